// The simulator's face as a face model: its mesh carries the markers, its own motion of the
// surface moves the markers as the takes do, and our feature-point deformation of the mesh from
// those markers agrees with the simulator's motion of every vertex over a spoken sentence.

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "sim/articulation.h"
#include "sim/face_mesh.h"
#include "sim/festival.h"
#include "sim/stage.h"

#include "face/deformation.h"
#include "tests/support/sim_session.h"

namespace efase::sim {
namespace {

// Controls of a sentence of the cached session, spoken happily (articulation and expression).
std::vector<FaceControls> SentenceControls() {
  const std::filesystem::path dir = testing::CachedSession(1, 7);
  Result<std::vector<Segment>> segments =
      ReadFestivalLabels((dir / "truth" / "s001_happy.lab").string());
  EXPECT_TRUE(segments.ok()) << segments.status().message();
  if (!segments.ok()) return {};
  std::mt19937_64 rng(3);
  const int64_t frames = static_cast<int64_t>(std::ceil(segments->back().end_s * 120));
  Result<std::vector<FaceControls>> controls = Articulate(*segments, frames, {}, rng);
  EXPECT_TRUE(controls.ok()) << controls.status().message();
  if (!controls.ok()) return {};
  AddExpression(devices::Emotion::kHappy, 120, *controls, rng);
  return *controls;
}

TEST(SimFace, MeshCarriesTheMarkersAndHasNoHoles) {
  const face::Mesh mesh = DefaultFaceMesh();
  EXPECT_GT(mesh.vertex_count(), 3000);
  EXPECT_LT(mesh.vertex_count(), 5000);
  const face::Correspondence c = DefaultFaceCorrespondence(mesh);
  ASSERT_EQ(c.markers.size(), DefaultFace().markers.size());
  const std::vector<float> on = face::SurfacePositions(mesh, c);
  double worst = 0;
  for (size_t i = 0; i < c.markers.size(); ++i) {
    const FaceMarker& m = DefaultFace().markers[i];
    double d2 = 0;
    for (int k = 0; k < 3; ++k) d2 += std::pow(on[3 * i + k] - m.neutral[k], 2);
    worst = std::max(worst, std::sqrt(d2));
    // On a triangle, not stuck at the border: every marker is inside the mesh.
    EXPECT_GT(c.points[i].u + c.points[i].v, -1e-6) << m.name;
  }
  // The mesh is the surface the markers lie on, to its chord error over 2.5 mm.
  EXPECT_LT(worst, 0.5) << "a marker is this far from the mesh (mm)";
}

TEST(SimFace, SurfaceMotionMovesTheMarkersAsTheTakesDo) {
  const FaceModel& model = DefaultFace();
  std::vector<float> at;
  for (const FaceMarker& m : model.markers)
    at.insert(at.end(), {float(m.neutral[0]), float(m.neutral[1]), float(m.neutral[2])});
  const SurfaceMotion motion(model, at);
  std::vector<float> expected(at.size()), got(at.size());
  double worst = 0;
  const std::vector<FaceControls> controls = SentenceControls();
  ASSERT_GT(controls.size(), 100u);
  for (size_t f = 0; f < controls.size(); f += 7) {
    DeformFace(model, controls[f], expected.data());
    motion.Move(controls[f], got.data());
    for (size_t i = 0; i < at.size(); ++i)
      worst = std::max(worst, double(std::abs(got[i] - expected[i])));
  }
  EXPECT_LT(worst, 0.01) << "mm";
}

// The check: the simulator's own motion of every vertex against our deformation of the
// mesh from the markers a database has (the 90 reliable ones), over a sentence.
TEST(SimFace, DeformationFromMarkersFollowsTheSimulatorWithinOneMillimetre) {
  const FaceModel& model = DefaultFace();
  const face::Mesh mesh = DefaultFaceMesh();
  const face::Correspondence all = DefaultFaceCorrespondence(mesh);
  face::Correspondence used;
  std::vector<int> index;
  std::vector<bool> moving;
  for (size_t i = 0; i < model.markers.size(); ++i) {
    if (model.markers[i].role == devices::MarkerRole::kUnreliable) continue;
    used.markers.push_back(all.markers[i]);
    used.points.push_back(all.points[i]);
    index.push_back(static_cast<int>(i));
    moving.push_back(model.markers[i].role != devices::MarkerRole::kRigid);
  }

  ASSERT_EQ(used.markers.size(), 90u);
  const std::vector<float> points = face::SurfacePositions(mesh, used);
  Result<face::FeatureDeformer> deformer = face::FeatureDeformer::Create(mesh, points, moving);
  ASSERT_TRUE(deformer.ok()) << deformer.status().message();
  const SurfaceMotion motion(model, mesh.vertices);
  const std::vector<FaceControls> controls = SentenceControls();
  ASSERT_GT(controls.size(), 100u);
  std::vector<float> markers(3 * model.markers.size()), positions(points.size());
  std::vector<float> truth(mesh.vertices.size()), ours(mesh.vertices.size());
  double sum = 0, worst = 0;
  size_t count = 0;
  for (const FaceControls& c : controls) {
    DeformFace(model, c, markers.data());
    for (size_t p = 0; p < index.size(); ++p) {
      const FaceMarker& m = model.markers[index[p]];
      for (int k = 0; k < 3; ++k)
        positions[3 * p + k] = points[3 * p + k] + markers[3 * index[p] + k] - float(m.neutral[k]);
    }
    deformer->Deform(positions.data(), ours.data());
    motion.Move(c, truth.data());
    for (size_t v = 0; v < truth.size(); v += 3) {
      double d2 = 0;
      for (int k = 0; k < 3; ++k) d2 += std::pow(double(ours[v + k]) - truth[v + k], 2);
      sum += d2;
      worst = std::max(worst, std::sqrt(d2));
      ++count;
    }
  }
  const double rms = std::sqrt(sum / count);
  RecordProperty("rms_mm", std::to_string(rms));
  std::printf("deformation vs the simulator over %zu frames: RMS %.3f mm, worst %.2f mm\n",
              controls.size(),
              rms,
              worst);
  EXPECT_LT(rms, 1.0);
}

}  // namespace
}  // namespace efase::sim
