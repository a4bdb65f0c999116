#include "synth/concatenate.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/synth/small_library.h"

namespace efase::synth {
namespace {

double MaxStep(const std::vector<float>& c, int dims, int64_t from, int64_t to) {
  double worst = 0;
  for (int64_t k = from + 1; k < to; ++k) {
    double d2 = 0;
    for (int d = 0; d < dims; ++d) {
      const double x = c[k * dims + d] - c[(k - 1) * dims + d];
      d2 += x * x;
    }
    worst = std::max(worst, std::sqrt(d2));
  }
  return worst;
}

TEST(Concatenate, ANodeOnItsOwnIntervalIsItsOwnFrames) {
  auto lib = SmallLibrary();
  ConcatOptions o;
  o.blend_s = 0;
  for (int slot = 0; slot < lib->size(); ++slot) {
    const MotionNode& n = lib->node(slot).node;
    const std::vector<float> c = Concatenate(*lib, {{n.start_s, n.end_s, slot, n.emotion}}, o);
    ASSERT_EQ(static_cast<int64_t>(c.size()), (n.first_frame + n.frames) * lib->dims());
    for (int64_t j = 0; j < n.frames; ++j) {
      for (int d = 0; d < lib->dims(); ++d) {
        EXPECT_NEAR(c[(n.first_frame + j) * lib->dims() + d],
                    lib->node(slot).coefficients[j * lib->dims() + d],
                    1e-5);
      }
    }
  }
}

TEST(Concatenate, NodesAreWarpedToTheirPhonesAndJunctionsBlended) {
  auto lib = SmallLibrary();
  const int dims = lib->dims();
  // Two unrelated nodes, the second stretched to twice its length.
  const int a = 0, b = lib->size() - 1;
  const double da = lib->node(a).node.end_s - lib->node(a).node.start_s;
  const double db = 2 * (lib->node(b).node.end_s - lib->node(b).node.start_s);
  const std::vector<Piece> pieces = {{0.1, 0.1 + da, a, "happy"},
                                     {0.1 + da, 0.1 + da + db, b, "happy"}};
  ConcatOptions hard;
  hard.blend_s = 0;
  const std::vector<float> raw = Concatenate(*lib, pieces, hard);
  const std::vector<float> blended = Concatenate(*lib, pieces, {});
  const int64_t frames = static_cast<int64_t>(raw.size()) / dims;
  EXPECT_EQ(frames, static_cast<int64_t>(std::ceil((0.1 + da + db) * 120 - 1e-9)));
  const int64_t junction = static_cast<int64_t>(std::ceil((0.1 + da) * 120 - 1e-9));
  // The jump at the junction is spread out: no step as large as the raw one.
  const double raw_step = MaxStep(raw, dims, junction - 1, junction + 1);
  EXPECT_LT(MaxStep(blended, dims, junction - 6, junction + 6), 0.6 * raw_step);
  // Away from the junctions the nodes are untouched, the stretched one at half speed: its
  // frames at even offsets are its own frames.
  const int64_t far = junction + 8;
  const int64_t j = far - junction;
  if (j % 2 == 0 && j / 2 < lib->node(b).node.frames) {
    for (int d = 0; d < dims; ++d)
      EXPECT_NEAR(blended[far * dims + d], lib->node(b).coefficients[(j / 2) * dims + d], 0.05);
  }
  // The pause before the first node relaxes towards the rest pose (zero here) and reaches
  // the node's first value at its start.
  EXPECT_LT(std::abs(raw[0]), std::abs(lib->node(a).coefficients[0]) + 1e-6);
}

}  // namespace
}  // namespace efase::synth
