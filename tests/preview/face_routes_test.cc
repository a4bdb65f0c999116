// Face models through the stage server: the model list, its mesh, rig and weights (what the face
// view deforms with: the weights times the markers' displacements give the server's own
// deformation), exports of a take and of a synthesis result, and bad requests.

#include "preview/face_routes.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "sim/face_mesh.h"

#include "face/gltf.h"
#include "pipeline/face_models.h"
#include "tests/preview/preview_fixture.h"
#include "tests/support/matchers.h"
#include "tests/support/model_fixture.h"

namespace efase::preview {
namespace {

using nlohmann::json;

// A copy of the rebuilt database with the simulator's face as model "sim".
std::string DatabaseWithFace(const std::filesystem::path& dir) {
  const std::string db = CopyOfDatabase(dir);
  EXPECT_TRUE(sim::WriteDefaultFaceModel(dir.string()).ok());
  auto store = store::OpenOrDie(db);
  pipeline::FaceModelSource source;
  source.name = "sim";
  source.mesh_path = (dir / "face.glb").string();
  source.guide_path = (dir / "face.correspondence.json").string();
  Result<pipeline::MadeFaceModel> made = pipeline::MakeFaceModel(*store, source);
  EXPECT_TRUE(made.ok()) << made.message();
  if (made.ok()) {
    EXPECT_TRUE(store->PutFaceModel(made->record).ok());
  }
  return db;
}

TEST(FaceRoutes, ModelRigWeightsAndExports) {
  const auto dir = pipeline::TestDir();
  const std::string db = DatabaseWithFace(dir);
  auto server = StartOn(db);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  const json models = Json(c.Get("/api/face/models"));
  ASSERT_EQ(models.size(), 1u);
  EXPECT_EQ(models[0]["name"], "sim");
  EXPECT_EQ(models[0]["blendshapes"], 23);

  const auto mesh = c.Get("/api/face/models/sim/mesh.glb");
  ASSERT_TRUE(mesh && mesh->status == 200);
  EXPECT_EQ(mesh->get_header_value("Content-Type"), "model/gltf-binary");
  const face::GltfModel glb =
      face::ParseGltf(std::vector<uint8_t>(mesh->body.begin(), mesh->body.end()), "mesh", "")
          .value();
  const json rig = Json(c.Get("/api/face/models/sim/rig"));
  const int vertices = rig["vertices"];
  const size_t markers = rig["markers"].size();
  EXPECT_EQ(glb.mesh.vertex_count(), vertices);
  EXPECT_EQ(rig["neutral"].size(), 3 * markers);
  const auto weights = c.Get(rig["weights_url"].get<std::string>());
  ASSERT_TRUE(weights && weights->status == 200);
  ASSERT_EQ(weights->body.size(), sizeof(float) * vertices * markers);

  // What the page computes from the rig and the weights is the server's own deformation.
  auto store = store::OpenOrDie(db);
  std::unique_ptr<pipeline::FaceRig> ours = pipeline::FaceRig::Load(*store, "sim").value();
  const std::string take = store->ListTakes().value()[0].meta.id;
  const pipeline::MarkerAnimation a = pipeline::TakeAnimation(*store, take).value();
  const devices::MarkerLayout layout = store->Layout().value().value();
  const float* frame = a.xyz.data() + (a.frames / 2) * 3 * layout.names.size();
  std::vector<float> expected(3 * vertices);
  ours->Deform(frame, expected.data());
  std::vector<float> w(weights->body.size() / sizeof(float));
  std::memcpy(w.data(), weights->body.data(), weights->body.size());
  const double s = rig["transform"]["scale"];
  const std::vector<double> r = rig["transform"]["rotation"];
  std::vector<double> d(3 * markers);
  for (size_t p = 0; p < markers; ++p) {
    const std::string name = rig["markers"][p];
    const size_t k = static_cast<size_t>(std::find(layout.names.begin(), layout.names.end(), name) -
                                         layout.names.begin());
    double e[3];
    for (int i = 0; i < 3; ++i) e[i] = frame[3 * k + i] - rig["neutral"][3 * p + i].get<double>();
    for (int i = 0; i < 3; ++i)
      d[3 * p + i] = s * (r[3 * i] * e[0] + r[3 * i + 1] * e[1] + r[3 * i + 2] * e[2]);
  }
  double worst = 0;
  for (int v = 0; v < vertices; ++v) {
    for (int i = 0; i < 3; ++i) {
      double x = glb.mesh.vertices[3 * v + i];
      for (size_t p = 0; p < markers; ++p) x += w[v * markers + p] * d[3 * p + i];
      worst = std::max(worst, std::abs(x - expected[3 * v + i]));
    }
  }
  EXPECT_LT(worst, 0.01) << "mm";

  const auto exported = c.Get("/api/takes/" + take + "/face?model=sim&format=glb&rate=24");
  ASSERT_TRUE(exported && exported->status == 200) << (exported ? exported->body : "");
  EXPECT_THAT(exported->get_header_value("Content-Disposition"), HasSubstr(take + "_sim.glb"));
  const face::GltfModel animation =
      face::ParseGltf(
          std::vector<uint8_t>(exported->body.begin(), exported->body.end()), "take", "")
          .value();
  EXPECT_EQ(static_cast<int64_t>(animation.blendshapes.names.size()),
            static_cast<int64_t>(std::floor(a.frames * 24.0 / a.rate_hz + 1e-9)));
  const auto csv = c.Get("/api/takes/" + take + "/face?model=sim&format=livelink");
  ASSERT_TRUE(csv && csv->status == 200);
  EXPECT_EQ(csv->body.rfind("Timecode,BlendShapeCount,", 0), 0u);

  // A synthesis result from the take's alignment, on the model.
  const json result = Json(PostJson(c, "/api/synth", {{"take", take}}));
  const std::string id = std::to_string(result["id"].get<int64_t>());
  const auto synth = c.Get("/api/synth/" + id + "/face?model=sim&format=livelink");
  ASSERT_TRUE(synth && synth->status == 200) << (synth ? synth->body : "");
  EXPECT_EQ(synth->get_header_value("Content-Type"), "text/csv; charset=utf-8");
}

TEST(FaceRoutes, BadRequests) {
  const auto dir = pipeline::TestDir();
  const std::string db = DatabaseWithFace(dir);
  auto server = StartOn(db);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  auto store = store::OpenOrDie(db);
  const std::string take = store->ListTakes().value()[0].meta.id;
  ExpectError(c.Get("/api/face/models/nobody/rig"), 404, "nobody");
  ExpectError(c.Get("/api/face/models/nobody/mesh.glb"), 404, "nobody");
  ExpectError(c.Get("/api/takes/" + take + "/face?format=glb"), 400, "model");
  ExpectError(c.Get("/api/takes/" + take + "/face?model=sim&format=fbx"), 400, "format");
  ExpectError(c.Get("/api/takes/" + take + "/face?model=sim&rate=-3"), 400, "rate");
  ExpectError(c.Get("/api/takes/" + take + "/face?model=sim&rate=1e9"), 400, "rate");
  ExpectError(c.Get("/api/takes/nosuchtake/face?model=sim"), 404, "nosuchtake");
  ExpectError(c.Get("/api/synth/12345678901234567890123/face?model=sim"), 404, "synthesis");
  ExpectError(c.Get("/api/synth/99/face?model=sim"), 404, "synthesis");
}

}  // namespace
}  // namespace efase::preview
