// Synthesis on a real motion database: a simulated session of ten sentences in four emotions,
// ingested and rebuilt once for this binary.

#include "synth/synthesizer.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <tuple>

#include <gtest/gtest.h>

#include "devices/motion_file.h"
#include "synth/evaluate.h"
#include "synth/export.h"

#include "pipeline/importer.h"
#include "store/alignments.h"
#include "tests/support/matchers.h"
#include "tests/support/model_fixture.h"
#include "tests/support/sim_session.h"

namespace efase::synth {
namespace {

namespace fs = std::filesystem;
using store::OpenOrDie;
using store::Store;

// The session's folder in this process' temporary space, removed at exit.
struct Scratch {
  fs::path dir = fs::temp_directory_path() / ("efase_synth_" + std::to_string(::getpid()));
  Scratch() { fs::create_directories(dir); }
  ~Scratch() {
    std::error_code ignored;
    fs::remove_all(dir, ignored);
  }
};

// The rebuilt database, shared read-only by the tests.
const std::string& BuiltPath() {
  static Scratch scratch;
  static const std::string path = [] {
    const fs::path& dir = scratch.dir;
    const std::string db = (dir / "stage.sqlite").string();
    auto store = OpenOrDie(db);
    const fs::path session = testing::CachedSession(10, 3) / "session.json";
    auto items = pipeline::ItemsFromSession(session.string());
    EXPECT_TRUE(items.ok()) << items.message();
    auto report = pipeline::ImportTakes(*store, items.value(), {});
    EXPECT_TRUE(report.ok()) << report.message();
    pipeline::RebuildOrDie(*store);
    return db;
  }();
  return path;
}

struct Built {
  std::unique_ptr<Store> store;
  std::shared_ptr<const NodeLibrary> library;
};

Built Open(const LibraryOptions& options = {}) {
  Built b;
  b.store = OpenOrDie(BuiltPath());
  auto lib = NodeLibrary::Load(*b.store, options);
  EXPECT_TRUE(lib.ok()) << lib.message();
  if (lib.ok()) b.library = lib.value();
  return b;
}

// A take's own alignment and emotion as synthesis input.
SynthesisInput InputOf(Store& store, const std::string& take) {
  SynthesisInput in;
  in.phones = store::LoadAlignmentRevision(store, take, 0).value().phones;
  const auto summaries = store.ListTakes().value();
  for (const auto& s : summaries) {
    if (s.meta.id == take && s.meta.emotion) {
      in.emotions = {{std::string(devices::EmotionName(*s.meta.emotion)), 0, in.phones.back().end}};
    }
  }
  return in;
}

std::string FirstTake(Store& store) {
  const std::vector<store::TakeSummary> takes = store.ListTakes().value();
  return takes.front().meta.id;
}

TEST(Synthesizer, HeldOutSentencesComeCloseToTheirCapture) {
  Built b = Open();
  // Every sentence in turn, its four takes held out.
  const std::vector<store::TakeSummary> takes = b.store->ListTakes().value();
  std::set<std::string> sentences;
  for (const auto& t : takes) sentences.insert(t.meta.sentence_id);
  ASSERT_GE(sentences.size(), 3u);
  int checked = 0;
  for (const std::string& sentence : sentences) {
    EvalOptions options;
    for (const auto& t : takes) {
      if (t.meta.sentence_id == sentence) options.takes.push_back(t.meta.id);
    }
    auto report = Evaluate(*b.store, options);
    ASSERT_TRUE(report.ok()) << report.message();
    ASSERT_EQ(report->excluded_sentences, std::vector<std::string>{sentence});
    std::map<std::string, MethodScore> m;
    for (const MethodScore& s : report->mean) m[s.method] = s;
    SCOPED_TRACE(sentence);
    EXPECT_LT(m["dp"].lip_rmse_mm, 0.6 * m["average_face"].lip_rmse_mm);
    EXPECT_LT(m["dp"].lip_rmse_mm, m["random"].lip_rmse_mm);
    EXPECT_LT(m["dp"].lip_rmse_mm, m["greedy"].lip_rmse_mm);
    EXPECT_GT(m["dp"].lip_vertical_correlation, 0.8);
    EXPECT_LE(m["dp"].cost, m["greedy"].cost + 1e-6);  // the optimum costs no more
    ++checked;
    if (checked == 3) break;
  }
}

TEST(Synthesizer, ATakeOnlyInTheSessionIsMeasuredAgainstItsGroundTruth) {
  // The same take evaluated from the database and, with the take deleted from a copy, from
  // the session's ground truth (brought into the database's head frame): the figures agree.
  Built b = Open();
  EvalOptions options;
  options.takes = {"s002_sad"};
  auto from_db = Evaluate(*b.store, options);
  ASSERT_TRUE(from_db.ok()) << from_db.message();
  const fs::path dir = pipeline::TestDir();
  fs::copy_file(BuiltPath(), dir / "copy.sqlite");
  auto copy = OpenOrDie((dir / "copy.sqlite").string());
  ASSERT_TRUE(copy->DeleteTake("s002_sad").ok());
  pipeline::RebuildOrDie(*copy);
  options.session_path = (testing::CachedSession(10, 3) / "session.json").string();
  options.plot_dir = (dir / "plots").string();
  auto from_session = Evaluate(*copy, options);
  ASSERT_TRUE(from_session.ok()) << from_session.message();
  EXPECT_TRUE(fs::exists(dir / "plots" / "s002_sad.png"));
  const MethodScore& a = from_db->mean[0];
  const MethodScore& c = from_session->mean[0];
  ASSERT_EQ(a.method, "dp");
  EXPECT_NEAR(c.lip_rmse_mm, a.lip_rmse_mm, 0.2 * a.lip_rmse_mm);
  EXPECT_NEAR(c.lip_vertical_correlation, a.lip_vertical_correlation, 0.05);
  ASSERT_EQ(from_session->mean.back().method, "average_face");
  EXPECT_LT(c.lip_rmse_mm, 0.6 * from_session->mean.back().lip_rmse_mm);
  options.takes = {"nosuch"};
  auto missing = Evaluate(*copy, options);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.message(), "take \"nosuch\" is neither in the database nor in the session");
}

TEST(Synthesizer, ConstraintsAppearAtTheirIndexAndReuseTheMatrices) {
  Built b = Open();
  SynthesisInput in = InputOf(*b.store, FirstTake(*b.store));
  Synthesizer synth(b.library);
  auto free = synth.Synthesize(in);
  ASSERT_TRUE(free.ok()) << free.message();
  EXPECT_GT(free->timings.matrices_computed, 0);
  // Constrain three utterances to the most expensive-to-reach node of their phone.
  std::vector<int> indices;
  for (const ChosenNode& c : free->path) {
    if (c.node != 0 && indices.size() < 3 && c.index % 3 == 1) indices.push_back(c.index);
  }
  ASSERT_EQ(indices.size(), 3u);
  for (int index : indices) {
    const std::vector<int>& slots = b.library->Candidates(in.phones[index].label);
    ASSERT_GE(slots.size(), 2u);
    int64_t other = b.library->node(slots.back()).node.id;
    if (other == free->path[index].node) other = b.library->node(slots.front()).node.id;
    in.constraints[index] = other;
  }
  auto constrained = synth.Synthesize(in);
  ASSERT_TRUE(constrained.ok()) << constrained.message();
  EXPECT_EQ(constrained->timings.matrices_computed, 0);
  for (const auto& [index, node] : in.constraints) {
    EXPECT_EQ(constrained->path[index].node, node);
    EXPECT_TRUE(constrained->path[index].constrained);
  }
  EXPECT_GE(constrained->cost.total, free->cost.total - 1e-6);
  // A node of another phone cannot stand for the utterance.
  const int index = indices[0];
  for (int slot = 0; slot < b.library->size(); ++slot) {
    if (b.library->node(slot).node.phone != in.phones[index].label) {
      in.constraints[index] = b.library->node(slot).node.id;
      break;
    }
  }
  auto wrong = synth.Synthesize(in);
  ASSERT_FALSE(wrong.ok());
  EXPECT_THAT(wrong.message(), HasSubstr("but phone " + std::to_string(index) + " is /"))
      << wrong.message();
}

TEST(Synthesizer, EmotionModifiersChooseNodesOfTheirEmotion) {
  Built b = Open();
  SynthesisInput in = InputOf(*b.store, FirstTake(*b.store));
  const double end = in.phones.back().end;
  in.emotions = {{"angry", 0, end / 2}, {"sad", end / 2, end}};
  Synthesizer synth(b.library);
  auto s = synth.Synthesize(in);
  ASSERT_TRUE(s.ok()) << s.message();
  int matched = 0, spoken = 0;
  for (const ChosenNode& c : s->path) {
    if (c.node == 0) continue;
    ++spoken;
    const double middle = 0.5 * (c.start_s + c.end_s);
    EXPECT_EQ(c.target_emotion, middle < end / 2 ? "angry" : "sad");
    matched += c.emotion == c.target_emotion;
  }
  EXPECT_GE(matched, spoken * 9 / 10);
  // Synthesized again with other emotions: no transition matrix computed again.
  in.emotions = {{"happy", 0, end}};
  auto again = synth.Synthesize(in);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->timings.matrices_computed, 0);
  // Intervals that stop before the phrase does are refused.
  in.emotions = {{"happy", 0, end / 2}};
  auto short_intervals = synth.Synthesize(in);
  ASSERT_FALSE(short_intervals.ok());
  EXPECT_THAT(short_intervals.message(), HasSubstr("extend the last interval"));
}

