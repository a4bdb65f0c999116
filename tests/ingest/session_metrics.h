#pragma once

// Error measures of cleaned takes against a simulated session's ground truth.

#include <vector>

#include "base/frame_buffer.h"
#include "devices/take.h"
#include "ingest/edits.h"

#include "tests/ingest/session_truth.h"

namespace efase::ingest::testing {

// Percentiles of a sample (p in 0..100); NaN when empty.
double Percentile(std::vector<double> v, double p);
double Rms(const std::vector<double>& v);

// Head rotation error in degrees of every frame: estimated against true world_from_head, after
// the one constant rotation between the two head frames (fitted over all frames given).
std::vector<double> RotationErrorsDeg(const std::vector<const std::vector<HeadPose>*>& estimated,
                                      const std::vector<const std::vector<HeadPose>*>& truth);

// One rigid transform taking estimated head coordinates onto the truth's, fitted by least squares
// over the given markers of all takes (estimated frames in `layout`, truth in the truth take's).
struct Alignment {
  double r[9];  // row-major
  double t[3];
};
Alignment AlignToTruth(const std::vector<const FloatBuffer*>& estimated,
                       const devices::MarkerLayout& layout,
                       const std::vector<const devices::Take*>& truth);
// The 3-D distance of sample (f, marker) of `estimated` (in `layout`) from the truth after
// `alignment`; NaN when either is missing.
double ErrorMm(const Alignment& alignment,
               const FloatBuffer& estimated,
               const devices::MarkerLayout& layout,
               int64_t frame,
               int marker,
               const devices::Take& truth);

// Whether the simulated face counts marker `name` as reliable (face or rigid role).
bool Reliable(const std::string& name);

}  // namespace efase::ingest::testing
