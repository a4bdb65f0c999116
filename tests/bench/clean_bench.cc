// Cleaning speed on a simulated session (102 markers at 120 Hz with head motion, noise,
// occlusions and label swaps, as `efase sim session` writes it): frames per second on one core.
//
//   Clean:            the whole ingest cleaning of a take (ingest::Clean): head-motion removal,
//                     swap repair, spike removal, gap filling, the database layout.
//   RemoveHeadMotion: the robust per-frame pose fit and the transform into head coordinates.
//   RepairSwaps, RemoveSpikes, FillGaps: each step alone on head-frame data.
//   BuildHeadModel:   rigid-marker selection and the reference shape over the session.
//
// Run: build/tests/bench/clean_bench [--benchmark_filter=...]; the session (16 sentences × 4
// emotions) is generated once into the system's temporary folder.

#include <filesystem>

#include <benchmark/benchmark.h>
#include <unistd.h>

#include "devices/c3d_reader.h"
#include "ingest/clean.h"
#include "ingest/markers.h"
#include "sim/session.h"

namespace efase::ingest {
namespace {

struct Bench {
  std::vector<devices::Take> takes;
  std::vector<const devices::Take*> ptrs;
  HeadModel model;
  devices::MarkerLayout layout;
  int64_t frames = 0;
  std::vector<FloatBuffer> head;  // head-frame data per take, for the single-step benchmarks
  std::vector<std::vector<float>> reference;
};

const Bench& Session() {
  static const Bench bench = [] {
    Bench b;
    const auto dir = std::filesystem::temp_directory_path() /
                     ("efase_clean_bench_" + std::to_string(::getpid()));
    sim::SessionOptions o;
    o.out_dir = dir.string();
    o.sentences = 16;
    o.seed = 5;
    Result<sim::SessionSummary> s = sim::GenerateSession(o);
    if (!s.ok()) throw std::runtime_error(s.message());
    for (const auto& e : std::filesystem::directory_iterator(dir / "takes")) {
      if (e.path().extension() != ".c3d") continue;
      Result<devices::Take> t = devices::ReadC3dFile(e.path().string());
      if (!t.ok() || !devices::ConvertToMillimetres(*t).ok()) throw std::runtime_error("read");
      b.frames += t->frames();
      b.takes.push_back(std::move(*t));
    }
    std::filesystem::remove_all(dir);
    for (const devices::Take& t : b.takes) b.ptrs.push_back(&t);
    Result<HeadModel> m = BuildHeadModel(b.ptrs, {});
    if (!m.ok()) throw std::runtime_error(m.message());
    b.model = *m;
    MarkerSelectionOptions so;
    so.always_keep = b.model.rigid;
    Result<MarkerSelection> sel = SelectMarkers(b.ptrs, so);
    if (!sel.ok()) throw std::runtime_error(sel.message());
    b.layout = sel->layout;
    for (const devices::Take& t : b.takes) {
      FloatBuffer head;
      std::vector<SampleEdit> edits;
      if (!RemoveHeadMotion(t, b.model, {}, head, edits).ok()) throw std::runtime_error("pose");
      std::vector<float> ref(static_cast<size_t>(t.markers()) * 3);
      for (int i = 0; i < t.markers() * 3; ++i)
        ref[static_cast<size_t>(i)] = head[static_cast<size_t>(i)];
      b.head.push_back(std::move(head));
      b.reference.push_back(std::move(ref));
    }
    return b;
  }();
  return bench;
}

std::vector<int> Kept(const devices::Take& t, const devices::MarkerLayout& layout) {
  Result<std::vector<int>> k = MapLayout(layout, t);
  return k.ok() ? *k : std::vector<int>{};
}

void BM_Clean(benchmark::State& state) {
  const Bench& b = Session();
  CleanScratch scratch;
  for (auto _ : state) {
    for (const devices::Take& t : b.takes) {
      Result<CleanTake> c = Clean(t, b.layout, b.model, {}, &scratch);
      benchmark::DoNotOptimize(c);
    }
  }
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(b.frames),
                                                  benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_Clean)->Unit(benchmark::kMillisecond);

void BM_RemoveHeadMotion(benchmark::State& state) {
  const Bench& b = Session();
  FloatBuffer head;
  std::vector<SampleEdit> edits;
  for (auto _ : state) {
    for (const devices::Take& t : b.takes) {
      edits.clear();
      Result<std::vector<HeadPose>> p = RemoveHeadMotion(t, b.model, {}, head, edits);
      benchmark::DoNotOptimize(p);
    }
  }
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(b.frames),
                                                  benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_RemoveHeadMotion)->Unit(benchmark::kMillisecond);

// One cleaning step on a copy of each take's head-frame data (the copy is timed too: a memcpy
// of the take, small next to the step).
template <typename Step>
void RunStep(benchmark::State& state, Step step) {
  const Bench& b = Session();
  FloatBuffer work;
  std::vector<SampleEdit> edits;
  for (auto _ : state) {
    for (size_t k = 0; k < b.takes.size(); ++k) {
      work.assign(b.head[k].begin(), b.head[k].end());
      edits.clear();
      step(b, k, work, edits);
      benchmark::DoNotOptimize(work.data());
    }
  }
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(b.frames),
                                                  benchmark::Counter::kIsIterationInvariantRate);
}

void BM_RepairSwaps(benchmark::State& state) {
  RunStep(state, [](const Bench& b, size_t k, FloatBuffer& w, std::vector<SampleEdit>& e) {
    RepairSwaps(w.data(), b.takes[k].frames(), b.takes[k].markers(), b.reference[k].data(), {}, e);
  });
}
BENCHMARK(BM_RepairSwaps)->Unit(benchmark::kMillisecond);

void BM_RemoveSpikes(benchmark::State& state) {
  RunStep(state, [](const Bench& b, size_t k, FloatBuffer& w, std::vector<SampleEdit>& e) {
    RemoveSpikes(
        w.data(), b.takes[k].frames(), b.takes[k].markers(), Kept(b.takes[k], b.layout), {}, e);
  });
}
BENCHMARK(BM_RemoveSpikes)->Unit(benchmark::kMillisecond);

void BM_FillGaps(benchmark::State& state) {
  RunStep(state, [](const Bench& b, size_t k, FloatBuffer& w, std::vector<SampleEdit>& e) {
    FillGaps(
        w.data(), b.takes[k].frames(), b.takes[k].markers(), Kept(b.takes[k], b.layout), {}, e);
  });
}
BENCHMARK(BM_FillGaps)->Unit(benchmark::kMillisecond);

void BM_BuildHeadModel(benchmark::State& state) {
  const Bench& b = Session();
  for (auto _ : state) {
    Result<HeadModel> m = BuildHeadModel(b.ptrs, {});
    benchmark::DoNotOptimize(m);
  }
}
BENCHMARK(BM_BuildHeadModel)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace efase::ingest

BENCHMARK_MAIN();
