#pragma once

// A simulated session's takes read with their ground truth, for the ingest tests.

#include <filesystem>
#include <string>
#include <vector>

#include "devices/take.h"
#include "ingest/edits.h"

namespace efase::ingest::testing {

struct TruthSwap {
  std::string a, b;
  int64_t first = 0, last = 0;
};

struct SessionTake {
  std::string id;
  devices::Take raw;            // as the stage delivered it, mm
  devices::Take truth;          // clean head-frame markers, mm
  std::vector<HeadPose> poses;  // world_from_head
  std::vector<TruthSwap> swaps;
};

// Reads every take of the session in `dir` (session.json and its files). Fails the test on an
// error.
std::vector<SessionTake> ReadSessionTakes(const std::filesystem::path& dir);

}  // namespace efase::ingest::testing