TEST(Synthesizer, RecommendationsRankEveryCandidateByItsBestPath) {
  Built b = Open();
  SynthesisInput in = InputOf(*b.store, FirstTake(*b.store));
  Synthesizer synth(b.library);
  auto s = synth.Synthesize(in);
  ASSERT_TRUE(s.ok());
  int index = 0;
  while (s->path[index].node == 0) ++index;
  ++index;
  while (s->path[index].node == 0) ++index;
  auto r = synth.Recommend(in, index, 0.5);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->nodes.size(), b.library->Candidates(in.phones[index].label).size());
  EXPECT_NEAR(r->best_cost, s->cost.total, 1e-3 * (1 + s->cost.total));
  EXPECT_TRUE(r->nodes.front().chosen);
  EXPECT_EQ(r->nodes.front().node, s->path[index].node);
  for (size_t i = 1; i < r->nodes.size(); ++i) EXPECT_GE(r->nodes[i].cost, r->nodes[i - 1].cost);
  // Constraining a recommended node gives exactly its recommended cost.
  const Recommendation& pick = r->nodes[r->nodes.size() / 2];
  in.constraints[index] = pick.node;
  auto constrained = synth.Synthesize(in);
  ASSERT_TRUE(constrained.ok());
  EXPECT_NEAR(constrained->cost.total, pick.cost, 1e-3 * (1 + pick.cost));
  // Context-correct and time-correct, checked against the nodes themselves.
  const std::string prev = in.phones[index - 1].label, next = in.phones[index + 1].label;
  for (const Recommendation& rec : r->nodes) {
    const MotionNode& n = b.library->node(b.library->SlotOf(rec.node)).node;
    EXPECT_EQ(rec.context_correct, n.prev_phone == prev && n.next_phone == next);
    const double t = database::RelativeTime(n, rec.time_correct_frame, b.library->rate_hz());
    for (int64_t f = 0; f < n.frames; ++f) {
      EXPECT_LE(std::abs(t - 0.5),
                std::abs(database::RelativeTime(n, f, b.library->rate_hz()) - 0.5) + 1e-12);
    }
  }
  EXPECT_FALSE(synth.Recommend(in, 0, 0.5).ok());  // a pause
}

