// Non-speech takes (a smile, a sigh, a yawn, listening) as motion nodes: ingested with one
// interval of their kind over the whole take, searched like phones, and placed into a pause of
// a phrase like a constraint.

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "align/phone_set.h"
#include "sim/session.h"
#include "synth/actors.h"
#include "synth/evaluate.h"
#include "synth/library.h"
#include "synth/synthesizer.h"

#include "store/alignments.h"
#include "tests/support/store_fixtures.h"
#include "tests/synth/session_database.h"

namespace efase::synth {
namespace {

// Four sentences and the four non-speech performances, ingested and rebuilt once.
const std::string& Database() {
  static const std::string db = [] {
    sim::SessionOptions o;
    o.sentences = 4;
    o.emotions = {devices::Emotion::kNeutral, devices::Emotion::kHappy};
    o.nonspeech = true;
    o.stage_alignment = true;
    o.seed = 8;
    return (testing::IngestedSession(o, "nonspeech") / "db.sqlite").string();
  }();
  return db;
}

TEST(NonSpeech, ATakeWithoutWordsIsOneNodeOfItsKind) {
  auto store = store::OpenOrDie(Database());
  Result<align::Alignment> a = store::LoadAlignmentRevision(*store, "ns_smile", 0);
  ASSERT_TRUE(a.ok()) << a.message();
  ASSERT_EQ(a->phones.size(), 1u);
  EXPECT_EQ(a->phones[0].label, "ns_smile");
  EXPECT_EQ(a->phones[0].start, 0);
  Result<std::vector<store::LogEntry>> log = store->TakeLog("ns_smile");
  ASSERT_TRUE(log.ok());
  EXPECT_TRUE(std::any_of(log->begin(), log->end(), [](const store::LogEntry& e) {
    return e.message.find("non-speech take") != std::string::npos;
  }));
  Result<std::shared_ptr<const NodeLibrary>> lib = NodeLibrary::Load(*store);
  ASSERT_TRUE(lib.ok()) << lib.message();
  for (const char* kind : {"ns_smile", "ns_sigh", "ns_yawn", "ns_listening"}) {
    const std::vector<int>& slots = lib.value()->Candidates(kind);
    ASSERT_EQ(slots.size(), 1u) << kind;
    const MotionNode& n = lib.value()->node(slots[0]).node;
    EXPECT_EQ(n.take, kind);
    EXPECT_EQ(n.first_frame, 0);
    EXPECT_GT(n.frames, 120) << kind;  // a second or more
  }
  // It has its map like any phone.
  Result<std::optional<store::PhonemeMap>> map = store->LoadMap("ns_smile", false);
  ASSERT_TRUE(map.ok()) << map.message();
  EXPECT_TRUE(map->has_value());
}

// Two runs of four of the library's phones with a 0.6 s pause between them (phone `pause`).
SynthesisInput PhraseWithAPause(const NodeLibrary& lib, int& pause) {
  std::vector<std::string> spoken;
  for (const std::string& p : lib.Phones()) {
    if (!align::IsNonSpeechLabel(p) && spoken.size() < 4) spoken.push_back(p);
  }
  std::vector<std::string> phones = {"pau"};
  for (int run = 0; run < 2; ++run) {
    phones.insert(phones.end(), spoken.begin(), spoken.end());
    phones.push_back("pau");
  }
  SynthesisInput in;
  double t = 0;
  for (const std::string& p : phones) {
    const double d = p == "pau" ? 0.6 : 0.09;
    in.phones.push_back({p, t, t + d});
    t += d;
  }
  pause = static_cast<int>(spoken.size()) + 1;
  return in;
}

TEST(NonSpeech, ASmilePlacedInAPauseIsHeld) {
  auto store = store::OpenOrDie(Database());
  Result<std::shared_ptr<const NodeLibrary>> lib = NodeLibrary::Load(*store);
  ASSERT_TRUE(lib.ok()) << lib.message();
  const int slot = lib.value()->Candidates("ns_smile").front();
  const int64_t smile = lib.value()->node(slot).node.id;
  int pause = 0;
  SynthesisInput in = PhraseWithAPause(*lib.value(), pause);
  Synthesizer synthesizer(lib.value());
  Result<Synthesis> plain = synthesizer.Synthesize(in);
  ASSERT_TRUE(plain.ok()) << plain.message();
  in.constraints[pause] = smile;
  Result<Synthesis> placed = synthesizer.Synthesize(in);
  ASSERT_TRUE(placed.ok()) << placed.message();
  const ChosenNode& c = placed->path[static_cast<size_t>(pause)];
  EXPECT_EQ(c.phone, "ns_smile");
  EXPECT_EQ(c.node, smile);
  EXPECT_TRUE(c.constrained);
  EXPECT_EQ(plain->path[static_cast<size_t>(pause)].node, 0);  // relaxed, without it
  // The lip corners rise and spread in the pause, as they do in the smile take.
  const devices::MarkerLayout& layout = placed->take.layout;
  ASSERT_TRUE(layout.Find("LC_L").has_value());
  const int corner = *layout.Find("LC_L");
  auto height = [&](const Synthesis& s, int64_t f) { return s.take.frame(f)[3 * corner + 1]; };
  const auto middle = static_cast<int64_t>(0.5 * (c.start_s + c.end_s) * placed->rate_hz);
  EXPECT_GT(height(*placed, middle) - height(*plain, middle), 1.0);
  // A phone file may name it too: searched among the non-speech nodes.
  SynthesisInput named = PhraseWithAPause(*lib.value(), pause);
  named.phones[static_cast<size_t>(pause)].label = "ns_smile";
  Result<Synthesis> searched = synthesizer.Synthesize(named);
  ASSERT_TRUE(searched.ok()) << searched.message();
  EXPECT_EQ(searched->path[static_cast<size_t>(pause)].node, smile);
  // A pause constrained to a phone's node is still refused.
  SynthesisInput wrong = PhraseWithAPause(*lib.value(), pause);
  wrong.constraints[pause] =
      lib.value()->node(lib.value()->Candidates(wrong.phones[1].label)[0]).node.id;
  Result<Synthesis> refused = synthesizer.Synthesize(wrong);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.message().find("non-speech node can be placed there"), std::string::npos);
}

TEST(NonSpeech, ADatabaseOfOneActorIsTheirsAndItsShareCountsSpokenSentencesOnly) {
  auto store = store::OpenOrDie(Database());
  // One actor: the plain library, whoever is asked for by no name.
  Result<ActorLibrary> lib = LoadActorLibrary(*store, {});
  ASSERT_TRUE(lib.ok()) << lib.message();
  EXPECT_EQ(lib->actors, std::vector<std::string>{"simulated actor"});
  Result<std::shared_ptr<const NodeLibrary>> plain = NodeLibrary::Load(*store);
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(lib->library->candidates(), plain.value()->candidates());
  ActorChoice combined;
  combined.actor = "simulated actor";
  combined.combined = true;
  EXPECT_FALSE(LoadActorLibrary(*store, combined).ok());
  // Half of the actor's other sentences: the smile and the sigh are no sentences to count.
  EvalOptions options;
  options.takes = {"s001_neutral", "s001_happy"};
  options.own_share = 0.5;
  Result<EvalReport> half = Evaluate(*store, options);
  ASSERT_TRUE(half.ok()) << half.message();
  EXPECT_EQ(half->own_sentences_total, 3);  // s002, s003, s004
  EXPECT_EQ(half->own_sentences, 2);
  EXPECT_EQ(half->actor, "simulated actor");
}

}  // namespace
}  // namespace efase::synth
