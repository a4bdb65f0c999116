#include "sim/actors.h"

#include <algorithm>
#include <random>

namespace efase::sim {
namespace {

bool IsMouth(FaceRegion r) {
  switch (r) {
    case FaceRegion::kUpperLipOuter:
    case FaceRegion::kUpperLipInner:
    case FaceRegion::kLowerLipOuter:
    case FaceRegion::kLowerLipInner:
    case FaceRegion::kLipCorner:
    case FaceRegion::kMentolabial:
      return true;
    default:
      return false;
  }
}

// The default face with its width, height and depth scaled about the markers' centre, and the
// mouth's width scaled again about the midline.
FaceModel ReshapedFace(double sx, double sy, double sz, double mouth) {
  FaceModel face = DefaultFace();
  std::array<double, 3> centre{};
  for (const FaceMarker& m : face.markers) {
    for (int k = 0; k < 3; ++k)
      centre[k] += m.neutral[k] / static_cast<double>(face.markers.size());
  }
  const std::array<double, 3> scale{sx, sy, sz};
  auto reshape = [&](std::array<double, 3>& p) {
    for (int k = 0; k < 3; ++k) p[k] = centre[k] + scale[k] * (p[k] - centre[k]);
  };
  for (FaceMarker& m : face.markers) {
    reshape(m.neutral);
    if (IsMouth(m.region)) m.neutral[0] = centre[0] + mouth * (m.neutral[0] - centre[0]);
  }
  reshape(face.jaw_hinge);
  return face;
}

}  // namespace

std::vector<SimulatedActor> MakeActors(int count, uint64_t seed) {
  std::vector<SimulatedActor> actors;
  std::mt19937_64 rng(seed ^ 0xac70125eedULL);
  std::normal_distribution<double> shape(1.0, 0.05), style(1.0, 0.12), tempo(1.0, 0.05);
  std::uniform_real_distribution<double> rest(0.0, 0.12);
  for (int i = 0; i < count; ++i) {
    SimulatedActor a;
    a.name = count == 1 ? "simulated actor" : "actor " + std::to_string(i + 1);
    if (i == 0) {
      a.face = DefaultFace();
    } else {
      const double sx = std::clamp(shape(rng), 0.85, 1.15), sy = std::clamp(shape(rng), 0.85, 1.15);
      const double sz = std::clamp(shape(rng), 0.85, 1.15);
      const double mouth = std::clamp(shape(rng), 0.85, 1.15);
      a.face = ReshapedFace(sx, sy, sz, mouth);
      a.amplitude = std::clamp(style(rng), 0.7, 1.3);
      a.decay_per_s = 28 * std::clamp(style(rng), 0.7, 1.3);
      a.tempo = std::clamp(tempo(rng), 0.9, 1.1);
      a.rest.smile = rest(rng);
      a.rest.brow_lower = rest(rng);
      a.rest.inner_brow_raise = rest(rng);
      a.rest.corner_depress = rest(rng);
    }
    actors.push_back(std::move(a));
  }
  return actors;
}

}  // namespace efase::sim