TEST(Synthesizer, ThePrunedSearchChoosesWhatTheDenseOneDoes) {
  // The same session twice, over dense matrices and with the pruned search (as a library too
  // big for the matrices is searched): the same nodes, costs and recommendations.
  Built b = Open();
  SynthesisInput in = InputOf(*b.store, FirstTake(*b.store));
  SynthesisOptions pruned_options;
  pruned_options.dense_pairs = 0;
  Synthesizer dense(b.library), pruned(b.library, pruned_options);
  const auto nodes = [](const Synthesis& s) {
    std::vector<int64_t> out;
    for (const ChosenNode& c : s.path) out.push_back(c.node);
    return out;
  };
  for (int round = 0; round < 3; ++round) {
    auto d = dense.Synthesize(in);
    auto p = pruned.Synthesize(in);
    ASSERT_TRUE(d.ok() && p.ok());
    EXPECT_EQ(d->timings.search, "dense");
    EXPECT_EQ(p->timings.search, "pruned");
    EXPECT_EQ(p->timings.matrices_computed, 0);
    EXPECT_EQ(nodes(*p), nodes(*d)) << "round " << round;
    EXPECT_NEAR(p->cost.total, d->cost.total, 1e-4 * (1 + d->cost.total));
    int index = static_cast<int>(in.phones.size()) / 2 + round;
    while (d->path[index].node == 0) ++index;
    auto rd = dense.Recommend(in, index, 0.5);
    auto rp = pruned.Recommend(in, index, 0.5);
    ASSERT_TRUE(rd.ok() && rp.ok());
    ASSERT_EQ(rp->nodes.size(), rd->nodes.size());
    for (size_t i = 0; i < rd->nodes.size(); ++i) {
      EXPECT_NEAR(rp->nodes[i].cost, rd->nodes[i].cost, 1e-3 * (1 + rd->nodes[i].cost));
    }
    // The next round: the third recommendation constrained, the emotion changed.
    in.constraints[index] = rd->nodes[2].node;
    in.emotions = {{round % 2 ? "sad" : "angry", 0, in.phones.back().end}};
  }
  // Options set again (as a server does with every request) keep the passes; other transition
  // weights drop them.
  ASSERT_TRUE(pruned.Synthesize(in).ok());
  pruned.SetOptions(pruned_options);
  EXPECT_EQ(pruned.Synthesize(in)->timings.steps_computed, 0);
  SynthesisOptions smoother = pruned_options;
  smoother.costs.smoothing = 2;
  pruned.SetOptions(smoother);
  EXPECT_GT(pruned.Synthesize(in)->timings.steps_computed, 0);
}

