#include "align/spectrogram.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <mutex>
#include <numbers>
#include <string>
#include <vector>

#include <fftw3.h>

#include "base/check.h"
#include "base/png.h"

namespace efase::align {
namespace {

// The largest transform accepted: far beyond any useful resolution, small enough to allocate.
constexpr int kMaxFftSize = 1 << 20;

// FFTW's planner keeps global state: creating and destroying plans must be serialized, while
// executing a plan on its own buffers is thread-safe (FFTW manual, 5.4 "Thread safety").
std::mutex& PlannerMutex() {
  static std::mutex mutex;
  return mutex;
}

struct FftwFree {
  void operator()(void* p) const { fftwf_free(p); }
};

// One real-to-complex transform of `size` points with its aligned buffers, planned once.
class RealFft {
 public:
  explicit RealFft(int size)
      : in_(static_cast<float*>(fftwf_malloc(sizeof(float) * size))),
        out_(static_cast<fftwf_complex*>(fftwf_malloc(sizeof(fftwf_complex) * (size / 2 + 1)))) {
    EFASE_CHECK(in_ && out_) << "fftwf_malloc of " << size << " points failed";
    std::lock_guard<std::mutex> lock(PlannerMutex());
    plan_ = fftwf_plan_dft_r2c_1d(size, in_.get(), out_.get(), FFTW_ESTIMATE);
    EFASE_CHECK(plan_ != nullptr) << "FFTW could not plan " << size << " points";
  }
  ~RealFft() {
    std::lock_guard<std::mutex> lock(PlannerMutex());
    fftwf_destroy_plan(plan_);
  }
  RealFft(const RealFft&) = delete;
  RealFft& operator=(const RealFft&) = delete;

  float* in() { return in_.get(); }
  const fftwf_complex* out() const { return out_.get(); }
  void Execute() { fftwf_execute(plan_); }

