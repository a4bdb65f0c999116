// Classical MDS's two leading eigenpairs of B = −½ J S J for a matrix S of squared distances.
//
// Small matrices: B formed in double and a dense symmetric eigensolver. Large ones: block
// Lanczos with full reorthogonalization and thick restarts, each step one pass of S (float, the
// matrix the shortest paths wrote) times a block of four vectors, split by rows over threads.
// The basis is kept orthogonal to the all-ones vector, so J X = X and B X = −½ J (S X); B is
// never formed. Rayleigh–Ritz picks the two algebraically largest Ritz values (B of non-Euclidean
// geodesics has negative eigenvalues, some of them large: power-type iterations on |λ| would not
// do), and stops when both residuals ‖B u − θ u‖ are below kTolerance of the largest |θ|.

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Dense>

#include "base/check.h"
#include "database/isomap_internal.h"

namespace efase::database::isomap_internal {
namespace {

using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

constexpr int kDenseLimit = 300;  // up to this size the dense solver
constexpr int kBlock = 4;         // vectors per pass over S
constexpr int kMaxBasis = 44;     // basis columns before a thick restart
constexpr int kKeep = 12;         // Ritz vectors kept at a restart
constexpr int kMaxPasses = 200;
constexpr double kTolerance = 1e-6;
constexpr int kRowsPerTask = 256;

TopEigenpairs Dense(const float* s, int m) {
  Eigen::MatrixXd b(m, m);
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < m; ++j) {
      b(i, j) =
          0.5 * (double{s[static_cast<size_t>(i) * m + j]} + s[static_cast<size_t>(j) * m + i]);
    }
  }
  const Eigen::VectorXd mean = b.rowwise().mean();  // b is symmetric: row means = column means
  const double grand = mean.mean();
  b = (-0.5 * ((b.colwise() - mean).rowwise() - mean.transpose()).array() - 0.5 * grand).matrix();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(b);
  EFASE_CHECK(solver.info() == Eigen::Success) << "dense MDS eigensolver failed";
  TopEigenpairs top;
  top.vectors.resize(m, 2);
  for (int c = 0; c < 2; ++c) {
    top.values[c] = solver.eigenvalues()(m - 1 - c);
    top.vectors.col(c) = solver.eigenvectors().col(m - 1 - c);
    top.vectors.col(c).array() -= top.vectors.col(c).mean();
  }
  return top;
}

class Lanczos {
 public:
  Lanczos(const float* s, int m, int threads, uint64_t seed, MdsScratch* scratch)
      : s_(s),
        m_(m),
        threads_(threads),
        rng_(seed),
        q_(scratch->basis),
        bq_(scratch->image),
        in_(scratch->block_in),
        out_(scratch->block_out) {
    q_.resize(m, kMaxBasis);
    bq_.resize(m, kMaxBasis);
    h_ = Eigen::MatrixXd::Zero(kMaxBasis, kMaxBasis);
  }

  TopEigenpairs Solve() {
    Eigen::MatrixXd start(m_, kBlock);
    for (int c = 0; c < kBlock; ++c) start.col(c) = RandomVector();
    Append(start);
    TopEigenpairs top;
    top.vectors.resize(m_, 2);
    for (int pass = 1;; ++pass) {
      ApplyToNew();
      top.products = pass;
      const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ritz(h_.topLeftCorner(cols_, cols_));
      EFASE_CHECK(ritz.info() == Eigen::Success) << "Rayleigh-Ritz eigensolver failed";
      const int wanted = std::min(kBlock, cols_);
      // The `wanted` largest Ritz pairs, largest first.
      const Eigen::MatrixXd y = ritz.eigenvectors().rightCols(wanted).rowwise().reverse();
      const Eigen::VectorXd theta = ritz.eigenvalues().tail(wanted).reverse();
      const Eigen::MatrixXd u = q_.leftCols(cols_) * y;
      const Eigen::MatrixXd residual = bq_.leftCols(cols_) * y - u * theta.asDiagonal();
      const double scale = std::max(ritz.eigenvalues().cwiseAbs().maxCoeff(), 1e-300);
      const bool done = residual.col(0).norm() <= kTolerance * scale &&
                        (wanted < 2 || residual.col(1).norm() <= kTolerance * scale);
      if (done || pass == kMaxPasses || cols_ >= m_ - 1) {
        for (int c = 0; c < 2; ++c) {
          top.values[c] = c < wanted ? theta(c) : 0;
          if (c < wanted) {
            top.vectors.col(c) = u.col(c);
          } else {
            top.vectors.col(c).setZero();
          }
        }
        return top;
      }
      if (cols_ + kBlock > kMaxBasis) Restart(ritz);
      Append(residual);
    }
  }

