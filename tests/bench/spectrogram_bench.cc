// Spectrogram speed on a 10 s, 16 kHz signal (a chirp plus noise) with the default options
// (window 512, hop 128: 1,247 frames × 257 bins); target: under 50 ms. Also the waveform peaks.
//
// Run: build/tests/bench/spectrogram_bench [--benchmark_filter=...]

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "align/spectrogram.h"

namespace efase::align {
namespace {

constexpr int kRateHz = 16000;
constexpr int kSeconds = 10;

const std::vector<float>& BenchSignal() {
  static const std::vector<float> signal = [] {
    std::vector<float> s(kRateHz * kSeconds);
    std::mt19937 random(7);
    std::normal_distribution<float> noise(0, 0.01f);
    for (size_t i = 0; i < s.size(); ++i) {
      const double t = static_cast<double>(i) / kRateHz;
      // 100 Hz rising to 4 kHz over the 10 s.
      const double phase = 2 * std::numbers::pi * (100 * t + 195 * t * t);
      s[i] = static_cast<float>(0.5 * std::sin(phase)) + noise(random);
    }
    return s;
  }();
  return signal;
}

void BM_Spectrogram10s(benchmark::State& state) {
  const std::vector<float>& signal = BenchSignal();
  for (auto _ : state) {
    Result<Spectrogram> spectrogram = ComputeSpectrogram(signal, kRateHz, {});
    benchmark::DoNotOptimize(spectrogram);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(signal.size()));
}
BENCHMARK(BM_Spectrogram10s)->Unit(benchmark::kMillisecond);

void BM_Peaks10s(benchmark::State& state) {
  const std::vector<float>& signal = BenchSignal();
  for (auto _ : state) {
    std::vector<WaveformPeaks> peaks = ComputePeaks(signal);
    benchmark::DoNotOptimize(peaks);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(signal.size()));
}
BENCHMARK(BM_Peaks10s)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace efase::align

BENCHMARK_MAIN();