TEST(Synthesizer, EmotionsPreparedAheadAreReadOffTheKeptPasses) {
  Built b = Open();
  SynthesisInput in = InputOf(*b.store, FirstTake(*b.store));
  SynthesisOptions pruned_options;
  pruned_options.dense_pairs = 0;
  Synthesizer dense(b.library), pruned(b.library, pruned_options);
  in.emotions = {{"neutral", 0, in.phones.back().end}};
  ASSERT_TRUE(pruned.Synthesize(in).ok());
  // Stopped after three steps: three steps done, kept.
  int asked = 0;
  EXPECT_EQ(pruned.PrepareEmotions(in, [&] { return ++asked <= 3; }), 3);
  // Then all of them; the neutral passes were there already.
  EXPECT_GT(pruned.PrepareEmotions(in, [] { return true; }), 0);
  EXPECT_EQ(pruned.PrepareEmotions(in, [] { return true; }), 0);
  for (const char* emotion : {"happy", "angry", "sad", "neutral"}) {
    in.emotions = {{emotion, 0, in.phones.back().end}};
    auto p = pruned.Synthesize(in);
    auto d = dense.Synthesize(in);
    ASSERT_TRUE(p.ok() && d.ok());
    EXPECT_EQ(p->timings.steps_computed, 0) << emotion;
    EXPECT_NEAR(p->cost.total, d->cost.total, 1e-4 * (1 + d->cost.total)) << emotion;
    for (size_t i = 0; i < p->path.size(); ++i) EXPECT_EQ(p->path[i].node, d->path[i].node);
  }
  // Over dense matrices there is nothing to prepare.
  EXPECT_EQ(dense.PrepareEmotions(in, [] { return true; }), 0);
}

TEST(Synthesizer, DeletedNodesAreNeverChosen) {
  const fs::path dir = pipeline::TestDir();
  const fs::path db = dir / "copy.sqlite";
  fs::copy_file(BuiltPath(), db);
  auto store = OpenOrDie(db.string());
  SynthesisInput in = InputOf(*store, FirstTake(*store));
  auto lib = NodeLibrary::Load(*store).value();
  Synthesizer synth(lib);
  const Synthesis before = synth.Synthesize(in).value();
  std::set<int64_t> gone;
  for (const ChosenNode& c : before.path) {
    if (c.node != 0 && gone.size() < 4) gone.insert(c.node);
  }
  for (int64_t id : gone) ASSERT_TRUE(store->SetNodeDeleted(id, true, "test", "contaminated").ok());
  auto reloaded = NodeLibrary::Load(*store).value();
  Synthesizer again(reloaded);
  const Synthesis after = again.Synthesize(in).value();
  for (const ChosenNode& c : after.path) EXPECT_EQ(gone.count(c.node), 0u) << c.node;
  // Constraining a deleted node is a clear error.
  in.constraints[before.path[1].index] = *gone.begin();
  int index = 0;
  for (const ChosenNode& c : before.path) {
    if (c.node == *gone.begin()) index = c.index;
  }
  in.constraints = {{index, *gone.begin()}};
  auto refused = again.Synthesize(in);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(refused.message(), HasSubstr("is deleted")) << refused.message();
}

int SlotOfCheck(const NodeLibrary& lib, int64_t id) { return lib.SlotOf(id); }

// Every node, frame, feature and rest pose of two libraries, and what they were read from.
void ExpectSameLibrary(const NodeLibrary& a, const NodeLibrary& b) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.dims(), b.dims());
  EXPECT_EQ(a.rate_hz(), b.rate_hz());
  EXPECT_EQ(a.variance(), b.variance());
  EXPECT_EQ(a.velocity_variance(), b.velocity_variance());
  EXPECT_EQ(a.generation(), b.generation());
  EXPECT_EQ(a.candidates(), b.candidates());
  EXPECT_EQ(a.Phones(), b.Phones());
  for (const std::string& phone : a.Phones()) EXPECT_EQ(a.Candidates(phone), b.Candidates(phone));
  const int stride = a.signature_size() + 5 * a.dims();
  for (int s = 0; s < a.size(); ++s) {
    const LibraryNode& x = a.node(s);
    const LibraryNode& y = b.node(s);
    EXPECT_EQ(x.node.id, y.node.id);
    EXPECT_EQ(std::tie(x.node.take,
                       x.node.sentence,
                       x.node.phone,
                       x.node.prev_phone,
                       x.node.next_phone,
                       x.node.emotion),
              std::tie(y.node.take,
                       y.node.sentence,
                       y.node.phone,
                       y.node.prev_phone,
                       y.node.next_phone,
                       y.node.emotion));
    EXPECT_EQ(std::tie(x.node.first_frame,
                       x.node.frames,
                       x.node.pred,
                       x.node.succ,
                       x.node.start_s,
                       x.node.end_s,
                       x.node.sub_sentence,
                       x.node.position,
                       x.node.deleted,
                       x.node.alignment_revision),
              std::tie(y.node.first_frame,
                       y.node.frames,
                       y.node.pred,
                       y.node.succ,
                       y.node.start_s,
                       y.node.end_s,
                       y.node.sub_sentence,
                       y.node.position,
                       y.node.deleted,
                       y.node.alignment_revision));
    EXPECT_EQ(std::tie(x.predecessor, x.prev_phone, x.next_phone, x.candidate),
              std::tie(y.predecessor, y.prev_phone, y.next_phone, y.candidate));
    ASSERT_EQ(SlotOfCheck(a, x.node.id), s);
    EXPECT_TRUE(
        std::equal(x.coefficients, x.coefficients + x.node.frames * a.dims(), y.coefficients));
    EXPECT_TRUE(std::equal(a.signature(s), a.signature(s) + stride, b.signature(s)));
  }
  EXPECT_EQ(a.rest().overall, b.rest().overall);
  EXPECT_EQ(a.rest().by_emotion, b.rest().by_emotion);
}

