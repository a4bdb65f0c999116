#pragma once

#include <string>
#include <vector>

#include "base/status.h"
#include "devices/take.h"
#include "sim/articulation.h"

namespace efase::sim {

// How an emotion sounds: Festival's duration stretch and target pitch (Hz, mean and spread).
struct Prosody {
  double duration_stretch = 1.0;
  double f0_mean_hz = 105;
  double f0_std_hz = 14;
};
Prosody ProsodyFor(devices::Emotion emotion);

// One sentence to speak, and where Festival writes its audio and its segment times.
struct SpeechRequest {
  std::string text;
  devices::Emotion emotion = devices::Emotion::kNeutral;
  double tempo = 1.0;    // this repetition's own pace: multiplies the emotion's duration stretch
  std::string wav_path;  // 16 kHz mono RIFF
  std::string lab_path;  // Festival's segment file: "end_time 100 phone" lines after "#"
};

// Speaks every request with one Festival process (voice kal_diphone), writing each WAV and
// segment file: each request's emotion becomes its prosody (ProsodyFor), the duration stretch
// times its tempo, and the rest is align::SpeakAll (align/speech.h), whose errors it returns.
// `script_path` is where the Scheme script is kept (for reproducing a run).
// Errors: festival missing or failing (its last line of output is quoted), a file not written.
Status SpeakAll(const std::vector<SpeechRequest>& requests, const std::string& script_path);

// Reads Festival's segment file (also Festival's label files: "#" line, then "end 100 phone"
// or "end phone" lines) into segments starting at 0 s. Errors name the file and line.
Result<std::vector<Segment>> ReadFestivalLabels(const std::string& path);

// Writes segments as a Festival label file ("#", then "end 100 phone" lines, 4 decimals).
Status WriteFestivalLabels(const std::string& path, const std::vector<Segment>& segments);

}  // namespace efase::sim
