// The small tools around the phoneme-Isomaps: Procrustes alignment, placing new points into an
// embedding, and the neighbour accuracy of labels in one.

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>
#include <vector>

#include <Eigen/Dense>

#include "base/check.h"
#include "database/isomap.h"
#include "database/isomap_internal.h"

namespace efase::database {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int HardwareThreads() { return std::max(1, static_cast<int>(std::thread::hardware_concurrency())); }

// The coordinates of `point` as the regularized locally linear combination of its k nearest
// known points index[0..k): min ‖Σ w_j (known_j − point)‖² + reg ‖w‖² with Σ w_j = 1 and
// reg = 1e-3 tr(G) (scikit-learn's LLE regularization), from G w = 1 normalized.
Eigen::RowVector2d LocallyLinear(const PointMatrix& known,
                                 const Embedding& known_coordinates,
                                 const Eigen::Ref<const Eigen::RowVectorXf>& point,
                                 const int32_t* index,
                                 int k) {
  Eigen::MatrixXd z(k, known.cols());
  for (int j = 0; j < k; ++j) z.row(j) = (known.row(index[j]) - point).cast<double>();
  Eigen::MatrixXd gram = z * z.transpose();
  gram.diagonal().array() += 1e-3 * gram.trace();
  Eigen::VectorXd w = gram.ldlt().solve(Eigen::VectorXd::Ones(k));
  w /= w.sum();
  Eigen::RowVector2d y = Eigen::RowVector2d::Zero();
  for (int j = 0; j < k; ++j) y += w(j) * known_coordinates.row(index[j]);
  return y;
}

}  // namespace

Embedding Transform2::Apply(const Embedding& points) const {
  Embedding out = scale * (points * rotation);
  out.rowwise() += translation;
  return out;
}

ProcrustesResult ProcrustesAlign(const Embedding& moving,
                                 const Embedding& target,
                                 bool with_scale) {
  EFASE_CHECK(moving.rows() == target.rows())
      << "Procrustes of " << moving.rows() << " onto " << target.rows() << " points";
  EFASE_CHECK(moving.rows() >= 2) << "Procrustes needs two points, got " << moving.rows();
  const Eigen::RowVector2d moving_mean = moving.colwise().mean();
  const Eigen::RowVector2d target_mean = target.colwise().mean();
  const Embedding x = moving.rowwise() - moving_mean;
  const Embedding y = target.rowwise() - target_mean;
  // max over orthogonal R of tr(Rᵀ xᵀ y): R = U Vᵀ from the SVD xᵀ y = U Σ Vᵀ (reflections
  // allowed, so no determinant correction); the best scale is tr Σ / ‖x‖².
  const Eigen::Matrix2d cross = x.transpose() * y;
  const Eigen::JacobiSVD<Eigen::Matrix2d> svd(cross, Eigen::ComputeFullU | Eigen::ComputeFullV);
  ProcrustesResult result;
  Transform2& t = result.transform;
  t.rotation = svd.matrixU() * svd.matrixV().transpose();
  const double moving_spread = x.squaredNorm();
  t.scale = with_scale && moving_spread > 0 ? svd.singularValues().sum() / moving_spread : 1.0;
  t.translation = target_mean - t.scale * moving_mean * t.rotation;
  const double residual = (t.Apply(moving) - target).squaredNorm();
  const double spread = y.squaredNorm();
  result.relative_residual = spread > 0     ? std::sqrt(residual / spread)
                             : residual > 0 ? std::numeric_limits<double>::infinity()
                                            : 0.0;
  return result;
}