TEST(Synthesizer, TheLibrarySnapshotHoldsWhatTheStoreDoes) {
  const fs::path dir = pipeline::TestDir();
  const fs::path db = dir / "copy.sqlite";
  fs::copy_file(BuiltPath(), db);
  const fs::path snapshot = NodeLibrary::SnapshotPath(db.string());
  EXPECT_EQ(snapshot, fs::path(db.string() + "-library"));
  auto store = OpenOrDie(db.string());
  // The first reader reads the store and leaves the snapshot; the next one reads that.
  auto from_store = NodeLibrary::Load(*store).value();
  EXPECT_FALSE(from_store->from_snapshot());
  ASSERT_TRUE(fs::exists(snapshot));
  auto mapped = NodeLibrary::Load(*store).value();
  EXPECT_TRUE(mapped->from_snapshot());
  ExpectSameLibrary(*from_store, *mapped);
  // The same synthesis from either.
  const SynthesisInput in = InputOf(*store, FirstTake(*store));
  Synthesizer a(from_store), b(mapped);
  EXPECT_EQ(a.Synthesize(in)->coefficients, b.Synthesize(in)->coefficients);
  // The bytes in memory: read with their digest or with none, refused with another one or
  // with a header that is not a snapshot's.
  {
    std::ifstream file(snapshot, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(file)), {});
    std::shared_ptr<unsigned char> copy(
        static_cast<unsigned char*>(std::aligned_alloc(64, (bytes.size() + 63) / 64 * 64)),
        std::free);
    std::memcpy(copy.get(), bytes.data(), bytes.size());
    auto any = NodeLibrary::FromSnapshot(copy, copy.get(), bytes.size(), nullptr);
    ASSERT_NE(any, nullptr);
    EXPECT_EQ(any->size(), from_store->size());
    const NodeLibrary::Digest wrong{1, 2};
    EXPECT_EQ(NodeLibrary::FromSnapshot(copy, copy.get(), bytes.size(), &wrong), nullptr);
    EXPECT_EQ(NodeLibrary::FromSnapshot(copy, copy.get(), bytes.size() - 1, nullptr), nullptr);
    copy.get()[12] ^= 1;  // the byte order
    EXPECT_EQ(NodeLibrary::FromSnapshot(copy, copy.get(), bytes.size(), nullptr), nullptr);
  }
  // Options other than the defaults read the store.
  LibraryOptions other;
  other.signature_samples = 3;
  EXPECT_FALSE(NodeLibrary::Load(*store, other).value()->from_snapshot());
  // A cut file, or one of another database, is read around and written again.
  const auto bytes = fs::file_size(snapshot);
  fs::resize_file(snapshot, bytes / 2);
  auto after_cut = NodeLibrary::Load(*store).value();
  EXPECT_FALSE(after_cut->from_snapshot());
  ExpectSameLibrary(*from_store, *after_cut);
  EXPECT_EQ(fs::file_size(snapshot), bytes);
  EXPECT_TRUE(NodeLibrary::Load(*store).value()->from_snapshot());
  // A node deleted moves the model's generation: the snapshot is stale until read again.
  const int64_t gone = from_store->node(from_store->Candidates("ay").front()).node.id;
  ASSERT_TRUE(store->SetNodeDeleted(gone, true, "test", "contaminated").ok());
  auto fresh = NodeLibrary::Load(*store).value();
  EXPECT_FALSE(fresh->from_snapshot());
  EXPECT_TRUE(fresh->node(fresh->SlotOf(gone)).node.deleted);
  auto again = NodeLibrary::Load(*store).value();
  EXPECT_TRUE(again->from_snapshot());
  ExpectSameLibrary(*fresh, *again);
  EXPECT_FALSE(again->node(again->SlotOf(gone)).candidate);
}

TEST(Synthesizer, OutputIsTimedToThePhonesAndExports) {
  Built b = Open();
  SynthesisInput in = InputOf(*b.store, FirstTake(*b.store));
  Synthesizer synth(b.library);
  const Synthesis s = synth.Synthesize(in).value();
  const double end = in.phones.back().end;
  EXPECT_EQ(s.take.frames(), static_cast<int64_t>(std::ceil(end * 120 - 1e-6)));
  EXPECT_EQ(s.take.layout.names, b.library->layout().names);
  EXPECT_EQ(s.path.size(), in.phones.size());
  for (float v : s.take.xyz) ASSERT_TRUE(std::isfinite(v));
  const fs::path dir = pipeline::TestDir();
  for (const char* ext : {".c3d", ".trc", ".csv"}) {
    const fs::path out = dir / (std::string("out") + ext);
    ASSERT_TRUE(WriteSynthesis(out.string(), s).ok());
    EXPECT_GT(fs::file_size(out), 1000u);
  }
  auto back = devices::ReadMotionFile((dir / "out.c3d").string());
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->frames(), s.take.frames());
  EXPECT_EQ(back->layout.names, s.take.layout.names);
  EXPECT_NEAR(back->frame(10)[4], s.take.frame(10)[4], 1e-3);
  // Another output rate gives the same motion on another grid.
  SynthesisOptions o;
  o.concat.rate_hz = 60;
  Synthesizer at60(b.library, o);
  const Synthesis s60 = at60.Synthesize(in).value();
  EXPECT_EQ(s60.take.frames(), static_cast<int64_t>(std::ceil(end * 60 - 1e-6)));
  EXPECT_EQ(s60.path.size(), s.path.size());
}

