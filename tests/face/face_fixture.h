#pragma once

// A test face: a grid over the front of an ellipsoid, with feature points at some of its vertices.

#include <cmath>
#include <vector>

#include "face/mesh.h"

namespace efase::face {

// A (cols + 1) × (rows + 1) vertex grid from x, y in [-80, 80] × [-100, 100] mm, z on an
// ellipsoid's front with a nose and lips (the simulator's face shape); two triangles a cell.
inline Mesh GridFace(int cols, int rows) {
  Mesh m;
  for (int r = 0; r <= rows; ++r) {
    for (int c = 0; c <= cols; ++c) {
      const double x = -80 + 160.0 * c / cols, y = -100 + 200.0 * r / rows;
      const double e = 1 - (x / 90) * (x / 90) - (y / 120) * (y / 120);
      double z = 95 * std::sqrt(std::max(e, 0.05));
      z += 24 * std::exp(-(x / 11) * (x / 11) - ((y - 2) / 22) * ((y - 2) / 22));
      z += 7 * std::exp(-(x / 26) * (x / 26) - ((y + 45) / 9) * ((y + 45) / 9));
      m.vertices.insert(m.vertices.end(),
                        {static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)});
    }
  }
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const int a = r * (cols + 1) + c, b = a + 1, d = a + cols + 1, e = d + 1;
      m.triangles.insert(m.triangles.end(), {a, b, e, a, e, d});
    }
  }
  return m;
}

// Every `step`-th vertex of the mesh as a feature point (P × 3).
inline std::vector<float> PointsAtVertices(const Mesh& m, int step, std::vector<int>* indices) {
  std::vector<float> p;
  for (int v = 0; v < m.vertex_count(); v += step) {
    p.insert(p.end(), {m.vertices[3 * v], m.vertices[3 * v + 1], m.vertices[3 * v + 2]});
    if (indices) indices->push_back(v);
  }
  return p;
}

}  // namespace efase::face
