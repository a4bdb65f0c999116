#include "devices/c3d_reader.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "devices/c3d_bytes.h"

#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

using efase::testing::LoadExpected;
using efase::testing::SharedDataDir;
using nlohmann::json;

// EXPECTED.json gives values to 4 decimals.
void ExpectSample(const json& want, const float* got, const std::string& where) {
  if (want.is_null()) {
    EXPECT_TRUE(std::isnan(got[0]) && std::isnan(got[1]) && std::isnan(got[2]))
        << where << ": expected missing, got " << got[0] << " " << got[1] << " " << got[2];
    return;
  }
  for (int k = 0; k < 3; ++k) {
    const double w = want[k].get<double>();
    EXPECT_NEAR(got[k], w, 1e-3 + 1e-6 * std::abs(w)) << where << " axis " << k;
  }
}

class SharedC3dFile : public ::testing::TestWithParam<std::string> {};

TEST_P(SharedC3dFile, MatchesExpected) {
  const std::string file = GetParam();
  const json want = LoadExpected("c3d")[file];
  const std::string path = (SharedDataDir() / "c3d" / file).string();
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::OpenFile(path);
  if (want.value("error", false)) {
    ASSERT_FALSE(reader.ok());
    EXPECT_NE(reader.message().find(file), std::string::npos) << reader.message();
    return;
  }
  ASSERT_TRUE(reader.ok()) << reader.message();
  const C3dInfo& info = (*reader)->info();
  EXPECT_EQ(C3dProcessorName(info.processor), want["processor"].get<std::string>());
  EXPECT_EQ(info.float_storage ? "float" : "int", want["storage"].get<std::string>());
  EXPECT_EQ(info.points, want["points"].get<int>());
  EXPECT_EQ(info.frames, want["frames"].get<int64_t>());
  EXPECT_EQ(info.first_frame, want["first_frame"].get<int64_t>());
  EXPECT_NEAR(info.rate_hz, want["rate"].get<double>(), 1e-4);
  EXPECT_EQ(info.analog_channels, want["analog_channels"].get<int>());
  EXPECT_EQ(info.labels, want["labels"].get<std::vector<std::string>>());
  std::vector<float> xyz;
  for (const auto& [frame, points] : want["samples"].items()) {
    const int64_t f = std::stoll(frame);
    ASSERT_TRUE((*reader)->ReadPoints(f, 1, xyz).ok());
    ASSERT_EQ(xyz.size(), 3 * points.size());
    for (size_t m = 0; m < points.size(); ++m) {
      ExpectSample(
          points[m], &xyz[3 * m], file + " frame " + frame + " point " + std::to_string(m));
    }
  }
}

std::vector<std::string> SharedFiles() {
  std::vector<std::string> files;
  const json expected = LoadExpected("c3d");
  for (const auto& [name, value] : expected.items()) files.push_back(name);
  return files;
}

std::string TestName(const ::testing::TestParamInfo<std::string>& info) {
  std::string name;
  for (char c : info.param) name += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return name;
}

INSTANTIATE_TEST_SUITE_P(C3dReader, SharedC3dFile, ::testing::ValuesIn(SharedFiles()), TestName);

TEST(C3dReader, EverySharedFileIsListed) {
  size_t c3d_files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(SharedDataDir() / "c3d")) {
    if (entry.path().extension() == ".c3d") ++c3d_files;
  }
  EXPECT_EQ(c3d_files, SharedFiles().size());
}

}  // namespace
}  // namespace efase::devices
