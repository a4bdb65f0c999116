// Several actors in one database: each actor's own library, the combined library retargeted into
// the target actor's face, and the evaluation of one actor's held-out takes from either.

#include "synth/actors.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "sim/session.h"
#include "synth/evaluate.h"

#include "pipeline/actor_maps.h"
#include "store/store.h"
#include "tests/support/model_fixture.h"
#include "tests/support/store_fixtures.h"
#include "tests/synth/session_database.h"

namespace efase::synth {
namespace {

// Three actors, six sentences, neutral and happy, with the stage's alignment; ingested and
// rebuilt once per process.
const std::string& Database() {
  static const std::string db = [] {
    sim::SessionOptions o;
    o.sentences = 6;
    o.emotions = {devices::Emotion::kNeutral, devices::Emotion::kHappy};
    o.actors = 3;
    o.stage_alignment = true;
    o.seed = 11;
    return (testing::IngestedSession(o, "actors") / "db.sqlite").string();
  }();
  return db;
}

// The actor of a node's take ("a2_s001_happy" is actor 2's).
std::string ActorOf(const MotionNode& n) {
  return n.take.size() > 3 && n.take[0] == 'a' ? "actor " + n.take.substr(1, n.take.find('_') - 1)
                                               : "";
}

std::set<std::string> ActorsIn(const NodeLibrary& lib) {
  std::set<std::string> actors;
  for (int s = 0; s < lib.size(); ++s) {
    if (lib.node(s).candidate) actors.insert(ActorOf(lib.node(s).node));
  }
  return actors;
}

std::vector<float> Markers(const NodeLibrary& lib, const float* c) {
  const PcaBasis& b = lib.basis();
  Eigen::VectorXd x = b.mean;
  for (int d = 0; d < b.dims(); ++d) x += c[d] * b.components.row(d).transpose();
  return std::vector<float>(x.data(), x.data() + x.size());
}

TEST(Actors, OneActorsLibraryHoldsOnlyTheirNodes) {
  auto store = store::OpenOrDie(Database());
  Result<std::vector<std::string>> actors = ModelActors(*store);
  ASSERT_TRUE(actors.ok()) << actors.message();
  EXPECT_EQ(actors.value(), (std::vector<std::string>{"actor 1", "actor 2", "actor 3"}));
  int total = 0;
  for (const std::string& actor : actors.value()) {
    ActorChoice choice;
    choice.actor = actor;
    Result<ActorLibrary> lib = LoadActorLibrary(*store, choice);
    ASSERT_TRUE(lib.ok()) << lib.message();
    EXPECT_EQ(ActorsIn(*lib->library), std::set<std::string>{actor});
    EXPECT_TRUE(lib->others.empty());
    EXPECT_EQ(lib->own_candidates, lib->library->candidates());
    // Every pause node too: its take is the actor's.
    for (const int slot : lib->library->Candidates("pau")) {
      EXPECT_EQ(ActorOf(lib->library->node(slot).node), actor);
    }
    total += lib->library->candidates();
  }
  // Together they are the whole database's.
  Result<std::shared_ptr<const NodeLibrary>> all = NodeLibrary::Load(*store);
  ASSERT_TRUE(all.ok()) << all.message();
  EXPECT_EQ(total, all.value()->candidates());
  // Read again, each comes from its own snapshot, and is the same.
  ActorChoice two;
  two.actor = "actor 2";
  Result<ActorLibrary> again = LoadActorLibrary(*store, two);
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->library->from_snapshot());
  EXPECT_EQ(ActorsIn(*again->library), std::set<std::string>{"actor 2"});
}

TEST(Actors, ADatabaseOfSeveralActorsAsksWhichOne) {
  auto store = store::OpenOrDie(Database());
  Result<ActorLibrary> none = LoadActorLibrary(*store, {});
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.message().find("3 actors (actor 1, actor 2, actor 3)"), std::string::npos)
      << none.message();
  EXPECT_NE(none.message().find("--actor"), std::string::npos);
  ActorChoice unknown;
  unknown.actor = "actor 9";
  Result<ActorLibrary> bad = LoadActorLibrary(*store, unknown);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("no such actor"), std::string::npos) << bad.message();
  ActorChoice self;
  self.actor = "actor 1";
  self.combined = true;
  self.others = {"actor 1"};
  EXPECT_FALSE(LoadActorLibrary(*store, self).ok());
}

