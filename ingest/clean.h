#pragma once

// Cleaning a take for the database: head-motion removal, label-swap repair, spike removal and gap
// filling, then the database layout's markers. Every sample filled, removed or repaired is
// recorded in the result's edits.

#include <cstdint>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "devices/take.h"
#include "ingest/edits.h"
#include "ingest/gap_fill.h"
#include "ingest/head_motion.h"
#include "ingest/outliers.h"

namespace efase::ingest {

struct CleanOptions {
  PoseFitOptions pose;
  SwapOptions swaps;
  SpikeOptions spikes;
  GapFillOptions gaps;

  Status Check() const;
};

// What cleaning did, in numbers.
struct CleanStats {
  int64_t frames = 0;
  int64_t swaps_repaired = 0;     // intervals
  int64_t spike_samples = 0;      // samples removed as spikes
  int64_t spline_samples = 0;     // samples filled by a spline
  int64_t neighbour_samples = 0;  // samples filled from neighbours
  int64_t excluded_samples = 0;   // samples left missing in the clean frames
  int64_t pose_interpolated = 0;  // frames whose head pose was interpolated
  int64_t rigid_outliers = 0;     // rigid samples the pose fit discounted
  double pose_rms_mm = 0;         // RMS residual of the pose fits
};

struct CleanTake {
  // frames × database-layout markers × 3, mm, head coordinates; NaN only where excluded.
  FloatBuffer clean;
  std::vector<HeadPose> poses;  // world_from_head per frame
  // Edits with marker indices in the take's own (raw) layout.
  std::vector<SampleEdit> edits;
  CleanStats stats;
};

// Reusable buffers for cleaning many takes without allocating per take.
struct CleanScratch {
  FloatBuffer head;
  std::vector<float> samples;
  std::vector<float> reference;
};

// Cleans `take` (mm) into the database layout `layout` with the session's head model. Errors: a
// take without frames, a marker of the layout or of the head model missing from the take, no
// frame that shows enough rigid markers.
Result<CleanTake> Clean(const devices::Take& take,
                        const devices::MarkerLayout& layout,
                        const HeadModel& model,
                        const CleanOptions& options,
                        CleanScratch* scratch = nullptr);

}  // namespace efase::ingest
