// Head-motion removal on simulated sessions, measured against their ground truth.

#include "ingest/head_motion.h"

#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "sim/session.h"

#include "tests/ingest/session_metrics.h"
#include "tests/ingest/session_truth.h"
#include "tests/support/matchers.h"
#include "tests/support/sim_session.h"

namespace efase::ingest {
namespace {

using testing::Percentile;
using testing::ReadSessionTakes;
using testing::SessionTake;

const std::vector<SessionTake>& Session() { return testing::SmallSession(); }

std::vector<const devices::Take*> RawTakes() {
  std::vector<const devices::Take*> out;
  for (const SessionTake& t : Session()) out.push_back(&t.raw);
  return out;
}

// How far marker `name`'s true head-frame position ranges over the takes, the largest of its
// three coordinates' ranges (mm).
double TrueRange(const std::vector<SessionTake>& takes, const std::string& name) {
  double worst = 0;
  for (const SessionTake& t : takes) {
    const int i = *t.truth.layout.Find(name);
    for (int k = 0; k < 3; ++k) {
      double lo = 1e9, hi = -1e9;
      for (int64_t f = 0; f < t.truth.frames(); ++f) {
        lo = std::min<double>(lo, t.truth.frame(f)[3 * i + k]);
        hi = std::max<double>(hi, t.truth.frame(f)[3 * i + k]);
      }
      worst = std::max(worst, hi - lo);
    }
  }
  return worst;
}

TEST(HeadModel, FindsTheSkullMarkers) {
  Result<HeadModel> model = BuildHeadModel(RawTakes(), {});
  ASSERT_TRUE(model.ok()) << model.message();
  // Every chosen marker really is still in the head's frame: its true position varies little.
  EXPECT_GE(model->rigid.size(), 4u);
  for (const std::string& name : model->rigid) {
    const double worst = TrueRange(Session(), name);
    std::printf("rigid marker %s: true range %.3f mm\n", name.c_str(), worst);
    EXPECT_LT(worst, 0.5) << name;
  }
  const std::set<std::string> skull = {"FH_C", "FH_L", "FH_R", "NB", "TMP_L", "TMP_R"};
  int on_skull = 0;
  for (const std::string& name : model->rigid) on_skull += skull.count(name) ? 1 : 0;
  EXPECT_GE(on_skull, 3);
  EXPECT_NE(std::find(model->rigid.begin(), model->rigid.end(), model->origin), model->rigid.end());
  const size_t origin = static_cast<size_t>(
      std::find(model->rigid.begin(), model->rigid.end(), model->origin) - model->rigid.begin());
  for (int k = 0; k < 3; ++k) EXPECT_EQ(model->reference[origin][k], 0.0);
  for (double s : model->spread_mm) EXPECT_LT(s, 0.5);
  EXPECT_GT(model->frames_used, 1000);
}

TEST(HeadModel, JsonRoundTrip) {
  Result<HeadModel> model = BuildHeadModel(RawTakes(), {});
  ASSERT_TRUE(model.ok()) << model.message();
  Result<HeadModel> back = HeadModel::FromJson(model->ToJson());
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->rigid, model->rigid);
  EXPECT_EQ(back->reference, model->reference);
  EXPECT_EQ(back->origin, model->origin);
  EXPECT_FALSE(HeadModel::FromJson("{\"rigid\": []}").ok());
  EXPECT_FALSE(HeadModel::FromJson("not json").ok());
  // A frame count that is no int is refused, not converted (the session fuzzer's finding).
  nlohmann::json j = nlohmann::json::parse(model->ToJson());
  for (const nlohmann::json& bad : {nlohmann::json(2.2e128),
                                    nlohmann::json(2.5),
                                    nlohmann::json(-1),
                                    nlohmann::json(uint64_t{1} << 63)}) {
    j["frames_used"] = bad;
    const Result<HeadModel> refused = HeadModel::FromJson(j.dump());
    ASSERT_FALSE(refused.ok()) << bad;
    EXPECT_THAT(refused.message(), HasSubstr("frames_used")) << refused.message();
  }
}

TEST(HeadModel, ChosenOrigin) {
  HeadModelOptions o;
  o.origin = "NB";
  Result<HeadModel> model = BuildHeadModel(RawTakes(), o);
  ASSERT_TRUE(model.ok()) << model.message();
  EXPECT_EQ(model->origin, "NB");
  o.origin = "LIP_U";
  Result<HeadModel> bad = BuildHeadModel(RawTakes(), o);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.message(), HasSubstr("LIP_U")) << bad.message();
}

