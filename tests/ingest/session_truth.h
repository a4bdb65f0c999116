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

// The small session most ingest tests share (3 sentences × 4 emotions, seed 11), read once.
const std::vector<SessionTake>& SmallSession();

// Sets frames first..last of `marker` missing in `xyz` (frames × markers × 3).
void Cut(std::vector<float>& xyz, int markers, int marker, int64_t first, int64_t last);

// The small session's truth takes end to end, each followed by itself backwards so that the
// motion stays continuous where they join: one long 102-marker take. Sets `markers`.
std::vector<float> LongTake(int& markers);

}  // namespace efase::ingest::testing
