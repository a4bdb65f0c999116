#pragma once

// Small motion databases built in memory, for checking the search against brute force.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "synth/library.h"

namespace efase::synth {

struct SmallLibrarySpec {
  // Phones and how many nodes each has; nodes of one "take" are chained as captured
  // sentences are (every node's predecessor is the previous one of its take).
  std::vector<std::pair<std::string, int>> phones = {{"ay", 3}, {"n", 3}, {"ow", 2}, {"m", 3}};
  int takes = 3;
  int dims = 3;
  uint64_t seed = 7;
  std::vector<int64_t> deleted;  // node ids
};

// Random trajectories (smooth within a node), random durations and emotions, triphone contexts
// taken from the take's own phone order. Node ids are 1, 2, ... in creation order.
std::shared_ptr<const NodeLibrary> SmallLibrary(const SmallLibrarySpec& spec = {});

// A basis of `dims` dimensions over one marker's 3 coordinates (so frames reconstruct).
PcaBasis SmallBasis(int dims);

}  // namespace efase::synth
