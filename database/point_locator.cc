// PointLocator (declared in triangulation.h): a uniform grid of triangle buckets for the
// covering triangle, and the triangulation's boundary edges for snapping points outside it.

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <tuple>
#include <utility>

#include "base/check.h"
#include "database/triangulation.h"

namespace efase::database {
namespace {

// Barycentric weights may be this far below 0 (a share of the triangle) and still count as
// inside: a point on an edge shared by two triangles must be found in one of them.
constexpr double kTolerance = 1e-9;

double Cross(double ax, double ay, double bx, double by) { return ax * by - ay * bx; }

// The barycentric weights of (x, y) in triangle t, or false for a triangle of zero area.
bool Barycentric(const Embedding& p,
                 const std::array<int32_t, 3>& t,
                 double x,
                 double y,
                 std::array<double, 3>* w) {
  const double ax = p(t[0], 0) - x, ay = p(t[0], 1) - y;
  const double bx = p(t[1], 0) - x, by = p(t[1], 1) - y;
  const double cx = p(t[2], 0) - x, cy = p(t[2], 1) - y;
  // Twice the signed areas of the sub-triangles opposite each vertex; their sum is the whole.
  const double wa = Cross(bx, by, cx, cy);
  const double wb = Cross(cx, cy, ax, ay);
  const double wc = Cross(ax, ay, bx, by);
  const double area = wa + wb + wc;
  if (area == 0 || !std::isfinite(area)) return false;
  *w = {wa / area, wb / area, wc / area};
  return true;
}

// The weights of an accepted point clamped into [0, 1] and summing to 1.
std::array<double, 3> Clamped(std::array<double, 3> w) {
  for (double& v : w) v = std::clamp(v, 0.0, 1.0);
  const double sum = w[0] + w[1] + w[2];
  for (double& v : w) v /= sum;
  return w;
}

Pick EmptyPick(double x, double y) {
  Pick pick;
  pick.vertices = {-1, -1, -1};
  pick.x = x;
  pick.y = y;
  return pick;
}

}  // namespace

PointLocator::PointLocator(const Embedding& coordinates, Triangles triangles)
    : coordinates_(coordinates), triangles_(std::move(triangles)) {
  const auto n = static_cast<int32_t>(coordinates_.rows());
  for (size_t k = 0; k < triangles_.size(); ++k) {
    for (const int32_t v : triangles_[k]) {
      EFASE_CHECK(v >= 0 && v < n) << "triangle " << k << " has vertex " << v << " of " << n;
      EFASE_CHECK(std::isfinite(coordinates_(v, 0)) && std::isfinite(coordinates_(v, 1)))
          << "triangle " << k << " has vertex " << v << " at a non-finite position";
    }
  }
  BuildGrid();
  FindBoundary();
}

// The grid covers the triangles' bounding box with about one cell per triangle; each cell lists
// the triangles whose bounding boxes overlap it.
void PointLocator::BuildGrid() {
  if (triangles_.empty()) return;
  double lo_x = std::numeric_limits<double>::infinity(), lo_y = lo_x;
  double hi_x = -lo_x, hi_y = -lo_x;
  for (const auto& t : triangles_) {
    for (const int32_t v : t) {
      lo_x = std::min(lo_x, coordinates_(v, 0));
      hi_x = std::max(hi_x, coordinates_(v, 0));
      lo_y = std::min(lo_y, coordinates_(v, 1));
      hi_y = std::max(hi_y, coordinates_(v, 1));
    }
  }
  const double count = static_cast<double>(triangles_.size());
  const double w = hi_x - lo_x, h = hi_y - lo_y;
  // A thin box would otherwise get a very long row of cells.
  cell_ = std::max(std::sqrt(w * h / count), std::max(w, h) / (4 * count + 16));
  if (!(cell_ > 0) || !std::isfinite(cell_)) cell_ = 1;
  x0_ = lo_x;
  y0_ = lo_y;
  columns_ = static_cast<int>(std::floor(w / cell_)) + 1;
  rows_ = static_cast<int>(std::floor(h / cell_)) + 1;
  FillCells();
}

// One formula for bucketing (monotone in x), so a point inside a triangle's box always lands in
// one of the triangle's cells.
int PointLocator::Column(double x) const {
  return std::clamp(static_cast<int>(std::floor((x - x0_) / cell_)), 0, columns_ - 1);
}

int PointLocator::Row(double y) const {
  return std::clamp(static_cast<int>(std::floor((y - y0_) / cell_)), 0, rows_ - 1);
}

void PointLocator::FillCells() {
  // Two passes, counting then filling: one array for all cells.
  cell_start_.assign(static_cast<size_t>(columns_) * rows_ + 1, 0);
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t k = 0; k < triangles_.size(); ++k) {
      const auto& t = triangles_[k];
      const auto [min_x, max_x] =
          std::minmax({coordinates_(t[0], 0), coordinates_(t[1], 0), coordinates_(t[2], 0)});
      const auto [min_y, max_y] =
          std::minmax({coordinates_(t[0], 1), coordinates_(t[1], 1), coordinates_(t[2], 1)});
      for (int r = Row(min_y); r <= Row(max_y); ++r) {
        for (int c = Column(min_x); c <= Column(max_x); ++c) {
          const size_t cell = static_cast<size_t>(r) * columns_ + c;
          if (pass == 0) {
            ++cell_start_[cell + 1];
          } else {
            cell_triangles_[cell_start_[cell]++] = static_cast<int32_t>(k);
          }
        }
      }
    }
    if (pass == 0) {
      std::partial_sum(cell_start_.begin(), cell_start_.end(), cell_start_.begin());
      cell_triangles_.resize(cell_start_.back());
    }
  }
  // Filling moved each cell's start to the next cell's: shift them back.
  std::rotate(cell_start_.rbegin(), cell_start_.rbegin() + 1, cell_start_.rend());
  cell_start_[0] = 0;
}

