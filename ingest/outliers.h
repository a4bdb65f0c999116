#pragma once

// Label-swap and spike detection on head-motion-free marker trajectories. Detected swaps are
// undone in place; spikes are removed (set missing) so that the gap filler can fill them. Each
// repaired or removed run is recorded.

#include <cstdint>
#include <vector>

#include "ingest/edits.h"

namespace efase::ingest {

struct SwapOptions {
  // Pairs of markers closer than this on the reference shape are checked for swaps. A little
  // more than the largest nearest-neighbour distance of the layout (the simulated face's is
  // 29.8 mm, forehead centre to brow).
  double max_pair_distance_mm = 40.0;
  // A frame-to-frame jump must be at least this long for a swap to start or end there.
  double min_jump_mm = 2.0;
  // Relabelling must explain the motion this much better (swapped cost / kept cost below it).
  double max_cost_ratio = 0.35;

  Status Check() const;
};

// Finds intervals where the labels of two neighbouring markers were exchanged by the tracker
// and exchanges them back in `xyz` (frames × markers × 3, mm, head motion removed; NaN =
// missing). `reference` holds markers × 3 positions of the face at rest in the same coordinates
// (NaN for a marker without one), used to choose which pairs are neighbours. Appends one
// kSwapRepaired edit per undone interval (marker < other_marker).
void RepairSwaps(float* xyz,
                 int64_t frames,
                 int markers,
                 const float* reference,
                 const SwapOptions& options,
                 std::vector<SampleEdit>& edits);

struct SpikeOptions {
  // A sample further than this from what its neighbours in time predict is a spike.
  double threshold_mm = 2.5;
  // Frames on each side used for the prediction.
  int half_window = 3;
  // Runs longer than this are motion, not a spike.
  int max_spike_frames = 4;

  Status Check() const;
};

// Sets velocity outliers of the markers in `check` to missing (NaN) and appends one
// kSpikeRemoved edit per removed run. Samples that fit their neighbours are never changed.
void RemoveSpikes(float* xyz,
                  int64_t frames,
                  int markers,
                  const std::vector<int>& check,
                  const SpikeOptions& options,
                  std::vector<SampleEdit>& edits);

}  // namespace efase::ingest
