#include "devices/head_pose.h"

#include <cstdio>
#include <fstream>

#include "base/text.h"

namespace efase::devices {

namespace {
constexpr char kHeader[] = "frame,qw,qx,qy,qz,tx,ty,tz";
}  // namespace

Status WritePoseCsv(const std::string& path, const std::vector<HeadPose>& poses) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) return Status::Error(path + ": cannot write");
  std::fprintf(f, "%s\n", kHeader);
  for (size_t i = 0; i < poses.size(); ++i) {
    const HeadPose& p = poses[i];
    std::fprintf(f,
                 "%zu,%.9f,%.9f,%.9f,%.9f,%.4f,%.4f,%.4f\n",
                 i,
                 p.q[0],
                 p.q[1],
                 p.q[2],
                 p.q[3],
                 p.t[0],
                 p.t[1],
                 p.t[2]);
  }
  const bool ok = std::ferror(f) == 0;
  if (std::fclose(f) != 0 || !ok) return Status::Error(path + ": write error");
  return Status::Ok();
}

Result<std::vector<HeadPose>> ReadPoseCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::Error(path + ": cannot open");
  std::string line;
  if (!std::getline(in, line) || Trim(line) != kHeader) {
    return Status::Error(path + ":1: expected the header \"" + kHeader + "\"");
  }
  std::vector<HeadPose> poses;
  for (int number = 2; std::getline(in, line); ++number) {
    if (Trim(line).empty()) continue;
    const std::vector<std::string_view> fields = SplitFields(Trim(line), ',');
    const std::string where = path + ":" + std::to_string(number) + ": ";
    if (fields.size() != 8) {
      return Status::Error(where + "expected 8 values, found " + std::to_string(fields.size()));
    }
    const std::optional<long long> frame = ParseInt(Trim(fields[0]));
    if (!frame || *frame != static_cast<long long>(poses.size())) {
      return Status::Error(where + "expected frame " + std::to_string(poses.size()));
    }
    HeadPose p;
    for (int k = 0; k < 7; ++k) {
      const std::string_view field = Trim(fields[static_cast<size_t>(k) + 1]);
      const std::optional<double> v = ParseDouble(field);
      if (!v) return Status::Error(where + "\"" + std::string(field) + "\" is not a number");
      (k < 4 ? p.q[static_cast<size_t>(k)] : p.t[static_cast<size_t>(k) - 4]) = *v;
    }
    poses.push_back(p);
  }
  return poses;
}

}  // namespace efase::devices
