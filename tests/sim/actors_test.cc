// What the simulated stage adds beyond one still face reading every line once: motion in pauses,
// repetitions of a line, and actors of their own.

#include "sim/actors.h"

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "devices/c3d_reader.h"
#include "sim/articulation.h"
#include "sim/festival.h"
#include "sim/nonspeech.h"
#include "sim/session.h"

#include "tests/support/test_support.h"

namespace efase::sim {
namespace {

namespace fs = std::filesystem;
using efase::testing::CreateTestDir;

std::vector<FaceControls> Speak(bool pause_motion) {
  // A long pause, one vowel, a long pause.
  const std::vector<Segment> segments = {{"pau", 0, 0.8}, {"aa", 0.8, 1.0}, {"pau", 1.0, 2.0}};
  ArticulationOptions o;
  o.pause_motion = pause_motion;
  o.target_jitter = 0;
  std::mt19937_64 rng(3);
  Result<std::vector<FaceControls>> c = Articulate(segments, 240, o, rng);
  EXPECT_TRUE(c.ok()) << c.message();
  return c.ok() ? *c : std::vector<FaceControls>(240);
}

TEST(Articulation, PausesBreatheBeforeSpeechAndCloseAfter) {
  const std::vector<FaceControls> still = Speak(false), alive = Speak(true);
  // Before the vowel the lips part and the jaw drops for a breath (its peak 0.18 s before).
  const size_t breath = static_cast<size_t>(0.62 * 120);
  EXPECT_GT(alive[breath].lip_open - still[breath].lip_open, 0.08);
  EXPECT_GT(alive[breath].jaw_deg - still[breath].jaw_deg, 1.5);
  // After it the lips come together.
  const size_t closing = static_cast<size_t>(1.3 * 120);
  EXPECT_GT(alive[closing].closure - still[closing].closure, 0.15);
  // Deep in the first pause the still face holds; the living one moves.
  auto range = [](const std::vector<FaceControls>& c, double FaceControls::*field) {
    double lo = 1e9, hi = -1e9;
    for (size_t f = 6; f < 36; ++f) lo = std::min(lo, c[f].*field), hi = std::max(hi, c[f].*field);
    return hi - lo;
  };
  EXPECT_LT(range(still, &FaceControls::jaw_deg), 1e-6);
  EXPECT_GT(range(alive, &FaceControls::jaw_deg), 0.02);
  // The vowel itself is what it was: the pause gives way to it.
  const size_t vowel = static_cast<size_t>(0.9 * 120);
  EXPECT_NEAR(alive[vowel].jaw_deg, still[vowel].jaw_deg, 0.35);
}

double MouthWidth(const FaceModel& face) {
  const auto& l = face.markers[face.Index("LC_L")].neutral;
  const auto& r = face.markers[face.Index("LC_R")].neutral;
  return std::hypot(l[0] - r[0], l[1] - r[1], l[2] - r[2]);
}

TEST(Actors, TheFirstIsTheDefaultFaceTheOthersTheirOwn) {
  const std::vector<SimulatedActor> one = MakeActors(1, 7);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0].name, "simulated actor");
  const std::vector<SimulatedActor> three = MakeActors(3, 7);
  ASSERT_EQ(three.size(), 3u);
  EXPECT_EQ(three[0].name, "actor 1");
  EXPECT_EQ(three[2].name, "actor 3");
  const FaceModel& base = DefaultFace();
  for (size_t m = 0; m < base.markers.size(); ++m) {
    EXPECT_EQ(three[0].face.markers[m].neutral, base.markers[m].neutral);
  }
  EXPECT_EQ(three[0].amplitude, 1.0);
  for (int a = 1; a < 3; ++a) {
    SCOPED_TRACE(a);
    const SimulatedActor& actor = three[a];
    EXPECT_EQ(actor.face.Layout().names, base.Layout().names);
    double moved = 0;
    for (size_t m = 0; m < base.markers.size(); ++m) {
      const auto& p = actor.face.markers[m].neutral;
      const auto& q = base.markers[m].neutral;
      moved += std::hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]) / base.markers.size();
    }
    EXPECT_GT(moved, 0.5);                                                 // mm: a face of its own
    EXPECT_LT(moved, 15.0);                                                // and still a face
    EXPECT_GT(std::fabs(MouthWidth(actor.face) - MouthWidth(base)), 0.5);  // mm
    EXPECT_NE(actor.amplitude, 1.0);
    EXPECT_NE(actor.decay_per_s, 28.0);
  }
  // The same seed, the same actors.
  EXPECT_EQ(MakeActors(3, 7)[1].amplitude, three[1].amplitude);
  EXPECT_NE(MakeActors(3, 8)[1].amplitude, three[1].amplitude);
}

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(Session, RepetitionsAndActorsEachTakeTheirOwn) {
  const fs::path dir = CreateTestDir() / "session";
  SessionOptions o;
  o.out_dir = dir.string();
  o.sentences = 1;
  o.emotions = {devices::Emotion::kNeutral};
  o.repetitions = 2;
  o.actors = 2;
  Result<SessionSummary> summary = GenerateSession(o);
  ASSERT_TRUE(summary.ok()) << summary.message();
  const nlohmann::json session = nlohmann::json::parse(Slurp(dir / "session.json"));
  const nlohmann::json& takes = session["takes"];
  ASSERT_EQ(takes.size(), 4u);
  const char* ids[] = {
      "a1_s001_neutral_r1", "a1_s001_neutral_r2", "a2_s001_neutral_r1", "a2_s001_neutral_r2"};
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(takes[i]["id"], ids[i]);
    EXPECT_EQ(takes[i]["sentence"], "s001");
    EXPECT_EQ(takes[i]["repetition"], static_cast<int>(i % 2 + 1));
    EXPECT_EQ(takes[i]["actor"], i < 2 ? "actor 1" : "actor 2");
    Result<devices::Take> take =
        devices::ReadC3dFile((dir / takes[i]["c3d"].get<std::string>()).string());
    ASSERT_TRUE(take.ok()) << take.message();
    EXPECT_EQ(take->meta.actor, takes[i]["actor"]);
  }
  // Repetitions say the same phones at their own pace; each is its own capture.
  std::vector<std::vector<Segment>> truth;
  for (size_t i = 0; i < 4; ++i) {
    Result<std::vector<Segment>> lab =
        ReadFestivalLabels((dir / takes[i]["truth"]["lab"].get<std::string>()).string());
    ASSERT_TRUE(lab.ok()) << lab.message();
    truth.push_back(*lab);
  }
  for (size_t i = 1; i < 4; ++i) {
    ASSERT_EQ(truth[i].size(), truth[0].size());
    for (size_t k = 0; k < truth[0].size(); ++k) EXPECT_EQ(truth[i][k].phone, truth[0][k].phone);
    EXPECT_NEAR(truth[i].back().end_s, truth[0].back().end_s, 0.2 * truth[0].back().end_s);
    EXPECT_NE(truth[i].back().end_s, truth[0].back().end_s);  // each at its own pace
    EXPECT_NE(Slurp(dir / takes[i]["truth"]["c3d"].get<std::string>()),
              Slurp(dir / takes[0]["truth"]["c3d"].get<std::string>()));
  }
  // The second actor's face at rest is not the first's: compare the first frames' mouths.
  auto first_frame_width = [&](size_t i) {
    Result<devices::Take> t =
        devices::ReadC3dFile((dir / takes[i]["truth"]["c3d"].get<std::string>()).string());
    EXPECT_TRUE(t.ok());
    const int l = DefaultFace().Index("LC_L"), r = DefaultFace().Index("LC_R");
    const float* p = t->xyz.data() + 3 * l;
    const float* q = t->xyz.data() + 3 * r;
    return std::hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
  };
  EXPECT_NEAR(first_frame_width(0), first_frame_width(1), 1.5);
  EXPECT_GT(std::fabs(first_frame_width(2) - first_frame_width(0)), 0.5);
}