TEST(Actors, AnActorRetargetedOntoItsOwnFaceIsUnchanged) {
  auto store = store::OpenOrDie(Database());
  ActorChoice choice;
  choice.actor = "actor 2";
  Result<ActorLibrary> own = LoadActorLibrary(*store, choice);
  ASSERT_TRUE(own.ok()) << own.message();
  const NodeLibrary& lib = *own->library;
  // The frames, marker by marker.
  const std::vector<float> neutral = NeutralFace(lib);
  Result<FaceRetarget> self = FaceRetarget::Create(neutral, neutral);
  ASSERT_TRUE(self.ok()) << self.message();
  const LibraryNode& n = lib.node(lib.Candidates("aa").front());
  const std::vector<float> frame = Markers(lib, n.coefficients);
  std::vector<float> out(frame.size());
  self->Apply(frame.data(), out.data());
  for (size_t i = 0; i < out.size(); ++i) ASSERT_EQ(out[i], frame[i]) << i;
  // And a whole library into its own face: every node's coefficients as they were.
  Result<std::shared_ptr<const NodeLibrary>> again =
      CombineLibraries(own->library, {own->library}, /*own=*/false);
  ASSERT_TRUE(again.ok()) << again.message();
  ASSERT_EQ(again.value()->candidates(), lib.candidates());
  double worst = 0;
  for (int s = 0; s < lib.size(); ++s) {
    const LibraryNode& a = lib.node(s);
    if (!a.candidate || a.node.phone == "pau") continue;
    const int t = again.value()->SlotOf(a.node.id);
    ASSERT_GE(t, 0);
    const LibraryNode& b = again.value()->node(t);
    ASSERT_EQ(b.node.frames, a.node.frames);
    for (int64_t i = 0; i < a.node.frames * lib.dims(); ++i) {
      worst = std::max(worst, double(std::abs(a.coefficients[i] - b.coefficients[i])));
    }
  }
  EXPECT_LT(worst, 1e-3);  // coefficients are mm-sized; this is float rounding
}