TEST(MarkerWeights, RegionsAreFoundByTheMarkersNames) {
  CostOptions o;
  EXPECT_FALSE(o.HasMarkerWeights());
  ASSERT_TRUE(ParseCostWeights("lips=3, jaw=2,cheeks=0.5,brows=0", o).ok());
  EXPECT_TRUE(o.HasMarkerWeights());
  devices::MarkerLayout layout;
  layout.names = {"ULO_C",
                  "LLI_C",
                  "LC_L",
                  "CHIN_C",
                  "JAW_R",
                  "ML_C",
                  "CHK3a_R",
                  "NL1_L",
                  "BR2_L",
                  "NOSE_TIP",
                  "FH_C"};
  EXPECT_EQ(o.MarkerWeights(layout), (std::vector<double>{3, 3, 3, 2, 2, 2, 0.5, 0.5, 0, 1, 1}));
  Status bad = ParseCostWeights("lip=2", o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("lips, jaw, cheeks or brows"), std::string::npos);
  EXPECT_FALSE(ParseCostWeights("lips=-1", o).ok());
  CostOptions a, b;
  b.lips = 2;
  EXPECT_FALSE(a.SameTransitions(b));  // kept matrices are measured with the weights
  EXPECT_FALSE(a.SameMarkerWeights(b));
}

TEST(MarkerWeights, FeaturesMeasureTheWeightedDistanceOfTheMarkers) {
  Built b = Open();
  const NodeLibrary& base = *b.library;
  const int markers = base.layout().size(), k = base.dims();
  // All ones: the features are the library's own (the transform is a rotation at most).
  auto same = NodeLibrary::Weighted(b.library, std::vector<double>(markers, 1.0));
  ASSERT_TRUE(same.ok()) << same.message();
  auto squared = [k](const float* x, const float* y) {
    double d = 0;
    for (int i = 0; i < k; ++i) d += (double(x[i]) - y[i]) * (double(x[i]) - y[i]);
    return d;
  };
  const int u = 3, v = base.size() / 2;
  EXPECT_NEAR(squared((*same)->first(u), (*same)->first(v)),
              squared(base.first(u), base.first(v)),
              1e-4 * squared(base.first(u), base.first(v)));
  // Lips three times: the distance of two first frames is their markers' weighted distance,
  // scaled as the model's spread is.
  CostOptions o;
  o.lips = 3;
  const std::vector<double> w = o.MarkerWeights(base.layout());
  auto lips = NodeLibrary::Weighted(b.library, w);
  ASSERT_TRUE(lips.ok()) << lips.message();
  const Eigen::MatrixXd& c = base.basis().components;
  Eigen::VectorXd dc(k);
  const double sigma = std::sqrt(base.variance());
  for (int i = 0; i < k; ++i) dc[i] = (double(base.first(u)[i]) - base.first(v)[i]) * sigma;
  const Eigen::VectorXd dx = c.transpose() * dc;
  double weighted = 0, kept = 0, trace = 0;
  for (int m = 0; m < markers; ++m) weighted += w[m] * dx.segment<3>(3 * m).squaredNorm();
  for (int i = 0; i < k; ++i) {
    double mii = 0;
    for (int j = 0; j < c.cols(); ++j) mii += c(i, j) * c(i, j) * w[j / 3];
    kept += base.basis().eigenvalues[i];
    trace += mii * base.basis().eigenvalues[i];
  }
  const double expected = weighted * (kept / trace) / base.variance();
  EXPECT_NEAR(squared((*lips)->first(u), (*lips)->first(v)), expected, 1e-3 * expected);
  EXPECT_GT(std::fabs(expected - squared(base.first(u), base.first(v))), 1e-3 * expected);
  // The velocities keep their mean square over the nodes.
  double v_base = 0, v_lips = 0;
  for (int slot = 0; slot < base.size(); ++slot) {
    const std::vector<float> zero(k, 0.0f);
    v_base += squared(base.first_velocity(slot), zero.data());
    v_lips += squared((*lips)->first_velocity(slot), zero.data());
  }
  EXPECT_NEAR(v_lips, v_base, 0.05 * v_base);
  // Everything but the features is the library's.
  EXPECT_EQ((*lips)->size(), base.size());
  EXPECT_EQ((*lips)->node(v).coefficients, base.node(v).coefficients);
  EXPECT_EQ((*lips)->Candidates("aa"), base.Candidates("aa"));
  // Bad weights.
  EXPECT_FALSE(NodeLibrary::Weighted(b.library, {1.0, 2.0}).ok());
  EXPECT_FALSE(NodeLibrary::Weighted(b.library, std::vector<double>(markers, -1.0)).ok());
  auto none = NodeLibrary::Weighted(b.library, std::vector<double>(markers, 0.0));
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.message(), "marker weights: the weighted markers do not move in the model");
}

