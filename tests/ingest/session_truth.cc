#include "tests/ingest/session_truth.h"

#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "devices/c3d_reader.h"
#include "devices/head_pose.h"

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

}  // namespace efase::ingest::testing