TEST(Session, RepetitionsAndActorsAreChecked) {
  SessionOptions o;
  o.out_dir = "x";
  o.repetitions = 0;
  EXPECT_NE(o.Check().message().find("repetitions must be 1..20"), std::string::npos);
  o.repetitions = 1;
  o.actors = 11;
  EXPECT_NE(o.Check().message().find("actors must be 1..10"), std::string::npos);
  o.actors = 10;
  o.repetitions = 20;
  o.sentences = 100;
  EXPECT_NE(o.Check().message().find("at most 20000"), std::string::npos);
  o.sentences = 25;
  EXPECT_TRUE(o.Check().ok()) << o.Check().message();
}

TEST(NonSpeech, EachPerformanceMovesTheFaceItsOwnWay) {
  std::mt19937_64 rng(5);
  for (NonSpeech kind : AllNonSpeech()) {
    SCOPED_TRACE(std::string(NonSpeechName(kind)));
    EXPECT_EQ(ParseNonSpeech(NonSpeechName(kind)), kind);
    const std::vector<Segment> segments = NonSpeechSegments(kind, rng);
    ASSERT_EQ(segments.size(), 3u);
    EXPECT_EQ(segments[0].phone, "pau");
    EXPECT_EQ(segments[1].phone, NonSpeechName(kind));
    EXPECT_EQ(segments[2].phone, "pau");
    EXPECT_GE(segments[1].end_s - segments[1].start_s, 1.6);
    const auto frames = static_cast<size_t>(segments.back().end_s * 120);
    std::vector<FaceControls> c(frames);
    AddNonSpeech(kind, segments[1], 120, c);
    // At rest before and after, nothing happens.
    EXPECT_EQ(c[10].jaw_deg, 0);
    EXPECT_EQ(c[10].smile, 0);
    EXPECT_EQ(c[frames - 5].jaw_deg, 0);
    auto at = [&](double u) -> const FaceControls& {
      const double t = segments[1].start_s + u * (segments[1].end_s - segments[1].start_s);
      return c[static_cast<size_t>(t * 120)];
    };
    switch (kind) {
      case NonSpeech::kSmile:
        EXPECT_GT(at(0.5).smile, 0.7);
        EXPECT_GT(at(0.5).cheek_raise, 0.5);
        break;
      case NonSpeech::kSigh:
        EXPECT_GT(at(0.2).jaw_deg, 3.5);  // the breath in
        EXPECT_GT(at(0.6).round, 0.1);    // the long breath out
        EXPECT_GT(at(0.5).inner_brow_raise, 0.3);
        break;
      case NonSpeech::kYawn:
        EXPECT_GT(at(0.5).jaw_deg, 20);
        EXPECT_GT(at(0.5).blink, 0.8);
        break;
      case NonSpeech::kListening:
        EXPECT_GT(at(0.5).closure, 0.25);
        EXPECT_GT(at(0.3).inner_brow_raise, 0.2);
        EXPECT_LT(at(0.5).jaw_deg, 0.5);
        break;
    }
  }
  EXPECT_FALSE(ParseNonSpeech("cough").has_value());
}

