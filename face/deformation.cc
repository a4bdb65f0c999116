#include "face/deformation.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace efase::face {
namespace {

// 1 up to `a`, 0 from `b` on, a smooth step between.
double Fade(double d, double a, double b) {
  if (d <= a) return 1;
  if (d >= b) return 0;
  const double t = (d - a) / (b - a);
  return 1 - t * t * (3 - 2 * t);
}

}  // namespace

Status DeformationOptions::Check() const {
  if (!(falloff_mm > 0 && falloff_mm < 1e5)) {
    return Status::Error("the deformation's falloff must be in (0, 100000) mm");
  }
  return Status::Ok();
}

Result<FeatureDeformer> FeatureDeformer::Create(const Mesh& neutral,
                                                const std::vector<float>& points,
                                                const std::vector<bool>& moving,
                                                const DeformationOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  const int n = static_cast<int>(points.size() / 3);
  if (points.size() % 3 != 0 || static_cast<int>(moving.size()) != n) {
    return Status::Error("feature points: " + std::to_string(points.size()) + " coordinates and " +
                         std::to_string(moving.size()) + " moving flags do not agree");
  }
  if (n < 4) {
    return Status::Error("feature-point deformation needs at least 4 points, not " +
                         std::to_string(n));
  }
  for (float v : points) {
    if (!std::isfinite(v)) return Status::Error("a feature point's neutral position is not finite");
  }
  const auto point = [&](int i) {
    return Eigen::Vector3d(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
  };
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if ((point(i) - point(j)).norm() < 1e-3) {
        return Status::Error("feature points " + std::to_string(i) + " and " + std::to_string(j) +
                             " are at the same place: two markers cannot share a point");
      }
    }
  }
  // [Phi P; P^T 0] [w; a] = [d; 0]: phi(r) = r, P the rows (1, x, y, z).
  const int m = n + 4;
  Eigen::MatrixXd system = Eigen::MatrixXd::Zero(m, m);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) system(i, j) = (point(i) - point(j)).norm();
    const Eigen::Vector3d p = point(i);
    const double poly[4] = {1, p.x(), p.y(), p.z()};
    for (int k = 0; k < 4; ++k) system(i, n + k) = system(n + k, i) = poly[k];
  }
  // Points on one plane leave the polynomial part singular: the least-squares inverse still
  // interpolates them.
  const Eigen::MatrixXd inverse = system.completeOrthogonalDecomposition().pseudoInverse();
  const Eigen::MatrixXd to_weights = inverse.leftCols(n);  // m × n

  FeatureDeformer d;
  d.points_ = n;
  d.vertices_ = neutral.vertex_count();
  d.neutral_points_ = points;
  d.neutral_vertices_ = neutral.vertices;
  d.weights_.resize(static_cast<size_t>(d.vertices_) * n);
  d.displacement_.resize(3 * static_cast<size_t>(n));
  Eigen::RowVectorXd basis(m);
  for (int v = 0; v < d.vertices_; ++v) {
    const Eigen::Vector3d x(
        neutral.vertices[3 * v], neutral.vertices[3 * v + 1], neutral.vertices[3 * v + 2]);
    double nearest = 1e300;
    for (int i = 0; i < n; ++i) {
      const double r = (x - point(i)).norm();
      basis(i) = r;
      if (moving[i]) nearest = std::min(nearest, r);
    }
    basis(n) = 1;
    basis(n + 1) = x.x();
    basis(n + 2) = x.y();
    basis(n + 3) = x.z();
    const double fade = Fade(nearest, options.falloff_mm, 2 * options.falloff_mm);
    const Eigen::RowVectorXd row = fade * (basis * to_weights);
    for (int i = 0; i < n; ++i)
      d.weights_[static_cast<size_t>(v) * n + i] = static_cast<float>(row(i));
  }
  return d;
}

void FeatureDeformer::Deform(const float* positions, float* out) const {
  const int n = points_;
  float* dx = displacement_.data();
  float* dy = dx + n;
  float* dz = dy + n;
  for (int i = 0; i < n; ++i) {
    const float* p = positions + 3 * i;
    const bool missing = !std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]);
    dx[i] = missing ? 0.0f : p[0] - neutral_points_[3 * i];
    dy[i] = missing ? 0.0f : p[1] - neutral_points_[3 * i + 1];
    dz[i] = missing ? 0.0f : p[2] - neutral_points_[3 * i + 2];
  }
  // One dot product per vertex and axis over the points: contiguous, so it vectorizes.
  for (int v = 0; v < vertices_; ++v) {
    const float* w = weights_.data() + static_cast<size_t>(v) * n;
    float sx = 0, sy = 0, sz = 0;
    for (int i = 0; i < n; ++i) {
      sx += w[i] * dx[i];
      sy += w[i] * dy[i];
      sz += w[i] * dz[i];
    }
    out[3 * v] = neutral_vertices_[3 * v] + sx;
    out[3 * v + 1] = neutral_vertices_[3 * v + 1] + sy;
    out[3 * v + 2] = neutral_vertices_[3 * v + 2] + sz;
  }
}

}  // namespace efase::face
