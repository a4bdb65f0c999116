#include "face/deformation.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/face/face_fixture.h"
#include "tests/support/matchers.h"

namespace efase::face {
namespace {

TEST(FeatureDeformer, FeaturePointsMoveExactly) {
  const Mesh mesh = GridFace(40, 50);
  std::vector<int> at;
  const std::vector<float> points = PointsAtVertices(mesh, 23, &at);
  auto d = FeatureDeformer::Create(mesh, points, std::vector<bool>(points.size() / 3, true));
  ASSERT_TRUE(d.ok()) << d.message();
  std::vector<float> moved = points;
  for (size_t i = 0; i < moved.size(); ++i) moved[i] += static_cast<float>(3 * std::sin(0.7 * i));
  std::vector<float> out(mesh.vertices.size());
  d->Deform(moved.data(), out.data());
  double worst = 0;
  for (size_t p = 0; p < at.size(); ++p) {
    for (int k = 0; k < 3; ++k) {
      worst = std::max(worst, std::abs(out[3 * at[p] + k] - moved[3 * p + k]) * 1.0);
    }
  }
  EXPECT_LT(worst, 0.01) << "mm at the feature points";
}

TEST(FeatureDeformer, AnAffineMotionIsReproducedEverywhere) {
  const Mesh mesh = GridFace(30, 30);
  const std::vector<float> points = PointsAtVertices(mesh, 37, nullptr);
  DeformationOptions o;
  o.falloff_mm = 1000;  // no fading: the whole mesh follows
  auto d = FeatureDeformer::Create(mesh, points, std::vector<bool>(points.size() / 3, true), o);
  ASSERT_TRUE(d.ok()) << d.message();
  // A small rotation about y plus a shift: the linear term carries it to every vertex.
  const double a = 0.05;
  const auto move = [&](const float* p, float* q) {
    q[0] = static_cast<float>(std::cos(a) * p[0] + std::sin(a) * p[2] + 2);
    q[1] = p[1] - 1.5f;
    q[2] = static_cast<float>(-std::sin(a) * p[0] + std::cos(a) * p[2]);
  };
  std::vector<float> moved(points.size());
  for (size_t i = 0; i < points.size() / 3; ++i) move(&points[3 * i], &moved[3 * i]);
  std::vector<float> out(mesh.vertices.size());
  d->Deform(moved.data(), out.data());
  double worst = 0;
  for (int v = 0; v < mesh.vertex_count(); ++v) {
    float want[3];
    move(&mesh.vertices[3 * v], want);
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(out[3 * v + k] - want[k]) * 1.0);
  }
  EXPECT_LT(worst, 0.01) << "mm";
}

TEST(FeatureDeformer, TheSkullStaysAndMissingPointsDoNotPull) {
  const Mesh mesh = GridFace(40, 40);
  // Four still (rigid) points and moving ones around the mouth only (y < -40).
  std::vector<float> points;
  std::vector<bool> moving;
  for (int v = 0; v < mesh.vertex_count(); ++v) {
    const float* p = &mesh.vertices[3 * v];
    const bool mouth = p[1] < -40 && std::abs(p[0]) < 40 && v % 7 == 0;
    const bool skull = p[1] > 60 && v % 97 == 0;
    if (!mouth && !skull) continue;
    points.insert(points.end(), p, p + 3);
    moving.push_back(mouth);
  }
  DeformationOptions o;
  o.falloff_mm = 30;
  auto d = FeatureDeformer::Create(mesh, points, moving, o);
  ASSERT_TRUE(d.ok()) << d.message();
  std::vector<float> moved = points;
  for (size_t i = 0; i < moving.size(); ++i) {
    if (moving[i]) moved[3 * i + 1] -= 8;  // the jaw opens
  }
  std::vector<float> out(mesh.vertices.size());
  d->Deform(moved.data(), out.data());
  int far = 0;
  for (int v = 0; v < mesh.vertex_count(); ++v) {
    if (mesh.vertices[3 * v + 1] < 50) continue;  // the forehead: > 60 mm from every moving point
    ++far;
    for (int k = 0; k < 3; ++k) EXPECT_EQ(out[3 * v + k], mesh.vertices[3 * v + k]) << v;
  }
  EXPECT_GT(far, 100);
  // Every point missing: the neutral face.
  std::vector<float> missing(points.size(), NAN);
  d->Deform(missing.data(), out.data());
  for (size_t i = 0; i < out.size(); ++i) ASSERT_FLOAT_EQ(out[i], mesh.vertices[i]);
}

TEST(FeatureDeformer, RefusesTooFewOrRepeatedPoints) {
  const Mesh mesh = GridFace(4, 4);
  const std::vector<float> three = {0, 0, 90, 10, 0, 90, 0, 10, 90};
  auto few = FeatureDeformer::Create(mesh, three, {true, true, true});
  ASSERT_FALSE(few.ok());
  EXPECT_THAT(few.message(), HasSubstr("at least 4 points")) << few.message();
  const std::vector<float> twice = {0, 0, 90, 10, 0, 90, 0, 10, 90, 0, 0, 90};
  auto same = FeatureDeformer::Create(mesh, twice, {true, true, true, true});
  ASSERT_FALSE(same.ok());
  EXPECT_THAT(same.message(), HasSubstr("same place")) << same.message();
  EXPECT_FALSE(FeatureDeformer::Create(mesh, twice, {true, true}).ok());
  DeformationOptions o;
  o.falloff_mm = -1;
  EXPECT_FALSE(FeatureDeformer::Create(mesh, twice, {true, true, true, true}, o).ok());
}

}  // namespace
}  // namespace efase::face
