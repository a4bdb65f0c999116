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

// The channels averaged into one and brought to `rate_hz` by libsamplerate's band-limited
// (sinc) converter, or as they are when the rate is already `rate_hz`. Errors: a rate that is not
// positive, the converter failing.
Result<std::vector<float>> MonoAt(const Audio& audio, int rate_hz);

// Facts of an audio file read from its header alone (nothing decoded): for refusing a file too
// long to handle before its samples are read. Errors as ReadWav.
struct AudioInfo {
  int rate_hz = 0;
  int channels = 0;
  int64_t frames = 0;
  double seconds() const { return rate_hz > 0 ? static_cast<double>(frames) / rate_hz : 0; }
};
Result<AudioInfo> ProbeWav(const std::string& path);

// `audio` as a WAV file's bytes: 16-bit PCM, its channels and rate (samples clipped to -1..1).
std::vector<uint8_t> EncodeWav(const Audio& audio);

}  // namespace efase::align
