#pragma once

// Head pose per frame and its CSV file (`frame,qw,qx,qy,qz,tx,ty,tz`), the format the simulator
// writes its true poses in and `efase pose` exports.

#include <array>
#include <string>
#include <vector>

#include "base/status.h"

namespace efase::devices {

// World from head: x_world = R(q) · x_head + t.
struct HeadPose {
  std::array<double, 4> q{1, 0, 0, 0};  // qw, qx, qy, qz (unit)
  std::array<double, 3> t{};            // mm
};

// One row per frame, numbered from 0; quaternions with 9 decimals, translations with 4.
Status WritePoseCsv(const std::string& path, const std::vector<HeadPose>& poses);

// Reads what WritePoseCsv writes. Errors name the file and line: a header other than
// `frame,qw,qx,qy,qz,tx,ty,tz`, a row without eight numbers, frames not counting 0, 1, 2, ...
Result<std::vector<HeadPose>> ReadPoseCsv(const std::string& path);

}  // namespace efase::devices