TEST(Actors, RetargetingCarriesAnExpressionIntoTheOtherFace) {
  auto store = store::OpenOrDie(Database());
  std::map<std::string, std::shared_ptr<const NodeLibrary>> libs;
  for (const char* actor : {"actor 1", "actor 3"}) {
    ActorChoice choice;
    choice.actor = actor;
    Result<ActorLibrary> lib = LoadActorLibrary(*store, choice);
    ASSERT_TRUE(lib.ok()) << lib.message();
    libs[actor] = lib->library;
  }
  const NodeLibrary& from = *libs["actor 3"];
  const NodeLibrary& to = *libs["actor 1"];
  const std::vector<float> a = NeutralFace(from), t = NeutralFace(to);
  Result<FaceRetarget> r = FaceRetarget::Create(a, t);
  ASSERT_TRUE(r.ok()) << r.message();
  // The neutral face lands on the neutral face.
  std::vector<float> out(a.size());
  r->Apply(a.data(), out.data());
  for (size_t i = 0; i < a.size(); ++i) ASSERT_NEAR(out[i], t[i], 1e-3);
  // Actor 3's happy rest pose, retargeted, is nearer actor 1's than it was, and nearer than
  // the plain offset from one neutral face to the other.
  ASSERT_TRUE(from.rest().by_emotion.count("happy") && to.rest().by_emotion.count("happy"));
  const std::vector<float> happy_a = Markers(from, from.rest().by_emotion.at("happy").data());
  const std::vector<float> happy_t = Markers(to, to.rest().by_emotion.at("happy").data());
  r->Apply(happy_a.data(), out.data());
  double raw = 0, offset = 0, mapped = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    raw += std::pow(happy_a[i] - happy_t[i], 2);
    offset += std::pow(t[i] + (happy_a[i] - a[i]) - happy_t[i], 2);
    mapped += std::pow(out[i] - happy_t[i], 2);
  }
  EXPECT_LT(mapped, 0.2 * raw);
  EXPECT_LE(mapped, offset);
  // A face a hundredth of a millimetre off: every map is near the identity, and a frame
  // hardly moves (the maps are fitted, not short-cut).
  std::vector<float> near(a);
  for (size_t i = 0; i < near.size(); ++i)
    near[i] += 0.01f * static_cast<float>((i * 7919) % 3) - 0.01f;
  Result<FaceRetarget> close = FaceRetarget::Create(a, near);
  ASSERT_TRUE(close.ok());
  for (int k = 0; k < close->markers(); ++k) {
    for (int i = 0; i < 9; ++i) ASSERT_NEAR(close->map(k)[i], i % 4 == 0 ? 1.0 : 0.0, 0.01) << k;
  }
  close->Apply(happy_a.data(), out.data());
  for (size_t i = 0; i < a.size(); ++i) ASSERT_NEAR(out[i], happy_a[i], 0.05) << i;
  // A face 10 % larger scales every motion by 10 %.
  std::vector<float> larger(a);
  for (float& v : larger) v *= 1.1f;
  Result<FaceRetarget> grown = FaceRetarget::Create(a, larger);
  ASSERT_TRUE(grown.ok());
  for (int k = 0; k < grown->markers(); ++k) {
    const std::array<double, 9>& j = grown->map(k);
    for (int i = 0; i < 9; ++i) ASSERT_NEAR(j[i], i % 4 == 0 ? 1.1 : 0.0, 1e-4) << k;
  }
  // Different layouts, missing markers and too few markers are refused.
  EXPECT_FALSE(FaceRetarget::Create(a, std::vector<float>(a.begin(), a.end() - 3)).ok());
  std::vector<float> gap(a);
  gap[4] = std::nanf("");
  EXPECT_FALSE(FaceRetarget::Create(gap, t).ok());
  EXPECT_FALSE(FaceRetarget::Create(std::vector<float>(9, 1.0f), std::vector<float>(9, 1.0f)).ok());
}

TEST(Actors, TheCombinedLibraryHoldsEveryActorsNodesInTheTargetsFace) {
  auto store = store::OpenOrDie(Database());
  ActorChoice choice;
  choice.actor = "actor 1";
  choice.combined = true;
  Result<ActorLibrary> combined = LoadActorLibrary(*store, choice);
  ASSERT_TRUE(combined.ok()) << combined.message();
  EXPECT_EQ(combined->others, (std::vector<std::string>{"actor 2", "actor 3"}));
  EXPECT_EQ(ActorsIn(*combined->library), (std::set<std::string>{"actor 1", "actor 2", "actor 3"}));
  const NodeLibrary& own = *combined->own_library;
  // The target's own nodes are unchanged in it.
  for (int s = 0; s < own.size(); ++s) {
    const LibraryNode& a = own.node(s);
    if (!a.candidate || a.node.phone == "pau") continue;
    const LibraryNode& b = combined->library->node(combined->library->SlotOf(a.node.id));
    ASSERT_TRUE(
        std::equal(a.coefficients, a.coefficients + a.node.frames * own.dims(), b.coefficients));
  }
  // Another actor's frames now sit on the target's face: their mean is near the target's
  // mean, not their own actor's.
  auto mean_of = [](const NodeLibrary& lib, const std::string& actor) {
    std::vector<double> m(lib.dims(), 0.0);
    int64_t frames = 0;
    for (int s = 0; s < lib.size(); ++s) {
      const LibraryNode& n = lib.node(s);
      if (!n.candidate || ActorOf(n.node) != actor) continue;
      for (int64_t f = 0; f < n.node.frames; ++f) {
        for (int d = 0; d < lib.dims(); ++d) m[d] += n.coefficients[f * lib.dims() + d];
      }
      frames += n.node.frames;
    }
    for (double& v : m) v /= static_cast<double>(std::max<int64_t>(frames, 1));
    return m;
  };
  ActorChoice two;
  two.actor = "actor 2";
  Result<ActorLibrary> alone = LoadActorLibrary(*store, two);
  ASSERT_TRUE(alone.ok());
  const std::vector<double> target = mean_of(own, "actor 1");
  const std::vector<double> moved = mean_of(*combined->library, "actor 2");
  const std::vector<double> before = mean_of(*alone->library, "actor 2");
  double to_target = 0, before_to_target = 0;
  for (size_t d = 0; d < target.size(); ++d) {
    to_target += std::pow(moved[d] - target[d], 2);
    before_to_target += std::pow(before[d] - target[d], 2);
  }
  EXPECT_LT(to_target, 0.1 * before_to_target);
  // The others alone: no node of the target's.
  choice.own = false;
  choice.others = {"actor 3"};
  Result<ActorLibrary> others = LoadActorLibrary(*store, choice);
  ASSERT_TRUE(others.ok()) << others.message();
  EXPECT_EQ(ActorsIn(*others->library), std::set<std::string>{"actor 3"});
}

