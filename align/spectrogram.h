#pragma once

// Short-time spectra and waveform overviews of a mono signal, for the alignment view.

#include <string>
#include <vector>

#include "base/status.h"

namespace efase::align {

struct SpectrogramOptions {
  int window = 512;        // samples a frame (Hann-weighted); >= 16, even
  int hop = 128;           // samples between frame starts; 1..window
  double floor_db = -100;  // lowest level kept, dB re full scale; < 0
  // Points of each transform: 0 means `window`; otherwise an even number >= window, the
  // weighted window zero-padded to it (finer bins, the same time resolution).
  int fft_size = 0;
  // Highest frequency kept, Hz: 0 keeps every bin up to the Nyquist frequency; otherwise the bins
  // from 0 Hz up to and including the first at or above max_hz (all of them past Nyquist); >= 0.
  double max_hz = 0;

  // Ok, or an error naming the field and the violated constraint.
  Status Check() const;
};

struct Spectrogram {
  int frames = 0;         // time frames
  int bins = 0;           // frequency bins, fft_size / 2 + 1 (0 Hz .. Nyquist), fewer with max_hz
  double hop_s = 0;       // seconds between frames; frame f starts at f · hop_s
  double bin_hz = 0;      // Hz between bins, rate / fft_size; bin b is centred at b · bin_hz
  std::vector<float> db;  // frames × bins, row-major, dB re full scale, >= floor_db
};

// The magnitude spectrogram of `mono` (samples in -1..1 at `rate_hz`): Hann window, real FFT of
// options.fft_size points (the window zero-padded), the magnitude scaled so a full-scale sine
// peaks at 0 dB. Frames start every `hop` samples while a
// whole window fits; a signal shorter than one window gives one zero-padded frame. Errors:
// options.Check(), rate_hz <= 0, an empty signal. Thread-safe.
Result<Spectrogram> ComputeSpectrogram(const std::vector<float>& mono,
                                       int rate_hz,
                                       const SpectrogramOptions& options);

struct WaveformPeaks {
  int samples_per_peak = 0;  // input samples summarized by each min/max pair
  std::vector<float> min;    // ceil(samples / samples_per_peak) values, the lowest of each block
  std::vector<float> max;    // likewise, the highest of each block
};

// Min/max overviews of `mono` for a zoomable waveform: level k summarizes blocks of
// base · 2^k samples (the last block may be shorter), each level built from the one below.
// EFASE_CHECK: base >= 1, 1 <= levels <= 24. An empty signal gives levels with no peaks.
std::vector<WaveformPeaks> ComputePeaks(const std::vector<float>& mono,
                                        int base = 64,
                                        int levels = 8);

// Writes `spectrogram` as a PNG, one column a frame and one row a bin, low frequencies at the
// bottom, floor..max dB mapped along a black-blue-red-yellow-white ramp. Errors: an empty
// spectrogram, the file.
Status WriteSpectrogramPng(const std::string& path, const Spectrogram& spectrogram);

}  // namespace efase::align
