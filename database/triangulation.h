#pragma once

// The 2-D Delaunay triangulation of a phoneme-Isomap (CGAL, private to triangulation.cc), and
// picking: a point on the map gives the triangle that covers it and barycentric weights of its
// three vertices, so three embedded frames interpolate a new one.

#include <array>
#include <cstdint>
#include <vector>

#include "database/isomap.h"

namespace efase::database {

// Triangles as triples of row indices into the triangulated points, counter-clockwise. Points
// that coincide exactly are one vertex: only the first of them (lowest index) is used.
// Collinear or fewer than three distinct points give no triangles.
using Triangles = std::vector<std::array<int32_t, 3>>;
Triangles DelaunayTriangles(const Embedding& coordinates);

// Where a picked point fell.
struct Pick {
  int32_t triangle = -1;                 // index into the triangles; −1 when there are none
  std::array<int32_t, 3> vertices{};     // the triangle's point indices
  std::array<double, 3> weights{};       // barycentric, each in [0, 1], summing to 1
  bool snapped = false;                  // the point was outside every triangle
  double distance = 0;                   // how far it was moved (map units; 0 inside)
  double x = 0, y = 0;                   // the point the weights describe (moved when snapped)
};

// Finds covering triangles fast (a uniform grid of triangle buckets), for many picks on one
// map. Built once per map; const methods are thread-safe.
class PointLocator {
 public:
  // `coordinates` n × 2 and `triangles` over them; both are copied.
  PointLocator(const Embedding& coordinates, Triangles triangles);
  // The triangle covering (x, y) with its barycentric weights. A point outside the
  // triangulation snaps to the nearest point of the nearest triangle (snapped = true,
  // distance > 0). Without triangles, triangle = −1 and the nearest single point gets weight 1
  // in vertices[0] (snapped = true unless the point is exactly on it); without points, −1 and
  // all weights 0.
  Pick Locate(double x, double y) const;
  const Triangles& triangles() const { return triangles_; }

 private:
  struct Grid;
  Embedding coordinates_;
  Triangles triangles_;
  std::vector<std::vector<int32_t>> cells_;  // triangle indices per grid cell
  double x0_ = 0, y0_ = 0, cell_ = 1;
  int columns_ = 0, rows_ = 0;
};

}  // namespace efase::database
