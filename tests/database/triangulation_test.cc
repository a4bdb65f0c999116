#include "database/triangulation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <vector>

#include <gtest/gtest.h>

namespace efase::database {
namespace {

Embedding RandomPoints(int n, uint64_t seed, double lo = 0, double hi = 1) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(lo, hi);
  Embedding points(n, 2);
  for (int i = 0; i < n; ++i) points.row(i) << u(rng), u(rng);
  return points;
}

Embedding GridPoints(int rows, int columns) {
  Embedding points(rows * columns, 2);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < columns; ++c) points.row(r * columns + c) << c, r;
  }
  return points;
}

// Twice the signed area of (a, b, c): positive when counter-clockwise.
double Orientation(const Embedding& p, int32_t a, int32_t b, int32_t c) {
  return (p(b, 0) - p(a, 0)) * (p(c, 1) - p(a, 1)) - (p(b, 1) - p(a, 1)) * (p(c, 0) - p(a, 0));
}

// The convex hull, counter-clockwise, without collinear points (Andrew's monotone chain):
// computed here independently of CGAL.
std::vector<Eigen::RowVector2d> ConvexHull(const Embedding& p) {
  std::vector<Eigen::RowVector2d> s;
  for (Eigen::Index i = 0; i < p.rows(); ++i) s.push_back(p.row(i));
  std::sort(s.begin(), s.end(), [](const auto& a, const auto& b) {
    return a(0) < b(0) || (a(0) == b(0) && a(1) < b(1));
  });
  const auto cross = [](const auto& o, const auto& a, const auto& b) {
    return (a(0) - o(0)) * (b(1) - o(1)) - (a(1) - o(1)) * (b(0) - o(0));
  };
  std::vector<Eigen::RowVector2d> hull(2 * s.size());
  size_t k = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], s[i]) <= 0) --k;
    hull[k++] = s[i];
  }
  for (size_t i = s.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(hull[k - 2], hull[k - 1], s[i - 1]) <= 0) --k;
    hull[k++] = s[i - 1];
  }
  hull.resize(k - 1);
  return hull;
}

bool InsideHull(const std::vector<Eigen::RowVector2d>& hull, double x, double y) {
  for (size_t i = 0; i < hull.size(); ++i) {
    const auto& a = hull[i];
    const auto& b = hull[(i + 1) % hull.size()];
    if ((b(0) - a(0)) * (y - a(1)) - (b(1) - a(1)) * (x - a(0)) < 0) return false;
  }
  return true;
}

