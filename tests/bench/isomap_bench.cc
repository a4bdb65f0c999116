// Isomap speed on 25-D points shaped like a phoneme cluster (the generator of
// tests/database/isomap_test.cc, fixed seed), side by side with scikit-learn on the very same
// points (sklearn_isomap_time.py beside this file, run once per size with /usr/bin/python3).
// Target: at least 20× faster than scikit-learn at 2,600 and 8,000 points.
//
//   BM_Isomap/n        a reused workspace (the way a caller embedding many clusters runs it);
//                      counters sklearn_s and speedup = sklearn_s / ours
//   BM_IsomapCold/n    a fresh workspace each call (allocation and first touch included)
//   BM_IsomapLandmark  20,000 points, landmark Isomap with the default options; counter
//                      relative_residual: its Procrustes residual against the exact embedding
//
// Run: build/tests/bench/isomap_bench [--benchmark_filter=...]

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>

#include <Eigen/Dense>
#include <benchmark/benchmark.h>
#include <unistd.h>

#include "database/isomap.h"

#include "tests/support/face_like_cluster.h"

namespace efase::database {
namespace {

using testing::FaceLikeCluster;

const PointMatrix& Points(int n) {
  static std::map<int, PointMatrix> cache;
  auto it = cache.find(n);
  if (it == cache.end()) it = cache.emplace(n, FaceLikeCluster(n, 2024)).first;
  return it->second;
}

void WriteNpy(const std::filesystem::path& path, const PointMatrix& points) {
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" +
                       std::to_string(points.rows()) + ", " + std::to_string(points.cols()) +
                       "), }";
  header.append(64 - (10 + header.size() + 1) % 64, ' ');
  header += '\n';
  std::ofstream out(path, std::ios::binary);
  out.write("\x93NUMPY\x01\x00", 8);
  out.put(static_cast<char>(header.size() & 0xff));
  out.put(static_cast<char>(header.size() >> 8));
  out << header;
  out.write(reinterpret_cast<const char*>(points.data()),
            static_cast<std::streamsize>(points.size() * sizeof(float)));
}

// scikit-learn's seconds on Points(n), measured once per n; NaN when it cannot run.
double SklearnSeconds(int n) {
  static std::map<int, double> cache;
  if (auto it = cache.find(n); it != cache.end()) return it->second;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("efase_isomap_bench_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path in = dir / ("points_" + std::to_string(n) + ".npy");
  const std::filesystem::path out = dir / "seconds.txt";
  WriteNpy(in, Points(n));
  const std::filesystem::path script =
      std::filesystem::path(EFASE_TEST_SOURCE_DIR) / "sklearn_isomap_time.py";
  const std::string command =
      "/usr/bin/python3 '" + script.string() + "' '" + in.string() + "' > '" + out.string() + "'";
  double seconds = std::nan("");
  if (std::system(command.c_str()) == 0) std::ifstream(out) >> seconds;
  std::filesystem::remove_all(dir);
  cache[n] = seconds;
  return seconds;
}

void BM_Isomap(benchmark::State& state) {
  const PointMatrix& points = Points(static_cast<int>(state.range(0)));
  IsomapWorkspace workspace;
  if (!Isomap(points, IsomapOptions{}, &workspace).ok()) state.SkipWithError("Isomap failed");
  double total = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    Result<IsomapResult> result = Isomap(points, IsomapOptions{}, &workspace);
    total += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    benchmark::DoNotOptimize(result);
  }
  const double ours = total / static_cast<double>(state.iterations());
  const double sklearn = SklearnSeconds(static_cast<int>(state.range(0)));
  state.counters["ours_s"] = ours;
  state.counters["sklearn_s"] = sklearn;
  state.counters["speedup"] = sklearn / ours;
}
BENCHMARK(BM_Isomap)
    ->Arg(2600)
    ->Arg(8000)
    ->MinTime(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_IsomapCold(benchmark::State& state) {
  const PointMatrix& points = Points(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    IsomapWorkspace workspace;
    Result<IsomapResult> result = Isomap(points, IsomapOptions{}, &workspace);
    benchmark::DoNotOptimize(result);
  }
}
BENCHMARK(BM_IsomapCold)
    ->Arg(2600)
    ->Arg(8000)
    ->MinTime(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_IsomapLandmark(benchmark::State& state) {
  const PointMatrix& points = Points(static_cast<int>(state.range(0)));
  IsomapWorkspace workspace;
  Result<IsomapResult> result = Isomap(points, IsomapOptions{}, &workspace);
  if (!result.ok()) state.SkipWithError("Isomap failed");
  for (auto _ : state) {
    result = Isomap(points, IsomapOptions{}, &workspace);
    benchmark::DoNotOptimize(result);
  }
  // The exact embedding of the same points once, for the landmark error.
  IsomapOptions exact;
  exact.exact_limit = static_cast<int>(state.range(0));
  const Result<IsomapResult> reference = Isomap(points, exact);
  if (result.ok() && reference.ok()) {
    state.counters["relative_residual"] =
        ProcrustesAlign(result->coordinates, reference->coordinates, true).relative_residual;
    state.counters["exact_s"] = reference->summary.seconds;
  }
}
BENCHMARK(BM_IsomapLandmark)->Arg(20000)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace efase::database

BENCHMARK_MAIN();