TEST(MarkerWeights, TheSynthesizerSearchesWithThemAndDropsThemAgain) {
  Built b = Open();
  SynthesisOptions options;
  options.costs.lips = 4;
  Synthesizer weighted(b.library, options);
  EXPECT_NE(&weighted.library(), b.library.get());
  const SynthesisInput in = InputOf(*b.store, FirstTake(*b.store));
  auto with = weighted.Synthesize(in);
  ASSERT_TRUE(with.ok()) << with.message();
  Synthesizer plain(b.library);
  auto without = plain.Synthesize(in);
  ASSERT_TRUE(without.ok()) << without.message();
  EXPECT_EQ(&plain.library(), b.library.get());
  // The weighted search measured its transitions otherwise.
  EXPECT_NE(with->cost.transition, without->cost.transition);
  EXPECT_TRUE(with->warnings.empty());
  // Two synthesizers with the same weights share one weighted library.
  Synthesizer twin(b.library, options);
  EXPECT_EQ(&twin.library(), &weighted.library());
  // Back to no weights: the library given, and the plain search's result.
  weighted.SetOptions(SynthesisOptions{});
  EXPECT_EQ(&weighted.library(), b.library.get());
  auto again = weighted.Synthesize(in);
  ASSERT_TRUE(again.ok()) << again.message();
  ASSERT_EQ(again->path.size(), without->path.size());
  for (size_t i = 0; i < again->path.size(); ++i)
    EXPECT_EQ(again->path[i].node, without->path[i].node);
  EXPECT_NEAR(again->cost.total, without->cost.total, 1e-9);
}

TEST(PauseNodes, TheLibraryMakesThemOfTheFramesBetweenNodes) {
  Built b = Open();
  const NodeLibrary& lib = *b.library;
  const std::vector<int>& pauses = lib.Candidates("pau");
  ASSERT_GT(pauses.size(), 20u);  // every take starts and ends with one
  int between = 0;
  for (const int slot : pauses) {
    const MotionNode& n = lib.node(slot).node;
    SCOPED_TRACE(n.id);
    EXPECT_LT(n.id, 0);
    EXPECT_EQ(n.phone, "pau");
    EXPECT_GE(n.frames, kMinPauseFrames);
    EXPECT_FALSE(n.take.empty());
    // The phones either side end and start where the pause does.
    if (n.pred != 0) {
      const MotionNode& before = lib.node(lib.SlotOf(n.pred)).node;
      EXPECT_EQ(before.take, n.take);
      EXPECT_EQ(before.first_frame + before.frames, n.first_frame);
      EXPECT_EQ(before.phone, n.prev_phone);
    } else {
      EXPECT_EQ(n.prev_phone, "pau");
    }
    if (n.succ != 0) {
      const MotionNode& after = lib.node(lib.SlotOf(n.succ)).node;
      EXPECT_EQ(after.first_frame, n.first_frame + n.frames);
      EXPECT_EQ(after.phone, n.next_phone);
    } else {
      EXPECT_EQ(n.next_phone, "pau");
    }
    between += n.pred != 0 && n.succ != 0 ? 1 : 0;
  }
  EXPECT_GT(between, 0);  // pauses between words too
  // They are not phones: not counted, not listed.
  int64_t phones = 0;
  for (const std::string& p : lib.Phones()) {
    EXPECT_NE(p, "pau");
    phones += static_cast<int64_t>(lib.Candidates(p).size());
  }
  EXPECT_EQ(phones, lib.candidates());
}

TEST(PauseNodes, APauseFromAnotherPlaceOrFarFromItsLengthCostsMore) {
  CostOptions o;
  Utterance end;  // the pause that ends a sentence
  end.phone = "pau";
  end.prev = "er";
  end.next = "pau";
  end.start_s = 1.0;
  end.end_s = 1.4;
  MotionNode n;
  n.phone = "pau";
  n.prev_phone = "er";
  n.next_phone = "pau";
  n.start_s = 2.0;
  n.end_s = 2.4;
  const double same = ObservationCost(end, n, false, o);
  EXPECT_NEAR(same, 0.0, 1e-12);
  MotionNode between = n;  // a breath between words
  between.next_phone = "dh";
  EXPECT_NEAR(
      ObservationCost(end, between, false, o) - same,
      o.pause_place + o.context * (1 - PhoneSimilarity(PhoneIndex("pau"), PhoneIndex("dh"))),
      1e-9);
  MotionNode short_one = n;  // a quarter of the length: stretched past twice
  short_one.end_s = 2.1;
  const double r = std::log(4.0);
  EXPECT_NEAR(ObservationCost(end, short_one, false, o), o.duration * r * r + o.pause_place, 1e-9);
  MotionNode near = n;  // two thirds of the length: within the limits
  near.end_s = 2.0 + 0.4 * 2 / 3;
  const double q = std::log(1.5);
  EXPECT_NEAR(ObservationCost(end, near, false, o), o.duration * q * q, 1e-9);
}

