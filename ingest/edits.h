#pragma once

// What cleaning produces besides the clean frames: the head pose of every frame and a record of
// every sample it filled, removed or repaired, so that nothing is invented silently.

#include <cstdint>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "devices/head_pose.h"

namespace efase::ingest {

// Head pose of one frame: world_from_head, x_world = R(q) · x_head + t, with x_head in the clean
// frames' coordinates.
using devices::HeadPose;

// What cleaning did to a run of samples of one marker.
enum class EditKind {
  kSplineFill,        // a short gap filled by a spline through the samples on both sides
  kNeighbourFill,     // a long gap filled from correlated neighbouring markers
  kSpikeRemoved,      // a velocity outlier removed (a fill or kExcluded edit covers it too)
  kSwapRepaired,      // a label swap with `other_marker` undone
  kExcluded,          // left missing (NaN): nothing could be filled or repaired safely
  kPoseInterpolated,  // marker -1: too few rigid markers seen, head pose interpolated
};
// "spline_fill", "neighbour_fill", "spike_removed", "swap_repaired", "excluded",
// "pose_interpolated".
std::string_view EditKindName(EditKind kind);
Result<EditKind> ParseEditKind(std::string_view name);

struct SampleEdit {
  EditKind kind = EditKind::kSplineFill;
  int marker = -1;        // marker index in the take's capture (raw) layout; -1: the whole frame
  int other_marker = -1;  // kSwapRepaired: the marker it was swapped with (raw layout)
  int64_t first = 0;      // first frame (0-based, inclusive)
  int64_t last = 0;       // last frame (inclusive)

  int64_t frames() const { return last - first + 1; }
};

}  // namespace efase::ingest
