#include "face/mesh.h"

#include <gtest/gtest.h>

#include "tests/face/face_fixture.h"
#include "tests/support/matchers.h"

namespace efase::face {
namespace {

TEST(ObjMesh, ReadsVerticesAndSplitsPolygons) {
  const Result<Mesh> m = ParseObj(
      "# a quad and a triangle\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0.5\nvt 0 0\nvn 0 0 1\n"
      "f 1/1/1 2/1/1 3/1/1 4/1/1\nf -4//1 -3//1 -1//1\ns off\n",
      "quad.obj");
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_EQ(m->vertex_count(), 4);
  EXPECT_EQ(m->triangles, (std::vector<int32_t>{0, 1, 2, 0, 2, 3, 0, 1, 3}));
  EXPECT_FLOAT_EQ(m->vertices[11], 0.5f);
  const Result<Mesh> back = ParseObj(WriteObj(*m), "back.obj");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->vertices, m->vertices);
  EXPECT_EQ(back->triangles, m->triangles);
}

TEST(ObjMesh, RefusesWhatIsNoSurface) {
  ExpectError(ParseObj("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "points.obj"), "no faces");
  ExpectError(ParseObj("# nothing\n", "empty.obj"), "no vertices");
  ExpectError(ParseObj("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "f.obj"), "f.obj:3: face vertex 3");
  ExpectError(ParseObj("v 0 0 0\nv 1 0 0\nv 1 1 1\nf 1 2\n", "two.obj"), "at least 3");
  ExpectError(ParseObj("v 0 nan 0\n", "nan.obj"), "nan.obj:1:");
  ExpectError(ParseObj("v 0 0 0\nv 1 0 0\nv 1 1 1\nf 1 x 3\n", "x.obj"), "'x'");
  ExpectError(ReadObj("/nonexistent/face.obj"), "cannot read");
}

TEST(ObjMesh, NormalsPointOutOfTheFace) {
  const Mesh m = GridFace(8, 10);
  const std::vector<float> n = VertexNormals(m);
  // The middle vertex faces forward (+z) on the ellipsoid's front.
  const int middle = 5 * 9 + 4;
  EXPECT_GT(n[3 * middle + 2], 0.99f);
}

}  // namespace
}  // namespace efase::face