TEST(Actors, EachActorHasAMapOfTheirOwn) {
  auto store = store::OpenOrDie(Database());
  // The phone with the most frames.
  Result<std::vector<store::PhonemeMapSummary>> maps = store->ListMaps();
  ASSERT_TRUE(maps.ok() && !maps->empty());
  const std::string phone =
      std::max_element(maps->begin(), maps->end(), [](const auto& a, const auto& b) {
        return a.points < b.points;
      })->phone;
  Result<std::optional<store::PhonemeMap>> stored = store->LoadMap(phone, false);
  ASSERT_TRUE(stored.ok() && stored->has_value());
  Result<store::PhonemeMap> own = pipeline::ActorMap(*store, phone, "actor 2");
  ASSERT_TRUE(own.ok()) << own.message();
  std::printf("/%s/: stored map %lld frames in %d parts; actor 2's %lld frames in %d parts\n",
              phone.c_str(),
              static_cast<long long>((*stored)->points()),
              (*stored)->isomap.components,
              static_cast<long long>(own->points()),
              own->isomap.components);
  // Only the actor's frames, about a third of the stored map's, and not the islands of three
  // faces.
  std::map<int64_t, std::string> take_of;
  Result<std::vector<MotionNode>> nodes = store->ListNodes(phone);
  ASSERT_TRUE(nodes.ok()) << nodes.message();
  for (const MotionNode& n : *nodes) take_of[n.id] = n.take;
  for (int64_t id : own->nodes) ASSERT_EQ(take_of.at(id).rfind("a2_", 0), 0u) << id;
  EXPECT_LT(own->points(), (*stored)->points() / 2);
  EXPECT_GE((*stored)->isomap.components, 3);
  EXPECT_LT(own->isomap.components, (*stored)->isomap.components);
  EXPECT_FALSE(own->png.empty());
  EXPECT_EQ(own->version, store->ModelGeneration().value());
  // Made again, it keeps where its points were: unchanged, the same map; with a node deleted
  // (on a copy of the database), the others stay put.
  std::vector<uint64_t> keys;
  for (size_t i = 0; i < own->nodes.size(); ++i) {
    keys.push_back(pipeline::FrameKey(take_of.at(own->nodes[i]), own->frames[i]));
  }
  Result<store::PhonemeMap> again = pipeline::ActorMap(*store, phone, "actor 2", {}, &*own, keys);
  ASSERT_TRUE(again.ok()) << again.message();
  EXPECT_EQ(again->coordinates, own->coordinates);
  const std::filesystem::path copy = pipeline::TestDir() / "edited.sqlite";
  std::filesystem::copy_file(Database(), copy);
  auto edited = store::OpenOrDie(copy.string());
  ASSERT_TRUE(edited->SetNodeDeleted(own->nodes.front(), true, "test", "").ok());
  Result<store::PhonemeMap> after = pipeline::ActorMap(*edited, phone, "actor 2", {}, &*own, keys);
  ASSERT_TRUE(after.ok()) << after.message();
  ASSERT_LT(after->points(), own->points());
  std::map<std::pair<int64_t, int32_t>, std::array<double, 2>> was;
  for (int64_t i = 0; i < own->points(); ++i) {
    was[{own->nodes[i], own->frames[i]}] = {own->coordinates(i, 0), own->coordinates(i, 1)};
  }
  const double extent = own->view.x1 - own->view.x0;
  double moved = 0;
  for (int64_t i = 0; i < after->points(); ++i) {
    const auto& p = was.at({after->nodes[i], after->frames[i]});
    moved = std::max(moved,
                     std::hypot(after->coordinates(i, 0) - p[0], after->coordinates(i, 1) - p[1]));
  }
  EXPECT_LT(moved, 0.1 * extent) << "the map turned or jumped";
  Result<store::PhonemeMap> none = pipeline::ActorMap(*store, phone, "actor 9");
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.message().find("has no phoneme-Isomap"), std::string::npos);
}

