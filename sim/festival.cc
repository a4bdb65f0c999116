#include "sim/festival.h"

#include <cstdio>
#include <fstream>

#include "align/speech.h"
#include "base/text.h"

namespace efase::sim {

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
  std::vector<align::SpeechRequest> spoken;
  spoken.reserve(requests.size());
  for (const SpeechRequest& r : requests) {
    const Prosody p = ProsodyFor(r.emotion);
    align::SpeechRequest& s = spoken.emplace_back();
    s.text = r.text;
    s.duration_stretch = p.duration_stretch * r.tempo;
    s.f0_mean_hz = p.f0_mean_hz;
    s.f0_std_hz = p.f0_std_hz;
    s.wav_path = r.wav_path;
    s.lab_path = r.lab_path;
  }
  return align::SpeakAll(spoken, script_path);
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
