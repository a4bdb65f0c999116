#pragma once

// Synthesis for the stage server's requests: one synthesizer per model generation, so its
// transition matrices are kept between requests (another emotion or constraint only searches
// again) and dropped when a rebuild changes the model; the latest results are kept for the page
// to fetch their frames and speech.

#include <cstdint>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "base/status.h"
#include "synth/synthesizer.h"

namespace efase::preview {

// What a request asks for: `text` (Festival speaks it) or `phonemes` (an alignment file's
// text), emotion modifiers and constraints as their files' text, cost weights as
// `efase synth --weights` takes them.
struct SynthRequest {
  std::string text, emotion = "neutral", phonemes, emotions, constraints, weights;
};

// One result's frames (frames × markers × 3, mm, head frame) and speech.
struct SynthFrames {
  int64_t id = 0;
  std::vector<float> xyz;
  int markers = 0;
  double rate = 0;
  std::string wav_path;  // empty without speech
};

class SynthSession {
 public:
  // Speech files go to a folder of the session's own under `temp` (removed with the session);
  // `keep`: results kept.
  SynthSession(std::string db, std::filesystem::path temp, size_t keep = 16);
  ~SynthSession();
  SynthSession(const SynthSession&) = delete;
  SynthSession& operator=(const SynthSession&) = delete;

  // The `efase synth --json` report with `id`, `markers`, `frames_url` and `audio_url`. On an
  // error `http_status` says whose it is: 400 the request's, 409 a database without a model,
  // 500 the store's.
  Result<nlohmann::json> Synthesize(const SynthRequest& request, int& http_status);
  // A kept result, or null.
  std::shared_ptr<const SynthFrames> Find(int64_t id) const;

 private:
  std::string db_;
  std::filesystem::path temp_;
  std::filesystem::path scratch_;  // made on first need
  size_t keep_;
  mutable std::mutex mu_;
  int64_t generation_ = -1;
  std::unique_ptr<synth::Synthesizer> synthesizer_;
  std::deque<std::shared_ptr<const SynthFrames>> results_;
  int64_t next_id_ = 1;
};

}  // namespace efase::preview
