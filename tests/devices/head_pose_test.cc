// The head-pose CSV: what efase pose and the simulator write, read back.

#include "devices/head_pose.h"

#include <fstream>

#include <gtest/gtest.h>

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

using efase::testing::CreateTestDir;

TEST(HeadPoseCsv, RoundTrip) {
  const std::string path = (CreateTestDir() / "pose.csv").string();
  std::vector<HeadPose> poses(3);
  poses[1].q = {0.9238795325, 0.0, 0.3826834324, 0.0};
  poses[1].t = {1.25, 1200.5, -30.0625};
  poses[2].t = {-0.0001, 0, 7};
  ASSERT_TRUE(WritePoseCsv(path, poses).ok());
  Result<std::vector<HeadPose>> back = ReadPoseCsv(path);
  ASSERT_TRUE(back.ok()) << back.message();
  ASSERT_EQ(back->size(), 3u);
  for (size_t f = 0; f < 3; ++f) {
    for (int k = 0; k < 4; ++k) EXPECT_NEAR((*back)[f].q[k], poses[f].q[k], 1e-9);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR((*back)[f].t[k], poses[f].t[k], 1e-4);
  }
  EXPECT_FALSE(WritePoseCsv((CreateTestDir() / "no/such/dir.csv").string(), poses).ok());
}

TEST(HeadPoseCsv, ErrorsNameTheLine) {
  const auto dir = CreateTestDir();
  auto expect_error = [&](const std::string& text, const std::string& what) {
    const std::string path = (dir / "bad.csv").string();
    std::ofstream(path) << text;
    Result<std::vector<HeadPose>> r = ReadPoseCsv(path);
    ASSERT_FALSE(r.ok()) << text;
    EXPECT_THAT(r.message(), HasSubstr(what)) << r.message();
  };
  expect_error("frame,qw\n0,1\n", "bad.csv:1: expected the header");
  expect_error("frame,qw,qx,qy,qz,tx,ty,tz\n0,1,0,0,0,1,2\n", "bad.csv:2: expected 8 values");
  expect_error("frame,qw,qx,qy,qz,tx,ty,tz\n0,1,0,0,0,1,2,3\n2,1,0,0,0,1,2,3\n",
               "bad.csv:3: expected frame 1");
  expect_error("frame,qw,qx,qy,qz,tx,ty,tz\n0,1,0,0,x,1,2,3\n", "\"x\" is not a number");
  EXPECT_FALSE(ReadPoseCsv((dir / "missing.csv").string()).ok());
}

}  // namespace
}  // namespace efase::devices
