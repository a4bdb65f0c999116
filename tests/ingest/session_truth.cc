#include "tests/ingest/session_truth.h"

#include <cmath>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "devices/c3d_reader.h"
#include "devices/head_pose.h"

#include "tests/support/sim_session.h"

namespace efase::ingest::testing {

namespace {

std::vector<HeadPose> ReadPoses(const std::filesystem::path& path) {
  Result<std::vector<HeadPose>> poses = devices::ReadPoseCsv(path.string());
  EXPECT_TRUE(poses.ok()) << poses.message();
  return poses.ok() ? std::move(*poses) : std::vector<HeadPose>{};
}

devices::Take ReadMm(const std::filesystem::path& path) {
  Result<devices::Take> take = devices::ReadC3dFile(path.string());
  EXPECT_TRUE(take.ok()) << take.message();
  if (!take.ok()) return {};
  EXPECT_TRUE(devices::ConvertToMillimetres(*take).ok());
  return std::move(*take);
}

}  // namespace

std::vector<SessionTake> ReadSessionTakes(const std::filesystem::path& dir) {
  std::ifstream in(dir / "session.json");
  EXPECT_TRUE(in.good()) << dir;
  const nlohmann::json session = nlohmann::json::parse(in);
  std::vector<SessionTake> out;
  for (const nlohmann::json& t : session.at("takes")) {
    SessionTake take;
    take.id = t.at("id").get<std::string>();
    take.raw = ReadMm(dir / t.at("c3d").get<std::string>());
    const nlohmann::json& truth = t.at("truth");
    take.truth = ReadMm(dir / truth.at("c3d").get<std::string>());
    take.poses = ReadPoses(dir / truth.at("pose").get<std::string>());
    for (const nlohmann::json& s : truth.at("swaps")) {
      take.swaps.push_back({s.at("a").get<std::string>(),
                            s.at("b").get<std::string>(),
                            s.at("first").get<int64_t>(),
                            s.at("last").get<int64_t>()});
    }
    EXPECT_EQ(take.raw.frames(), take.truth.frames());
    EXPECT_EQ(static_cast<int64_t>(take.poses.size()), take.raw.frames());
    out.push_back(std::move(take));
  }
  return out;
}

const std::vector<SessionTake>& SmallSession() {
  static const std::vector<SessionTake> takes =
      ReadSessionTakes(efase::testing::CachedSession(3, 11));
  return takes;
}

void Cut(std::vector<float>& xyz, int markers, int marker, int64_t first, int64_t last) {
  for (int64_t f = first; f <= last; ++f) {
    for (int k = 0; k < 3; ++k) xyz[static_cast<size_t>((f * markers + marker) * 3 + k)] = NAN;
  }
}

std::vector<float> LongTake(int& markers) {
  std::vector<float> xyz;
  for (const SessionTake& take : SmallSession()) {
    markers = take.truth.markers();
    const size_t per_frame = static_cast<size_t>(3 * markers);
    xyz.insert(xyz.end(), take.truth.xyz.begin(), take.truth.xyz.end());
    for (int64_t f = take.truth.frames() - 1; f >= 0; --f) {
      xyz.insert(xyz.end(), take.truth.frame(f), take.truth.frame(f) + per_frame);
    }
  }
  return xyz;
}

}  // namespace efase::ingest::testing
