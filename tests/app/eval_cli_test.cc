// efase eval: held-out takes of a simulated session (tests/app/synth_cli_support.h) synthesized
// and measured against their capture, from the database and from the session alone, with
// the baselines, plots, and bad input.

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/app/cli_support.h"
#include "tests/app/synth_cli_support.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace testing;

// The four takes of one sentence held out: the search beats the baselines on the lips.
TEST(EvalCli, HeldOutSentence) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path db = SynthDatabase();
  const std::vector<std::string> takes = TakesOf("s001");
  ASSERT_EQ(takes.size(), 4u);
  const std::string before = testing::Slurp(db);
  const auto run = Efase({"eval",
                          "--db",
                          db.string(),
                          "--takes",
                          Joined(takes),
                          "--session",
                          (SynthSessionDir() / "session.json").string(),
                          "--plot",
                          (dir / "plots").string(),
                          "--json"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(testing::Slurp(db), before) << "eval wrote to the database";
  const json r = json::parse(run.out);
  EXPECT_EQ(r["excluded_sentences"], json::array({"s001"}));
  EXPECT_EQ(r["markers"].size(), 90u);
  EXPECT_EQ(r["per_marker"].size(), 90u);
  EXPECT_FALSE(r["lip_markers"].empty());
  // The library: every node but those of the held-out sentence.
  const json nodes = RunJson({"db", "nodes", "--db", db.string(), "--json"});
  int64_t kept = 0;
  for (const json& n : nodes) kept += n["sentence"] != "s001" && !n["deleted"].get<bool>();
  EXPECT_EQ(r["library_nodes"], kept);
  ASSERT_EQ(r["takes"].size(), 4u);
  for (size_t i = 0; i < takes.size(); ++i) {
    const json& t = r["takes"][i];
    EXPECT_EQ(t["take"], takes[i]);
    EXPECT_EQ(t["sentence"], "s001");
    for (const char* m : {"dp", "dp_pauses", "dp_no_pvc", "greedy", "random", "average_face"}) {
      EXPECT_TRUE(t["methods"].contains(m)) << m;
    }
    const fs::path png = dir / "plots" / (takes[i] + ".png");
    EXPECT_EQ(t["plot"], png.string());
    EXPECT_EQ(testing::Slurp(png).substr(1, 3), "PNG") << png;
  }
  const json& mean = r["mean"];
  const double dp = mean["dp"]["lip_rmse_mm"].get<double>();
  EXPECT_GT(dp, 0);
  EXPECT_LT(dp, mean["average_face"]["lip_rmse_mm"].get<double>());
  EXPECT_LT(dp, mean["random"]["lip_rmse_mm"].get<double>());
  EXPECT_LT(mean["dp"]["rmse_mm"].get<double>(), mean["average_face"]["rmse_mm"].get<double>());
  // Measured 0.73 for s001 (0.69 to 0.86 over the six sentences) with five sentences left to
  // choose from; the motionless face has none.
  EXPECT_GT(mean["dp"]["lip_vertical_correlation"].get<double>(), 0.65);
  EXPECT_EQ(mean["average_face"]["lip_vertical_correlation"].get<double>(), 0.0);
}

// Takes only in the session (not ingested) are measured against their ground truth.
TEST(EvalCli, TakesOnlyInTheSession) {
  const fs::path db = FiveSentenceDatabase();
  const std::vector<std::string> takes = TakesOf("s006");
  ASSERT_EQ(takes.size(), 4u);
  const std::string ids = takes[0] + "," + takes[3];
  const json stats = RunJson({"db", "stats", "--db", db.string(), "--json"});
  const json r = RunJson({"eval",
                          "--db",
                          db.string(),
                          "--takes",
                          ids,
                          "--session",
                          (SynthSessionDir() / "session.json").string(),
                          "--json"});
  ASSERT_TRUE(r.is_object());
  EXPECT_EQ(r["excluded_sentences"], json::array({"s006"}));
  EXPECT_EQ(r["library_nodes"], stats["nodes"]);  // nothing of s006 to leave out
  ASSERT_EQ(r["takes"].size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    const json& t = r["takes"][i];
    const json truth = RunJson(
        {"inspect",
         (SynthSessionDir() / SynthSessionTake(t["take"])["truth"]["c3d"].get<std::string>())
             .string(),
         "--json"});
    EXPECT_EQ(t["frames"], truth["frames"]);
    EXPECT_TRUE(t["plot"].is_null());
    EXPECT_LT(t["methods"]["dp"]["lip_rmse_mm"].get<double>(),
              t["methods"]["average_face"]["lip_rmse_mm"].get<double>());
  }
  EXPECT_LT(r["mean"]["dp"]["lip_rmse_mm"].get<double>(),
            r["mean"]["random"]["lip_rmse_mm"].get<double>());
  // Without the session the takes are nowhere.
  const auto lost = Efase({"eval", "--db", db.string(), "--takes", ids});
  EXPECT_EQ(lost.exit_code, 2);
  EXPECT_TRUE(lost.out.empty());
  EXPECT_THAT(lost.err,
              HasSubstr("\"" + takes[0] + "\" is neither in the database nor in the session"))
      << lost.err;
}

TEST(EvalCli, BadInput) {
  const fs::path dir = testing::CreateTestDir();
  const std::string db = SynthDatabase().string();
  ExpectOneErrorLine(Efase({"eval", "--db", db, "--takes", "nosuch"}), "\"nosuch\"");
  ExpectOneErrorLine(Efase({"eval", "--db", db, "--takes", "s001_neutral", "--markers", "A,B"}),
                     "no marker A");
  ExpectOneErrorLine(Efase({"eval", "--db", db, "--takes", "s001_neutral", "--markers", "CHK3a_R"}),
                     "--markers");
  ExpectOneErrorLine(Efase({"eval", "--db", db, "--takes", "s001_neutral", "--weights", "foo=1"}),
                     "foo");
  ExpectOneErrorLine(Efase({"eval", "--db", (dir / "none.sqlite").string(), "--takes", "x"}),
                     "none.sqlite");
  ExpectOneErrorLine(Efase({"eval",
                            "--db",
                            db,
                            "--takes",
                            "nosuch",
                            "--session",
                            (dir / "no_session.json").string()}),
                     "no_session.json");
}

}  // namespace
}  // namespace efase
