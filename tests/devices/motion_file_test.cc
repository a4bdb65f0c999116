#include "devices/motion_file.h"

#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "devices/c3d_reader.h"
#include "devices/trc.h"

#include "tests/devices/take_fixtures.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

using efase::testing::CreateTestDir;
using efase::testing::LoadExpected;
using efase::testing::SharedDataDir;

std::vector<std::filesystem::path> ReadableShared(const std::string& folder) {
  std::vector<std::filesystem::path> files;
  const nlohmann::json expected = LoadExpected(folder);
  for (const auto& [name, value] : expected.items()) {
    if (!value.value("error", false)) files.push_back(SharedDataDir() / folder / name);
  }
  return files;
}

TEST(MotionFile, C3dToTrcToC3dKeepsEverySample) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::filesystem::path dir = CreateTestDir();
  for (const auto& path : ReadableShared("c3d")) {
    SCOPED_TRACE(path.filename().string());
    Result<Take> c3d = ReadMotionFile(path.string());
    ASSERT_TRUE(c3d.ok()) << c3d.message();
    const std::string trc = (dir / "take.trc").string();
    const std::string back = (dir / "take.c3d").string();
    ASSERT_TRUE(WriteMotionFile(trc, *c3d).ok());
    Result<Take> via_trc = ReadMotionFile(trc);
    ASSERT_TRUE(via_trc.ok()) << via_trc.message();
    ASSERT_TRUE(WriteMotionFile(back, *via_trc).ok());
    Result<Take> again = ReadMotionFile(back);
    ASSERT_TRUE(again.ok()) << again.message();
    ExpectSameTake(*c3d, *via_trc);
    ExpectSameTake(*c3d, *again);
  }
}

TEST(MotionFile, TrcToC3dToTrcKeepsEverySample) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::filesystem::path dir = CreateTestDir();
  for (const auto& path : ReadableShared("trc")) {
    SCOPED_TRACE(path.filename().string());
    Result<Take> trc = ReadMotionFile(path.string());
    ASSERT_TRUE(trc.ok()) << trc.message();
    ASSERT_TRUE(WriteMotionFile((dir / "t.c3d").string(), *trc).ok());
    Result<Take> c3d = ReadMotionFile((dir / "t.c3d").string());
    ASSERT_TRUE(c3d.ok()) << c3d.message();
    ASSERT_TRUE(WriteMotionFile((dir / "t.trc").string(), *c3d).ok());
    Result<Take> again = ReadMotionFile((dir / "t.trc").string());
    ASSERT_TRUE(again.ok()) << again.message();
    ExpectSameTake(*trc, *c3d);
    ExpectSameTake(*trc, *again);
  }
}

TEST(MotionFile, DetectsFormatByContent) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::filesystem::path dir = CreateTestDir();
  const std::filesystem::path misnamed = dir / "actually_c3d.dat";
  std::filesystem::copy_file(SharedDataDir() / "c3d" / "pc_real.c3d", misnamed);
  Result<MotionFormat> f = DetectMotionFormat(misnamed.string());
  ASSERT_TRUE(f.ok()) << f.message();
  EXPECT_EQ(*f, MotionFormat::kC3d);
  Result<Take> take = ReadMotionFile(misnamed.string());
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->markers(), 36);
}

TEST(MotionFile, RejectsUnknownExtension) {
  Result<MotionFormat> f = FormatFromExtension("take.fbx");
  ASSERT_FALSE(f.ok());
  EXPECT_THAT(f.message(), HasSubstr("unknown file type '.fbx'"));
}

TEST(MotionFile, CsvHasOneRowPerFrameAndBlankMissingSamples) {
  Take take = MakeTake(2, 3, 0);
  take.layout.names[1] = "lip, upper";
  std::ostringstream out;
  ASSERT_TRUE(WriteCsv(out, take, "t.csv").ok());
  std::istringstream lines(out.str());
  std::string line;
  std::getline(lines, line);
  EXPECT_EQ(line, "frame,time_s,M1_x,M1_y,M1_z,\"lip, upper_x\",\"lip, upper_y\",\"lip, upper_z\"");
  int rows = 0;
  while (std::getline(lines, line)) ++rows;
  EXPECT_EQ(rows, 3);
  // Sample 3 (frame 1, marker 1) is missing in MakeTake.
  EXPECT_THAT(out.str(), HasSubstr("\n2,0.008333333333333333,")) << out.str();
  EXPECT_THAT(out.str(), HasSubstr(",,,\n")) << out.str();
}

}  // namespace
}  // namespace efase::devices