 private:
  std::unique_ptr<float, FftwFree> in_;
  std::unique_ptr<fftwf_complex, FftwFree> out_;
  fftwf_plan plan_ = nullptr;
};

// The periodic Hann window (the one whose shifted copies at hop window/4 sum to a constant).
std::vector<float> HannWindow(int size) {
  std::vector<float> window(size);
  for (int i = 0; i < size; ++i) {
    window[i] = static_cast<float>(0.5 - 0.5 * std::cos(2 * std::numbers::pi * i / size));
  }
  return window;
}

// The frames, bins and their spacing of the spectrogram of `samples` samples (no values yet).
Spectrogram Shape(const SpectrogramOptions& options, int rate_hz, int64_t samples) {
  const int n = options.window;
  const int points = options.fft_size == 0 ? n : options.fft_size;
  Spectrogram shape;
  shape.frames = samples <= n ? 1 : static_cast<int>(1 + (samples - n) / options.hop);
  shape.bins = points / 2 + 1;
  shape.hop_s = static_cast<double>(options.hop) / rate_hz;
  shape.bin_hz = static_cast<double>(rate_hz) / points;
  if (options.max_hz > 0) {
    // A tolerance on the ratio, so that a limit on a bin (5000 Hz / 31.25 Hz = 160) keeps it.
    const double last = std::ceil(options.max_hz / shape.bin_hz - 1e-9);
    shape.bins = static_cast<int>(std::min<double>(last, shape.bins - 1)) + 1;
  }
  return shape;
}

// Maps t in 0..1 to black → blue → red → yellow → white.
void Ramp(double t, uint8_t* rgb) {
  static constexpr double kStops[5][3] = {
      {0, 0, 0}, {0, 0, 160}, {200, 0, 60}, {255, 210, 0}, {255, 255, 255}};
  const double x = std::clamp(t, 0.0, 1.0) * 4;
  const int i = std::min(static_cast<int>(x), 3);
  const double f = x - i;
  for (int c = 0; c < 3; ++c) {
    rgb[c] =
        static_cast<uint8_t>(std::lround(kStops[i][c] + f * (kStops[i + 1][c] - kStops[i][c])));
  }
}

}  // namespace

Status SpectrogramOptions::Check() const {
  if (window < 16 || window % 2 != 0) {
    return Status::Error("SpectrogramOptions.window: expected an even number >= 16, found " +
                         std::to_string(window));
  }
  if (hop < 1 || hop > window) {
    return Status::Error("SpectrogramOptions.hop: expected 1..window (" + std::to_string(window) +
                         "), found " + std::to_string(hop));
  }
  if (fft_size != 0 && (fft_size < window || fft_size % 2 != 0 || fft_size > kMaxFftSize)) {
    return Status::Error("SpectrogramOptions.fft_size: expected 0 (the window) or an even number " +
                         std::to_string(window) + ".." + std::to_string(kMaxFftSize) + ", found " +
                         std::to_string(fft_size));
  }
  if (!(max_hz >= 0) || !std::isfinite(max_hz)) {
    return Status::Error(
        "SpectrogramOptions.max_hz: expected 0 (up to Nyquist) or a frequency in "
        "Hz, found " +
        std::to_string(max_hz));
  }
  if (!(floor_db < 0)) {
    return Status::Error("SpectrogramOptions.floor_db: expected a negative dB level, found " +
                         std::to_string(floor_db));
  }
  return Status::Ok();
}

Result<Spectrogram> ComputeSpectrogram(const std::vector<float>& mono,
                                       int rate_hz,
                                       const SpectrogramOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  if (rate_hz <= 0) {
    return Status::Error("ComputeSpectrogram: expected a positive rate_hz, found " +
                         std::to_string(rate_hz));
  }
  if (mono.empty()) {
    return Status::Error("ComputeSpectrogram: empty signal");
  }
  const int n = options.window;
  const int points = options.fft_size == 0 ? n : options.fft_size;
  const auto samples = static_cast<int64_t>(mono.size());
  Spectrogram result = Shape(options, rate_hz, samples);
  result.db.resize(static_cast<size_t>(result.frames) * result.bins);

  const std::vector<float> window = HannWindow(n);
  double window_sum = 0;
  for (float w : window) window_sum += w;
  // A sine of amplitude A puts A · sum(w) / 2 in its bin (zero padding adds nothing to the sum):
  // this scale reads 0 dB at full scale. Levels come from the squared magnitude, one logarithm
  // a bin: 20 log10(|X| · scale) = 10 log10(|X|²) + 20 log10(scale).
  const auto offset_db = static_cast<float>(20 * std::log10(2 / window_sum));
  const auto floor_db = static_cast<float>(options.floor_db);

  RealFft fft(points);
  for (int f = 0; f < result.frames; ++f) {
    const int64_t start = static_cast<int64_t>(f) * options.hop;
    const int64_t available = std::min<int64_t>(n, samples - start);
    float* in = fft.in();
    for (int64_t i = 0; i < available; ++i) in[i] = mono[start + i] * window[i];
    std::fill(in + available, in + points, 0.0f);
    fft.Execute();
    const fftwf_complex* out = fft.out();
    float* row = &result.db[static_cast<size_t>(f) * result.bins];
    for (int b = 0; b < result.bins; ++b) {
      const float power = out[b][0] * out[b][0] + out[b][1] * out[b][1];
      const float db = power > 0 ? 10 * std::log10(power) + offset_db : floor_db;
      row[b] = std::max(db, floor_db);
    }
  }
  return result;
}

std::vector<WaveformPeaks> ComputePeaks(const std::vector<float>& mono, int base, int levels) {
  EFASE_CHECK(base >= 1) << "ComputePeaks: base " << base << " < 1";
  EFASE_CHECK(levels >= 1 && levels <= 24) << "ComputePeaks: levels " << levels << " not 1..24";
  std::vector<WaveformPeaks> pyramid(levels);
  WaveformPeaks& first = pyramid[0];
  first.samples_per_peak = base;
  const size_t blocks = (mono.size() + base - 1) / base;
  first.min.resize(blocks);
  first.max.resize(blocks);
  for (size_t i = 0; i < blocks; ++i) {
    const auto begin = mono.begin() + static_cast<std::ptrdiff_t>(i * base);
    const auto end =
        mono.begin() + static_cast<std::ptrdiff_t>(std::min(mono.size(), (i + 1) * base));
    const auto [lo, hi] = std::minmax_element(begin, end);
    first.min[i] = *lo;
    first.max[i] = *hi;
  }
  // Each level halves the one below: a block of 2s samples is two blocks of s.
  for (int k = 1; k < levels; ++k) {
    const WaveformPeaks& below = pyramid[k - 1];
    WaveformPeaks& level = pyramid[k];
    level.samples_per_peak = below.samples_per_peak * 2;
    const size_t count = (below.min.size() + 1) / 2;
    level.min.resize(count);
    level.max.resize(count);
    for (size_t i = 0; i < count; ++i) {
      const size_t j = std::min(2 * i + 1, below.min.size() - 1);
      level.min[i] = std::min(below.min[2 * i], below.min[j]);
      level.max[i] = std::max(below.max[2 * i], below.max[j]);
    }
  }
  return pyramid;
}

Status WriteSpectrogramPng(const std::string& path, const Spectrogram& spectrogram) {
  const size_t cells = static_cast<size_t>(spectrogram.frames) * spectrogram.bins;
  if (spectrogram.frames <= 0 || spectrogram.bins <= 0 || spectrogram.db.size() != cells) {
    return Status::Error(path + ": cannot draw a spectrogram of " +
                         std::to_string(spectrogram.frames) + " frames × " +
                         std::to_string(spectrogram.bins) + " bins with " +
                         std::to_string(spectrogram.db.size()) + " values");
  }
  const auto [lo_it, hi_it] = std::minmax_element(spectrogram.db.begin(), spectrogram.db.end());
  const double lo = *lo_it;
  const double range = std::max(static_cast<double>(*hi_it) - lo, 1e-6);
  Image image(spectrogram.frames, spectrogram.bins, 0);
  for (int f = 0; f < spectrogram.frames; ++f) {
    for (int b = 0; b < spectrogram.bins; ++b) {
      const int y = spectrogram.bins - 1 - b;  // low frequencies at the bottom
      const size_t pixel = (static_cast<size_t>(y) * image.width + f) * 3;
      Ramp((spectrogram.db[static_cast<size_t>(f) * spectrogram.bins + b] - lo) / range,
           &image.rgb[pixel]);
    }
  }
  return WritePng(path, image);
}

}  // namespace efase::align