 private:
  Eigen::VectorXd RandomVector() {
    std::normal_distribution<double> normal;
    Eigen::VectorXd v(m_);
    for (int i = 0; i < m_; ++i) v(i) = normal(rng_);
    return v;
  }

  // Orthonormalizes the columns of `w` against the basis and the all-ones vector (classical
  // Gram–Schmidt twice) and appends those that keep a part of their own; a column that
  // vanishes is replaced by a random vector, so the basis always grows.
  void Append(const Eigen::MatrixXd& w) {
    for (int c = 0; c < w.cols() && cols_ < std::min(kMaxBasis, m_ - 1); ++c) {
      Eigen::VectorXd v = w.col(c);
      for (int attempt = 0; attempt < 3; ++attempt) {
        const double before = v.norm();
        for (int twice = 0; twice < 2; ++twice) {
          v.array() -= v.mean();
          if (cols_ > 0) v -= q_.leftCols(cols_) * (q_.leftCols(cols_).transpose() * v);
        }
        const double after = v.norm();
        if (before > 0 && after > 1e-10 * before) {
          q_.col(cols_++) = v / after;
          break;
        }
        v = RandomVector();
      }
    }
  }

  // B times the basis columns not yet multiplied, and the new entries of H = Qᵀ B Q.
  void ApplyToNew() {
    const int first = applied_;
    const int count = cols_ - applied_;
    if (count == 0) return;
    in_ = q_.middleCols(first, count).cast<float>();
    out_.resize(m_, count);
    const Eigen::Map<const RowMajorF> s(s_, m_, m_);
    const int64_t tasks = (m_ + kRowsPerTask - 1) / kRowsPerTask;
    ParallelFor(threads_, tasks, [&](int64_t task, int) {
      const int r0 = static_cast<int>(task) * kRowsPerTask;
      const int rows = std::min(kRowsPerTask, m_ - r0);
      out_.middleRows(r0, rows).noalias() = s.middleRows(r0, rows) * in_;
    });
    auto image = bq_.middleCols(first, count);
    image = out_.cast<double>();
    image.rowwise() -= image.colwise().mean();
    image *= -0.5;
    const Eigen::MatrixXd block = q_.leftCols(cols_).transpose() * image;  // cols × count
    h_.block(0, first, cols_, count) = block;
    h_.block(first, 0, count, first) = block.topRows(first).transpose();
    const Eigen::MatrixXd square = block.bottomRows(count);
    h_.block(first, first, count, count) = 0.5 * (square + square.transpose());
    applied_ = cols_;
  }

  // Keeps the kKeep largest Ritz pairs as the new basis (their images follow from B Q).
  void Restart(const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>& ritz) {
    const int keep = std::min(kKeep, cols_);
    const Eigen::MatrixXd y = ritz.eigenvectors().rightCols(keep);
    const Eigen::MatrixXd q = q_.leftCols(cols_) * y;
    const Eigen::MatrixXd bq = bq_.leftCols(cols_) * y;
    q_.leftCols(keep) = q;
    bq_.leftCols(keep) = bq;
    h_.setZero();
    h_.topLeftCorner(keep, keep) = ritz.eigenvalues().tail(keep).asDiagonal();
    cols_ = applied_ = keep;
  }

  const float* s_;
  const int m_;
  const int threads_;
  std::mt19937_64 rng_;
  Eigen::MatrixXd& q_;   // m × kMaxBasis, orthonormal columns [0, cols_), each ⟂ 1
  Eigen::MatrixXd& bq_;  // B times the columns [0, applied_)
  Eigen::MatrixXf& in_;
  Eigen::MatrixXf& out_;
  Eigen::MatrixXd h_;
  int cols_ = 0;
  int applied_ = 0;
};

}  // namespace

TopEigenpairs CentredTopEigenpairs(
    const float* s, int m, int threads, uint64_t seed, MdsScratch* scratch) {
  EFASE_CHECK(m >= 3) << "MDS of " << m << " points";
  if (m <= kDenseLimit) return Dense(s, m);
  return Lanczos(s, m, threads, seed, scratch).Solve();
}

}  // namespace efase::database::isomap_internal