double Rms(const std::vector<float>& x, size_t a, size_t b) {
  double sum = 0;
  for (size_t i = a; i < b; ++i) sum += double{x[i]} * x[i];
  return std::sqrt(sum / static_cast<double>(b - a));
}

TEST(NonSpeech, ASighIsHeardAndASmileIsNot) {
  std::mt19937_64 rng(9);
  const Segment event{"sigh", 0.4, 2.4};
  const std::vector<float> sigh = NonSpeechAudio(NonSpeech::kSigh, event, 2.8, rng);
  const std::vector<float> smile = NonSpeechAudio(NonSpeech::kSmile, event, 2.8, rng);
  ASSERT_EQ(sigh.size(), 2.8 * 16000);
  const size_t out = static_cast<size_t>((0.4 + 0.6 * 2.0) * 16000);  // the breath out
  EXPECT_GT(Rms(sigh, out - 800, out + 800), 20 * Rms(sigh, 0, 4000));
  EXPECT_LT(Rms(smile, 0, smile.size()), 1e-3);
  EXPECT_GT(Rms(smile, 0, smile.size()), 0);  // the room, not digital silence
}

TEST(Session, NonSpeechTakesAreTaggedAndHaveTheirTimingAndSound) {
  const fs::path dir = CreateTestDir() / "session";
  SessionOptions o;
  o.out_dir = dir.string();
  o.sentences = 1;
  o.emotions = {devices::Emotion::kNeutral};
  o.nonspeech = true;
  o.stage_alignment = true;
  Result<SessionSummary> summary = GenerateSession(o);
  ASSERT_TRUE(summary.ok()) << summary.message();
  const nlohmann::json session = nlohmann::json::parse(Slurp(dir / "session.json"));
  ASSERT_EQ(session["takes"].size(), 5u);
  EXPECT_TRUE(session["takes"][0].contains("text"));
  for (size_t i = 1; i < 5; ++i) {
    const nlohmann::json& t = session["takes"][i];
    const std::string kind = std::string(NonSpeechName(AllNonSpeech()[i - 1]));
    SCOPED_TRACE(kind);
    EXPECT_EQ(t["id"], "ns_" + kind);
    EXPECT_EQ(t["nonspeech"], kind);
    EXPECT_EQ(t["sentence"], "ns_" + kind);
    EXPECT_FALSE(t.contains("text"));  // no words
    EXPECT_FALSE(t.contains("lab"));   // nothing to align
    Result<std::vector<Segment>> truth =
        ReadFestivalLabels((dir / t["truth"]["lab"].get<std::string>()).string());
    ASSERT_TRUE(truth.ok()) << truth.message();
    ASSERT_EQ(truth->size(), 3u);
    EXPECT_EQ((*truth)[1].phone, kind);
    Result<devices::Take> take =
        devices::ReadC3dFile((dir / t["truth"]["c3d"].get<std::string>()).string());
    ASSERT_TRUE(take.ok()) << take.message();
    EXPECT_NEAR(static_cast<double>(take->frames()) / 120, truth->back().end_s, 1.0 / 120);
    const auto wav_bytes = fs::file_size(dir / t["wav"].get<std::string>());
    EXPECT_NEAR((static_cast<double>(wav_bytes) - 44) / 32000.0, truth->back().end_s, 0.01);
    if (kind == "yawn") {  // the chin drops far, in the middle of the yawn
      const int chin = DefaultFace().Index("CHIN_C");
      const double mid = 0.5 * ((*truth)[1].start_s + (*truth)[1].end_s);
      const float* rest = take->frame(5) + 3 * chin;
      const float* open = take->frame(static_cast<int64_t>(mid * 120)) + 3 * chin;
      EXPECT_GT(rest[1] - open[1], 10.0f);
    }
  }
}

}  // namespace
}  // namespace efase::sim