TEST(HeadModel, Errors) {
  EXPECT_FALSE(BuildHeadModel({}, {}).ok());
  devices::Take empty = Session()[0].raw;
  empty.xyz.clear();
  EXPECT_FALSE(BuildHeadModel({&empty}, {}).ok());
  HeadModelOptions o;
  o.min_rigid = 2;
  EXPECT_FALSE(BuildHeadModel(RawTakes(), o).ok());
  // The middle of both lips and a corner, which move against each other: no rigid set.
  devices::Take lips = Session()[0].raw;
  std::vector<int> keep;
  for (int m = 0; m < lips.markers(); ++m) {
    const std::string& name = lips.layout.names[static_cast<size_t>(m)];
    if (name == "ULO_C" || name == "LLO_C" || name == "LC_L") {
      keep.push_back(m);
    }
  }
  ASSERT_EQ(keep.size(), 3u);
  devices::Take only;
  only.meta = lips.meta;
  for (int m : keep) only.layout.names.push_back(lips.layout.names[static_cast<size_t>(m)]);
  for (int64_t f = 0; f < lips.frames(); ++f) {
    for (int m : keep)
      only.xyz.insert(only.xyz.end(), lips.frame(f) + 3 * m, lips.frame(f) + 3 * m + 3);
  }
  Result<HeadModel> none = BuildHeadModel({&only}, {});
  ASSERT_FALSE(none.ok());
  EXPECT_THAT(none.message(), HasSubstr("rigid")) << none.message();
}

struct Removed {
  std::vector<std::vector<HeadPose>> poses;
  std::vector<FloatBuffer> head;
  std::vector<PoseFitStats> stats;
};

Removed RemoveAll(const HeadModel& model) {
  Removed out;
  for (const SessionTake& t : Session()) {
    FloatBuffer head;
    std::vector<SampleEdit> edits;
    PoseFitStats stats;
    Result<std::vector<HeadPose>> poses = RemoveHeadMotion(t.raw, model, {}, head, edits, &stats);
    EXPECT_TRUE(poses.ok()) << poses.message();
    if (!poses.ok()) continue;
    out.poses.push_back(std::move(*poses));
    out.head.push_back(std::move(head));
    out.stats.push_back(stats);
  }
  return out;
}

TEST(RemoveHeadMotion, RotationMatchesTruth) {
  Result<HeadModel> model = BuildHeadModel(RawTakes(), {});
  ASSERT_TRUE(model.ok()) << model.message();
  const Removed r = RemoveAll(*model);
  ASSERT_EQ(r.poses.size(), Session().size());
  std::vector<const std::vector<HeadPose>*> est, truth;
  for (size_t k = 0; k < r.poses.size(); ++k) {
    est.push_back(&r.poses[k]);
    truth.push_back(&Session()[k].poses);
  }
  const std::vector<double> errors = testing::RotationErrorsDeg(est, truth);
  const double median = Percentile(errors, 50), p99 = Percentile(errors, 99);
  std::printf("head rotation error over %zu frames: median %.4f deg, p99 %.4f deg, max %.4f deg\n",
              errors.size(),
              median,
              p99,
              Percentile(errors, 100));
  RecordProperty("rotation_median_deg", std::to_string(median));
  RecordProperty("rotation_p99_deg", std::to_string(p99));
  EXPECT_LT(median, 0.3);
  EXPECT_LT(p99, 1.0);
}

