#include "tests/support/test_voices.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include "align/festival_labels.h"
#include "base/text.h"

namespace efase::testing {
namespace {

std::string Quote(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string SchemeQuote(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

Result<std::string> Run(const std::string& command) {
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return Status::Error("cannot run " + command);
  std::string output;
  char buf[4096];
  while (fgets(buf, sizeof buf, pipe) != nullptr) output += buf;
  const int status = pclose(pipe);
  if (status != 0)
    return Status::Error(command + ": exit status " + std::to_string(status) + ": " + output);
  return output;
}

std::string Path(const std::string& dir, TestVoice voice, size_t i, const char* ext) {
  return dir + "/" + VoiceName(voice) + "_" + std::to_string(i) + ext;
}

// flite -psdur prints "phone:end_time" pairs separated by spaces.
Result<std::vector<align::Interval>> ParsePsdur(const std::string& output) {
  std::vector<align::Interval> out;
  for (std::string_view field : SplitWhitespace(output)) {
    const size_t colon = field.rfind(':');
    if (colon == std::string_view::npos) continue;
    std::optional<double> end = ParseDouble(field.substr(colon + 1));
    if (!end) return Status::Error("flite -psdur: cannot read '" + std::string(field) + "'");
    const double start = out.empty() ? 0 : out.back().end;
    if (*end <= start) continue;  // a zero-length segment marks nothing
    out.push_back({std::string(field.substr(0, colon)), start, *end, 0});
  }
  if (out.empty()) return Status::Error("flite -psdur printed no segments");
  return out;
}

Result<std::vector<VoiceSample>> Flite(TestVoice voice,
                                       const std::string& name,
                                       const std::vector<std::string>& texts,
                                       const std::string& dir) {
  std::vector<VoiceSample> out;
  for (size_t i = 0; i < texts.size(); ++i) {
    const std::string wav = Path(dir, voice, i, ".wav");
    Result<std::string> printed =
        Run("flite -voice " + name + " -psdur -t " + Quote(texts[i]) + " -o " + Quote(wav));
    if (!printed.ok()) return printed.status();
    Result<std::vector<align::Interval>> truth = ParsePsdur(*printed);
    if (!truth.ok()) return truth.status();
    out.push_back({texts[i], wav, std::move(*truth)});
  }
  return out;
}

Result<std::vector<VoiceSample>> Festival(TestVoice voice,
                                          const std::string& voice_call,
                                          const std::vector<std::string>& texts,
                                          const std::string& dir) {
  const std::string script = dir + "/" + VoiceName(voice) + ".scm";
  {
    std::ofstream s(script);
    s << "(" << voice_call << ")\n";
    for (size_t i = 0; i < texts.size(); ++i) {
      s << "(let ((u (utt.synth (eval (list 'Utterance 'Text " << SchemeQuote(texts[i]) << ")))))\n"
        << "  (utt.save.wave u " << SchemeQuote(Path(dir, voice, i, ".wav")) << " 'riff)\n"
        << "  (utt.save.segs u " << SchemeQuote(Path(dir, voice, i, ".lab")) << "))\n";
    }
  }
  Result<std::string> run = Run("festival -b " + Quote(script));
  if (!run.ok()) return run.status();
  std::vector<VoiceSample> out;
  for (size_t i = 0; i < texts.size(); ++i) {
    std::ifstream in(Path(dir, voice, i, ".lab"));
    std::stringstream text;
    text << in.rdbuf();
    std::vector<align::Problem> problems;
    Result<std::vector<align::Interval>> truth = align::ParseFestivalLabels(text.str(), problems);
    if (!truth.ok() || truth->empty()) {
      return Status::Error("festival (" + voice_call + ") wrote no segments for \"" + texts[i] +
                           "\": " + run.value());
    }
    out.push_back({texts[i], Path(dir, voice, i, ".wav"), std::move(*truth)});
  }
  return out;
}

}  // namespace

const std::vector<TestVoice>& AllTestVoices() {
  static const std::vector<TestVoice> kAll = {TestVoice::kKalDiphone,
                                              TestVoice::kSltHts,
                                              TestVoice::kFliteRms,
                                              TestVoice::kFliteSlt,
                                              TestVoice::kFliteAwb};
  return kAll;
}

std::string VoiceName(TestVoice voice) {
  switch (voice) {
    case TestVoice::kKalDiphone:
      return "kal_diphone";
    case TestVoice::kSltHts:
      return "slt_hts";
    case TestVoice::kFliteRms:
      return "flite_rms";
    case TestVoice::kFliteSlt:
      return "flite_slt";
    case TestVoice::kFliteAwb:
      return "flite_awb";
    case TestVoice::kKedDiphone:
      return "ked_diphone";
  }
  return "?";
}

std::optional<TestVoice> VoiceNamed(const std::string& name) {
  for (TestVoice v : {TestVoice::kKalDiphone,
                      TestVoice::kSltHts,
                      TestVoice::kFliteRms,
                      TestVoice::kFliteSlt,
                      TestVoice::kFliteAwb,
                      TestVoice::kKedDiphone}) {
    if (VoiceName(v) == name) return v;
  }
  return std::nullopt;
}

Result<std::vector<VoiceSample>> SpeakWith(TestVoice voice,
                                           const std::vector<std::string>& texts,
                                           const std::string& dir) {
  switch (voice) {
    case TestVoice::kKalDiphone:
      return Festival(voice, "voice_kal_diphone", texts, dir);
    case TestVoice::kSltHts:
      return Festival(voice, "voice_cmu_us_slt_arctic_hts", texts, dir);
    case TestVoice::kFliteRms:
      return Flite(voice, "rms", texts, dir);
    case TestVoice::kFliteSlt:
      return Flite(voice, "slt", texts, dir);
    case TestVoice::kFliteAwb:
      return Flite(voice, "awb", texts, dir);
    case TestVoice::kKedDiphone:
      return Festival(voice, "voice_ked_diphone", texts, dir);
  }
  return Status::Error("unknown voice");
}

}  // namespace efase::testing
