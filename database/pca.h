#pragma once

// PCA of the database's clean frames (paper section 3: 270-D frames of 90 markers reduced to
// 25 dimensions that keep 98.5 % of the variance), kept incrementally: the model holds running
// sums of every frame it has seen, so adding or removing a take changes it exactly without
// reading the other takes again. The basis is derived from the sums.
//
// Frames are D = 3 · markers floats (x y z of marker 0, then marker 1, ...), mm, head frame.
// The sums are taken around a fixed reference frame (the first frame the model saw) so that
// squares of large coordinates do not swamp the small motions in double precision.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "base/status.h"

namespace efase::database {

// The running sums of the frames in the model.
struct PcaSums {
  int64_t count = 0;          // frames summed
  Eigen::VectorXd reference;  // D, mm: subtracted from every frame before summing
  Eigen::VectorXd sum;        // D: Σ (x − reference)
  Eigen::MatrixXd scatter;    // D × D: Σ (x − reference)(x − reference)ᵀ, symmetric

  int dims() const { return static_cast<int>(reference.size()); }
};

// An empty model for frames of `dims` values.
PcaSums EmptySums(int dims);

// Adds (sign +1) or removes (sign −1) `frames` frames (frames × D floats, row-major) from the
// sums. Frames with a missing (NaN) value are skipped, on adding and removing alike; the number
// used is returned. The first frame added to an empty model becomes its reference.
int64_t AccumulateFrames(PcaSums& sums, const float* frames, int64_t count, int sign);

// The principal axes of the sums.
struct PcaBasis {
  int64_t version = 0;          // changes whenever the basis does
  Eigen::VectorXd mean;         // D, mm
  Eigen::MatrixXd components;   // K × D, orthonormal rows, largest variance first
  Eigen::VectorXd eigenvalues;  // D, mm², descending: the variance along every axis
  double variance_kept = 0;     // share of the total variance the K components keep (0…1)

  int dims() const { return static_cast<int>(components.rows()); }
  int frame_dims() const { return static_cast<int>(mean.size()); }
};

struct PcaOptions {
  double variance = 0.985;  // keep the fewest components whose share reaches this; (0, 1]
  int fixed_dims = 0;       // > 0: keep exactly this many components instead (≤ D)
  Status Check() const;
};

// The basis of the sums. Errors: fewer than two frames, no variance at all, options that fail
// Check(), fixed_dims larger than D.
Result<PcaBasis> ComputeBasis(const PcaSums& sums, const PcaOptions& options);

// How far reconstructions would move if `fresh` replaced `current`: the root mean square, over
// the frames of `sums`, of |P_fresh(x) − P_current(x)| (mm per marker, averaged over the D / 3
// markers), where P(x) = mean + CᵀC(x − mean) is a basis' reconstruction. Exact, from the sums.
double ReconstructionChangeMm(const PcaBasis& current, const PcaBasis& fresh, const PcaSums& sums);

// Coefficients of frames (count × D floats) in the basis: count × K floats, row-major, written
// to `out` (resized). A frame with a missing value gets NaN coefficients.
void Project(const PcaBasis& basis, const float* frames, int64_t count, std::vector<float>& out);

// Frames (count × D, mm) from coefficients (count × K).
void Reconstruct(const PcaBasis& basis,
                 const float* coefficients,
                 int64_t count,
                 std::vector<float>& out);

}  // namespace efase::database
