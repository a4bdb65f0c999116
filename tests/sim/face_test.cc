// The simulated face's physics: what a capture of a real face would show.

#include "sim/face.h"

#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "sim/articulation.h"
#include "sim/stage.h"

#include "tests/support/matchers.h"

namespace efase::sim {
namespace {

using Frame = std::vector<float>;

Frame Deformed(const FaceControls& c) {
  Frame out(3 * DefaultFace().markers.size());
  DeformFace(DefaultFace(), c, out.data());
  return out;
}

double Coord(const Frame& f, const std::string& marker, int axis) {
  const int i = DefaultFace().Index(marker);
  EXPECT_GE(i, 0) << marker;
  return f[static_cast<size_t>(3 * i + axis)];
}

// Inner-lip opening at the middle, mm (0 when the lips touch as at rest).
double LipGap(const Frame& f) {
  const double rest = Coord(Deformed({}), "ULI_C", 1) - Coord(Deformed({}), "LLI_C", 1);
  return Coord(f, "ULI_C", 1) - Coord(f, "LLI_C", 1) - rest;
}

double MouthWidth(const Frame& f) { return Coord(f, "LC_L", 0) - Coord(f, "LC_R", 0); }

// The articulation of `phones` (each 100 ms after 200 ms of silence) at the middle of phone k.
FaceControls At(const std::vector<std::string>& phones, size_t k) {
  std::vector<Segment> segs;
  double t = 0.2;
  segs.push_back({"pau", 0, t});
  for (const std::string& p : phones) segs.push_back({p, t, t + 0.1}), t += 0.1;
  segs.push_back({"pau", t, t + 0.3});
  std::mt19937_64 rng(3);
  ArticulationOptions options;
  options.target_jitter = 0;
  Result<std::vector<FaceControls>> c =
      Articulate(segs, static_cast<int64_t>((t + 0.3) * 120), options, rng);
  EXPECT_TRUE(c.ok()) << c.message();
  return (*c)[static_cast<size_t>((0.25 + 0.1 * static_cast<double>(k)) * 120)];
}

TEST(Face, Has102NamedMarkersWithRigidAndUnreliableOnes) {
  const FaceModel& face = DefaultFace();
  ASSERT_EQ(face.markers.size(), 102u);
  std::set<std::string> names;
  int rigid = 0, unreliable = 0;
  for (const FaceMarker& m : face.markers) {
    names.insert(m.name);
    rigid += m.role == devices::MarkerRole::kRigid;
    unreliable += m.role == devices::MarkerRole::kUnreliable;
  }
  EXPECT_EQ(names.size(), 102u);
  EXPECT_GE(rigid, 4);
  EXPECT_EQ(unreliable, 12);
}

TEST(Face, LipsCloseForBilabialsEvenBetweenOpenVowels) {
  for (const char* bilabial : {"p", "b", "m"}) {
    SCOPED_TRACE(bilabial);
    EXPECT_LT(LipGap(Deformed(At({"aa", bilabial, "aa"}, 1))), 0.8);
    EXPECT_GT(LipGap(Deformed(At({"aa", bilabial, "aa"}, 0))), 4.0);
  }
}

TEST(Face, RoundedPhonesRoundAndProtrudeTheLips) {
  const Frame rest = Deformed({});
  for (const char* rounded : {"uw", "ow", "w"}) {
    SCOPED_TRACE(rounded);
    const Frame f = Deformed(At({"t", rounded, "t"}, 1));
    EXPECT_LT(MouthWidth(f), MouthWidth(rest) - 4.0);
    EXPECT_GT(Coord(f, "ULO_C", 2), Coord(rest, "ULO_C", 2) + 2.0);
  }
  EXPECT_GT(MouthWidth(Deformed(At({"t", "iy", "t"}, 1))), MouthWidth(rest));
}

TEST(Face, JawOpensWiderForAaThanIy) {
  const double rest = Coord(Deformed({}), "CHIN_C", 1);
  const double aa = rest - Coord(Deformed(At({"t", "aa", "t"}, 1)), "CHIN_C", 1);
  const double iy = rest - Coord(Deformed(At({"t", "iy", "t"}, 1)), "CHIN_C", 1);
  EXPECT_GT(aa, 2.0 * iy);
  EXPECT_GT(iy, 0.5);
}

TEST(Face, JawOpeningIsARotationAboutTheHinge) {
  // Every jaw-borne marker keeps its distance to the hinge axis (x) as the jaw opens.
  FaceControls open;
  open.jaw_deg = 15;
  const Frame rest = Deformed({}), f = Deformed(open);
  const auto& hinge = DefaultFace().jaw_hinge;
  for (const char* m : {"CHIN_C", "CHIN_B", "JAW1_L", "ML_C"}) {
    auto radius = [&](const Frame& g) {
      return std::hypot(Coord(g, m, 1) - hinge[1], Coord(g, m, 2) - hinge[2]);
    };
    EXPECT_NEAR(radius(f), radius(rest), 1e-3) << m;
  }
  EXPECT_LT(Coord(f, "CHIN_C", 2), Coord(rest, "CHIN_C", 2));  // the chin also moves back
}

TEST(Face, LowerLipTucksForLabiodentals) {
  const Frame f = Deformed(At({"aa", "f", "aa"}, 1));
  const Frame rest = Deformed({});
  EXPECT_LT(Coord(f, "LLO_C", 2), Coord(rest, "LLO_C", 2) - 2.0);
}

TEST(Face, HappyRaisesAndSadLowersTheLipCorners) {
  std::mt19937_64 rng(1);
  auto corner = [&](devices::Emotion e) {
    std::vector<FaceControls> c(10);
    AddExpression(e, 120, c, rng);
    return Coord(Deformed(c[5]), "LC_L", 1);
  };
  const double neutral = corner(devices::Emotion::kNeutral);
  EXPECT_GT(corner(devices::Emotion::kHappy), neutral + 2.0);
  EXPECT_LT(corner(devices::Emotion::kSad), neutral - 2.0);
  std::vector<FaceControls> angry(10);
  AddExpression(devices::Emotion::kAngry, 120, angry, rng);
  EXPECT_LT(Coord(Deformed(angry[5]), "BR1_L", 1), Coord(Deformed({}), "BR1_L", 1) - 2.0);
}

TEST(Face, CoarticulationMakesAPhoneDependOnItsNeighbours) {
  // The same /t/ between rounded vowels is rounder than between spread ones.
  EXPECT_GT(At({"uw", "t", "uw"}, 1).round, At({"iy", "t", "iy"}, 1).round + 0.2);
}

TEST(Articulation, RejectsUnknownPhones) {
  std::mt19937_64 rng(1);
  Result<std::vector<FaceControls>> c = Articulate({{"qq", 0, 0.1}}, 12, {}, rng);
  ASSERT_FALSE(c.ok());
  EXPECT_THAT(c.message(), HasSubstr("'qq'"));
}

}  // namespace
}  // namespace efase::sim
