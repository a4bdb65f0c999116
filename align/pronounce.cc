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

std::string Which(size_t index, size_t count, const std::string& text) {
  return count == 1 ? "text \"" + text + "\""
                    : "text " + std::to_string(index) + " (\"" + text + "\")";
}

// Parses the front end's output for `texts`.
Result<std::vector<Pronunciation>> Parse(const std::string& output,
                                         const std::vector<std::string>& texts) {
  std::vector<Pronunciation> out(1);
  std::vector<std::string> silent;  // tokens of the current text that Festival could not say
  std::istringstream in(output);
  std::string line;
  // A token without phones is dropped; one with letters in it is remembered for the error.
  auto finish_token = [&] {
    Pronunciation& p = out.back();
    if (!p.words.empty() && p.words.back().phones.empty()) {
      if (!Sayable(p.words.back().text)) silent.push_back("'" + p.words.back().text + "'");
      p.words.pop_back();
    }
  };
  while (std::getline(in, line)) {
    const std::vector<std::string_view> f = SplitFields(line, '\t');
    if (f.empty()) continue;
    const size_t index = out.size() - 1;
    if (index >= texts.size())
      return Status::Error("festival's front end wrote more texts than asked");
    if (f[0] == "T" && f.size() == 2) {
      finish_token();
      out.back().words.push_back({std::string(f[1]), {}, false});
    } else if (f[0] == "P" && f.size() == 3 && !out.back().words.empty()) {
      Result<std::string> phone = MapPhone(f[1]);
      if (!phone.ok() || *phone == "pau") {
        return Status::Error(Which(index, texts.size(), texts[index]) +
                             ": festival's front end gave an unknown phone '" + std::string(f[1]) +
                             "'");
      }
      out.back().words.back().phones.push_back(*phone);
      out.back().words.back().phrase_break = f[2] == "pau";
    } else if (f[0] == "E") {
      finish_token();
      if (!silent.empty()) {
        std::string list;
        for (const std::string& token : silent) list += (list.empty() ? "" : ", ") + token;
        return Status::Error(Which(index, texts.size(), texts[index]) + ": Festival cannot say " +
                             list + " (no letters it knows; spell it in English)");
      }
      if (out.back().words.empty()) {
        return Status::Error(Which(index, texts.size(), texts[index]) + ": no word to say");
      }
      out.emplace_back();
    }
  }
  out.pop_back();
  if (out.size() != texts.size()) return Status::Error("festival's front end stopped early");
  return out;
}

}  // namespace

Result<std::vector<Pronunciation>> PronounceAll(const std::vector<std::string>& texts) {
  for (size_t i = 0; i < texts.size(); ++i) {
    if (internal::IsBlank(texts[i])) {
      return Status::Error(texts.size() == 1 ? std::string("the text is empty; nothing to align")
                                             : "text " + std::to_string(i) + " is empty");
    }
  }
  if (texts.empty()) return std::vector<Pronunciation>{};
  const std::string stem =
      (std::filesystem::temp_directory_path() / ("efase-pronounce-" + internal::UniqueSuffix()))
          .string();
  const std::string script_path = stem + ".scm", out_path = stem + ".txt";
  {
    std::ofstream script(script_path, std::ios::trunc);
    script << kPrelude << "(set! efase_out (fopen " << SchemeString(out_path) << " \"w\"))\n";
    for (const std::string& text : texts)
      script << "(efase_pron efase_out " << SchemeString(text) << ")\n";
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
  return Parse(output.str(), texts);
}

Result<Pronunciation> Pronounce(const std::string& text) {
  Result<std::vector<Pronunciation>> all = PronounceAll({text});
  if (!all.ok()) return all.status();
  return std::move(all->front());
}

}  // namespace efase::align
