#pragma once

// Isomap (Tenenbaum, de Silva, Langford 2000) of one phoneme cluster into 2-D: the k-nearest-
// neighbour graph of the frames' PCA coefficients, geodesic distances as shortest paths in it,
// and classical MDS of those distances. Exact up to IsomapOptions::exact_limit points; above it
// the landmark variant (de Silva & Tenenbaum 2003): MDS of the landmarks' geodesic distances and
// every other point placed by distance-based triangulation from its distances to the landmarks.
//
// Plus the small tools the phoneme-Isomaps need around it: Procrustes alignment of one
// embedding to another, placing new points into an existing embedding from their neighbours,
// and the k-NN accuracy of labels in an embedding.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "base/status.h"

namespace efase::database {

// Points: n × d, one point per row (PCA coefficients of frames, mm-scaled units).
using PointMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
// Embedded points: n × 2, one per row.
using Embedding = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

struct IsomapOptions {
  int neighbours = 12;      // k of the k-nearest-neighbour graph (the paper's 12); ≥ 1
  int exact_limit = 10000;  // up to this many points the exact Isomap; above, landmarks; ≥ 16
  int landmarks = 2000;     // landmark count of the landmark variant; ≥ 16, < exact_limit
  int threads = 0;          // worker threads; 0 = the machine's hardware threads
  uint64_t seed = 1;        // the landmark choice (deterministic for a seed)
  Status Check() const;     // names the field and the violated constraint
};

// Which Isomap was computed: "exact" (every point's geodesic distances) or "landmark" (L-Isomap:
// the landmarks' distances, the other points placed by them).
enum class IsomapMethod { kExact, kLandmark };
std::string_view IsomapMethodName(IsomapMethod method);
Result<IsomapMethod> ParseIsomapMethod(std::string_view name);

// What Isomap did, beside the coordinates.
struct IsomapSummary {
  IsomapMethod method = IsomapMethod::kExact;
  int points = 0;
  int landmarks = 0;               // 0 for exact
  int components = 1;              // connected components of the neighbour graph as built
  int joined_edges = 0;            // edges added to connect them (0 when connected)
  double eigenvalues[2] = {0, 0};  // the two MDS eigenvalues (largest first)
  double seconds = 0;
};

struct IsomapResult {
  Embedding coordinates;  // n × 2, centred on the origin; x along the largest MDS axis
  IsomapSummary summary;
};

// Reusable scratch memory (the n × n distance matrix and the graph): a caller embedding many
// clusters keeps one and passes it to every call, so large buffers are allocated once. Buffers
// only grow (up to 4·n² bytes for the largest exact cluster). One call at a time per workspace.
class IsomapWorkspace {
 public:
  IsomapWorkspace();
  ~IsomapWorkspace();
  IsomapWorkspace(const IsomapWorkspace&) = delete;
  IsomapWorkspace& operator=(const IsomapWorkspace&) = delete;
  struct Buffers;
  Buffers& buffers() { return *buffers_; }

 private:
  Buffers* buffers_;
};

// Embeds `points` (n × d, finite) into 2-D. A disconnected neighbour graph is connected first,
// the way scikit-learn does: for every pair of components the shortest edge between them is
// added (summary.components and summary.joined_edges say so). Errors: fewer than
// neighbours + 1 points ("a cluster of 9 frames is too small for Isomap with k = 12: it needs at
// least 13"), a non-finite coordinate, options that fail Check(). The coordinates are never
// NaN: an axis without a positive eigenvalue (e.g. points on a line) is 0. Deterministic for
// given points, options and processor (the thread count does not change the result). Calls on
// different workspaces may run concurrently; `options.threads` threads each.
Result<IsomapResult> Isomap(const PointMatrix& points,
                            const IsomapOptions& options,
                            IsomapWorkspace* workspace = nullptr);

// A similarity or rigid transform of 2-D points: y = scale · x · rotation + translation (row
// vectors; rotation may include a reflection).
struct Transform2 {
  Eigen::Matrix2d rotation = Eigen::Matrix2d::Identity();
  double scale = 1;
  Eigen::RowVector2d translation = Eigen::RowVector2d::Zero();
  Embedding Apply(const Embedding& points) const;
};

struct ProcrustesResult {
  Transform2 transform;  // moves `moving` onto `target`
  // sqrt(mean squared distance after the fit) / sqrt(mean squared distance of `target` from its
  // centroid): 0 for a perfect fit, 1 when the fit explains nothing (infinity for a target of
  // one repeated point that the fit misses).
  double relative_residual = 0;
};

// The least-squares Procrustes fit of `moving` to `target` (both n × 2, row i of one matches
// row i of the other; n ≥ 2). with_scale: a similarity (rotation, reflection, uniform scale,
// translation); otherwise rigid (rotation, reflection, translation).
ProcrustesResult ProcrustesAlign(const Embedding& moving, const Embedding& target, bool with_scale);

// Places new points into an existing embedding: each new point is written as the affine
// combination of its `neighbours` nearest known points that best reconstructs it (regularized
// locally linear weights, summing to 1), and gets the same combination of their coordinates.
// known: m × d (m ≥ 1, finite) with known_coordinates m × 2; fresh: q × d. Returns q × 2; a
// fresh point equal to a known one gets its coordinates exactly, a non-finite one NaN. Fewer
// known points than `neighbours` use them all. Mismatched shapes are a bug (EFASE_CHECK).
Embedding PlaceByNeighbours(const PointMatrix& known,
                            const Embedding& known_coordinates,
                            const PointMatrix& fresh,
                            int neighbours = 12);

// Leave-one-out k-NN classification accuracy of `labels` (one per row of `coordinates`, n × 2):
// each point's label is voted by its k nearest points whose group differs from its own (frames
// of the same take are excluded, or neighbouring frames would vote for each other). Ties go to
// the nearest of the tied labels. Points with no eligible neighbour are skipped. Returns the
// share of correctly voted points (0…1), or NaN when no point could vote. The neighbours are
// found on a grid, over the hardware threads. With `max_voters` > 0 at most that many points
// vote, evenly spread over the rows (every ⌈n / max_voters⌉-th from the first), while every
// point can be a neighbour: an estimate whose standard error is at most 0.5 / √max_voters.
double NeighbourAccuracy(const Embedding& coordinates,
                         const std::vector<int>& labels,
                         const std::vector<int>& groups,
                         int k = 5,
                         int max_voters = 0);

}  // namespace efase::database
