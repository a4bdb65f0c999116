// efase db: the real binary on an ingested simulated session — rebuild, stats, export (and
// scikit-learn's Isomap of the exported cluster), image, pick, nodes, delete-node, draw-node,
// and bad input.

#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "base/clock.h"
#include "database/isomap.h"

#include "store/store.h"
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

// A database of the 6-sentence simulated session, ingested and rebuilt, in a fresh folder.
fs::path BuiltDatabase(const fs::path& dir) {
  const fs::path session = testing::CachedSession(6, 17);
  const fs::path db = dir / "stage.sqlite";
  const auto ingest = Efase({"ingest", "--db", db.string(), (session / "session.json").string()});
  EXPECT_EQ(ingest.exit_code, 0) << ingest.err;
  return db;
}

std::vector<std::vector<std::string>> ReadCsv(const fs::path& path) {
  std::ifstream in(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::stringstream ss(line);
    std::string f;
    while (std::getline(ss, f, ',')) fields.push_back(f);
    rows.push_back(fields);
  }
  return rows;
}

database::Embedding Xy(const std::vector<std::vector<std::string>>& rows, int x_column) {
  database::Embedding e(static_cast<Eigen::Index>(rows.size() - 1), 2);
  for (size_t i = 1; i < rows.size(); ++i) {
    e(static_cast<Eigen::Index>(i - 1), 0) = std::stod(rows[i][x_column]);
    e(static_cast<Eigen::Index>(i - 1), 1) = std::stod(rows[i][x_column + 1]);
  }
  return e;
}

TEST(DbCli, RebuildStatsExportAndScikitLearn) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path db = BuiltDatabase(dir);
  const json r = RunJson({"db", "rebuild", "--db", db.string(), "--json"});
  EXPECT_TRUE(r["full"].get<bool>());
  EXPECT_EQ(r["takes"], 24);
  EXPECT_GE(r["pca_variance"].get<double>(), 0.985);
  EXPECT_GT(r["peak_rss_mb"].get<double>(), 10.0);  // the process's peak, frames and maps held
  const json stats = RunJson({"db", "stats", "--db", db.string(), "--json"});
  EXPECT_EQ(stats["takes"], 24);
  EXPECT_EQ(stats["nodes"], r["nodes"]);
  EXPECT_EQ(stats["pca"]["dims"], r["pca_dims"]);
  EXPECT_EQ(stats["pca"]["frame_dims"], 270);  // 90 markers
  EXPECT_GT(stats["phonemes"].get<int>(), 30);
  EXPECT_TRUE(stats["last_rebuild"]["timings"].contains("maps"));
  std::string largest;
  int64_t most = 0;
  for (const json& c : stats["clusters"]) {
    if (c["map"].is_null()) continue;
    EXPECT_EQ(c["map"]["points"], c["frames"]);
    if (c["frames"].get<int64_t>() > most) {
      most = c["frames"].get<int64_t>();
      largest = c["phoneme"].get<std::string>();
    }
  }
  const json sep = stats["emotion_separation"];
  EXPECT_GT(sep["clusters"].get<int>(), 30);
  EXPECT_GT(sep["isomap_mean"].get<double>(), 0.25);  // four emotions: chance is about 0.25
  // The exported cluster through scikit-learn's Isomap: the same map up to a similarity.
  const fs::path out = dir / largest;
  const auto exported =
      Efase({"db", "export", "--db", db.string(), "--phoneme", largest, "--out", out.string()});
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  const auto frames = ReadCsv(out / "frames.csv");
  const auto isomap = ReadCsv(out / "isomap.csv");
  ASSERT_EQ(static_cast<int64_t>(frames.size()), most + 1);
  ASSERT_EQ(frames.size(), isomap.size());
  EXPECT_EQ(frames[0][0], "node");
  EXPECT_EQ(frames[0][2], "rel_time");
  EXPECT_EQ(frames[0].size(), 3u + r["pca_dims"].get<size_t>());
  EXPECT_EQ(isomap[0], (std::vector<std::string>{"node", "x", "y"}));
  const std::string script = fs::path(EFASE_TEST_SOURCE_DIR) / "sklearn_isomap_csv.py";
  const std::string command = "/usr/bin/python3 " + testing::Quote(script) + " " +
                              testing::Quote((out / "frames.csv").string()) + " " +
                              testing::Quote((out / "sklearn.csv").string());
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  const auto sklearn = ReadCsv(out / "sklearn.csv");
  ASSERT_EQ(sklearn.size(), isomap.size());
  const auto fit = database::ProcrustesAlign(Xy(sklearn, 0), Xy(isomap, 1), true);
  ::testing::Test::RecordProperty("sklearn_relative_residual",
                                  std::to_string(fit.relative_residual));
  EXPECT_LT(fit.relative_residual, 0.01) << largest << ", " << most << " frames";
}