TEST(PauseNodes, PausesAreUtterancesWithTheirNearestPhonesAsContext) {
  SynthesisInput in;
  in.phones = {{"pau", 0.0, 0.2},
               {"aa", 0.2, 0.4},
               {"pau", 0.4, 0.5},
               {"pau", 0.5, 0.6},
               {"b", 0.6, 0.8},
               {"pau", 0.8, 1.0}};
  Result<PlanInput> plain = ToPlanInput(in);
  ASSERT_TRUE(plain.ok()) << plain.message();
  EXPECT_EQ(plain->utterances.size(), 2u);
  Result<PlanInput> paused = ToPlanInput(in, true);
  ASSERT_TRUE(paused.ok()) << paused.message();
  ASSERT_EQ(paused->utterances.size(), 6u);
  // A phone's neighbours are as they were (a pause next to it is "pau"); a pause's are the
  // nearest phones either side, past the other pause.
  const std::vector<std::pair<std::string, std::string>> context = {
      {"pau", "aa"}, {"pau", "pau"}, {"aa", "b"}, {"aa", "b"}, {"pau", "pau"}, {"b", "pau"}};
  for (size_t i = 0; i < 6; ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(paused->utterances[i].prev, context[i].first);
    EXPECT_EQ(paused->utterances[i].next, context[i].second);
    EXPECT_FALSE(paused->after_pause[i] && i > 0);  // one segment: pauses join the phrase
  }
  in.phones = {{"pau", 0.0, 0.5}};
  Result<PlanInput> only = ToPlanInput(in, true);
  ASSERT_FALSE(only.ok());
  EXPECT_EQ(only.message(), "the input has only pauses, no phone to speak");
}

TEST(PauseNodes, ASynthesisSearchesThemInPausesWhenAsked) {
  Built b = Open();
  const SynthesisInput in = InputOf(*b.store, FirstTake(*b.store));
  Synthesizer relaxed(b.library);
  SynthesisOptions options;
  options.pause_nodes = true;
  Synthesizer searched(b.library, options);
  auto a = relaxed.Synthesize(in);
  auto c = searched.Synthesize(in);
  ASSERT_TRUE(a.ok() && c.ok());
  ASSERT_EQ(a->path.size(), c->path.size());
  int pauses = 0;
  for (size_t i = 0; i < c->path.size(); ++i) {
    if (c->path[i].phone != "pau") continue;
    ++pauses;
    EXPECT_EQ(a->path[i].node, 0);  // relaxing, as the paper
    EXPECT_LT(c->path[i].node, 0);  // a pause node of the library
    EXPECT_EQ(c->path[i].node_phone, "pau");
    EXPECT_GT(c->path[i].frames, 0);
  }
  ASSERT_GE(pauses, 2);
  EXPECT_NE(a->cost.total, c->cost.total);
  // The first pause moves as a captured one did, not as a relaxation: its frames differ.
  ASSERT_EQ(a->take.frames(), c->take.frames());
  const int64_t f = static_cast<int64_t>(0.5 * in.phones[0].end * a->rate_hz);
  double moved = 0;
  for (int k = 0; k < a->take.markers() * 3; ++k) {
    moved = std::max(moved, std::fabs(double(a->take.frame(f)[k]) - c->take.frame(f)[k]));
  }
  EXPECT_GT(moved, 0.01);  // mm
}

TEST(Synthesizer, AnEmptyDatabaseIsAClearError) {
  const fs::path dir = pipeline::TestDir();
  auto store = OpenOrDie((dir / "empty.sqlite").string());
  auto lib = NodeLibrary::Load(*store);
  ASSERT_FALSE(lib.ok());
  EXPECT_THAT(lib.message(), HasSubstr("efase db rebuild")) << lib.message();
}

TEST(Synthesizer, TextIsSpokenByFestivalAndSynthesized) {
  Built b = Open();
  const fs::path dir = pipeline::TestDir();
  auto in = InputFromText("I know you meant it.", "happy", (dir / "line.wav").string());
  ASSERT_TRUE(in.ok()) << in.message();
  EXPECT_TRUE(fs::exists(dir / "line.wav"));
  EXPECT_EQ(in->phones.front().label, "pau");
  Synthesizer synth(b.library);
  auto s = synth.Synthesize(in.value());
  ASSERT_TRUE(s.ok()) << s.message();
  for (const ChosenNode& c : s->path) EXPECT_EQ(c.target_emotion, "happy");
  EXPECT_FALSE(InputFromText("hello", "bored", (dir / "x.wav").string()).ok());
}

}  // namespace
}  // namespace efase::synth
