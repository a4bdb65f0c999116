#include "database/triangulation.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

// The point locator (PointLocator) is in point_locator.cc; CGAL stays in this file.

namespace efase::database {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using VertexBase = CGAL::Triangulation_vertex_base_with_info_2<int32_t, Kernel>;
using DataStructure =
    CGAL::Triangulation_data_structure_2<VertexBase, CGAL::Triangulation_face_base_2<Kernel>>;
using Delaunay = CGAL::Delaunay_triangulation_2<Kernel, DataStructure>;

// The finite rows, one per distinct position: the lowest index of each group of exact
// duplicates. CGAL would keep whichever duplicate it inserted first, and its spatial sort
// reorders the input, so duplicates are removed here.
std::vector<std::pair<Kernel::Point_2, int32_t>> DistinctPoints(const Embedding& coordinates) {
  std::vector<int32_t> order;
  order.reserve(coordinates.rows());
  for (Eigen::Index i = 0; i < coordinates.rows(); ++i) {
    if (std::isfinite(coordinates(i, 0)) && std::isfinite(coordinates(i, 1))) {
      order.push_back(static_cast<int32_t>(i));
    }
  }
  const auto position = [&](int32_t i) { return std::pair(coordinates(i, 0), coordinates(i, 1)); };
  std::sort(order.begin(), order.end(), [&](int32_t a, int32_t b) {
    return std::pair(position(a), a) < std::pair(position(b), b);
  });
  std::vector<std::pair<Kernel::Point_2, int32_t>> points;
  points.reserve(order.size());
  for (size_t k = 0; k < order.size(); ++k) {
    if (k > 0 && position(order[k]) == position(order[k - 1])) continue;
    points.emplace_back(Kernel::Point_2(coordinates(order[k], 0), coordinates(order[k], 1)),
                        order[k]);
  }
  return points;
}

}  // namespace

Triangles DelaunayTriangles(const Embedding& coordinates) {
  const auto points = DistinctPoints(coordinates);
  if (points.size() < 3) return {};
  Delaunay delaunay;
  delaunay.insert(points.begin(), points.end());  // spatially sorted insertion
  if (delaunay.dimension() < 2) return {};        // all collinear
  Triangles triangles;
  triangles.reserve(delaunay.number_of_faces());
  for (auto face = delaunay.finite_faces_begin(); face != delaunay.finite_faces_end(); ++face) {
    // CGAL's faces are counter-clockwise; a rotation keeps that.
    std::array<int32_t, 3> t = {
        face->vertex(0)->info(), face->vertex(1)->info(), face->vertex(2)->info()};
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
    triangles.push_back(t);
  }
  std::sort(triangles.begin(), triangles.end());
  return triangles;
}

}  // namespace efase::database
