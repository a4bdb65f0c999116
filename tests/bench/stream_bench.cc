// The live marker stream on loopback: a StreamServer sends a capture-sized take (102 markers) at
// 120 Hz, a TCP MarkerSource receives it, for a fixed wall-clock duration (60 s by default).
//
// Counters:
//   rate_hz          achieved arrival rate: (frames - 1) / (last - first receive time)
//   jitter_p50_ms,   inter-arrival jitter: |(r[i] - r[i-1]) - (n[i] - n[i-1]) / 120 s| over
//   jitter_p99_ms,   consecutive frames, r the receive time (steady clock, stamped by the
//   jitter_max_ms    receiver thread right after recv) and n the frame index
//   late_p99_ms,     lateness against the ideal schedule r[0] + (n[i] - n[0]) / 120 s, less the
//   late_max_ms      earliest frame's: how far arrivals stray from absolute pacing
//   drift_ms         lateness of the last frame minus the first's (0 for drift-free pacing)
//   lost_frames      frame indices that never arrived (SourceStatus::frames_lost)
//   frames           frames received
//
// Run: build/tests/bench/stream_bench [--stream_seconds=N] (or EFASE_STREAM_BENCH_SECONDS=N).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "base/text.h"
#include "devices/marker_source.h"
#include "sim/stream_server.h"

#include "tests/bench/bench_flags.h"

namespace efase {
namespace {

constexpr int kMarkers = 102;
constexpr int64_t kTakeFrames = 1200;  // 10 s, looped
constexpr double kRateHz = 120;

double g_duration_s = 60;

devices::Take BenchTake() {
  devices::Take take;
  take.meta.rate_hz = kRateHz;
  take.meta.id = "bench";
  for (int m = 0; m < kMarkers; ++m) take.layout.names.push_back("F" + std::to_string(m));
  take.xyz.resize(static_cast<size_t>(kTakeFrames) * kMarkers * 3);
  for (size_t i = 0; i < take.xyz.size(); ++i) {
    take.xyz[i] = static_cast<float>(100.0 * std::sin(0.001 * static_cast<double>(i)));
  }
  return take;
}

double Seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The q-quantile (0..1) of `v`, which it sorts.
double Quantile(std::vector<double>& v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t i = static_cast<size_t>(std::llround(q * static_cast<double>(v.size() - 1)));
  return v[i];
}

struct Arrival {
  int64_t index;
  double received_s;
};

void SetCounters(benchmark::State& state,
                 const std::vector<Arrival>& a,
                 const devices::SourceStatus& status) {
  std::vector<double> jitter_ms, late_ms;
  for (size_t i = 1; i < a.size(); ++i) {
    const double ideal = static_cast<double>(a[i].index - a[i - 1].index) / kRateHz;
    jitter_ms.push_back(1e3 * std::abs(a[i].received_s - a[i - 1].received_s - ideal));
  }
  double earliest = 0;
  for (const Arrival& x : a) {
    const double late =
        x.received_s - a[0].received_s - static_cast<double>(x.index - a[0].index) / kRateHz;
    late_ms.push_back(1e3 * late);
    earliest = std::min(earliest, 1e3 * late);
  }
  for (double& l : late_ms) l -= earliest;
  const double drift = late_ms.back() - late_ms.front();
  state.counters["frames"] = static_cast<double>(a.size());
  state.counters["rate_hz"] =
      static_cast<double>(a.size() - 1) / (a.back().received_s - a.front().received_s);
  state.counters["jitter_p50_ms"] = Quantile(jitter_ms, 0.5);
  state.counters["jitter_p99_ms"] = Quantile(jitter_ms, 0.99);
  state.counters["jitter_max_ms"] = *std::max_element(jitter_ms.begin(), jitter_ms.end());
  state.counters["late_p99_ms"] = Quantile(late_ms, 0.99);
  state.counters["late_max_ms"] = *std::max_element(late_ms.begin(), late_ms.end());
  state.counters["drift_ms"] = drift;
  state.counters["lost_frames"] = static_cast<double>(status.frames_lost);
  state.counters["overflowed"] = static_cast<double>(status.frames_overflowed);
}

void LiveStream(benchmark::State& state) {
  const devices::Take take = BenchTake();
  for (auto _ : state) {
    Result<std::unique_ptr<sim::StreamServer>> server = sim::StreamServer::Start({}, take);
    if (!server.ok()) return state.SkipWithError(server.message().c_str());
    devices::MarkerSourceOptions options;
    options.address = "tcp://127.0.0.1:" + std::to_string((*server)->port());
    Result<std::unique_ptr<devices::MarkerSource>> source = devices::CreateMarkerSource(options);
    if (!source.ok()) return state.SkipWithError(source.message().c_str());
    std::vector<Arrival> arrivals;
    arrivals.reserve(static_cast<size_t>(g_duration_s * kRateHz * 1.1) + 16);
    double end = Seconds() + 2;  // to connect; then the duration from the first frame
    while (Seconds() < end) {
      Result<std::optional<devices::StreamFrame>> frame = (*source)->Next(0.5);
      if (!frame.ok()) return state.SkipWithError(frame.message().c_str());
      if (!frame->has_value()) continue;
      if (arrivals.empty()) end = (*frame)->received_s + g_duration_s;
      arrivals.push_back({(*frame)->index, (*frame)->received_s});
    }
    if (arrivals.size() < 2) return state.SkipWithError("no frames arrived");
    SetCounters(state, arrivals, (*source)->status());
    state.SetLabel(sim::FormatStats((*server)->stats(), kRateHz));
  }
}
BENCHMARK(LiveStream)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);

}  // namespace
}  // namespace efase

int main(int argc, char** argv) {
  efase::g_duration_s =
      efase::DurationFlag(argc, argv, "stream_seconds", "EFASE_STREAM_BENCH_SECONDS", 60);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
