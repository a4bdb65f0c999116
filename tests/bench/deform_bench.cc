// Feature-point deformation speed: one frame of a 20,000-vertex face mesh from 90 markers (the
// database layout's count), as the preview deforms it at every frame. Target: under 2 ms a
// frame (live playback at 120 Hz leaves 8.3 ms a frame for everything).
//
//   BM_Deform/vertices   one frame into a reused buffer
//   BM_Build/vertices    solving the model once (the RBF system and the vertices' weights)
//
// Run: build/tests/bench/deform_bench [--benchmark_filter=...]

#include <cmath>
#include <vector>

#include <benchmark/benchmark.h>

#include "face/deformation.h"
#include "tests/face/face_fixture.h"

namespace {

using efase::face::FeatureDeformer;
using efase::face::GridFace;
using efase::face::Mesh;

// A grid of about `vertices` vertices and 90 feature points spread over it.
struct Model {
  Mesh mesh;
  std::vector<float> points;
  explicit Model(int vertices) {
    const int cols = static_cast<int>(std::sqrt(vertices * 0.8));
    mesh = GridFace(cols, vertices / (cols + 1) - 1);
    const int step = mesh.vertex_count() / 90;
    for (int i = 0; i < 90; ++i) {
      const float* p = &mesh.vertices[3 * (i * step + (i % 7) * 3)];
      points.insert(points.end(), p, p + 3);
    }
  }
};

void BM_Deform(benchmark::State& state) {
  const Model m(static_cast<int>(state.range(0)));
  auto d = FeatureDeformer::Create(m.mesh, m.points, std::vector<bool>(90, true)).value();
  std::vector<float> moved = m.points, out(m.mesh.vertices.size());
  int64_t frame = 0;
  for (auto _ : state) {
    for (size_t i = 0; i < moved.size(); ++i) {
      moved[i] = m.points[i] + static_cast<float>(2 * std::sin(0.01 * frame + i));
    }
    d.Deform(moved.data(), out.data());
    benchmark::DoNotOptimize(out.data());
    ++frame;
  }
  state.counters["vertices"] = m.mesh.vertex_count();
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(frame), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Deform)->Arg(20000)->Arg(5000)->Unit(benchmark::kMicrosecond);

void BM_Build(benchmark::State& state) {
  const Model m(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    auto d = FeatureDeformer::Create(m.mesh, m.points, std::vector<bool>(90, true));
    benchmark::DoNotOptimize(d);
  }
}
BENCHMARK(BM_Build)->Arg(20000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
