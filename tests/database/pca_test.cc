#include "database/pca.h"

#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

namespace efase::database {
namespace {

// Frames of `dims` values around a large offset (like marker coordinates in mm), varying along
// a few axes with decreasing spread, plus noise.
std::vector<float> MakeFrames(int64_t count, int dims, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd axes = Eigen::MatrixXd::Random(dims, 4);
  std::vector<float> frames(static_cast<size_t>(count) * dims);
  for (int64_t f = 0; f < count; ++f) {
    Eigen::Vector4d z(10 * normal(rng), 4 * normal(rng), 2 * normal(rng), 0.5 * normal(rng));
    for (int i = 0; i < dims; ++i) {
      frames[f * dims + i] =
          static_cast<float>(100 + 3 * i + axes.row(i).dot(z) + 0.05 * normal(rng));
    }
  }
  return frames;
}

// The covariance of all frames, computed directly in double.
Eigen::MatrixXd DirectCovariance(const std::vector<float>& frames,
                                 int dims,
                                 Eigen::VectorXd* mean) {
  const int64_t n = static_cast<int64_t>(frames.size()) / dims;
  Eigen::MatrixXd x(n, dims);
  for (int64_t f = 0; f < n; ++f) {
    for (int i = 0; i < dims; ++i) x(f, i) = frames[f * dims + i];
  }
  *mean = x.colwise().mean().transpose();
  const Eigen::MatrixXd centred = x.rowwise() - mean->transpose();
  return centred.transpose() * centred / static_cast<double>(n);
}

TEST(Pca, MatchesADirectEigenDecomposition) {
  const int dims = 30;
  const auto frames = MakeFrames(5000, dims, 1);
  PcaSums sums = EmptySums(dims);
  EXPECT_EQ(AccumulateFrames(sums, frames.data(), 5000, +1), 5000);
  auto basis = ComputeBasis(sums, {});
  ASSERT_TRUE(basis.ok()) << basis.message();
  Eigen::VectorXd mean;
  const Eigen::MatrixXd cov = DirectCovariance(frames, dims, &mean);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> direct(cov);
  EXPECT_LT((basis->mean - mean).cwiseAbs().maxCoeff(), 1e-9);
  const Eigen::VectorXd values = direct.eigenvalues().reverse();
  for (int k = 0; k < dims; ++k) EXPECT_NEAR(basis->eigenvalues[k], values[k], 1e-8 * values[0]);
  // Four axes carry nearly all variance; 98.5 % needs three or four of them.
  EXPECT_GE(basis->dims(), 3);
  EXPECT_LE(basis->dims(), 4);
  EXPECT_GE(basis->variance_kept, 0.985);
  const double kept_before = values.head(basis->dims() - 1).sum() / values.sum();
  EXPECT_LT(kept_before, 0.985);
  for (int k = 0; k < basis->dims(); ++k) {
    const Eigen::VectorXd v = direct.eigenvectors().col(dims - 1 - k);
    EXPECT_NEAR(std::abs(basis->components.row(k).dot(v)), 1.0, 1e-9) << k;
  }
}

TEST(Pca, AddingAndRemovingATakeIsExact) {
  const int dims = 24;
  const auto a = MakeFrames(3000, dims, 2);
  const auto b = MakeFrames(700, dims, 3);
  PcaSums only_a = EmptySums(dims);
  AccumulateFrames(only_a, a.data(), 3000, +1);
  PcaSums both = only_a;
  AccumulateFrames(both, b.data(), 700, +1);
  PcaSums removed = both;
  AccumulateFrames(removed, b.data(), 700, -1);
  EXPECT_EQ(removed.count, 3000);
  EXPECT_LT((removed.sum - only_a.sum).cwiseAbs().maxCoeff(),
            1e-9 * only_a.sum.cwiseAbs().maxCoeff());
  EXPECT_LT((removed.scatter - only_a.scatter).cwiseAbs().maxCoeff(),
            1e-9 * only_a.scatter.cwiseAbs().maxCoeff());
  // Adding in another order gives the same model as one pass over all frames.
  std::vector<float> all = b;
  all.insert(all.end(), a.begin(), a.end());
  PcaSums one_pass = EmptySums(dims);
  AccumulateFrames(one_pass, all.data(), 3700, +1);
  const auto from_parts = ComputeBasis(both, {}).value();
  const auto from_all = ComputeBasis(one_pass, {}).value();
  EXPECT_LT((from_parts.mean - from_all.mean).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((from_parts.eigenvalues - from_all.eigenvalues).cwiseAbs().maxCoeff(),
            1e-8 * from_all.eigenvalues[0]);
  EXPECT_LT(ReconstructionChangeMm(from_parts, from_all, one_pass), 1e-6);
}

TEST(Pca, SkipsFramesWithMissingValues) {
  const int dims = 6;
  auto frames = MakeFrames(100, dims, 4);
  frames[10 * dims + 2] = std::nanf("");
  PcaSums sums = EmptySums(dims);
  EXPECT_EQ(AccumulateFrames(sums, frames.data(), 100, +1), 99);
  EXPECT_EQ(sums.count, 99);
  EXPECT_TRUE(sums.scatter.allFinite());
  const auto basis = ComputeBasis(sums, {}).value();
  std::vector<float> coefficients;
  Project(basis, frames.data(), 100, coefficients);
  EXPECT_TRUE(std::isnan(coefficients[10 * basis.dims()]));
  EXPECT_TRUE(std::isfinite(coefficients[11 * basis.dims()]));
}

TEST(Pca, FixedDimensionsAndRoundTrip) {
  const int dims = 12;
  const auto frames = MakeFrames(400, dims, 5);
  PcaSums sums = EmptySums(dims);
  AccumulateFrames(sums, frames.data(), 400, +1);
  PcaOptions all;
  all.fixed_dims = dims;
  const auto basis = ComputeBasis(sums, all).value();
  EXPECT_EQ(basis.dims(), dims);
  EXPECT_NEAR(basis.variance_kept, 1.0, 1e-12);
  std::vector<float> c, back;
  Project(basis, frames.data(), 400, c);
  Reconstruct(basis, c.data(), 400, back);
  for (size_t i = 0; i < frames.size(); ++i) EXPECT_NEAR(back[i], frames[i], 2e-3);
  // With fewer dimensions the reconstruction error is what the dropped variance says.
  PcaOptions two;
  two.fixed_dims = 2;
  const auto small = ComputeBasis(sums, two).value();
  Project(small, frames.data(), 400, c);
  Reconstruct(small, c.data(), 400, back);
  double sq = 0;
  for (size_t i = 0; i < frames.size(); ++i) sq += (back[i] - frames[i]) * (back[i] - frames[i]);
  EXPECT_NEAR(sq / 400,
              small.eigenvalues.tail(dims - 2).sum(),
              0.02 * small.eigenvalues.tail(dims - 2).sum());
}

TEST(Pca, ReconstructionChangeMeasuresABasisSwap) {
  const int dims = 9;
  const auto frames = MakeFrames(2000, dims, 6);
  PcaSums sums = EmptySums(dims);
  AccumulateFrames(sums, frames.data(), 2000, +1);
  PcaOptions three;
  three.fixed_dims = 3;
  PcaOptions two;
  two.fixed_dims = 2;
  const auto b3 = ComputeBasis(sums, three).value();
  const auto b2 = ComputeBasis(sums, two).value();
  EXPECT_NEAR(ReconstructionChangeMm(b3, b3, sums), 0, 1e-9);
  // Dropping the third axis moves every reconstruction by its coefficient along it.
  std::vector<float> c3, r3, c2, r2;
  Project(b3, frames.data(), 2000, c3);
  Reconstruct(b3, c3.data(), 2000, r3);
  Project(b2, frames.data(), 2000, c2);
  Reconstruct(b2, c2.data(), 2000, r2);
  double sq = 0;
  for (size_t i = 0; i < r3.size(); ++i) sq += (r3[i] - r2[i]) * (r3[i] - r2[i]);
  const double direct = std::sqrt(sq / 2000 / (dims / 3.0));
  EXPECT_NEAR(ReconstructionChangeMm(b3, b2, sums), direct, 1e-3 * direct);
}

TEST(Pca, RejectsTooFewFramesAndBadOptions) {
  PcaSums sums = EmptySums(3);
  EXPECT_EQ(ComputeBasis(sums, {}).message(),
            "the PCA needs at least 2 frames without missing samples; the database has 0");
  const float same[6] = {1, 2, 3, 1, 2, 3};
  AccumulateFrames(sums, same, 2, +1);
  EXPECT_EQ(ComputeBasis(sums, {}).message(), "the frames in the database do not vary at all");
  PcaOptions bad;
  bad.variance = 1.5;
  EXPECT_EQ(ComputeBasis(sums, bad).message(), "PCA variance share 1.500000 is not in (0, 1]");
  PcaOptions many;
  many.fixed_dims = 4;
  EXPECT_EQ(ComputeBasis(sums, many).message(),
            "PCA dimensions 4 is more than the frames' 3 values");
}

}  // namespace
}  // namespace efase::database
