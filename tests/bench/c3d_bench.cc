// C3D read and write speed on a capture-sized take: 102 markers at 120 Hz, 100,000 frames
// (13.9 minutes), in float and int storage.
//
//   DecodePoints: frames decoded from a file in the page cache into a reused buffer; bytes/s
//                 counts the file's point data (16 bytes a marker in float storage, 8 in int).
//   WholeLoad:    ReadC3dFile into a new Take each time: opening, parsing, allocating and first
//                 touching the frames' memory (a FloatBuffer: huge pages), decoding.
//   Write:        WriteC3d of the whole take to a file.
//
// Run: build/tests/bench/c3d_bench [--benchmark_filter=...]

#include <cmath>
#include <filesystem>
#include <fstream>

#include <benchmark/benchmark.h>

#include "devices/c3d_reader.h"
#include "devices/c3d_writer.h"

namespace efase::devices {
namespace {

constexpr int kMarkers = 102;
constexpr int64_t kFrames = 100000;

const Take& BenchTake() {
  static const Take take = [] {
    Take t;
    t.meta.rate_hz = 120;
    for (int m = 0; m < kMarkers; ++m) t.layout.names.push_back("F" + std::to_string(m));
    t.xyz.resize(static_cast<size_t>(kFrames) * kMarkers * 3);
    for (size_t i = 0; i < t.xyz.size(); ++i) {
      t.xyz[i] = static_cast<float>(100.0 * std::sin(0.001 * static_cast<double>(i)));
    }
    for (size_t i = 17; i < t.xyz.size(); i += 3 * 997) {  // some missing samples
      t.xyz[i - i % 3] = t.xyz[i - i % 3 + 1] = t.xyz[i - i % 3 + 2] = NAN;
    }
    return t;
  }();
  return take;
}

std::string BenchFile(bool float_storage) {
  const auto path = std::filesystem::temp_directory_path() /
                    (float_storage ? "efase_bench_float.c3d" : "efase_bench_int.c3d");
  static bool written[2] = {false, false};
  if (!written[float_storage]) {
    C3dWriteOptions options;
    options.float_storage = float_storage;
    const Status s = WriteC3dFile(path.string(), BenchTake(), options);
    if (!s.ok()) throw std::runtime_error(s.message());
    written[float_storage] = true;
  }
  return path.string();
}

void DecodePoints(benchmark::State& state) {
  const bool float_storage = state.range(0) != 0;
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::OpenFile(BenchFile(float_storage));
  if (!reader.ok()) {
    state.SkipWithError(reader.message().c_str());
    return;
  }
  FloatBuffer xyz;
  xyz.reserve(static_cast<size_t>(kFrames) * kMarkers * 3);
  for (auto _ : state) {
    const Status s = (*reader)->ReadPoints(0, kFrames, xyz);
    if (!s.ok()) state.SkipWithError(s.message().c_str());
    benchmark::DoNotOptimize(xyz.data());
  }
  const int64_t point_bytes = kFrames * kMarkers * (float_storage ? 16 : 8);
  state.SetBytesProcessed(state.iterations() * point_bytes);
  state.SetItemsProcessed(state.iterations() * kFrames);  // items = frames
  state.SetLabel(float_storage ? "float storage" : "int storage");
}
BENCHMARK(DecodePoints)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

void WholeLoad(benchmark::State& state) {
  const bool float_storage = state.range(0) != 0;
  const std::string path = BenchFile(float_storage);
  for (auto _ : state) {
    Result<Take> take = ReadC3dFile(path);
    if (!take.ok()) state.SkipWithError(take.message().c_str());
    benchmark::DoNotOptimize(take);
  }
  state.SetBytesProcessed(state.iterations() *
                          static_cast<int64_t>(std::filesystem::file_size(path)));
  state.SetItemsProcessed(state.iterations() * kFrames);
  state.SetLabel(float_storage ? "float storage" : "int storage");
}
BENCHMARK(WholeLoad)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

void Write(benchmark::State& state) {
  const bool float_storage = state.range(0) != 0;
  C3dWriteOptions options;
  options.float_storage = float_storage;
  const auto path = std::filesystem::temp_directory_path() / "efase_bench_write.c3d";
  for (auto _ : state) {
    const Status s = WriteC3dFile(path.string(), BenchTake(), options);
    if (!s.ok()) state.SkipWithError(s.message().c_str());
  }
  state.SetBytesProcessed(state.iterations() *
                          static_cast<int64_t>(std::filesystem::file_size(path)));
  state.SetItemsProcessed(state.iterations() * kFrames);
  state.SetLabel(float_storage ? "float storage" : "int storage");
  std::filesystem::remove(path);
}
BENCHMARK(Write)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace efase::devices

BENCHMARK_MAIN();
