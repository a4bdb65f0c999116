// The repetition floor of `efase eval`: a session whose lines were each captured three times,
// ingested and rebuilt; every held-out take is measured against its other captures too.

#include <cmath>
#include <filesystem>
#include <map>

#include <gtest/gtest.h>

#include "sim/session.h"
#include "synth/evaluate.h"

#include "tests/support/model_fixture.h"
#include "tests/synth/session_database.h"

namespace efase::synth {
namespace {

namespace fs = std::filesystem;

struct Repeated {
  fs::path dir;
  std::string db;
};

// Five sentences, neutral and happy, three captures each, with the stage's alignment; built
// once per process in its own folder, removed at exit.
const Repeated& Built() {
  static const Repeated built = [] {
    sim::SessionOptions o;
    o.sentences = 5;
    o.emotions = {devices::Emotion::kNeutral, devices::Emotion::kHappy};
    o.repetitions = 3;
    o.stage_alignment = true;
    o.seed = 4;
    Repeated r;
    r.dir = testing::IngestedSession(o, "floor");
    r.db = (r.dir / "db.sqlite").string();
    return r;
  }();
  return built;
}

std::map<std::string, MethodScore> ByMethod(const std::vector<MethodScore>& scores) {
  std::map<std::string, MethodScore> m;
  for (const MethodScore& s : scores) m[s.method] = s;
  return m;
}

TEST(RepetitionFloor, EveryHeldOutTakeIsMeasuredAgainstItsOtherCaptures) {
  const Repeated& r = Built();
  auto store = store::OpenOrDie(r.db);
  EvalOptions options;
  options.takes = {"s001_neutral_r1", "s002_neutral_r2"};
  Result<EvalReport> report = Evaluate(*store, options);
  ASSERT_TRUE(report.ok()) << report.message();
  ASSERT_EQ(report->takes.size(), 2u);
  for (const TakeEval& t : report->takes) {
    SCOPED_TRACE(t.take);
    ASSERT_TRUE(t.floor.has_value());
    EXPECT_EQ(t.floor_captures, 2);  // the line's two other captures, not the other emotion's
    const std::map<std::string, MethodScore> m = ByMethod(t.methods);
    // Two performances of one line are closer than any synthesis from other lines.
    EXPECT_GT(t.floor->rmse_mm, 0.05);
    EXPECT_LT(t.floor->rmse_mm, m.at("dp").rmse_mm);
    EXPECT_LT(t.floor->rmse_mm, 0.5 * m.at("average_face").rmse_mm);
    EXPECT_GT(t.floor->lip_vertical_correlation, 0.9);
    for (const auto& [name, s] : m) {
      EXPECT_NEAR(s.floor_ratio, s.rmse_mm / t.floor->rmse_mm, 1e-9) << name;
      EXPECT_GT(s.floor_ratio, 1.0) << name;
    }
    // Speech and pauses split the frames: the whole lies between its parts.
    const MethodScore& dp = m.at("dp");
    EXPECT_GT(dp.pause_rmse_mm, 0);
    EXPECT_LE(dp.rmse_mm, std::max(dp.speech_rmse_mm, dp.pause_rmse_mm) + 1e-9);
    EXPECT_GE(dp.rmse_mm, std::min(dp.speech_rmse_mm, dp.pause_rmse_mm) - 1e-9);
    // Pauses searched among the captured ones come closer to the capture than relaxing.
    EXPECT_LT(m.at("dp_pauses").pause_rmse_mm, dp.pause_rmse_mm);
  }
  ASSERT_TRUE(report->floor.has_value());
  EXPECT_EQ(report->floor_takes, 2);
  const std::map<std::string, MethodScore> mean = ByMethod(report->mean);
  EXPECT_NEAR(mean.at("dp").floor_ratio, mean.at("dp").rmse_mm / report->floor->rmse_mm, 1e-9);
  EXPECT_LT(mean.at("dp").floor_ratio, mean.at("average_face").floor_ratio);
  const std::string json = EvalJson(*report);
  EXPECT_NE(json.find("\"floor_takes\":2"), std::string::npos);
  EXPECT_NE(json.find("\"floor_captures\":2"), std::string::npos);
  EXPECT_NE(json.find("\"pause_rmse_mm\""), std::string::npos);
}

TEST(RepetitionFloor, ALineCapturedOnceHasNone) {
  // The same session's takes, one capture of each line kept.
  const Repeated& r = Built();
  const fs::path dir = pipeline::TestDir();
  fs::copy_file(r.db, dir / "once.sqlite");
  auto store = store::OpenOrDie((dir / "once.sqlite").string());
  for (const char* id : {"s001_neutral_r2", "s001_neutral_r3"}) {
    ASSERT_TRUE(store->DeleteTake(id).ok());
  }
  pipeline::RebuildOrDie(*store);
  EvalOptions options;
  options.takes = {"s001_neutral_r1", "s003_neutral_r1"};
  Result<EvalReport> report = Evaluate(*store, options);
  ASSERT_TRUE(report.ok()) << report.message();
  EXPECT_FALSE(report->takes[0].floor.has_value());
  EXPECT_EQ(report->takes[0].floor_captures, 0);
  EXPECT_EQ(report->takes[0].methods[0].floor_ratio, 0);
  ASSERT_TRUE(report->takes[1].floor.has_value());
  EXPECT_EQ(report->floor_takes, 1);  // the mean's floor is over the take that has one
}

TEST(RepetitionFloor, EveryTakeCountsOnceInTheMeanHoweverManyCapturesItHas) {
  // s001 keeps its two other captures, s005 one.
  const Repeated& r = Built();
  const fs::path dir = pipeline::TestDir();
  fs::copy_file(r.db, dir / "fewer.sqlite");
  auto store = store::OpenOrDie((dir / "fewer.sqlite").string());
  ASSERT_TRUE(store->DeleteTake("s005_neutral_r3").ok());
  pipeline::RebuildOrDie(*store);
  EvalOptions options;
  options.takes = {"s001_neutral_r1", "s005_neutral_r1"};
  Result<EvalReport> report = Evaluate(*store, options);
  ASSERT_TRUE(report.ok()) << report.message();
  const TakeEval& a = report->takes[0];
  const TakeEval& b = report->takes[1];
  ASSERT_TRUE(a.floor && b.floor && report->floor);
  EXPECT_EQ(a.floor_captures, 2);
  EXPECT_EQ(b.floor_captures, 1);
  // The mean floor weighs each take by its frames (every marker of every frame is there).
  const double fa = static_cast<double>(a.frames), fb = static_cast<double>(b.frames);
  const double expected = std::sqrt(
      (fa * a.floor->rmse_mm * a.floor->rmse_mm + fb * b.floor->rmse_mm * b.floor->rmse_mm) /
      (fa + fb));
  EXPECT_NEAR(report->floor->rmse_mm, expected, 0.01 * expected);
}

TEST(RepetitionFloor, TheSessionsOwnCapturesCountForATakeOnlyInTheSession) {
  const Repeated& r = Built();
  const fs::path dir = pipeline::TestDir();
  fs::copy_file(r.db, dir / "copy.sqlite");
  auto store = store::OpenOrDie((dir / "copy.sqlite").string());
  ASSERT_TRUE(store->DeleteTake("s004_neutral_r1").ok());
  pipeline::RebuildOrDie(*store);
  EvalOptions options;
  options.takes = {"s004_neutral_r1"};
  options.session_path = (r.dir / "session" / "session.json").string();
  Result<EvalReport> report = Evaluate(*store, options);
  ASSERT_TRUE(report.ok()) << report.message();
  ASSERT_TRUE(report->takes[0].floor.has_value());
  EXPECT_EQ(report->takes[0].floor_captures, 2);  // r2 and r3, from the session's truth
  EXPECT_LT(report->takes[0].floor->rmse_mm, report->takes[0].methods[0].rmse_mm);
}

}  // namespace
}  // namespace efase::synth
