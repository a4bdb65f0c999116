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

#if defined(__x86_64__)
#include <immintrin.h>  // the AVX2 product (EFASE_ISOMAP_X86_DISPATCH)
#endif

#include "base/check.h"
#include "database/isomap_internal.h"

namespace efase::database::isomap_internal {
namespace {

using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

constexpr int kDenseLimit = 300;  // up to this size the dense solver
constexpr int kBlock = 4;         // vectors per pass over S (the AVX2 product takes four)
constexpr int kMaxBasis = 44;     // basis columns before a thick restart
constexpr int kKeep = 12;         // Ritz vectors kept at a restart
constexpr int kMaxPasses = 200;
constexpr double kTolerance = 1e-6;
constexpr int kRowsPerTask = 256;

#if EFASE_ISOMAP_X86_DISPATCH
__attribute__((target("avx2,fma"))) inline float HorizontalSum(__m256 v) {
  __m128 x = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  x = _mm_add_ps(x, _mm_movehl_ps(x, x));
  x = _mm_add_ss(x, _mm_shuffle_ps(x, x, 1));
  return _mm_cvtss_f32(x);
}

// y = S x for rows [r0, r0 + rows) of the m × m row-major S and four vectors x (m × 4,
// column-major; y likewise): two rows of S against the four vectors per step, eight fused
// multiply-adds per pair of loads of S. Eigen's product, built for the baseline (SSE2, no
// FMA), is compute-bound here; this one is bound by memory (the solver 1.45× faster on one
// thread at m = 8,000).
__attribute__((target("avx2,fma"))) void ProductAvx2(
    const float* s, int m, int r0, int rows, const float* x, float* y) {
  const int vector_end = m / 8 * 8;
  int r = r0;
  for (; r + 2 <= r0 + rows; r += 2) {
    const float* a = s + static_cast<size_t>(r) * m;
    const float* b = a + m;
    __m256 acc[2][4];
    for (auto& row : acc) {
      for (__m256& v : row) v = _mm256_setzero_ps();
    }
    for (int j = 0; j < vector_end; j += 8) {
      const __m256 sa = _mm256_loadu_ps(a + j);
      const __m256 sb = _mm256_loadu_ps(b + j);
      for (int c = 0; c < 4; ++c) {
        const __m256 xc = _mm256_loadu_ps(x + static_cast<size_t>(c) * m + j);
        acc[0][c] = _mm256_fmadd_ps(sa, xc, acc[0][c]);
        acc[1][c] = _mm256_fmadd_ps(sb, xc, acc[1][c]);
      }
    }
    for (int c = 0; c < 4; ++c) {
      float ya = HorizontalSum(acc[0][c]);
      float yb = HorizontalSum(acc[1][c]);
      for (int j = vector_end; j < m; ++j) {
        ya += a[j] * x[static_cast<size_t>(c) * m + j];
        yb += b[j] * x[static_cast<size_t>(c) * m + j];
      }
      y[static_cast<size_t>(c) * m + r] = ya;
      y[static_cast<size_t>(c) * m + r + 1] = yb;
    }
  }
  for (; r < r0 + rows; ++r) {  // an odd last row
    const float* a = s + static_cast<size_t>(r) * m;
    for (int c = 0; c < 4; ++c) {
      double sum = 0;
      for (int j = 0; j < m; ++j) sum += a[j] * x[static_cast<size_t>(c) * m + j];
      y[static_cast<size_t>(c) * m + r] = static_cast<float>(sum);
    }
  }
}
#endif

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
    Multiply(first, count);
    auto image = bq_.middleCols(first, count);
    image = out_.leftCols(count).cast<double>();
    image.rowwise() -= image.colwise().mean();
    image *= -0.5;
    const Eigen::MatrixXd block = q_.leftCols(cols_).transpose() * image;  // cols × count
    h_.block(0, first, cols_, count) = block;
    h_.block(first, 0, count, first) = block.topRows(first).transpose();
    const Eigen::MatrixXd square = block.bottomRows(count);
    h_.block(first, first, count, count) = 0.5 * (square + square.transpose());
    applied_ = cols_;
  }

  // out_ = S · (basis columns [first, first + count)), count ≤ kBlock, split by rows over threads.
  void Multiply(int first, int count) {
    const bool avx2 = EFASE_ISOMAP_X86_DISPATCH && HasAvx2Fma();
    // The AVX2 product takes exactly four vectors: missing ones are zero.
    in_.setZero(m_, avx2 ? kBlock : count);
    in_.leftCols(count) = q_.middleCols(first, count).cast<float>();
    out_.resize(m_, in_.cols());
    const Eigen::Map<const RowMajorF> s(s_, m_, m_);
    const int64_t tasks = (m_ + kRowsPerTask - 1) / kRowsPerTask;
    ParallelFor(threads_, tasks, [&](int64_t task, int) {
      const int r0 = static_cast<int>(task) * kRowsPerTask;
      const int rows = std::min(kRowsPerTask, m_ - r0);
#if EFASE_ISOMAP_X86_DISPATCH
      if (avx2) {
        ProductAvx2(s_, m_, r0, rows, in_.data(), out_.data());
        return;
      }
#endif
      out_.middleRows(r0, rows).noalias() = s.middleRows(r0, rows) * in_;
    });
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