double DistanceToHull(const std::vector<Eigen::RowVector2d>& hull, double x, double y) {
  double best = std::numeric_limits<double>::infinity();
  const Eigen::RowVector2d q(x, y);
  for (size_t i = 0; i < hull.size(); ++i) {
    const Eigen::RowVector2d a = hull[i], d = hull[(i + 1) % hull.size()] - a;
    const double t = std::clamp((q - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (q - (a + t * d)).norm());
  }
  return best;
}

// Checks the weights of a pick: in [0, 1], summing to 1, reproducing (pick.x, pick.y).
void ExpectValidWeights(const Embedding& p, const Pick& pick) {
  double sum = 0, x = 0, y = 0;
  for (int i = 0; i < 3; ++i) {
    EXPECT_GE(pick.weights[i], 0);
    EXPECT_LE(pick.weights[i], 1);
    sum += pick.weights[i];
    x += pick.weights[i] * p(pick.vertices[i], 0);
    y += pick.weights[i] * p(pick.vertices[i], 1);
  }
  EXPECT_NEAR(sum, 1, 1e-12);
  EXPECT_NEAR(x, pick.x, 1e-9);
  EXPECT_NEAR(y, pick.y, 1e-9);
}

TEST(DelaunayTriangles, Nominal) {
  const int rows = 5, columns = 7;
  const Embedding points = GridPoints(rows, columns);
  const Triangles triangles = DelaunayTriangles(points);
  ASSERT_EQ(triangles.size(), 2u * (rows - 1) * (columns - 1));
  std::set<int32_t> used;
  double area = 0;
  for (const auto& t : triangles) {
    const double twice = Orientation(points, t[0], t[1], t[2]);
    EXPECT_GT(twice, 0) << "not counter-clockwise";
    area += twice / 2;
    used.insert(t.begin(), t.end());
  }
  EXPECT_EQ(used.size(), static_cast<size_t>(rows * columns));
  EXPECT_DOUBLE_EQ(area, (rows - 1) * (columns - 1));  // the grid is covered exactly
}

TEST(DelaunayTriangles, OutputIsDeterministicAndOrdered) {
  const Embedding points = RandomPoints(300, 7);
  const Triangles triangles = DelaunayTriangles(points);
  EXPECT_EQ(triangles, DelaunayTriangles(points));
  EXPECT_TRUE(std::is_sorted(triangles.begin(), triangles.end()));
  for (const auto& t : triangles) EXPECT_TRUE(t[0] < t[1] && t[0] < t[2]);
}

TEST(DelaunayTriangles, EmptyCircumcircles) {
  const Embedding p = RandomPoints(400, 11);
  const Triangles triangles = DelaunayTriangles(p);
  // Euler: a triangulation of n points with h on the hull has 2n − 2 − h triangles.
  const auto hull = ConvexHull(p);
  EXPECT_EQ(triangles.size(), 2 * 400 - 2 - hull.size());
  for (const auto& t : triangles) {
    for (Eigen::Index q = 0; q < p.rows(); ++q) {
      if (q == t[0] || q == t[1] || q == t[2]) continue;
      // The in-circle determinant: positive when q is inside the CCW triangle's circumcircle.
      double m[3][3];
      for (int i = 0; i < 3; ++i) {
        const double dx = p(t[i], 0) - p(q, 0), dy = p(t[i], 1) - p(q, 1);
        m[i][0] = dx, m[i][1] = dy, m[i][2] = dx * dx + dy * dy;
      }
      const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                         m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                         m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
      EXPECT_LE(det, 1e-12) << "point " << q << " inside the circumcircle of " << t[0] << " "
                            << t[1] << " " << t[2];
    }
  }
}

TEST(DelaunayTriangles, DuplicatesCollapseToTheFirstIndex) {
  Embedding p(6, 2);
  p << 0, 0,  //
      1, 0,   //
      0, 1,   //
      1, 0,   // a copy of 1
      1, 1,   //
      0, 0;   // a copy of 0
  const Triangles triangles = DelaunayTriangles(p);
  ASSERT_EQ(triangles.size(), 2u);
  std::set<int32_t> used;
  for (const auto& t : triangles) used.insert(t.begin(), t.end());
  EXPECT_EQ(used, (std::set<int32_t>{0, 1, 2, 4}));
}

TEST(DelaunayTriangles, CollinearGivesNone) {
  Embedding p(5, 2);
  for (int i = 0; i < 5; ++i) p.row(i) << 0.5 * i, 1 + 0.25 * i;
  EXPECT_TRUE(DelaunayTriangles(p).empty());
}

TEST(DelaunayTriangles, FewerThanThreeDistinctGiveNone) {
  EXPECT_TRUE(DelaunayTriangles(Embedding(0, 2)).empty());
  Embedding p(4, 2);
  p << 1, 2, 3, 4, 1, 2, 3, 4;
  EXPECT_TRUE(DelaunayTriangles(p).empty());
}

TEST(DelaunayTriangles, NonFiniteRowsAreLeftOut) {
  Embedding p(5, 2);
  p << 0, 0, std::nan(""), 0.5, 1, 0, 0, 1, 0.5, std::numeric_limits<double>::infinity();
  const Triangles triangles = DelaunayTriangles(p);
  ASSERT_EQ(triangles.size(), 1u);
  EXPECT_EQ(triangles[0], (std::array<int32_t, 3>{0, 2, 3}));
}

TEST(PointLocator, Nominal) {
  const Embedding p = RandomPoints(500, 3);
  const PointLocator locator(p, DelaunayTriangles(p));
  const auto hull = ConvexHull(p);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  int inside = 0;
  for (int k = 0; k < 20000; ++k) {
    const double x = u(rng), y = u(rng);
    if (!InsideHull(hull, x, y) || DistanceToHull(hull, x, y) < 1e-9) continue;
    ++inside;
    const Pick pick = locator.Locate(x, y);
    ASSERT_GE(pick.triangle, 0);
    EXPECT_EQ(pick.vertices, locator.triangles()[pick.triangle]);
    EXPECT_FALSE(pick.snapped);
    EXPECT_EQ(pick.distance, 0);
    EXPECT_EQ(pick.x, x);
    EXPECT_EQ(pick.y, y);
    ExpectValidWeights(p, pick);
  }
  EXPECT_GT(inside, 15000);
}

TEST(PointLocator, VertexGetsWeightOne) {
  const Embedding p = RandomPoints(200, 9);
  const PointLocator locator(p, DelaunayTriangles(p));
  for (int32_t i = 0; i < 200; ++i) {
    const Pick pick = locator.Locate(p(i, 0), p(i, 1));
    ASSERT_GE(pick.triangle, 0);
    EXPECT_FALSE(pick.snapped);
    const auto at = std::find(pick.vertices.begin(), pick.vertices.end(), i);
    ASSERT_NE(at, pick.vertices.end()) << "point " << i;
    EXPECT_NEAR(pick.weights[at - pick.vertices.begin()], 1, 1e-12);
  }
}

TEST(PointLocator, SharedEdgeIsFound) {
  const Embedding p = GridPoints(4, 4);
  const PointLocator locator(p, DelaunayTriangles(p));
  // Every interior grid edge midpoint and cell diagonal centre lies on a shared edge or vertex.
  for (double x = 0.5; x < 3; x += 0.5) {
    for (double y = 0.5; y < 3; y += 0.5) {
      const Pick pick = locator.Locate(x, y);
      ASSERT_GE(pick.triangle, 0) << x << " " << y;
      EXPECT_FALSE(pick.snapped) << x << " " << y;
      ExpectValidWeights(p, pick);
    }
  }
}

TEST(PointLocator, OutsideSnapsToTheHull) {
  const Embedding p = RandomPoints(300, 13);
  const PointLocator locator(p, DelaunayTriangles(p));
  const auto hull = ConvexHull(p);
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-3, 4);
  int outside = 0;
  for (int k = 0; k < 5000; ++k) {
    const double x = u(rng), y = u(rng);
    if (InsideHull(hull, x, y)) continue;
    ++outside;
    const Pick pick = locator.Locate(x, y);
    ASSERT_GE(pick.triangle, 0);
    EXPECT_TRUE(pick.snapped);
    const double expected = DistanceToHull(hull, x, y);
    EXPECT_GT(pick.distance, 0);
    EXPECT_NEAR(pick.distance, expected, 1e-12);
    EXPECT_NEAR(std::hypot(pick.x - x, pick.y - y), expected, 1e-12);
    EXPECT_NEAR(DistanceToHull(hull, pick.x, pick.y), 0, 1e-12);  // on the hull
    ExpectValidWeights(p, pick);
  }
  EXPECT_GT(outside, 4000);
}