TEST(DbCli, ImagePickNodesDeleteAndDraw) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path db = BuiltDatabase(dir);
  ASSERT_EQ(Efase({"db", "rebuild", "--db", db.string()}).exit_code, 0);
  // The picture.
  const fs::path png = dir / "aa.png";
  const auto image =
      Efase({"db", "image", "--db", db.string(), "--phoneme", "aa", "--out", png.string()});
  ASSERT_EQ(image.exit_code, 0) << image.err;
  EXPECT_EQ(testing::Slurp(png).substr(1, 3), "PNG");
  // Nodes.
  const json nodes = RunJson({"db", "nodes", "--db", db.string(), "--phoneme", "aa", "--json"});
  ASSERT_GT(nodes.size(), 2u);
  for (const json& n : nodes) {
    EXPECT_EQ(n["phoneme"], "aa");
    EXPECT_GT(n["frames"].get<int>(), 0);
    EXPECT_TRUE(n.contains("prev") && n.contains("next") && n.contains("emotion"));
  }
  // Pick at a point of the map: that frame, weight 1.
  const fs::path out = dir / "aa";
  ASSERT_EQ(Efase({"db", "export", "--db", db.string(), "--phoneme", "aa", "--out", out.string()})
                .exit_code,
            0);
  const auto isomap = ReadCsv(out / "isomap.csv");
  const json pick = RunJson({"db",
                             "pick",
                             "--db",
                             db.string(),
                             "--phoneme",
                             "aa",
                             "--x",
                             isomap[5][1],
                             "--y",
                             isomap[5][2],
                             "--json"});
  EXPECT_FALSE(pick["snapped"].get<bool>());
  bool found = false;
  for (const json& v : pick["vertices"]) {
    if (v["weight"].get<double>() > 0.999999) {
      found = std::to_string(v["node"].get<int64_t>()) == isomap[5][0];
    }
  }
  EXPECT_TRUE(found) << pick.dump();
  EXPECT_EQ(pick["markers"].size(), 90u);
  const auto far = Efase(
      {"db", "pick", "--db", db.string(), "--phoneme", "aa", "--x", "1e6", "--y", "1e6", "--json"});
  ASSERT_EQ(far.exit_code, 0);
  EXPECT_TRUE(json::parse(far.out)["snapped"].get<bool>());
  EXPECT_THAT(far.err, HasSubstr("snapped to the nearest triangle"));
  // Delete a node: gone from the map; restore: back.
  const std::string id = std::to_string(nodes[0]["id"].get<int64_t>());
  const auto del =
      Efase({"db", "delete-node", "--db", db.string(), "--node", id, "--note", "smear"});
  ASSERT_EQ(del.exit_code, 0) << del.err;
  ASSERT_EQ(Efase({"db", "export", "--db", db.string(), "--phoneme", "aa", "--out", out.string()})
                .exit_code,
            0);
  const auto fewer = ReadCsv(out / "isomap.csv");
  EXPECT_EQ(fewer.size(), isomap.size() - nodes[0]["frames"].get<size_t>());
  for (size_t i = 1; i < fewer.size(); ++i) EXPECT_NE(fewer[i][0], id);
  ExpectOneErrorLine(Efase({"db", "delete-node", "--db", db.string(), "--node", id}), id);
  ASSERT_EQ(Efase({"db", "delete-node", "--db", db.string(), "--node", id, "--restore"}).exit_code,
            0);
  ASSERT_EQ(Efase({"db", "export", "--db", db.string(), "--phoneme", "aa", "--out", out.string()})
                .exit_code,
            0);
  EXPECT_EQ(ReadCsv(out / "isomap.csv").size(), isomap.size());
  // Draw a node between two points of the map.
  const auto draw =
      Efase({"db",
             "draw-node",
             "--db",
             db.string(),
             "--phoneme",
             "aa",
             "--points",
             isomap[1][1] + "," + isomap[1][2] + ";" + isomap[9][1] + "," + isomap[9][2],
             "--emotion",
             "sad",
             "--duration",
             "0.05"});
  ASSERT_EQ(draw.exit_code, 0) << draw.err;
  const json after = RunJson({"db", "nodes", "--db", db.string(), "--phoneme", "aa", "--json"});
  ASSERT_EQ(after.size(), nodes.size() + 1);
  EXPECT_EQ(after.back()["origin"], "drawn");
  EXPECT_EQ(after.back()["frames"], 6);
  EXPECT_EQ(after.back()["emotion"], "sad");
}