Embedding PlaceByNeighbours(const PointMatrix& known,
                            const Embedding& known_coordinates,
                            const PointMatrix& fresh,
                            int neighbours) {
  EFASE_CHECK(known.rows() == known_coordinates.rows())
      << known.rows() << " known points with " << known_coordinates.rows() << " coordinates";
  EFASE_CHECK(known.rows() >= 1) << "no known points to place new ones by";
  EFASE_CHECK(fresh.cols() == known.cols())
      << "new points of dimension " << fresh.cols() << ", known " << known.cols();
  EFASE_CHECK(neighbours >= 1) << "neighbours = " << neighbours;
  EFASE_CHECK(known.allFinite() && known_coordinates.allFinite()) << "non-finite known point";
  Embedding placed = Embedding::Constant(fresh.rows(), 2, kNaN);
  // Non-finite new points stay NaN; the others are placed.
  std::vector<int32_t> rows;
  for (Eigen::Index i = 0; i < fresh.rows(); ++i) {
    if (fresh.row(i).allFinite()) rows.push_back(static_cast<int32_t>(i));
  }
  if (rows.empty()) return placed;
  PointMatrix queries(rows.size(), fresh.cols());
  for (size_t r = 0; r < rows.size(); ++r) queries.row(r) = fresh.row(rows[r]);
  const int k = static_cast<int>(std::min<Eigen::Index>(neighbours, known.rows()));
  isomap_internal::KnnScratch scratch;
  isomap_internal::NeighbourLists lists;
  isomap_internal::NearestNeighbours(
      queries, known, k, /*exclude_self=*/false, HardwareThreads(), &scratch, &lists);
  for (size_t r = 0; r < rows.size(); ++r) {
    const int32_t* index = lists.index.data() + r * k;
    if (lists.distance[r * k] == 0) {  // a copy of a known point (the lowest-numbered one)
      placed.row(rows[r]) = known_coordinates.row(index[0]);
    } else {
      placed.row(rows[r]) = LocallyLinear(known, known_coordinates, queries.row(r), index, k);
    }
  }
  return placed;
}

namespace {

// The 2-D points on a uniform grid of about two points per cell, for nearest-neighbour queries.
struct PointGrid {
  double x0 = 0, y0 = 0, cell = 1;
  int columns = 1, rows = 1;
  std::vector<int> start;   // cell c holds points[start[c] .. start[c + 1])
  std::vector<int> points;  // point indices, by cell

  explicit PointGrid(const Embedding& xy) {
    const int n = static_cast<int>(xy.rows());
    double x1 = 0, y1 = 0;
    bool any = false;
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(xy(i, 0)) || !std::isfinite(xy(i, 1))) continue;
      if (!any) x0 = x1 = xy(i, 0), y0 = y1 = xy(i, 1), any = true;
      x0 = std::min(x0, xy(i, 0)), x1 = std::max(x1, xy(i, 0));
      y0 = std::min(y0, xy(i, 1)), y1 = std::max(y1, xy(i, 1));
    }
    const double area = std::max((x1 - x0) * (y1 - y0), 1e-300);
    cell =
        std::max(std::sqrt(2.0 * area / std::max(n, 1)), 1e-12 + 1e-9 * std::max(x1 - x0, y1 - y0));
    columns = std::clamp(static_cast<int>((x1 - x0) / cell) + 1, 1, 4096);
    rows = std::clamp(static_cast<int>((y1 - y0) / cell) + 1, 1, 4096);
    cell = std::max((x1 - x0) / columns, (y1 - y0) / rows) * (1 + 1e-9) + 1e-300;
    start.assign(static_cast<size_t>(columns) * rows + 1, 0);
    std::vector<int> cell_of(n, -1);
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(xy(i, 0)) || !std::isfinite(xy(i, 1))) continue;
      cell_of[i] = Cell(Column(xy(i, 0)), Row(xy(i, 1)));
      ++start[cell_of[i] + 1];
    }
    for (size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
    points.resize(start.back());
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int i = 0; i < n; ++i) {
      if (cell_of[i] >= 0) points[fill[cell_of[i]]++] = i;
    }
  }
  int Column(double x) const {
    return std::clamp(static_cast<int>((x - x0) / cell), 0, columns - 1);
  }
  int Row(double y) const { return std::clamp(static_cast<int>((y - y0) / cell), 0, rows - 1); }
  int Cell(int column, int row) const { return row * columns + column; }
};

}  // namespace