TEST(PointLocator, WithoutTrianglesTheNearestPoint) {
  Embedding p(3, 2);
  p << 0, 0, 1, 1, 2, 2;  // collinear: no triangles
  const PointLocator locator(p, DelaunayTriangles(p));
  Pick pick = locator.Locate(1.2, 0.9);
  EXPECT_EQ(pick.triangle, -1);
  EXPECT_EQ(pick.vertices, (std::array<int32_t, 3>{1, 1, 1}));
  EXPECT_EQ(pick.weights, (std::array<double, 3>{1, 0, 0}));
  EXPECT_TRUE(pick.snapped);
  EXPECT_NEAR(pick.distance, std::hypot(0.2, 0.1), 1e-15);
  EXPECT_EQ(pick.x, 1);
  EXPECT_EQ(pick.y, 1);

  pick = locator.Locate(2, 2);
  EXPECT_EQ(pick.vertices[0], 2);
  EXPECT_EQ(pick.weights[0], 1);
  EXPECT_FALSE(pick.snapped);
  EXPECT_EQ(pick.distance, 0);
}

TEST(PointLocator, WithoutPointsNothing) {
  const PointLocator locator(Embedding(0, 2), {});
  const Pick pick = locator.Locate(0.5, 0.5);
  EXPECT_EQ(pick.triangle, -1);
  EXPECT_EQ(pick.vertices, (std::array<int32_t, 3>{-1, -1, -1}));
  EXPECT_EQ(pick.weights, (std::array<double, 3>{0, 0, 0}));
  EXPECT_FALSE(pick.snapped);
}

TEST(PointLocator, NonFiniteQueryFindsNothing) {
  const Embedding p = RandomPoints(50, 19);
  const PointLocator locator(p, DelaunayTriangles(p));
  for (const double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    const Pick pick = locator.Locate(bad, 0.5);
    EXPECT_EQ(pick.triangle, -1);
    EXPECT_EQ(pick.weights, (std::array<double, 3>{0, 0, 0}));
  }
}

TEST(PointLocator, RejectsATriangleOutsideThePoints) {
  const Embedding p = RandomPoints(3, 23);
  EXPECT_THROW(PointLocator(p, {{0, 1, 3}}), InternalError);
  EXPECT_THROW(PointLocator(p, {{-1, 1, 2}}), InternalError);
}

}  // namespace
}  // namespace efase::database
