#pragma once

// Synthetic point clouds shaped like phoneme clusters, shared by the Isomap tests and its
// benchmark.

#include <cmath>
#include <cstdint>
#include <random>

#include <Eigen/Dense>

#include "database/isomap.h"

namespace efase::testing {

using database::PointMatrix;

// Points shaped like one phoneme cluster's PCA coefficients: a curved sheet of two arc-length
// parameters (u around a bend of radius 30 over 4 rad, v straight over 45) with a thin third
// one (w, 7.5 across) and gentle ripples, mapped into 25-D by a random orthonormal map, plus
// isotropic noise of σ = `noise`.
inline PointMatrix FaceLikeCluster(int n, uint64_t seed, double noise = 0.3) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0, 1);
  std::normal_distribution<double> normal(0, 1);
  const Eigen::MatrixXd random = Eigen::MatrixXd::NullaryExpr(25, 5, [&] { return normal(rng); });
  const Eigen::MatrixXd map = Eigen::HouseholderQR<Eigen::MatrixXd>(random).householderQ() *
                              Eigen::MatrixXd::Identity(25, 5);
  PointMatrix points(n, 25);
  for (int i = 0; i < n; ++i) {
    const double u = 4 * uniform(rng);
    const double v = 1.5 * uniform(rng);
    const double w = 0.25 * uniform(rng);
    Eigen::VectorXd f(5);
    f << (1 + w) * std::cos(u), (1 + w) * std::sin(u), v, 0.2 * std::sin(2 * v) * std::cos(u),
        0.1 * std::sin(3 * u);
    const Eigen::VectorXd x = 30 * (map * f);
    for (int c = 0; c < 25; ++c) points(i, c) = static_cast<float>(x(c) + noise * normal(rng));
  }
  return points;
}

}  // namespace efase::testing
