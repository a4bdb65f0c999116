#include "sim/festival.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include "base/text.h"

namespace efase::sim {
namespace {

// A Scheme string literal.
std::string SchemeString(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

std::string Script(const std::vector<SpeechRequest>& requests) {
  std::ostringstream s;
  s.imbue(std::locale::classic());
  s << "(voice_kal_diphone)\n"
       ";; Utterance quotes its arguments, so the text goes in through eval.\n"
       "(define (efase_say text stretch f0mean f0std wav lab)\n"
       "  (Parameter.set 'Duration_Stretch stretch)\n"
       "  (set! int_lr_params (list (list 'target_f0_mean f0mean) (list 'target_f0_std f0std)\n"
       "                            (list 'model_f0_mean 170) (list 'model_f0_std 34)))\n"
       "  (let ((u (utt.synth (eval (list 'Utterance 'Text text)))))\n"
       "    (utt.save.wave u wav 'riff)\n"
       "    (utt.save.segs u lab)))\n";
  for (const SpeechRequest& r : requests) {
    const Prosody p = ProsodyFor(r.emotion);
    s << "(efase_say " << SchemeString(r.text) << " " << p.duration_stretch * r.tempo << " "
      << p.f0_mean_hz << " " << p.f0_std_hz << " " << SchemeString(r.wav_path) << " "
      << SchemeString(r.lab_path) << ")\n";
  }
  return s.str();
}

}  // namespace

Prosody ProsodyFor(devices::Emotion emotion) {
  switch (emotion) {
    case devices::Emotion::kNeutral:
      return {1.0, 105, 14};
    case devices::Emotion::kHappy:
      return {0.93, 135, 32};
    case devices::Emotion::kAngry:
      return {0.9, 125, 28};
    case devices::Emotion::kSad:
      return {1.22, 92, 7};
  }
  return {};
}

Status SpeakAll(const std::vector<SpeechRequest>& requests, const std::string& script_path) {
  {
    std::ofstream script(script_path, std::ios::trunc);
    script << Script(requests);
    if (!script) return Status::Error(script_path + ": cannot write the Festival script");
  }
  const std::string command = "festival -b '" + script_path + "' 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return Status::Error("cannot start festival");
  std::string output, line;
  char buf[4096];
  while (fgets(buf, sizeof buf, pipe) != nullptr) output += buf;
  const int status = pclose(pipe);
  for (const SpeechRequest& r : requests) {
    std::ifstream wav(r.wav_path, std::ios::binary);
    if (status != 0 || !wav.good() || !std::ifstream(r.lab_path).good()) {
      std::string last = output.substr(output.find_last_of('\n', output.size() - 2) + 1);
      return Status::Error("festival did not speak '" + r.text + "' (" + r.wav_path +
                           "; exit status " + std::to_string(status) +
                           "): " + std::string(Trim(last)) +
                           " (is Debian's festival with festvox-kallpc16k installed?)");
    }
  }
  return Status::Ok();
}

Result<std::vector<Segment>> ReadFestivalLabels(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::Error(path + ": cannot open");
  std::vector<Segment> segments;
  std::string line;
  int number = 0;
  bool in_body = false;
  double previous_end = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::string_view text = Trim(line);
    if (!in_body) {
      in_body = text == "#";
      continue;
    }
    if (text.empty()) continue;
    const std::vector<std::string_view> f = SplitWhitespace(text);
    const std::optional<double> end = f.empty() ? std::nullopt : ParseDouble(f[0]);
    if (!end || (f.size() != 2 && f.size() != 3) || *end < previous_end) {
      return Status::Error(path + ":" + std::to_string(number) +
                           ": expected 'end_time [100] phone' with increasing times, found '" +
                           Printable(text) + "'");
    }
    segments.push_back({std::string(f.back()), previous_end, *end});
    previous_end = *end;
  }
  if (segments.empty()) return Status::Error(path + ": no segments after the '#' line");
  return segments;
}

Status WriteFestivalLabels(const std::string& path, const std::vector<Segment>& segments) {
  std::ofstream out(path, std::ios::trunc);
  out << "#\n";
  char buf[64];
  for (const Segment& s : segments) {
    std::snprintf(buf, sizeof buf, "%.4f 100 %s\n", s.end_s, s.phone.c_str());
    out << buf;
  }
  out.close();
  if (!out) return Status::Error(path + ": write failed");
  return Status::Ok();
}

}  // namespace efase::sim