// Edges used by exactly one triangle. In a triangulation the union of the triangles is bounded
// by them, so the nearest covered point to an outside point lies on one of them: snapping looks
// at the boundary (the convex hull for a Delaunay triangulation, O(√n) edges) and not at every
// triangle.
void PointLocator::FindBoundary() {
  struct Edge {
    int32_t lo, hi, a, b, triangle;
  };
  std::vector<Edge> edges;
  edges.reserve(triangles_.size() * 3);
  for (size_t k = 0; k < triangles_.size(); ++k) {
    for (int i = 0; i < 3; ++i) {
      const int32_t a = triangles_[k][i], b = triangles_[k][(i + 1) % 3];
      edges.push_back({std::min(a, b), std::max(a, b), a, b, static_cast<int32_t>(k)});
    }
  }
  std::sort(edges.begin(), edges.end(), [](const Edge& e, const Edge& f) {
    return std::tie(e.lo, e.hi, e.triangle) < std::tie(f.lo, f.hi, f.triangle);
  });
  for (size_t i = 0; i < edges.size();) {
    size_t j = i + 1;
    while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
    if (j == i + 1) boundary_.push_back({edges[i].a, edges[i].b, edges[i].triangle});
    i = j;
  }
}

// Among the triangles of (x, y)'s cell that contain it, the one where it is deepest inside (a
// point on a shared edge or vertex is in several).
bool PointLocator::FindCovering(double x, double y, Pick* pick) const {
  if (cell_triangles_.empty()) return false;
  // Outside the grid (beyond rounding) no triangle covers the point.
  if (x < x0_ || y < y0_ || x > x0_ + columns_ * cell_ || y > y0_ + rows_ * cell_) return false;
  const size_t cell = static_cast<size_t>(Row(y)) * columns_ + Column(x);
  double best = -kTolerance;
  bool found = false;
  for (int32_t i = cell_start_[cell]; i < cell_start_[cell + 1]; ++i) {
    const int32_t k = cell_triangles_[i];
    std::array<double, 3> w;
    if (!Barycentric(coordinates_, triangles_[k], x, y, &w)) continue;
    const double depth = std::min({w[0], w[1], w[2]});
    if (depth < best) continue;
    if (found && depth == best) continue;  // the first of equals, for a deterministic answer
    best = depth;
    found = true;
    pick->triangle = k;
    pick->vertices = triangles_[k];
    pick->weights = w;
  }
  if (found) pick->weights = Clamped(pick->weights);
  return found;
}

Pick PointLocator::SnapToBoundary(double x, double y) const {
  Pick pick = EmptyPick(x, y);
  double best = std::numeric_limits<double>::infinity();
  for (const BoundaryEdge& e : boundary_) {
    const double ax = coordinates_(e.a, 0), ay = coordinates_(e.a, 1);
    const double dx = coordinates_(e.b, 0) - ax, dy = coordinates_(e.b, 1) - ay;
    const double length2 = dx * dx + dy * dy;
    const double t =
        length2 > 0 ? std::clamp(((x - ax) * dx + (y - ay) * dy) / length2, 0.0, 1.0) : 0.0;
    const double sx = ax + t * dx, sy = ay + t * dy;
    const double d2 = (x - sx) * (x - sx) + (y - sy) * (y - sy);
    if (!(d2 < best)) continue;
    best = d2;
    pick.triangle = e.triangle;
    pick.vertices = triangles_[e.triangle];
    for (int i = 0; i < 3; ++i) {
      pick.weights[i] = pick.vertices[i] == e.a ? 1 - t : pick.vertices[i] == e.b ? t : 0.0;
    }
    pick.x = sx;
    pick.y = sy;
  }
  pick.snapped = true;
  pick.distance = std::sqrt(best);
  return pick;
}

Pick PointLocator::NearestPoint(double x, double y) const {
  Pick pick = EmptyPick(x, y);
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < coordinates_.rows(); ++i) {
    const double dx = coordinates_(i, 0) - x, dy = coordinates_(i, 1) - y;
    const double d2 = dx * dx + dy * dy;
    if (!(d2 < best)) continue;  // also skips non-finite rows
    best = d2;
    const auto v = static_cast<int32_t>(i);
    pick.vertices = {v, v, v};
  }
  if (pick.vertices[0] < 0) return pick;
  pick.weights = {1, 0, 0};
  pick.x = coordinates_(pick.vertices[0], 0);
  pick.y = coordinates_(pick.vertices[0], 1);
  pick.distance = std::sqrt(best);
  pick.snapped = pick.distance > 0;
  return pick;
}

Pick PointLocator::Locate(double x, double y) const {
  if (!std::isfinite(x) || !std::isfinite(y) || coordinates_.rows() == 0) return EmptyPick(x, y);
  if (triangles_.empty()) return NearestPoint(x, y);
  Pick pick = EmptyPick(x, y);
  if (FindCovering(x, y, &pick)) return pick;
  return SnapToBoundary(x, y);
}

}  // namespace efase::database