TEST(RemoveHeadMotion, HeadFrameMarkersMatchTruth) {
  Result<HeadModel> model = BuildHeadModel(RawTakes(), {});
  ASSERT_TRUE(model.ok()) << model.message();
  const Removed r = RemoveAll(*model);
  ASSERT_EQ(r.head.size(), Session().size());
  std::vector<const FloatBuffer*> est;
  std::vector<const devices::Take*> truth;
  for (size_t k = 0; k < r.head.size(); ++k) {
    est.push_back(&r.head[k]);
    truth.push_back(&Session()[k].truth);
  }
  const devices::MarkerLayout& layout = Session()[0].raw.layout;
  const testing::Alignment a = testing::AlignToTruth(est, layout, truth);
  std::vector<double> errors;
  for (size_t k = 0; k < r.head.size(); ++k) {
    const SessionTake& t = Session()[k];
    for (int m = 0; m < layout.size(); ++m) {
      const std::string& name = layout.names[static_cast<size_t>(m)];
      if (!testing::Reliable(name)) continue;
      for (int64_t f = 0; f < t.raw.frames(); ++f) {
        bool swapped = false;
        for (const testing::TruthSwap& s : t.swaps) {
          swapped = swapped || ((s.a == name || s.b == name) && f >= s.first && f <= s.last);
        }
        if (swapped) continue;
        const double e = testing::ErrorMm(a, r.head[k], layout, f, m, t.truth);
        if (!std::isnan(e)) errors.push_back(e);
      }
    }
  }
  const double rms = testing::Rms(errors);
  std::printf("head-frame marker error (raw noise included) over %zu samples: RMS %.3f mm\n",
              errors.size(),
              rms);
  EXPECT_LT(rms, 0.5);
}

// Three actors of different face shapes, two sentences each: generated once.
const std::vector<SessionTake>& ThreeActors() {
  static const std::vector<SessionTake> takes = [] {
    const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                      ("efase_head_actors_" + std::to_string(::getpid()));
    sim::SessionOptions o;
    o.out_dir = dir.string();
    o.sentences = 2;
    o.emotions = {devices::Emotion::kNeutral, devices::Emotion::kHappy};
    o.actors = 3;
    o.seed = 5;
    Result<sim::SessionSummary> made = sim::GenerateSession(o);
    EXPECT_TRUE(made.ok()) << made.message();
    std::vector<SessionTake> read = ReadSessionTakes(dir);
    std::error_code ignored;
    std::filesystem::remove_all(dir, ignored);
    return read;
  }();
  return takes;
}

// Per actor, the median and 99th percentile of the head rotation error (degrees).
std::map<std::string, std::pair<double, double>> RotationErrorsByActor(const HeadModel& model) {
  std::map<std::string, std::vector<std::vector<HeadPose>>> poses;
  std::map<std::string, std::vector<const std::vector<HeadPose>*>> truth;
  for (const SessionTake& t : ThreeActors()) {
    FloatBuffer head;
    std::vector<SampleEdit> edits;
    Result<std::vector<HeadPose>> p = RemoveHeadMotion(t.raw, model, {}, head, edits);
    EXPECT_TRUE(p.ok()) << p.message();
    if (!p.ok()) continue;
    poses[t.raw.meta.actor].push_back(std::move(*p));
    truth[t.raw.meta.actor].push_back(&t.poses);
  }
  std::map<std::string, std::pair<double, double>> out;
  for (auto& [actor, est] : poses) {
    std::vector<const std::vector<HeadPose>*> e;
    for (const std::vector<HeadPose>& p : est) e.push_back(&p);
    const std::vector<double> errors = testing::RotationErrorsDeg(e, truth[actor]);
    out[actor] = {Percentile(errors, 50), Percentile(errors, 99)};
  }
  return out;
}

