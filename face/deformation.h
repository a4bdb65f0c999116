#pragma once

// Feature-point deformation of a face mesh (the paper's reference [KGT00]): the displacements
// of feature points (the markers' points on the mesh) from their neutral positions are carried
// to every vertex by radial basis functions, phi(r) = r, with a linear polynomial term, so that
// the feature points move exactly as given and everything between them moves smoothly. The
// system is solved once per model; each frame is then one matrix product (vertices × points).
// Vertices far from every moving feature point fade to no motion (the skull stays rigid).

#include <cstdint>
#include <memory>
#include <vector>

#include "base/status.h"

#include "face/mesh.h"

namespace efase::face {

struct DeformationOptions {
  // Vertices within this distance of a moving feature point move fully; beyond twice it, not at
  // all; in between, smoothly less (mm).
  double falloff_mm = 45;

  Status Check() const;
};

class FeatureDeformer {
 public:
  // `points`: the feature points' neutral positions (P × 3, mm), on or near the mesh's surface;
  // `moving[p]` false for points that stay with the skull (rigid markers). Errors: fewer than 4
  // points, two points closer than 0.001 mm, bad options.
  static Result<FeatureDeformer> Create(const Mesh& neutral,
                                        const std::vector<float>& points,
                                        const std::vector<bool>& moving,
                                        const DeformationOptions& options = {});

  // The mesh's vertices (V × 3, mm) when the feature points are at `positions` (P × 3, mm). A
  // missing point (NaN) counts as not displaced. `out` must hold V × 3 floats.
  void Deform(const float* positions, float* out) const;

  // Each vertex's share of each point's displacement: V × P, row-major (a viewer that deforms
  // the mesh itself needs these and the neutral positions).
  const std::vector<float>& weights() const { return weights_; }
  const std::vector<float>& neutral_points() const { return neutral_points_; }

  int point_count() const { return points_; }
  int vertex_count() const { return vertices_; }

 private:
  int points_ = 0;
  int vertices_ = 0;
  std::vector<float> neutral_points_;    // P × 3
  std::vector<float> neutral_vertices_;  // V × 3
  std::vector<float> weights_;           // V × P, row-major: vertex displacement = W · point's
  mutable std::vector<float> displacement_;  // 3 × P: x, y, z rows (reused per frame)
};

}  // namespace efase::face
