// Face models in the database: the store's table (and the migration to it), a model made from
// the simulator's face fitted to the database's neutral face, the rig deforming takes, exports
// as glTF and Live Link Face CSV, and bad input.

#include "pipeline/face_models.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "sim/face_mesh.h"

#include "face/gltf.h"
#include "store/store_schema.h"
#include "tests/support/matchers.h"
#include "tests/support/model_fixture.h"
#include "tests/support/store_fixtures.h"
#include "tests/support/test_support.h"

namespace efase::pipeline {
namespace {

namespace fs = std::filesystem;

store::FaceModelRecord SmallRecord(const std::string& name) {
  store::FaceModelRecord r;
  r.name = name;
  r.source = "face.glb";
  r.glb = {1, 2, 3, 4};
  r.correspondence = "{}";
  r.neutral = {0, 1, 2, 3, 4, 5};
  r.fit_rms_mm = 0.25;
  r.vertices = 10;
  r.blendshapes = 2;
  return r;
}

class FaceModelStore : public store::OnEachEngine {};
EFASE_ON_EACH_ENGINE(FaceModelStore);

TEST_P(FaceModelStore, PutListLoadReplaceDelete) {
  std::unique_ptr<store::Store> store = store::OpenOrDie(NewDatabase());
  EXPECT_TRUE(store->ListFaceModels().value().empty());
  ASSERT_TRUE(store->PutFaceModel(SmallRecord("actor_a")).ok());
  ASSERT_TRUE(store->PutFaceModel(SmallRecord("sim")).ok());
  store::FaceModelRecord again = SmallRecord("sim");
  again.vertices = 20;
  ASSERT_TRUE(store->PutFaceModel(again).ok());  // the same name: replaced
  const std::vector<store::FaceModelRecord> list = store->ListFaceModels().value();
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0].name, "actor_a");
  EXPECT_EQ(list[1].vertices, 20);
  EXPECT_TRUE(list[1].glb.empty()) << "the list leaves the mesh out";
  EXPECT_FALSE(list[1].created.empty());
  const std::optional<store::FaceModelRecord> back = store->LoadFaceModel("actor_a").value();
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->glb, (std::vector<uint8_t>{1, 2, 3, 4}));
  EXPECT_EQ(back->neutral, (std::vector<float>{0, 1, 2, 3, 4, 5}));
  ASSERT_TRUE(back->fit_rms_mm.has_value());
  EXPECT_DOUBLE_EQ(*back->fit_rms_mm, 0.25);
  EXPECT_EQ(back->version.size(), 16u);
  EXPECT_FALSE(store->LoadFaceModel("nobody").value().has_value());
  ASSERT_TRUE(store->DeleteFaceModel("actor_a").ok());
  const Status gone = store->DeleteFaceModel("actor_a");
  EXPECT_THAT(gone.message(), HasSubstr("no face model \"actor_a\"")) << gone.message();
  for (const std::string& bad : std::vector<std::string>{"", "a b", "../x", std::string(65, 'a')}) {
    const Status s = store->PutFaceModel(SmallRecord(bad));
    EXPECT_FALSE(s.ok()) << bad;
    EXPECT_THAT(s.message(), HasSubstr("face model name")) << s.message();
  }
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
}

TEST(FaceModelStoreFile, MigratesVersion4File) {
  const fs::path dir = TestDir();
  const std::string path = (dir / "v4.db").string();
  {
    store::RawDb raw(path);
    raw.Exec("BEGIN");
    for (int i = 0; i < 4; ++i) raw.Exec(store::internal::MigrationSql(i));
    raw.Exec("PRAGMA application_id = " + std::to_string(store::internal::ApplicationId()));
    raw.Exec("PRAGMA user_version = 4");
    raw.Exec("COMMIT");
    raw.Exec(
        "INSERT INTO watch_folders (folder, host, pid, started, heartbeat, stopped) VALUES "
        "('/stage', 'h', 1, 'a', 'b', 'c')");
  }
  std::unique_ptr<store::Store> store = store::OpenOrDie(path);
  EXPECT_EQ(store->schema_version(), store::Store::CurrentSchemaVersion());
  EXPECT_EQ(store->ListWatchFolders().value().size(), 1u);
  EXPECT_TRUE(store->ListFaceModels().value().empty());
  ASSERT_TRUE(store->PutFaceModel(SmallRecord("sim")).ok());
  EXPECT_EQ(store->ListFaceModels().value().size(), 1u);
}