TEST(HeadModel, EachActorIsMeasuredOnTheirOwnFace) {
  std::vector<const devices::Take*> raw;
  for (const SessionTake& t : ThreeActors()) raw.push_back(&t.raw);
  ASSERT_EQ(raw.size(), 12u);
  Result<HeadModel> model = BuildHeadModel(raw, {});
  ASSERT_TRUE(model.ok()) << model.message();
  // Every actor has a shape of the same rigid markers; the faces differ, so the shapes do.
  ASSERT_EQ(model->actors.size(), 3u);
  EXPECT_EQ(model->ReferenceOf("actor 1"), model->reference);
  double apart = 0;
  for (size_t i = 0; i < model->rigid.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      apart = std::max(
          apart, std::abs(model->actors.at("actor 1")[i][k] - model->actors.at("actor 3")[i][k]));
    }
  }
  EXPECT_GT(apart, 1.0);
  // Only markers that stay still in every actor's head frame are rigid ones.
  for (const std::string& name : model->rigid)
    EXPECT_LT(TrueRange(ThreeActors(), name), 0.5) << name;
  // Pooled as one face, the distances vary with the face and the poses come out worse.
  std::vector<devices::Take> pooled;
  for (const devices::Take* t : raw) pooled.push_back(*t), pooled.back().meta.actor = "";
  std::vector<const devices::Take*> pooled_takes;
  for (const devices::Take& t : pooled) pooled_takes.push_back(&t);
  Result<HeadModel> one = BuildHeadModel(pooled_takes, {});
  ASSERT_TRUE(one.ok()) << one.message();
  one->actors.clear();
  const auto pooled_errors = RotationErrorsByActor(*one);
  for (const auto& [actor, e] : RotationErrorsByActor(*model)) {
    std::printf("%s: head rotation error median %.4f deg, p99 %.4f deg (pooled: %.4f, %.4f)\n",
                actor.c_str(),
                e.first,
                e.second,
                pooled_errors.at(actor).first,
                pooled_errors.at(actor).second);
    EXPECT_LT(e.first, 0.3) << actor;
    EXPECT_LT(e.second, 1.0) << actor;
    EXPECT_GT(pooled_errors.at(actor).first, 2 * e.first) << actor;
  }
  // The shapes survive the database's settings.
  Result<HeadModel> back = HeadModel::FromJson(model->ToJson());
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->actors, model->actors);
}

TEST(HeadModel, TakesOfNoActorGoWithTheFirstActor) {
  std::vector<devices::Take> takes;
  for (const SessionTake& t : ThreeActors()) {
    takes.push_back(t.raw);
    if (takes.back().meta.actor == "actor 3") takes.back().meta.actor = "";
  }
  std::vector<const devices::Take*> raw;
  for (const devices::Take& t : takes) raw.push_back(&t);
  Result<HeadModel> model = BuildHeadModel(raw, {});
  ASSERT_TRUE(model.ok()) << model.message();
  EXPECT_EQ(model->actors.size(), 2u);
  EXPECT_FALSE(model->actors.count(""));
  EXPECT_EQ(model->ReferenceOf(""), model->reference);
  // With no actor named at all, one shape for all, as before actors had any.
  for (devices::Take& t : takes) t.meta.actor = "";
  Result<HeadModel> none = BuildHeadModel(raw, {});
  ASSERT_TRUE(none.ok()) << none.message();
  EXPECT_TRUE(none->actors.empty());
  EXPECT_FALSE(HeadModel::FromJson(none->ToJson())->actors.size());
}

TEST(HeadModel, AnActorWhoComesLaterGetsTheirShape) {
  std::vector<const devices::Take*> first, later;
  for (const SessionTake& t : ThreeActors()) {
    (t.raw.meta.actor == "actor 2" ? later : first).push_back(&t.raw);
  }
  Result<HeadModel> model = BuildHeadModel(first, {});
  ASSERT_TRUE(model.ok()) << model.message();
  ASSERT_EQ(model->actors.size(), 2u);
  ASSERT_TRUE(AddActorShape(*model, "actor 2", later, {}).ok());
  ASSERT_EQ(model->actors.size(), 3u);
  const auto errors = RotationErrorsByActor(*model);
  EXPECT_LT(errors.at("actor 2").first, 0.3);
  EXPECT_LT(errors.at("actor 2").second, 1.0);
  // A take without the rigid markers is refused, and names the marker.
  devices::Take bare = *later.front();
  bare.layout.names[static_cast<size_t>(*bare.layout.Find(model->rigid.front()))] = "X";
  const Status missing = AddActorShape(*model, "actor 4", {&bare}, {});
  EXPECT_FALSE(missing.ok());
  EXPECT_NE(missing.message().find(model->rigid.front()), std::string::npos);
}