namespace {

// The k nearest points to point i of groups other than i's, ordered by (distance, index) as a
// scan in index order would find them (d2: squared distances); rings of grid cells around the
// point's cell until no nearer point can be left. Returns how many were found (at most k).
int NearestOfOtherGroups(const PointGrid& grid,
                         const Embedding& coordinates,
                         const std::vector<int>& groups,
                         int i,
                         int k,
                         std::vector<double>& d2,
                         std::vector<int>& index) {
  const double qx = coordinates(i, 0), qy = coordinates(i, 1);
  int count = 0;
  auto consider = [&](int j) {
    if (groups[j] == groups[i]) return;
    const double d = (coordinates.row(j) - coordinates.row(i)).squaredNorm();
    if (count == k && (d > d2[k - 1] || (d == d2[k - 1] && j > index[k - 1]))) return;
    int at = count < k ? count++ : k - 1;
    for (; at > 0 && (d2[at - 1] > d || (d2[at - 1] == d && index[at - 1] > j)); --at) {
      d2[at] = d2[at - 1];
      index[at] = index[at - 1];
    }
    d2[at] = d;
    index[at] = j;
  };
  const int c0 = grid.Column(qx), r0 = grid.Row(qy);
  const int max_ring = std::max(grid.columns, grid.rows);
  for (int ring = 0; ring <= max_ring; ++ring) {
    for (int r = r0 - ring; r <= r0 + ring; ++r) {
      if (r < 0 || r >= grid.rows) continue;
      const bool edge_row = r == r0 - ring || r == r0 + ring;
      for (int c = c0 - ring; c <= c0 + ring; c += edge_row ? 1 : 2 * ring) {
        if (c >= 0 && c < grid.columns) {
          const int cell = grid.Cell(c, r);
          for (int p = grid.start[cell]; p < grid.start[cell + 1]; ++p) consider(grid.points[p]);
        }
        if (ring == 0) break;
      }
    }
    // Points beyond this ring are at least `ring` cells away.
    const double reach = static_cast<double>(ring) * grid.cell;
    if (count == k && d2[k - 1] < reach * reach) break;
  }
  return count;
}

// The label most of `index`'s first `count` points have; among equal counts the label met first,
// i.e. the nearest's. `tally`: scratch.
int MajorityLabel(const std::vector<int>& labels,
                  const std::vector<int>& index,
                  int count,
                  std::vector<std::pair<int, int>>& tally) {
  tally.clear();
  for (int a = 0; a < count; ++a) {
    auto it = std::find_if(
        tally.begin(), tally.end(), [&](const auto& t) { return t.first == labels[index[a]]; });
    if (it == tally.end()) {
      tally.emplace_back(labels[index[a]], 1);
    } else {
      ++it->second;
    }
  }
  auto winner = tally.begin();
  for (auto it = tally.begin(); it != tally.end(); ++it) {
    if (it->second > winner->second) winner = it;
  }
  return winner->first;
}

}  // namespace

double NeighbourAccuracy(const Embedding& coordinates,
                         const std::vector<int>& labels,
                         const std::vector<int>& groups,
                         int k,
                         int max_voters) {
  const int n = static_cast<int>(coordinates.rows());
  EFASE_CHECK(static_cast<int>(labels.size()) == n && static_cast<int>(groups.size()) == n)
      << n << " points, " << labels.size() << " labels, " << groups.size() << " groups";
  EFASE_CHECK(k >= 1) << "k = " << k;
  const PointGrid grid(coordinates);
  const int every = max_voters > 0 && n > max_voters ? (n + max_voters - 1) / max_voters : 1;
  const int voters_asked = (n + every - 1) / every;
  // vote[v]: voter v (row v · every) voted right (1), wrong (0), had no eligible neighbour (−1).
  std::vector<int8_t> vote(voters_asked, -1);
  constexpr int kChunk = 256;
  isomap_internal::ParallelFor(
      HardwareThreads(), (voters_asked + kChunk - 1) / kChunk, [&](int64_t task, int) {
        std::vector<double> d2(k);
        std::vector<int> index(k);
        std::vector<std::pair<int, int>> tally;  // (label, votes) in order of first vote
        const int v1 = std::min(voters_asked, static_cast<int>(task + 1) * kChunk);
        for (int v = static_cast<int>(task) * kChunk; v < v1; ++v) {
          const int i = v * every;
          if (!std::isfinite(coordinates(i, 0)) || !std::isfinite(coordinates(i, 1))) continue;
          const int count = NearestOfOtherGroups(grid, coordinates, groups, i, k, d2, index);
          if (count == 0) continue;
          vote[v] = MajorityLabel(labels, index, count, tally) == labels[i] ? 1 : 0;
        }
      });
  int voters = 0;
  int right = 0;
  for (const int8_t v : vote) {
    voters += v >= 0;
    right += v == 1;
  }
  return voters > 0 ? static_cast<double>(right) / voters : kNaN;
}

}  // namespace efase::database
