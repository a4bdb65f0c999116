#include "tests/synth/small_library.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace efase::synth {

PcaBasis SmallBasis(int dims) {
  constexpr int kMarkers = 2;
  PcaBasis basis;
  basis.version = 1;
  basis.mean = Eigen::VectorXd::LinSpaced(3 * kMarkers, 10.0, 20.0);
  basis.components = Eigen::MatrixXd::Identity(3 * kMarkers, 3 * kMarkers).topRows(dims);
  basis.eigenvalues = Eigen::VectorXd::Constant(3 * kMarkers, 1.0);
  basis.variance_kept = 1.0;
  return basis;
}

std::shared_ptr<const NodeLibrary> SmallLibrary(const SmallLibrarySpec& spec) {
  std::mt19937_64 rng(spec.seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const char* emotions[] = {"neutral", "happy", "angry", "sad"};
  // Deal the phones' nodes out to the takes, in a random order per take.
  std::vector<std::vector<std::string>> takes(spec.takes);
  int k = 0;
  for (const auto& [phone, count] : spec.phones) {
    for (int i = 0; i < count; ++i) takes[k++ % spec.takes].push_back(phone);
  }
  NodeLibrary::Source source;
  source.basis = SmallBasis(spec.dims);
  source.layout.names = {"A", "B"};
  source.rate_hz = 120;
  int64_t id = 1;
  for (int t = 0; t < spec.takes; ++t) {
    std::shuffle(takes[t].begin(), takes[t].end(), rng);
    const std::string emotion = emotions[t % 4];
    int64_t frame = 10;
    for (size_t p = 0; p < takes[t].size(); ++p) {
      MotionNode n;
      n.id = id++;
      n.take = "t" + std::to_string(t);
      n.sentence = "s" + std::to_string(t);
      n.phone = takes[t][p];
      n.prev_phone = p > 0 ? takes[t][p - 1] : "pau";
      n.next_phone = p + 1 < takes[t].size() ? takes[t][p + 1] : "pau";
      n.emotion = emotion;
      n.frames = 3 + static_cast<int>(rng() % 8);
      n.first_frame = frame;
      n.start_s = frame / 120.0;
      n.end_s = (frame + n.frames) / 120.0;
      frame += n.frames;
      n.position = static_cast<int>(p);
      n.pred = p > 0 ? n.id - 1 : 0;
      n.succ = p + 1 < takes[t].size() ? n.id + 1 : 0;
      n.deleted = std::find(spec.deleted.begin(), spec.deleted.end(), n.id) != spec.deleted.end();
      std::vector<float> c(static_cast<size_t>(n.frames) * spec.dims);
      std::vector<double> start(spec.dims), slope(spec.dims);
      for (int d = 0; d < spec.dims; ++d) {
        start[d] = unit(rng);
        slope[d] = 0.2 * unit(rng);
      }
      for (int64_t f = 0; f < n.frames; ++f) {
        for (int d = 0; d < spec.dims; ++d)
          c[f * spec.dims + d] = static_cast<float>(start[d] + slope[d] * f + 0.02 * unit(rng));
      }
      source.nodes.push_back(n);
      source.coefficients.push_back(std::move(c));
    }
  }
  auto lib = NodeLibrary::Build(std::move(source));
  EXPECT_TRUE(lib.ok()) << lib.message();
  return lib.ok() ? lib.value() : nullptr;
}

}  // namespace efase::synth