TEST(RemoveHeadMotion, ToleratesMissingAndSwappedRigidMarkers) {
  Result<HeadModel> model = BuildHeadModel(RawTakes(), {});
  ASSERT_TRUE(model.ok()) << model.message();
  const SessionTake& t = Session()[1];
  devices::Take take = t.raw;
  const int m = take.markers();
  const int a = *take.layout.Find(model->rigid[0]);
  const int b = *take.layout.Find(model->rigid[1]);
  const int c = *take.layout.Find(model->rigid[2]);
  // Frames 20..39: two rigid markers exchanged; frames 60..69: all rigid markers missing.
  for (int64_t f = 20; f < 40; ++f) {
    for (int k = 0; k < 3; ++k)
      std::swap(take.xyz[(f * m + a) * 3 + k], take.xyz[(f * m + b) * 3 + k]);
  }
  for (int64_t f = 60; f < 70; ++f) {
    for (const std::string& name : model->rigid) {
      const int i = *take.layout.Find(name);
      for (int k = 0; k < 3; ++k) take.xyz[(f * m + i) * 3 + k] = NAN;
    }
  }
  // Frame 0: another pair exchanged, with no previous frame to start from.
  for (int k = 0; k < 3; ++k) std::swap(take.xyz[a * 3 + k], take.xyz[c * 3 + k]);
  FloatBuffer head;
  std::vector<SampleEdit> edits;
  PoseFitStats stats;
  Result<std::vector<HeadPose>> poses = RemoveHeadMotion(take, *model, {}, head, edits, &stats);
  ASSERT_TRUE(poses.ok()) << poses.message();
  ASSERT_EQ(edits.size(), 1u);
  EXPECT_EQ(edits[0].kind, EditKind::kPoseInterpolated);
  EXPECT_EQ(edits[0].first, 60);
  EXPECT_EQ(edits[0].last, 69);
  EXPECT_EQ(stats.interpolated, 10);
  EXPECT_GE(stats.outliers, 40);
  // Compared with the untouched take's poses: the same within noise.
  FloatBuffer head0;
  std::vector<SampleEdit> edits0;
  Result<std::vector<HeadPose>> reference = RemoveHeadMotion(t.raw, *model, {}, head0, edits0);
  ASSERT_TRUE(reference.ok());
  const std::vector<double> errors = testing::RotationErrorsDeg({&*poses}, {&*reference});
  EXPECT_LT(Percentile(errors, 100), 0.5);
}

TEST(RemoveHeadMotion, Errors) {
  Result<HeadModel> model = BuildHeadModel(RawTakes(), {});
  ASSERT_TRUE(model.ok()) << model.message();
  devices::Take take = Session()[0].raw;
  take.layout.names[static_cast<size_t>(*take.layout.Find(model->rigid[0]))] = "OTHER";
  FloatBuffer head;
  std::vector<SampleEdit> edits;
  Result<std::vector<HeadPose>> missing = RemoveHeadMotion(take, *model, {}, head, edits);
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(missing.message(), HasSubstr(model->rigid[0])) << missing.message();
  devices::Take blind = Session()[0].raw;
  for (float& v : blind.xyz) v = NAN;
  EXPECT_FALSE(RemoveHeadMotion(blind, *model, {}, head, edits).ok());
  PoseFitOptions bad;
  bad.min_markers = 2;
  EXPECT_FALSE(RemoveHeadMotion(Session()[0].raw, *model, bad, head, edits).ok());
}

}  // namespace
}  // namespace efase::ingest
