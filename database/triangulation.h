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
// Collinear or fewer than three distinct points give no triangles. Rows with a non-finite
// coordinate are left out. The output is deterministic: each triple starts at its lowest index
// (keeping the orientation) and the triples are sorted.
using Triangles = std::vector<std::array<int32_t, 3>>;
Triangles DelaunayTriangles(const Embedding& coordinates);

// Where a picked point fell.
struct Pick {
  int32_t triangle = -1;              // index into the triangles; −1 when there are none
  std::array<int32_t, 3> vertices{};  // the triangle's point indices
  std::array<double, 3> weights{};    // barycentric, each in [0, 1], summing to 1
  bool snapped = false;               // the point was outside every triangle
  double distance = 0;                // how far it was moved (map units; 0 inside)
  double x = 0, y = 0;                // the point the weights describe (moved when snapped)
};

// Finds covering triangles fast (a uniform grid of triangle buckets, about one triangle a
// cell), for many picks on one map. Built once per map; const methods are thread-safe.
class PointLocator {
 public:
  // `coordinates` n × 2 and `triangles` over them; both are copied. The triangles are expected
  // to form a triangulation (edge to edge, not overlapping, as DelaunayTriangles gives), either
  // orientation. Throws InternalError (EFASE_CHECK) for a triangle index outside [0, n) or a
  // triangle vertex with a non-finite coordinate.
  PointLocator(const Embedding& coordinates, Triangles triangles);
  // The triangle covering (x, y) with its barycentric weights; a point on an edge shared by two
  // triangles (within 1e-9 of a barycentric weight) gets one of them. A point outside the
  // triangulation snaps to the nearest point of the nearest triangle (snapped = true,
  // distance > 0), which lies on an edge of the triangulation's boundary: the weights are on
  // that edge's two vertices and 0 on the third. Without triangles, triangle = −1 and the
  // nearest single point gets weight 1 in vertices[0] (snapped = true unless the point is
  // exactly on it; vertices[1] and [2] repeat vertices[0] with weight 0, so interpolating
  // frames stays in range); without points (or with a non-finite x or y), −1, vertices −1 and
  // all weights 0.
  Pick Locate(double x, double y) const;
  const Triangles& triangles() const { return triangles_; }

 private:
  // An edge of exactly one triangle: the triangulation's boundary, where snapping lands.
  struct BoundaryEdge {
    int32_t a = 0, b = 0;  // point indices
    int32_t triangle = 0;
  };
  void BuildGrid();
  void FillCells();
  int Column(double x) const;  // the grid cell of x, clamped into the grid
  int Row(double y) const;
  void FindBoundary();
  bool FindCovering(double x, double y, Pick* pick) const;
  Pick SnapToBoundary(double x, double y) const;
  Pick NearestPoint(double x, double y) const;

  Embedding coordinates_;
  Triangles triangles_;
  // Triangle indices per grid cell (cells row-major): cell i's are
  // cell_triangles_[cell_start_[i] … cell_start_[i + 1]).
  std::vector<int32_t> cell_start_;
  std::vector<int32_t> cell_triangles_;
  std::vector<BoundaryEdge> boundary_;
  double x0_ = 0, y0_ = 0, cell_ = 1;
  int columns_ = 0, rows_ = 0;
};

}  // namespace efase::database
