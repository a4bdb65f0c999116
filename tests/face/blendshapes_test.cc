#include "face/blendshapes.h"

#include <cmath>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include "tests/support/matchers.h"

namespace efase::face {
namespace {

// Random shapes over `vertices` vertices, each moving its own part of the face.
BlendshapeSet RandomSet(int shapes, int vertices, uint32_t seed) {
  BlendshapeSet s;
  s.vertices = vertices;
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0, 2);
  for (int k = 0; k < shapes; ++k) {
    s.names.push_back(ArkitShapeNames()[k]);
    for (int i = 0; i < vertices * 3; ++i)
      s.deltas.push_back((i / 3) % shapes == k ? n(rng) : 0.1f * n(rng));
  }
  return s;
}

TEST(Blendshapes, NonNegativeFitRecoversTheWeights) {
  const BlendshapeSet set = RandomSet(12, 400, 7);
  const std::vector<double> truth = {0, 0.8, 0.1, 0, 0, 0.5, 1, 0, 0.3, 0, 0.05, 0};
  std::vector<float> d(set.vertices * 3, 0);
  for (size_t k = 0; k < truth.size(); ++k) {
    for (size_t i = 0; i < d.size(); ++i)
      d[i] += static_cast<float>(truth[k] * set.deltas[k * d.size() + i]);
  }
  Result<std::vector<double>> w = FitBlendshapeWeights(set, d);
  ASSERT_TRUE(w.ok()) << w.message();
  for (size_t k = 0; k < truth.size(); ++k) EXPECT_NEAR((*w)[k], truth[k], 1e-4) << set.names[k];
  // The opposite of a shape cannot be made of positive weights: all stay at 0 or above.
  for (size_t i = 0; i < d.size(); ++i) d[i] = -set.deltas[i];
  w = FitBlendshapeWeights(set, d);
  ASSERT_TRUE(w.ok());
  for (double v : *w) EXPECT_GE(v, 0.0);
  EXPECT_EQ((*w)[0], 0.0);
  EXPECT_FALSE(FitBlendshapeWeights(set, std::vector<float>(5)).ok());
}

TEST(Blendshapes, LiveLinkFaceCsvHasTheAppsColumns) {
  EXPECT_EQ(ArkitShapeNames().size(), 52u);
  EXPECT_EQ(ArkitShapeIndex("jawOpen"), 17);
  EXPECT_EQ(ArkitShapeIndex("TongueOut"), 51);
  EXPECT_EQ(ArkitShapeIndex("Smile"), -1);
  std::vector<LiveLinkFrame> frames(3);
  for (int f = 0; f < 3; ++f) {
    frames[f].weights.assign(52, 0);
    frames[f].weights[17] = 0.25 * f;
  }
  frames[2].head_yaw = 0.1;
  Result<std::string> csv = WriteLiveLinkCsv(frames, 60);
  ASSERT_TRUE(csv.ok()) << csv.message();
  std::istringstream in(*csv);
  std::string header, row;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,", 0), 0u);
  EXPECT_THAT(header, HasSubstr(",JawForward,JawRight,JawLeft,JawOpen,MouthClose,"));
  EXPECT_THAT(header,
              HasSubstr(",NoseSneerRight,TongueOut,HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,"));
  EXPECT_EQ(std::count(header.begin(), header.end(), ','), 62) << "Timecode, count, 61 values";
  std::vector<std::string> rows;
  while (std::getline(in, row)) rows.push_back(row);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].rfind("00:00:00:00.000,61,", 0), 0u) << rows[0];
  EXPECT_EQ(rows[2].rfind("00:00:00:02.000,61,", 0), 0u) << rows[2];
  EXPECT_THAT(rows[2], HasSubstr(",0.500000,"));
  EXPECT_THAT(rows[2], HasSubstr(",0.100000,0.000000,0.000000"));
  EXPECT_EQ(std::count(rows[1].begin(), rows[1].end(), ','), 62);
  // At 120 Hz the frame field counts 120ths of a second.
  frames.resize(2);
  csv = WriteLiveLinkCsv(frames, 120);
  ASSERT_TRUE(csv.ok());
  EXPECT_NE(csv->find("\n00:00:00:01.000,61,"), std::string::npos) << *csv;
  frames[1].weights.pop_back();
  EXPECT_FALSE(WriteLiveLinkCsv(frames, 60).ok());
  EXPECT_FALSE(WriteLiveLinkCsv({}, 0).ok());
}

}  // namespace
}  // namespace efase::face
