#pragma once

// Audio files (WAV and the other formats libsndfile reads): 16/24/32-bit PCM and float samples,
// any channel count and rate, decoded to interleaved floats in -1..1.

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"

namespace efase::align {

struct Audio {
  int rate_hz = 0;             // samples a second, per channel
  int channels = 0;            // interleaved channels in `samples`
  std::vector<float> samples;  // frames × channels, interleaved, full scale -1..1

  // The channels averaged into one: one value a frame, -1..1.
  std::vector<float> Mono() const;
  // Duration in seconds (frames / rate_hz); 0 when rate_hz is 0.
  double seconds() const;
};

// Reads the audio file at `path`. Errors name the file and carry libsndfile's message (not a
// sound file, truncated header, unsupported encoding) or say the file holds no frames.
Result<Audio> ReadWav(const std::string& path);

// Reads audio from `bytes` held in memory (the database keeps WAV files as blobs), through
// libsndfile's virtual I/O; `bytes` is only read during the call. Errors as ReadWav, named
// "<memory>".
Result<Audio> ReadWavBytes(const std::vector<uint8_t>& bytes);

// `audio` as a WAV file's bytes: 16-bit PCM, its channels and rate (samples clipped to -1..1).
std::vector<uint8_t> EncodeWav(const Audio& audio);

}  // namespace efase::align
