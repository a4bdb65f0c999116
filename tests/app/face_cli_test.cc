// efase face: the real binary on an ingested simulated session — the simulator's face added
// (fitted, guided by its correspondence), listed, a take exported as glTF and as Live Link Face
// CSV, a motion file exported, the model removed, and bad input.

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "face/gltf.h"
#include "tests/app/cli_support.h"
#include "tests/support/matchers.h"
#include "tests/support/sim_session.h"
#include "tests/support/test_support.h"

namespace efase {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Efase;
using testing::ExpectOneErrorLine;
using testing::RunJson;

TEST(FaceCli, AddListExportRemove) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path session = testing::CachedSession(3, 11);
  const std::string db = (dir / "stage.sqlite").string();
  ASSERT_EQ(Efase({"ingest", "--db", db, (session / "session.json").string()}).exit_code, 0);
  const fs::path face = session / "face";
  const json added = RunJson({"face",
                              "add",
                              "--db",
                              db,
                              "--name",
                              "sim",
                              "--mesh",
                              (face / "face.obj").string(),
                              "--guide",
                              (face / "face.correspondence.json").string(),
                              "--json"});
  EXPECT_TRUE(added["fitted"].get<bool>());
  EXPECT_LT(added["fit"]["rms_mm"].get<double>(), 0.5);
  EXPECT_EQ(added["blendshapes"], 0) << "an OBJ has none";
  // The glTF of the same face brings its blendshapes; the text report says the fit.
  const testing::CommandRun again = Efase({"face",
                                           "add",
                                           "--db",
                                           db,
                                           "--name",
                                           "sim",
                                           "--mesh",
                                           (face / "face.glb").string(),
                                           "--guide",
                                           (face / "face.correspondence.json").string()});
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_THAT(again.out, HasSubstr("23 blendshapes")) << again.out;
  EXPECT_THAT(again.out, HasSubstr("mm RMS from the surface")) << again.out;
  const json list = RunJson({"face", "list", "--db", db, "--json"});
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0]["name"], "sim");
  EXPECT_EQ(list[0]["blendshapes"], 23);

  const json takes = RunJson({"takes", "--db", db, "--json"});
  const std::string take = takes[0]["id"];
  const std::string glb = (dir / "take.glb").string();
  const json exported = RunJson({"face",
                                 "export",
                                 "--db",
                                 db,
                                 "--model",
                                 "sim",
                                 "--take",
                                 take,
                                 "--out",
                                 glb,
                                 "--rate",
                                 "30",
                                 "--json"});
  EXPECT_EQ(exported["format"], "gltf");
  EXPECT_DOUBLE_EQ(exported["rate"].get<double>(), 30);
  Result<face::GltfModel> back = face::ReadGltf(glb);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(static_cast<int64_t>(back->blendshapes.names.size()),
            exported["frames"].get<int64_t>());
  EXPECT_EQ(back->mesh.vertex_count(), list[0]["vertices"].get<int>());
  const std::string csv = (dir / "take.csv").string();
  ASSERT_EQ(Efase({"face", "export", "--db", db, "--model", "sim", "--take", take, "--out", csv})
                .exit_code,
            0);
  std::ifstream in(csv);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("Timecode,BlendShapeCount,EyeBlinkLeft", 0), 0u);
  // A motion file in the database layout (here the take's clean markers as C3D).
  const std::string c3d = (dir / "clean.c3d").string();
  ASSERT_EQ(
      Efase({"export", "--db", db, "--take", take, "--stage", "clean", "--out", c3d}).exit_code, 0);
  const json motion = RunJson({"face",
                               "export",
                               "--db",
                               db,
                               "--model",
                               "sim",
                               "--motion",
                               c3d,
                               "--out",
                               (dir / "motion.glb").string(),
                               "--json"});
  EXPECT_GT(motion["frames"].get<int64_t>(), exported["frames"].get<int64_t>());

  ASSERT_EQ(Efase({"face", "remove", "--db", db, "--name", "sim"}).exit_code, 0);
  EXPECT_TRUE(RunJson({"face", "list", "--db", db, "--json"}).empty());
}

TEST(FaceCli, BadInput) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path session = testing::CachedSession(3, 11);
  const std::string db = (dir / "stage.sqlite").string();
  ASSERT_EQ(Efase({"ingest", "--db", db, (session / "session.json").string()}).exit_code, 0);
  std::ofstream(dir / "flat.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  ExpectOneErrorLine(
      Efase({"face", "add", "--db", db, "--name", "x", "--mesh", (dir / "flat.obj").string()}),
      "no faces");
  std::ofstream(dir / "c.json")
      << R"({"format": "efase-face-correspondence", "version": 1, "markers": [{"name": "EAR", "vertex": 0}]})";
  ExpectOneErrorLine(Efase({"face",
                            "add",
                            "--db",
                            db,
                            "--name",
                            "x",
                            "--mesh",
                            (session / "face" / "face.obj").string(),
                            "--correspondence",
                            (dir / "c.json").string()}),
                     "EAR");
  ExpectOneErrorLine(Efase({"face",
                            "export",
                            "--db",
                            db,
                            "--model",
                            "nobody",
                            "--take",
                            "x",
                            "--out",
                            (dir / "a.glb").string()}),
                     "nobody");
  ExpectOneErrorLine(Efase({"face",
                            "export",
                            "--db",
                            db,
                            "--model",
                            "sim",
                            "--take",
                            "x",
                            "--out",
                            (dir / "a.txt").string()}),
                     "FILE.glb");
  EXPECT_TRUE(RunJson({"face", "list", "--db", db, "--json"}).empty());
}

}  // namespace
}  // namespace efase
