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
  Eigen::MatrixXd z(k, known.cols());
  for (size_t r = 0; r < rows.size(); ++r) {
    const int32_t* index = lists.index.data() + r * k;
    if (lists.distance[r * k] == 0) {  // a copy of a known point (the lowest-numbered one)
      placed.row(rows[r]) = known_coordinates.row(index[0]);
      continue;
    }
    for (int j = 0; j < k; ++j) {
      z.row(j) = (known.row(index[j]) - queries.row(r)).cast<double>();
    }
    // Locally linear weights: min ‖Σ w_j z_j‖² + reg ‖w‖² with Σ w_j = 1, reg = 1e-3 tr(G)
    // (scikit-learn's LLE regularization), from G w = 1 normalized.
    Eigen::MatrixXd gram = z * z.transpose();
    gram.diagonal().array() += 1e-3 * gram.trace();
    Eigen::VectorXd w = gram.ldlt().solve(Eigen::VectorXd::Ones(k));
    w /= w.sum();
    Eigen::RowVector2d y = Eigen::RowVector2d::Zero();
    for (int j = 0; j < k; ++j) y += w(j) * known_coordinates.row(index[j]);
    placed.row(rows[r]) = y;
  }
  return placed;
}

double NeighbourAccuracy(const Embedding& coordinates,
                         const std::vector<int>& labels,
                         const std::vector<int>& groups,
                         int k) {
  const int n = static_cast<int>(coordinates.rows());
  EFASE_CHECK(static_cast<int>(labels.size()) == n && static_cast<int>(groups.size()) == n)
      << n << " points, " << labels.size() << " labels, " << groups.size() << " groups";
  EFASE_CHECK(k >= 1) << "k = " << k;
  // vote[i]: 1 voted right, 0 voted wrong, −1 no eligible neighbour.
  std::vector<int8_t> vote(n, -1);
  constexpr int kChunk = 256;
  isomap_internal::ParallelFor(
      HardwareThreads(), (n + kChunk - 1) / kChunk, [&](int64_t task, int) {
        std::vector<double> d2(k);
        std::vector<int> index(k);
        std::vector<std::pair<int, int>> tally;  // (label, votes) in order of first vote
        const int i1 = std::min(n, static_cast<int>(task + 1) * kChunk);
        for (int i = static_cast<int>(task) * kChunk; i < i1; ++i) {
          int count = 0;
          for (int j = 0; j < n; ++j) {
            if (groups[j] == groups[i]) continue;
            const double d = (coordinates.row(j) - coordinates.row(i)).squaredNorm();
            if (std::isnan(d) || (count == k && !(d < d2[k - 1]))) continue;
            int at = count < k ? count++ : k - 1;
            for (; at > 0 && d2[at - 1] > d; --at) {
              d2[at] = d2[at - 1];
              index[at] = index[at - 1];
            }
            d2[at] = d;
            index[at] = j;
          }
          if (count == 0) continue;
          tally.clear();
          for (int a = 0; a < count; ++a) {
            auto it = std::find_if(tally.begin(), tally.end(), [&](const auto& t) {
              return t.first == labels[index[a]];
            });
            if (it == tally.end()) {
              tally.emplace_back(labels[index[a]], 1);
            } else {
              ++it->second;
            }
          }
          // The most votes; among equal counts the label met first, i.e. the nearest.
          auto winner = tally.begin();
          for (auto it = tally.begin(); it != tally.end(); ++it) {
            if (it->second > winner->second) winner = it;
          }
          vote[i] = winner->first == labels[i] ? 1 : 0;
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
