#include "database/pca.h"

#include <cmath>
#include <string>

#include <Eigen/Eigenvalues>

namespace efase::database {
namespace {

using FrameMap =
    Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

bool Finite(const float* x, int dims) {
  for (int i = 0; i < dims; ++i) {
    if (!std::isfinite(x[i])) return false;
  }
  return true;
}

// Frames are summed in blocks: the scatter update of a block is one matrix product.
constexpr int64_t kBlock = 1024;

}  // namespace

Status PcaOptions::Check() const {
  if (!(variance > 0 && variance <= 1)) {
    return Status::Error("PCA variance share " + std::to_string(variance) + " is not in (0, 1]");
  }
  if (fixed_dims < 0) {
    return Status::Error("PCA dimensions " + std::to_string(fixed_dims) + " is negative");
  }
  return Status::Ok();
}

PcaSums EmptySums(int dims) {
  PcaSums sums;
  sums.reference = Eigen::VectorXd::Zero(dims);
  sums.sum = Eigen::VectorXd::Zero(dims);
  sums.scatter = Eigen::MatrixXd::Zero(dims, dims);
  return sums;
}

int64_t AccumulateFrames(PcaSums& sums, const float* frames, int64_t count, int sign) {
  const int dims = sums.dims();
  Eigen::MatrixXd block(kBlock, dims);
  int64_t used = 0;
  int rows = 0;
  auto flush = [&] {
    if (rows == 0) return;
    const auto b = block.topRows(rows);
    sums.sum.noalias() += sign * b.colwise().sum().transpose();
    sums.scatter.selfadjointView<Eigen::Lower>().rankUpdate(b.transpose(), sign);
    rows = 0;
  };
  for (int64_t f = 0; f < count; ++f) {
    const float* x = frames + f * dims;
    if (!Finite(x, dims)) continue;
    if (sums.count == 0 && used == 0 && sign > 0) {
      for (int i = 0; i < dims; ++i) sums.reference[i] = x[i];
    }
    for (int i = 0; i < dims; ++i) block(rows, i) = x[i] - sums.reference[i];
    ++used;
    if (++rows == kBlock) flush();
  }
  flush();
  sums.scatter.triangularView<Eigen::StrictlyUpper>() = sums.scatter.transpose();
  sums.count += sign * used;
  return used;
}

Result<PcaBasis> ComputeBasis(const PcaSums& sums, const PcaOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  const int dims = sums.dims();
  if (options.fixed_dims > dims) {
    return Status::Error("PCA dimensions " + std::to_string(options.fixed_dims) +
                         " is more than the frames' " + std::to_string(dims) + " values");
  }
  if (sums.count < 2) {
    return Status::Error(
        "the PCA needs at least 2 frames without missing samples; the database has " +
        std::to_string(sums.count));
  }
  const double n = static_cast<double>(sums.count);
  const Eigen::VectorXd centre = sums.sum / n;
  const Eigen::MatrixXd covariance = sums.scatter / n - centre * centre.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(covariance);
  if (solver.info() != Eigen::Success) {
    return Status::Error("the PCA eigen-decomposition did not converge");
  }
  PcaBasis basis;
  basis.mean = sums.reference + centre;
  basis.eigenvalues = solver.eigenvalues().reverse().cwiseMax(0.0);
  const double total = basis.eigenvalues.sum();
  if (!(total > 0)) return Status::Error("the frames in the database do not vary at all");
  int keep = options.fixed_dims;
  if (keep == 0) {
    double kept = 0;
    while (keep < dims && kept < options.variance * total * (1 - 1e-12))
      kept += basis.eigenvalues[keep++];
  }
  basis.components = solver.eigenvectors().rowwise().reverse().leftCols(keep).transpose();
  // A deterministic sign: the largest entry of each axis is positive.
  for (int k = 0; k < keep; ++k) {
    Eigen::Index at = 0;
    basis.components.row(k).cwiseAbs().maxCoeff(&at);
    if (basis.components(k, at) < 0) basis.components.row(k) *= -1;
  }
  basis.variance_kept = basis.eigenvalues.head(keep).sum() / total;
  return basis;
}

double ReconstructionChangeMm(const PcaBasis& current, const PcaBasis& fresh, const PcaSums& sums) {
  // P(x) = m + Q (x − m) with Q = CᵀC, so P_f(x) − P_c(x) = A x + b with A = Q_f − Q_c and
  // b = (I − Q_f) m_f − (I − Q_c) m_c. Over the frames, E|A x + b|² = tr(A S Aᵀ) / n with S the
  // second moment about the reference r, plus cross terms: write x = r + y.
  const int dims = sums.dims();
  if (sums.count <= 0 || current.frame_dims() != dims || fresh.frame_dims() != dims) return 0;
  const Eigen::MatrixXd identity = Eigen::MatrixXd::Identity(dims, dims);
  const Eigen::MatrixXd qc = current.components.transpose() * current.components;
  const Eigen::MatrixXd qf = fresh.components.transpose() * fresh.components;
  const Eigen::MatrixXd a = qf - qc;
  const Eigen::VectorXd b = (identity - qf) * fresh.mean - (identity - qc) * current.mean;
  const double n = static_cast<double>(sums.count);
  const Eigen::VectorXd c = a * sums.reference + b;  // the change at y = 0
  const Eigen::MatrixXd as = a * sums.scatter;
  const double quadratic = (as.cwiseProduct(a)).sum() / n;  // tr(A S Aᵀ) / n
  const double linear = 2 * c.dot(a * sums.sum) / n;
  const double mean_square = std::max(0.0, quadratic + linear + c.squaredNorm());
  return std::sqrt(mean_square / (dims / 3.0));
}

void Project(const PcaBasis& basis, const float* frames, int64_t count, std::vector<float>& out) {
  const int dims = basis.frame_dims();
  const int keep = basis.dims();
  out.resize(static_cast<size_t>(count) * keep);
  const Eigen::MatrixXf components = basis.components.cast<float>();
  const Eigen::RowVectorXf mean = basis.mean.cast<float>().transpose();
  Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> result(
      out.data(), count, keep);
  for (int64_t first = 0; first < count; first += kBlock) {
    const int64_t rows = std::min(kBlock, count - first);
    FrameMap x(frames + first * dims, rows, dims);
    result.middleRows(first, rows).noalias() = (x.rowwise() - mean) * components.transpose();
    for (int64_t r = 0; r < rows; ++r) {
      if (!Finite(frames + (first + r) * dims, dims)) {
        result.row(first + r).setConstant(std::numeric_limits<float>::quiet_NaN());
      }
    }
  }
}

void Reconstruct(const PcaBasis& basis,
                 const float* coefficients,
                 int64_t count,
                 std::vector<float>& out) {
  const int dims = basis.frame_dims();
  const int keep = basis.dims();
  out.resize(static_cast<size_t>(count) * dims);
  Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> c(
      coefficients, count, keep);
  Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> x(
      out.data(), count, dims);
  x.noalias() = c * basis.components.cast<float>();
  x.rowwise() += basis.mean.cast<float>().transpose();
}

}  // namespace efase::database
