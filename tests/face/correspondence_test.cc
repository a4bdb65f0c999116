#include "face/correspondence.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/face/face_fixture.h"
#include "tests/support/matchers.h"

namespace efase::face {
namespace {

// Markers at surface points of the grid face (cell centres), with names M0, M1, ...
struct Layout {
  std::vector<std::string> names;
  std::vector<float> on_mesh;  // P × 3, mesh frame
};
Layout MarkersOn(const Mesh& mesh, int step) {
  Layout l;
  for (int t = 7, i = 0; t < mesh.triangle_count(); t += step) {
    const int* tri = &mesh.triangles[3 * t];
    // Inside the face, not at the grid's rim (a real face mesh reaches well past its markers).
    const float* v0 = &mesh.vertices[3 * tri[0]];
    if (std::abs(v0[0]) > 50 || std::abs(v0[1]) > 70) continue;
    ++i;
    for (int k = 0; k < 3; ++k) {
      l.on_mesh.push_back(0.2f * mesh.vertices[3 * tri[0] + k] +
                          0.3f * mesh.vertices[3 * tri[1] + k] +
                          0.5f * mesh.vertices[3 * tri[2] + k]);
    }
    l.names.push_back("M" + std::to_string(i - 1));
  }
  return l;
}

TEST(FaceCorrespondence, AFitRecoversASimilarityAndTheSurfacePoints) {
  const Mesh mesh = GridFace(30, 36);
  const Layout l = MarkersOn(mesh, 23);
  ASSERT_GE(l.names.size(), 20u);
  // The database's frame: the mesh's turned 10 degrees about y, scaled by 0.9 and moved.
  const double a = 10 * M_PI / 180, s = 0.9;
  std::vector<float> neutral(l.on_mesh.size());
  for (size_t i = 0; i < l.names.size(); ++i) {
    const float* p = &l.on_mesh[3 * i];
    neutral[3 * i] = static_cast<float>(s * (std::cos(a) * p[0] + std::sin(a) * p[2]) + 3);
    neutral[3 * i + 1] = static_cast<float>(s * p[1] - 2);
    neutral[3 * i + 2] = static_cast<float>(s * (-std::sin(a) * p[0] + std::cos(a) * p[2]) + 1);
  }
  FitReport report;
  Result<Correspondence> c = FitCorrespondence(mesh, l.names, neutral, {}, &report);
  ASSERT_TRUE(c.ok()) << c.message();
  EXPECT_LT(report.rms_mm, 0.01);
  EXPECT_NEAR(c->transform.scale, 1 / s, 1e-3);
  const std::vector<float> at = SurfacePositions(mesh, *c);
  for (size_t i = 0; i < at.size(); ++i) EXPECT_NEAR(at[i], l.on_mesh[i], 0.02) << i;
  // Written and read back: the same points and transform.
  Result<Correspondence> back =
      ParseCorrespondence(WriteCorrespondence(*c), "c.json", mesh, l.names);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->markers, c->markers);
  EXPECT_NEAR(back->transform.scale, c->transform.scale, 1e-9);
  float q[3], r[3];
  c->transform.Apply(&neutral[0], q);
  back->transform.Apply(&neutral[0], r);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(q[k], r[k], 1e-4);
}

// A guide (another correspondence on the same mesh) places a layout far from where its
// coordinates are: here turned half a turn, which closest points alone do not undo.
TEST(FaceCorrespondence, AGuidePlacesTheLayoutFirst) {
  const Mesh mesh = GridFace(30, 36);
  const Layout l = MarkersOn(mesh, 23);
  std::vector<float> turned(l.on_mesh.size());
  for (size_t i = 0; i < l.names.size(); ++i) {
    const float* p = &l.on_mesh[3 * i];
    turned[3 * i] = -p[0] + 40;
    turned[3 * i + 1] = p[1];
    turned[3 * i + 2] = -p[2] - 300;
  }
  Correspondence guide;
  for (size_t i = 0; i < 5; ++i) {  // a few markers of it are enough
    double d2 = 0;
    guide.markers.push_back(l.names[4 * i]);
    guide.points.push_back(NearestOnTriangle(mesh, 0, &l.on_mesh[12 * i], &d2));
    for (int t = 1; t < mesh.triangle_count(); ++t) {
      double e2 = 0;
      const SurfacePoint s = NearestOnTriangle(mesh, t, &l.on_mesh[12 * i], &e2);
      if (e2 < d2) d2 = e2, guide.points.back() = s;
    }
  }
  FitOptions options;
  options.guide = &guide;
  FitReport report;
  Result<Correspondence> c = FitCorrespondence(mesh, l.names, turned, options, &report);
  ASSERT_TRUE(c.ok()) << c.message();
  EXPECT_LT(report.rms_mm, 0.01);
  const std::vector<float> at = SurfacePositions(mesh, *c);
  for (size_t i = 0; i < at.size(); ++i) EXPECT_NEAR(at[i], l.on_mesh[i], 0.02) << i;
  // Markers on a line cannot place it.
  Correspondence line;
  for (int i = 0; i < 3; ++i) {
    line.markers.push_back(l.names[i]);
    line.points.push_back(guide.points[0]);
  }
  options.guide = &line;
  const Result<Correspondence> bad = FitCorrespondence(mesh, l.names, turned, options, &report);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.message(), HasSubstr("on a line")) << bad.message();
}

