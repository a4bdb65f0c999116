// Writing and reading takes in the store on SQLite (a file in the system's temporary folder):
// a take of 400 frames × 102 markers with its raw and clean frames and head poses, and a long
// one of 3,000 frames (three frame chunks). PostgreSQL: scripts/bench-engines.
//
// Run: build/tests/bench/store_bench [--benchmark_filter=...]

#include <filesystem>

#include <benchmark/benchmark.h>
#include <unistd.h>

#include "store/store.h"
#include "tests/support/store_fixtures.h"

namespace efase::store {
namespace {

namespace fs = std::filesystem;

void InsertTakes(benchmark::State& state, int64_t frames) {
  const fs::path dir =
      fs::temp_directory_path() / ("efase_store_bench_" + std::to_string(getpid()));
  fs::create_directories(dir);
  auto opened = Store::Open((dir / "bench.sqlite").string());
  if (!opened.ok()) return state.SkipWithError(opened.message().c_str());
  std::unique_ptr<Store> store = std::move(opened).value();
  if (!store->SetLayout(MakeLayout(102)).ok()) return state.SkipWithError("layout");
  int64_t n = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const TakeRecord take = MakeCleanTake("t" + std::to_string(n), 102, 102, frames, n);
    ++n;
    state.ResumeTiming();
    if (!store->InsertTake(take).ok()) return state.SkipWithError("InsertTake failed");
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(n * frames), benchmark::Counter::kIsRate);
  store.reset();
  fs::remove_all(dir);
}

void BM_InsertTake(benchmark::State& state) { InsertTakes(state, 400); }
BENCHMARK(BM_InsertTake)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_InsertLongTake(benchmark::State& state) { InsertTakes(state, 3000); }
BENCHMARK(BM_InsertLongTake)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace efase::store

BENCHMARK_MAIN();