// efase db copy between two SQLite files (the PostgreSQL directions are in database_pg_test):
// every table's rows, checked; a destination with takes refused; and the rebuild lock.
TEST(DbCli, CopyAndOneRebuildAtATime) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path db = BuiltDatabase(dir);
  ASSERT_EQ(Efase({"db", "rebuild", "--db", db.string()}).exit_code, 0);
  const std::string copy = (dir / "copy.sqlite").string();
  const json report = RunJson({"db", "copy", "--from", db.string(), "--to", copy, "--json"});
  EXPECT_TRUE(report["verified"].get<bool>());
  EXPECT_GT(report["rows"].get<int64_t>(), 1000);
  bool frames = false;
  for (const json& t : report["tables"]) {
    if (t["table"] == "take_frames") frames = t["rows"].get<int64_t>() > 0;
  }
  EXPECT_TRUE(frames);
  json a = RunJson({"db", "stats", "--db", db.string(), "--json"});
  json b = RunJson({"db", "stats", "--db", copy, "--json"});
  EXPECT_EQ(a, b);
  ExpectOneErrorLine(Efase({"db", "copy", "--from", db.string(), "--to", copy}),
                     "already has takes");
  // While another process holds the rebuild lock (this test), a rebuild says who holds it.
  auto store = store::Store::Open(db.string()).value();
  {
    auto lock = store->Lock("rebuild", false).value();
    ExpectOneErrorLine(
        Efase({"db", "rebuild", "--db", db.string()}),
        "is running (efase process " + std::to_string(::getpid()) + " on " + HostName());
  }
  EXPECT_EQ(Efase({"db", "rebuild", "--db", db.string()}).exit_code, 0);
}

TEST(DbCli, BadInput) {
  const fs::path dir = testing::CreateTestDir();
  ExpectOneErrorLine(Efase({"db", "rebuild", "--db", (dir / "none.sqlite").string()}),
                     "none.sqlite");
  EXPECT_FALSE(fs::exists(dir / "none.sqlite"));
  // An empty database: the takes list works, the rebuild says what is missing.
  ASSERT_EQ(Efase({"takes", "--db", (dir / "empty.sqlite").string()}).exit_code, 0);
  ExpectOneErrorLine(Efase({"db", "rebuild", "--db", (dir / "empty.sqlite").string()}),
                     "no clean takes");
  const fs::path db = BuiltDatabase(dir);
  ExpectOneErrorLine(
      Efase({"db", "pick", "--db", db.string(), "--phoneme", "aa", "--x", "0", "--y", "0"}),
      "/aa/");
  ASSERT_EQ(Efase({"db", "rebuild", "--db", db.string()}).exit_code, 0);
  ExpectOneErrorLine(Efase({"db",
                            "image",
                            "--db",
                            db.string(),
                            "--phoneme",
                            "qq",
                            "--out",
                            (dir / "q.png").string()}),
                     "/qq/");
  ExpectOneErrorLine(Efase({"db", "delete-node", "--db", db.string(), "--node", "999999"}),
                     "999999");
  ExpectOneErrorLine(Efase({"db",
                            "draw-node",
                            "--db",
                            db.string(),
                            "--phoneme",
                            "aa",
                            "--points",
                            "1;2",
                            "--emotion",
                            "sad"}),
                     "--points");
  ExpectOneErrorLine(Efase({"db",
                            "draw-node",
                            "--db",
                            db.string(),
                            "--phoneme",
                            "aa",
                            "--points",
                            "0,0",
                            "--emotion",
                            "bored"}),
                     "bored");
  ExpectOneErrorLine(Efase({"db", "rebuild", "--db", db.string(), "--variance", "1.5"}),
                     "variance");
}

}  // namespace
}  // namespace efase