TEST(FaceCorrespondence, BadFilesAreRefusedWithTheReason) {
  const Mesh mesh = GridFace(4, 4);
  const std::vector<std::string> known = {"A", "B", "C", "D", "E"};
  const auto parse = [&](const std::string& markers) {
    return ParseCorrespondence(
        R"({"format": "efase-face-correspondence", "version": 1, "markers": [)" + markers + "]}",
        "c.json",
        mesh,
        known);
  };
  const std::string four = R"({"name": "A", "vertex": 0}, {"name": "B", "vertex": 1},
                              {"name": "C", "vertex": 2}, {"name": "D", "triangle": 3, "barycentric": [0.2, 0.3]})";
  ASSERT_TRUE(parse(four).ok()) << parse(four).message();
  const auto expect = [&](const std::string& markers, const std::string& needle) {
    const Result<Correspondence> r = parse(markers);
    ASSERT_FALSE(r.ok()) << markers;
    EXPECT_THAT(r.message(), HasSubstr(needle)) << r.message();
  };
  expect(four + R"(, {"name": "X", "vertex": 4})", "marker X is not one of the database layout");
  expect(four + R"(, {"name": "A", "vertex": 4})", "marker A is given twice");
  expect(four + R"(, {"name": "E", "vertex": 25})", "vertex 25 is not one of the mesh's 25");
  expect(four + R"(, {"name": "E", "triangle": 32, "barycentric": [0, 0]})", "triangle 32");
  expect(four + R"(, {"name": "E", "triangle": 1, "barycentric": [0.8, 0.4]})", "off the mesh");
  expect(R"({"name": "A", "vertex": 0})", "at least 4 markers");
  EXPECT_FALSE(ParseCorrespondence("{", "c.json", mesh, known).ok());
  EXPECT_FALSE(ParseCorrespondence(R"({"format": "x"})", "c.json", mesh, known).ok());
  const Result<Correspondence> turned = ParseCorrespondence(
      R"({"format": "efase-face-correspondence", "version": 1, "transform": {"scale": 1,
          "rotation": [2, 0, 0, 0, 1, 0, 0, 0, 1], "translation": [0, 0, 0]}, "markers": [)" +
          four + "]}",
      "c.json",
      mesh,
      known);
  ASSERT_FALSE(turned.ok());
  EXPECT_THAT(turned.message(), HasSubstr("not a rotation")) << turned.message();
}

TEST(FaceCorrespondence, NearestPointOnATriangle) {
  Mesh m;
  m.vertices = {0, 0, 0, 10, 0, 0, 0, 10, 0};
  m.triangles = {0, 1, 2};
  double d2 = 0;
  const float above[3] = {2, 3, 5};
  SurfacePoint s = NearestOnTriangle(m, 0, above, &d2);
  EXPECT_NEAR(s.u, 0.2, 1e-6);
  EXPECT_NEAR(s.v, 0.3, 1e-6);
  EXPECT_NEAR(d2, 25, 1e-6);
  const float beyond[3] = {20, -5, 0};  // nearest the corner (10, 0, 0)
  s = NearestOnTriangle(m, 0, beyond, &d2);
  EXPECT_NEAR(s.u, 1, 1e-6);
  EXPECT_NEAR(s.v, 0, 1e-6);
  EXPECT_NEAR(d2, 125, 1e-4);
}

}  // namespace
}  // namespace efase::face