// The simulator's face model files in a fresh folder.
fs::path SimFace(const fs::path& dir) {
  const Status s = sim::WriteDefaultFaceModel(dir.string());
  EXPECT_TRUE(s.ok()) << s.message();
  return dir;
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

TEST(FaceModels, SimulatorFaceFitsTheDatabaseAndDeformsItsTakes) {
  const fs::path dir = TestDir();
  std::unique_ptr<store::Store> store = store::OpenOrDie(IngestedCopy(dir));
  const fs::path face = SimFace(dir);
  const NeutralFace neutral = EstimateNeutralFace(*store).value();
  EXPECT_GT(neutral.takes, 0);
  FaceModelSource source;
  source.name = "sim";
  source.mesh_path = (face / "face.glb").string();
  source.guide_path = (face / "face.correspondence.json").string();
  Result<MadeFaceModel> made = MakeFaceModel(*store, source);
  ASSERT_TRUE(made.ok()) << made.message();
  EXPECT_TRUE(made->fitted);
  // The database's neutral markers sit on the simulator's surface: within the mesh's chord
  // error and the takes' noise.
  EXPECT_LT(made->fit.rms_mm, 0.5) << made->fit.worst;
  EXPECT_EQ(made->record.blendshapes, 23);
  EXPECT_EQ(made->record.neutral.size(), neutral.positions.size());
  ASSERT_TRUE(store->PutFaceModel(made->record).ok());

  std::unique_ptr<FaceRig> rig = FaceRig::Load(*store, "sim").value();
  // The neutral face gives the neutral mesh.
  std::vector<float> vertices(rig->mesh().vertices.size());
  rig->Deform(neutral.positions.data(), vertices.data());
  double worst = 0;
  for (size_t i = 0; i < vertices.size(); ++i)
    worst = std::max(worst, double(std::abs(vertices[i] - rig->mesh().vertices[i])));
  EXPECT_LT(worst, 1e-3);
  // A take: the chin goes down when the jaw opens, as the markers do.
  const std::string take = store->ListTakes().value()[0].meta.id;
  const MarkerAnimation a = TakeAnimation(*store, take).value();
  ASSERT_GT(a.frames, 100);
  const int chin = [&] {
    const auto& names = neutral.layout.names;
    return static_cast<int>(std::find(names.begin(), names.end(), "CHIN_C") - names.begin());
  }();
  ASSERT_LT(chin, static_cast<int>(neutral.layout.names.size()));
  // The vertex nearest the chin marker's point follows it.
  const std::vector<float> points = face::SurfacePositions(rig->mesh(), rig->correspondence());
  int marker = -1;
  for (size_t p = 0; p < rig->layout_index().size(); ++p)
    if (rig->layout_index()[p] == chin) marker = static_cast<int>(p);
  ASSERT_GE(marker, 0);
  int nearest = 0;
  double best = 1e300;
  for (int v = 0; v < rig->mesh().vertex_count(); ++v) {
    double d2 = 0;
    for (int k = 0; k < 3; ++k)
      d2 += std::pow(rig->mesh().vertices[3 * v + k] - points[3 * marker + k], 2);
    if (d2 < best) best = d2, nearest = v;
  }
  double moved_marker = 0, moved_vertex = 0;
  const size_t per_frame = 3 * neutral.layout.names.size();
  for (int64_t f = 0; f < a.frames; f += 5) {
    const float* frame = a.xyz.data() + f * per_frame;
    rig->Deform(frame, vertices.data());
    double dm = 0, dv = 0;
    for (int k = 0; k < 3; ++k) {
      dm += std::pow(frame[3 * chin + k] - neutral.positions[3 * chin + k], 2);
      dv += std::pow(vertices[3 * nearest + k] - rig->mesh().vertices[3 * nearest + k], 2);
    }
    moved_marker = std::max(moved_marker, std::sqrt(dm));
    moved_vertex = std::max(moved_vertex, std::sqrt(dv));
  }
  EXPECT_GT(moved_marker, 3.0) << "the take opens the jaw";
  EXPECT_NEAR(moved_vertex, moved_marker, 0.25 * moved_marker);

  // glTF: a morph target a frame at the asked rate, read back by our reader.
  const std::vector<uint8_t> glb = ExportGlb(*rig, a, 30).value();
  const face::GltfModel back = face::ParseGltf(glb, "export", "").value();
  EXPECT_EQ(back.mesh.vertex_count(), rig->mesh().vertex_count());
  EXPECT_EQ(static_cast<int64_t>(back.blendshapes.names.size()),
            static_cast<int64_t>(std::floor(a.frames * 30.0 / a.rate_hz + 1e-9)));
  // Live Link Face: the header, a row a frame, JawOpen up when the jaw is open.
  const std::string csv = ExportLiveLink(*rig, a).value();
  std::istringstream lines(csv);
  std::string header;
  std::getline(lines, header);
  EXPECT_EQ(header.rfind("Timecode,BlendShapeCount,EyeBlinkLeft,", 0), 0u) << header.substr(0, 80);
  EXPECT_THAT(header, HasSubstr(",JawOpen,"));
  EXPECT_THAT(header, HasSubstr(",HeadYaw,HeadPitch,HeadRoll,"));
  int rows = 0;
  double jaw_max = 0;
  size_t jaw_column = 0;
  {
    std::istringstream h(header);
    std::string field;
    for (size_t i = 0; std::getline(h, field, ','); ++i)
      if (field == "JawOpen") jaw_column = i;
  }
  for (std::string line; std::getline(lines, line); ++rows) {
    std::istringstream l(line);
    std::string field;
    for (size_t i = 0; std::getline(l, field, ','); ++i)
      if (i == jaw_column) jaw_max = std::max(jaw_max, std::stod(field));
  }
  EXPECT_EQ(rows, a.frames);
  EXPECT_GT(jaw_max, 0.1);
  EXPECT_LE(jaw_max, 1.0);
}

TEST(FaceModels, BadInputIsRefusedWithItsReason) {
  const fs::path dir = TestDir();
  std::unique_ptr<store::Store> store = store::OpenOrDie(IngestedCopy(dir));
  const fs::path face = SimFace(dir);
  auto refused = [&](FaceModelSource s, const std::string& reason) {
    s.name = "bad";
    const Result<MadeFaceModel> r = MakeFaceModel(*store, s);
    ASSERT_FALSE(r.ok()) << reason;
    EXPECT_THAT(r.message(), HasSubstr(reason)) << r.message();
    EXPECT_EQ(r.message().find('\n'), std::string::npos);
  };
  WriteText(dir / "nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  refused({"", (dir / "nofaces.obj").string(), "", "", false}, "no faces");
  WriteText(dir / "mesh.stl", "solid");
  refused({"", (dir / "mesh.stl").string(), "", "", false}, ".obj, .glb or .gltf");
  const std::string mesh = (face / "face.obj").string();
  WriteText(dir / "unknown.json",
            R"({"format": "efase-face-correspondence", "version": 1,
                "markers": [{"name": "NOSE_TIP", "vertex": 1}, {"name": "EAR_L", "vertex": 2},
                            {"name": "CHIN_C", "vertex": 3}, {"name": "FH_C", "vertex": 4}]})");
  refused({"", mesh, (dir / "unknown.json").string(), "", false}, "EAR_L");
  WriteText(dir / "off.json",
            R"({"format": "efase-face-correspondence", "version": 1,
                "markers": [{"name": "NOSE_TIP", "triangle": 0, "barycentric": [0.9, 0.9]}]})");
  refused({"", mesh, (dir / "off.json").string(), "", false}, "off the mesh");
  refused({"", (dir / "missing.obj").string(), "", "", false}, "cannot read");
  EXPECT_TRUE(store->ListFaceModels().value().empty()) << "nothing half-made is stored";
}

}  // namespace
}  // namespace efase::pipeline
