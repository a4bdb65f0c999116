#pragma once

// Gap filling for head-motion-free marker trajectories: a smooth spline across short gaps, and
// for long gaps a fill from the marker's correlated neighbours. Every filled run is recorded.

#include <cstdint>
#include <vector>

#include "ingest/edits.h"

namespace efase::ingest {

struct GapFillOptions {
  // Gaps up to this many frames are filled by a spline through the samples on both sides.
  int max_spline_gap = 12;
  // Samples used on each side of a gap for the spline fit.
  int spline_context = 6;
  // A spline needs at least this many consecutive present samples on each side; otherwise the
  // gap goes to the neighbour fill (or stays missing).
  int min_context = 3;
  // Gaps longer than this many frames are not filled (kExcluded).
  int max_gap = 240;
  // Correlated markers a neighbour fill regresses on.
  int neighbours = 4;
  // Frames on each side of a long gap used to fit the neighbour regression.
  int regression_window = 360;
  // A neighbour fill needs at least this many frames where the marker and its neighbours are all
  // present inside the window.
  int min_regression_frames = 40;

  Status Check() const;  // names the first option out of range
};

// Fills the missing samples (NaN) of the markers listed in `fill` in `xyz` (frames × markers × 3,
// row-major, mm, head motion removed). Present samples are never changed. Appends one edit per
// missing run of each listed marker: kSplineFill, kNeighbourFill, or kExcluded when it could not
// be filled (it stays NaN). Markers not in `fill` are read (as neighbours) but not filled.
void FillGaps(float* xyz,
              int64_t frames,
              int markers,
              const std::vector<int>& fill,
              const GapFillOptions& options,
              std::vector<SampleEdit>& edits);

}  // namespace efase::ingest
