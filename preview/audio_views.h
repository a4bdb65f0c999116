#pragma once

// What the alignment editor draws of a take's audio: a min/max waveform pyramid and a
// spectrogram quantized to bytes, as binary HTTP answers (a body and its X-Efase-* headers), and
// a small cache of them so that opening a take again costs no recomputation.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "align/spectrogram.h"
#include "base/status.h"

namespace efase::preview {

// One binary answer: application/octet-stream `body` with `headers` (name, value).
struct AudioView {
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
};

// The waveform of `mono` (samples in -1..1 at `rate_hz`): align::ComputePeaks(mono, 16, 8); for
// each level in order, its ceil(samples / samples_per_peak) minima then as many maxima, float32
// little-endian. Headers X-Efase-Rate (Hz), X-Efase-Samples, X-Efase-Levels (the levels'
// samples_per_peak, comma-separated).
AudioView WaveformView(const std::vector<float>& mono, int rate_hz);

// The editor's spectrogram analysis at `rate_hz`: a Hann window of 10 ms (rounded up to an even
// number of samples, at least 16), a hop of `hop_s` (2 ms by default; at least one sample),
// transforms of the next power of two at or above twice the window, levels down to -300 dB.
align::SpectrogramOptions EditorSpectrogramOptions(int rate_hz, double hop_s = 0.002);

struct SpectrogramViewOptions {
  double max_hz = 5000;  // highest frequency wanted, Hz; > 0 (clamped to the Nyquist frequency)
  double range_db = 70;  // levels from the loudest down to this far below it; 10..150
  double hop_ms = 2;     // time between frames, ms; 1..50 (a coarse first picture of a long take)

  // Ok, or an error naming the field and the violated constraint.
  Status Check() const;
};

// The spectrogram of `mono` with EditorSpectrogramOptions, bins 0 Hz up to the first at or above
// max_hz, as bytes: frames × bins row-major (frame-major), each round(255 · (dB − floor) /
// range_db) clamped to 0..255, where floor = max − range_db and max is the loudest value kept (a
// signal that is silent throughout reads 0). Headers X-Efase-Frames, -Bins, -Hop-S, -Bin-Hz,
// -Window-S, -Floor-Db, -Max-Db. Errors: options.Check(), an empty signal, a rate <= 0.
Result<AudioView> SpectrogramView(const std::vector<float>& mono,
                                  int rate_hz,
                                  const SpectrogramViewOptions& options);

// Recently computed answers by key, least recently used dropped first: at most `max_entries`,
// and at most `max_bytes` of bodies unless that would leave none. Thread-safe; answers are
// computed outside the lock, so two requests for different keys compute at once.
class AudioViewCache {
 public:
  AudioViewCache(size_t max_entries, size_t max_bytes);

  // The answer under `key`, made by `make` (and kept) when it is not there; `hit` tells which.
  // `make` may throw; nothing is kept then.
  std::shared_ptr<const AudioView> Get(const std::string& key,
                                       const std::function<AudioView()>& make,
                                       bool* hit = nullptr);

 private:
  using Entry = std::pair<std::string, std::shared_ptr<const AudioView>>;
  size_t max_entries_;
  size_t max_bytes_;
  std::mutex mu_;
  std::list<Entry> entries_;  // most recently used first
  size_t bytes_ = 0;
};

}  // namespace efase::preview
