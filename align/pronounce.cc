#include "align/pronounce.h"

#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string_view>

#include "align/festival_process.h"
#include "align/phone_set.h"
#include "base/text.h"

namespace efase::align {
namespace {

using internal::SchemeString;

// Runs the front end up to the post-lexical rules (no waveform) and writes, for each text,
// "T<tab>token" for every token, "P<tab>phone<tab>next segment" for each of its phones, "E"
// at the end.
constexpr const char* kPrelude =
    "(voice_kal_diphone)\n"
    "(define (efase_segs w)\n"
    "  (let ((ss (item.relation w 'SylStructure)))\n"
    "    (if ss (apply append (mapcar item.daughters (item.daughters ss))) nil)))\n"
    "(define (efase_tokens fd tok)\n"
    "  (if tok\n"
    "      (begin\n"
    "        (format fd \"T\\t%s\\n\" (item.name tok))\n"
    "        (mapcar (lambda (w)\n"
    "                  (mapcar (lambda (s)\n"
    "                            (format fd \"P\\t%s\\t%s\\n\" (item.name s)\n"
    "                                    (item.feat s \"R:Segment.n.name\")))\n"
    "                          (efase_segs w)))\n"
    "                (item.daughters tok))\n"
    "        (efase_tokens fd (item.next tok)))))\n"
    ";; Utterance quotes its arguments, so the text goes in through eval.\n"
    "(define (efase_pron fd text)\n"
    "  (let ((u (eval (list 'Utterance 'Text text))))\n"
    "    (Initialize u) (Text u) (Token_POS u) (Token u) (POS u) (Phrasify u) (Word u)\n"
    "    (Pauses u) (PostLex u)\n"
    "    (efase_tokens fd (utt.relation.first u 'Token))\n"
    "    (format fd \"E\\n\")))\n";

// A token with no phones is punctuation ("--") unless it holds letters, digits or bytes
// outside ASCII, which Festival could not say.
bool Sayable(const std::string& token) {
  for (char c : token) {
    const auto u = static_cast<unsigned char>(c);
    if (u >= 0x80 || std::isalnum(u)) return false;
  }
  return true;
}

// The text, for messages (cut at 60 bytes): "the text \"...\"".
std::string Which(const std::string& text) {
  return "the text \"" + (text.size() > 60 ? text.substr(0, 57) + "..." : text) + "\"";
}

// Reads the front end's output: one pronunciation (or why there is none) per text sent, in
// order; `name(k)` names the k-th text sent for messages.
template <typename Name>
Result<std::vector<Result<Pronunciation>>> Parse(const std::string& output,
                                                 size_t sent,
                                                 const Name& name) {
  std::vector<Result<Pronunciation>> results;
  Pronunciation current;
  std::vector<std::string> silent;  // tokens of the current text that Festival could not say
  std::string unknown;              // a phone the front end gave that is not Festival's
  // A token without phones is dropped; one with letters in it is remembered for the error.
  auto finish_token = [&] {
    if (!current.words.empty() && current.words.back().phones.empty()) {
      if (!Sayable(current.words.back().text))
        silent.push_back("'" + current.words.back().text + "'");
      current.words.pop_back();
    }
  };
  std::istringstream in(output);
  std::string line;
  while (std::getline(in, line)) {
    const std::vector<std::string_view> f = SplitFields(line, '\t');
    if (f.empty()) continue;
    if (results.size() >= sent)
      return Status::Error("festival's front end wrote more texts than asked");
    if (f[0] == "T" && f.size() == 2) {
      finish_token();
      current.words.push_back({std::string(f[1]), {}, false});
    } else if (f[0] == "P" && f.size() == 3 && !current.words.empty()) {
      Result<std::string> phone = MapPhone(f[1]);
      if (!phone.ok() || *phone == "pau") {
        unknown = std::string(f[1]);
        continue;
      }
      current.words.back().phones.push_back(*phone);
      current.words.back().phrase_break = f[2] == "pau";
    } else if (f[0] == "E") {
      finish_token();
      const std::string which = name(results.size());
      if (!unknown.empty()) {
        results.push_back(Status::Error(which + ": festival's front end gave an unknown phone '" +
                                        unknown + "'"));
      } else if (!silent.empty()) {
        results.push_back(Status::Error(which + ": Festival cannot say " + Join(silent, ", ") +
                                        " (no letters it knows; spell it in English)"));
      } else if (current.words.empty()) {
        results.push_back(Status::Error(which + ": no word to say"));
      } else {
        results.push_back(std::move(current));
      }
      current = {};
      silent.clear();
      unknown.clear();
    }
  }
  if (results.size() != sent) return Status::Error("festival's front end stopped early");
  return results;
}

// Runs the front end on `texts` (none blank); its output.
Result<std::string> RunFrontEnd(const std::vector<std::string>& texts) {
  const std::string stem =
      (std::filesystem::temp_directory_path() / ("efase-pronounce-" + internal::UniqueSuffix()))
          .string();
  const std::string script_path = stem + ".scm", out_path = stem + ".txt";
  {
    std::ofstream script(script_path, std::ios::trunc);
    script << kPrelude << "(set! efase_out (fopen " << SchemeString(out_path) << " \"w\"))\n";
    for (const std::string& text : texts) {
      script << "(efase_pron efase_out " << SchemeString(text) << ")\n";
    }
    script << "(fclose efase_out)\n";
    if (!script) return Status::Error(script_path + ": cannot write the Festival script");
  }
  std::string log;
  Result<int> status = internal::RunFestival(script_path, log);
  std::ifstream in(out_path, std::ios::binary);
  std::ostringstream output;
  output << in.rdbuf();
  std::error_code ignored;
  std::filesystem::remove(script_path, ignored);
  std::filesystem::remove(out_path, ignored);
  if (!status.ok()) return status.status();
  if (*status != 0) {
    return Status::Error("festival's front end failed (exit status " + std::to_string(*status) +
                         "): " + internal::LastLine(log) +
                         " (is Debian's festival with festvox-kallpc16k installed?)");
  }
  return output.str();
}

}  // namespace

Result<std::vector<Result<Pronunciation>>> PronounceEach(const std::vector<std::string>& texts) {
  std::vector<std::string> sent;
  std::vector<size_t> index;  // texts[index[k]] is sent[k]
  for (size_t i = 0; i < texts.size(); ++i) {
    if (!internal::IsBlank(texts[i])) {
      sent.push_back(texts[i]);
      index.push_back(i);
    }
  }
  std::vector<Result<Pronunciation>> out;
  for (size_t i = 0; i < texts.size(); ++i) {
    out.push_back(Status::Error(texts.size() == 1
                                    ? std::string("the text is empty; nothing to align")
                                    : "text " + std::to_string(i) + " is empty"));
  }
  if (sent.empty()) return out;
  Result<std::string> output = RunFrontEnd(sent);
  if (!output.ok()) return output.status();
  Result<std::vector<Result<Pronunciation>>> parsed =
      Parse(*output, sent.size(), [&](size_t k) { return Which(texts[index[k]]); });
  if (!parsed.ok()) return parsed.status();
  for (size_t k = 0; k < sent.size(); ++k) out[index[k]] = std::move((*parsed)[k]);
  return out;
}

Result<std::vector<Pronunciation>> PronounceAll(const std::vector<std::string>& texts) {
  Result<std::vector<Result<Pronunciation>>> each = PronounceEach(texts);
  if (!each.ok()) return each.status();
  std::vector<Pronunciation> out;
  for (Result<Pronunciation>& p : *each) {
    if (!p.ok()) return p.status();
    out.push_back(std::move(*p));
  }
  return out;
}

Result<Pronunciation> Pronounce(const std::string& text) {
  Result<std::vector<Pronunciation>> all = PronounceAll({text});
  if (!all.ok()) return all.status();
  return std::move(all->front());
}

}  // namespace efase::align