std::map<std::string, MethodScore> ByMethod(const std::vector<MethodScore>& scores) {
  std::map<std::string, MethodScore> m;
  for (const MethodScore& s : scores) m[s.method] = s;
  return m;
}

TEST(Actors, EvaluationOfOneActorFromOwnCombinedAndOtherLibraries) {
  auto store = store::OpenOrDie(Database());
  EvalOptions options;
  options.takes = {"a2_s001_neutral", "a2_s002_happy"};
  Result<EvalReport> own = Evaluate(*store, options);
  ASSERT_TRUE(own.ok()) << own.message();
  EXPECT_EQ(own->actor, "actor 2");
  EXPECT_EQ(own->own_sentences_total, 4);
  EXPECT_EQ(own->library_nodes, own->own_nodes);

  options.actors.actor = "actor 2";
  options.actors.combined = true;
  Result<EvalReport> combined = Evaluate(*store, options);
  ASSERT_TRUE(combined.ok()) << combined.message();
  EXPECT_EQ(combined->others, (std::vector<std::string>{"actor 1", "actor 3"}));
  EXPECT_GT(combined->library_nodes, 2 * own->library_nodes);

  options.actors.own = false;
  options.actors.others = {"actor 1"};
  Result<EvalReport> other = Evaluate(*store, options);
  ASSERT_TRUE(other.ok()) << other.message();
  EXPECT_EQ(other->own_nodes, 0);
  // The held-out sentences are left out of every actor's nodes.
  ActorChoice a1;
  a1.actor = "actor 1";
  LibraryOptions without;
  without.exclude_sentences = other->excluded_sentences;
  Result<ActorLibrary> a1_lib = LoadActorLibrary(*store, a1, without);
  ASSERT_TRUE(a1_lib.ok());
  EXPECT_EQ(other->library_nodes, a1_lib->library->candidates());
  // Another actor's nodes in this face do better than motionless.
  const auto other_m = ByMethod(other->mean);
  EXPECT_LT(other_m.at("dp").rmse_mm, other_m.at("average_face").rmse_mm);

  // Half the actor's own data: fewer own nodes.
  options.actors = {};
  options.own_share = 0.5;
  Result<EvalReport> half = Evaluate(*store, options);
  ASSERT_TRUE(half.ok()) << half.message();
  EXPECT_EQ(half->own_sentences, 2);
  EXPECT_LT(half->own_nodes, own->own_nodes);
  options.own_share = 0;
  EXPECT_FALSE(Evaluate(*store, options).ok());
  // Held-out takes of two actors are refused.
  options.own_share = 1;
  options.takes = {"a1_s001_neutral", "a2_s001_neutral"};
  Result<EvalReport> mixed = Evaluate(*store, options);
  ASSERT_FALSE(mixed.ok());
  EXPECT_NE(mixed.message().find("several actors"), std::string::npos);
}

}  // namespace
}  // namespace efase::synth
