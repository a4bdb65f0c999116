// Simulated sessions, with Festival really speaking: files, truth, determinism, stage faults.

#include "sim/session.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "devices/c3d_reader.h"
#include "sim/face.h"
#include "sim/festival.h"
#include "sim/phones.h"
#include "sim/stage.h"

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::sim {
namespace {

namespace fs = std::filesystem;
using efase::testing::CreateTestDir;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

nlohmann::json Generate(const fs::path& dir,
                        int sentences,
                        uint64_t seed,
                        std::vector<devices::Emotion> emotions = {devices::Emotion::kNeutral,
                                                                  devices::Emotion::kSad},
                        bool stage_alignment = false) {
  SessionOptions o;
  o.out_dir = dir.string();
  o.sentences = sentences;
  o.seed = seed;
  o.emotions = std::move(emotions);
  o.stage_alignment = stage_alignment;
  Result<SessionSummary> s = GenerateSession(o);
  EXPECT_TRUE(s.ok()) << s.message();
  return nlohmann::json::parse(Slurp(dir / "session.json"));
}

TEST(Session, Nominal) {
  const fs::path dir = CreateTestDir() / "session";
  const nlohmann::json session = Generate(dir, 2, 5);
  EXPECT_EQ(session["rate"], 120);
  EXPECT_EQ(session["markers"].size(), 102u);
  ASSERT_EQ(session["takes"].size(), 4u);  // 2 sentences x 2 emotions
  for (const auto& take : session["takes"]) {
    SCOPED_TRACE(take["id"].get<std::string>());
    for (const char* key : {"c3d", "wav"}) {
      EXPECT_TRUE(fs::exists(dir / take[key].get<std::string>())) << key;
    }
    // What a real stage delivers: markers, speech and text, no alignment.
    EXPECT_FALSE(take.contains("lab"));
    EXPECT_FALSE(fs::exists(dir / "takes" / (take["id"].get<std::string>() + ".lab")));
    for (const char* key : {"c3d", "pose", "lab"}) {
      EXPECT_TRUE(fs::exists(dir / take["truth"][key].get<std::string>())) << key;
    }
    // Every C3D the simulator writes reads back, 102 markers at 120 Hz, tagged.
    Result<devices::Take> raw =
        devices::ReadC3dFile((dir / take["c3d"].get<std::string>()).string());
    ASSERT_TRUE(raw.ok()) << raw.message();
    EXPECT_EQ(raw->markers(), 102);
    EXPECT_EQ(raw->meta.rate_hz, 120);
    EXPECT_EQ(raw->meta.text, take["text"].get<std::string>());
    EXPECT_EQ(raw->meta.emotion, devices::ParseEmotion(take["emotion"].get<std::string>()).value());
    EXPECT_TRUE(devices::Validate(*raw).ok());
    // The truth: the same markers, head-motion-free, none missing.
    Result<devices::Take> clean =
        devices::ReadC3dFile((dir / take["truth"]["c3d"].get<std::string>()).string());
    ASSERT_TRUE(clean.ok()) << clean.message();
    EXPECT_EQ(clean->layout.names, raw->layout.names);
    EXPECT_EQ(clean->frames(), raw->frames());
    EXPECT_TRUE(
        std::none_of(clean->xyz.begin(), clean->xyz.end(), [](float v) { return std::isnan(v); }));
    // Audio, motion and the true alignment share one clock: the motion lasts as the speech.
    Result<std::vector<Segment>> truth =
        ReadFestivalLabels((dir / take["truth"]["lab"].get<std::string>()).string());
    ASSERT_TRUE(truth.ok()) << truth.message();
    EXPECT_NEAR(static_cast<double>(raw->frames()) / 120.0, truth->back().end_s, 1.0 / 120);
    const auto wav_bytes = fs::file_size(dir / take["wav"].get<std::string>());
    EXPECT_NEAR((static_cast<double>(wav_bytes) - 44) / 32000.0, truth->back().end_s, 0.05);
  }
}

TEST(Session, SameSeedGivesTheSameBytes) {
  const fs::path a = CreateTestDir() / "a", b = CreateTestDir() / "b";
  const nlohmann::json session = Generate(a, 1, 11);
  Generate(b, 1, 11);
  for (const auto& take : session["takes"]) {
    for (const std::string f : {take["c3d"],
                                take["wav"],
                                take["truth"]["c3d"],
                                take["truth"]["pose"],
                                take["truth"]["lab"]}) {
      EXPECT_EQ(Slurp(a / f), Slurp(b / f)) << f;
    }
  }
  EXPECT_EQ(Slurp(a / "session.json"), Slurp(b / "session.json"));
  const fs::path c = CreateTestDir() / "c";
  const nlohmann::json other = Generate(c, 1, 12);
  EXPECT_NE(Slurp(a / session["takes"][0]["c3d"].get<std::string>()),
            Slurp(c / other["takes"][0]["c3d"].get<std::string>()));
}

TEST(Session, StageAlignmentOnlyWhenAskedAndNothingElseChanges) {
  const fs::path plain = CreateTestDir() / "plain", staged = CreateTestDir() / "staged";
  const nlohmann::json a = Generate(plain, 1, 11);
  const nlohmann::json b = Generate(staged, 1, 11, {devices::Emotion::kNeutral}, true);
  const nlohmann::json& take = b["takes"][0];
  ASSERT_TRUE(take.contains("lab"));
  Result<std::vector<Segment>> jittered =
      ReadFestivalLabels((staged / take["lab"].get<std::string>()).string());
  Result<std::vector<Segment>> truth =
      ReadFestivalLabels((staged / take["truth"]["lab"].get<std::string>()).string());
  ASSERT_TRUE(jittered.ok() && truth.ok());
  EXPECT_EQ(jittered->size(), truth->size());
  // The markers, speech and truth are the same bytes with or without it.
  for (const std::string f :
       {take["c3d"], take["wav"], take["truth"]["c3d"], take["truth"]["lab"]}) {
    EXPECT_EQ(Slurp(plain / f), Slurp(staged / f)) << f;
  }
}

TEST(Session, ParagraphTakesSpeakEverySentence) {
  const fs::path dir = CreateTestDir() / "paragraphs";
  SessionOptions o;
  o.out_dir = dir.string();
  o.sentences = 2;
  o.sentences_per_take = 3;
  o.seed = 5;
  o.emotions = {devices::Emotion::kNeutral};
  Result<SessionSummary> summary = GenerateSession(o);
  ASSERT_TRUE(summary.ok()) << summary.message();
  const nlohmann::json session = nlohmann::json::parse(Slurp(dir / "session.json"));
  ASSERT_EQ(session["takes"].size(), 2u);
  // The six sentences of a one-sentence-a-take session with the same seed, three a take.
  const nlohmann::json single = Generate(CreateTestDir() / "single", 6, 5, {o.emotions[0]});
  for (size_t t = 0; t < 2; ++t) {
    std::string text;
    for (size_t k = 0; k < 3; ++k) {
      text += (k > 0 ? " " : "") + single["takes"][3 * t + k]["text"].get<std::string>();
    }
    const nlohmann::json& take = session["takes"][t];
    EXPECT_EQ(take["text"], text);
    // Festival speaks the whole paragraph: the take lasts about as long as its sentences.
    Result<std::vector<Segment>> truth =
        ReadFestivalLabels((dir / take["truth"]["lab"].get<std::string>()).string());
    ASSERT_TRUE(truth.ok()) << truth.message();
    double sentences_s = 0;
    for (size_t k = 0; k < 3; ++k) {
      Result<std::vector<Segment>> one =
          ReadFestivalLabels((CreateTestDir() / "single" /
                              single["takes"][3 * t + k]["truth"]["lab"].get<std::string>())
                                 .string());
      ASSERT_TRUE(one.ok()) << one.message();
      sentences_s += one->back().end_s;
    }
    EXPECT_GT(truth->back().end_s, 0.8 * sentences_s);
    Result<devices::Take> raw =
        devices::ReadC3dFile((dir / take["c3d"].get<std::string>()).string());
    ASSERT_TRUE(raw.ok()) << raw.message();
    EXPECT_NEAR(static_cast<double>(raw->frames()) / 120.0, truth->back().end_s, 1.0 / 120);
    const auto wav_bytes = fs::file_size(dir / take["wav"].get<std::string>());
    EXPECT_NEAR((static_cast<double>(wav_bytes) - 44) / 32000.0, truth->back().end_s, 0.05);
  }
  o.sentences_per_take = 0;
  EXPECT_THAT(o.Check().message(), HasSubstr("sentences_per_take"));
  o.sentences_per_take = 101;
  EXPECT_THAT(o.Check().message(), HasSubstr("sentences_per_take"));
}

TEST(Session, EveryPhoneOccursInASixteenSentenceSession) {
  const fs::path dir = CreateTestDir() / "phones";
  const nlohmann::json session = Generate(dir, 16, 2, {devices::Emotion::kNeutral});
  std::set<std::string> seen;
  for (const auto& take : session["takes"]) {
    Result<std::vector<Segment>> truth =
        ReadFestivalLabels((dir / take["truth"]["lab"].get<std::string>()).string());
    ASSERT_TRUE(truth.ok());
    for (const Segment& s : *truth) seen.insert(s.phone);
  }
  for (const PhoneTarget& p : PhoneTargets())
    EXPECT_TRUE(seen.count(std::string(p.phone))) << p.phone;
}

// The stage's view of a clean take, with only the faults asked for.
struct Staged {
  FloatBuffer clean, raw;
  std::vector<HeadPose> poses;
  std::vector<Swap> swaps;
};

Staged Stage(const StageFaults& faults, uint64_t seed, size_t frames = 600) {
  const FaceModel& face = DefaultFace();
  std::mt19937_64 rng(seed);
  std::vector<FaceControls> controls(frames);
  AddExpression(devices::Emotion::kHappy, 120, controls, rng);
  Staged s;
  s.clean.resize(controls.size() * 3 * face.markers.size());
  for (size_t f = 0; f < controls.size(); ++f) {
    DeformFace(face, controls[f], s.clean.data() + f * 3 * face.markers.size());
  }
  s.poses = MakeHeadMotion(controls, 120, rng);
  s.raw = RecordStage(face, s.clean, s.poses, faults, rng, s.swaps);
  return s;
}

double Distance(const FloatBuffer& xyz, size_t frame, int a, int b) {
  const size_t m = DefaultFace().markers.size();
  double d = 0;
  for (int k = 0; k < 3; ++k) {
    const double e = xyz[(frame * m + static_cast<size_t>(a)) * 3 + static_cast<size_t>(k)] -
                     xyz[(frame * m + static_cast<size_t>(b)) * 3 + static_cast<size_t>(k)];
    d += e * e;
  }
  return std::sqrt(d);
}

// A stage that only moves the head, with `swaps` label swaps per take.
StageFaults HeadMotionOnly(double swaps = 0) {
  StageFaults f;
  f.noise_mm = 0;
  f.gaps_per_s_unreliable = f.gaps_per_s_other = 0;
  f.swaps_per_take = swaps;
  return f;
}

TEST(Stage, SkullMarkersStayRigidUnderHeadMotion) {
  const Staged s = Stage(HeadMotionOnly(), 4);
  std::vector<int> rigid;
  for (size_t i = 0; i < DefaultFace().markers.size(); ++i) {
    if (DefaultFace().markers[i].role == devices::MarkerRole::kRigid)
      rigid.push_back(static_cast<int>(i));
  }
  double max_angle = 0;
  for (const HeadPose& p : s.poses)
    max_angle = std::max(max_angle, 2 * std::acos(std::min(1.0, std::abs(p.q[0]))) * 180 / M_PI);
  EXPECT_GT(max_angle, 3.0);   // the head really moves...
  EXPECT_LT(max_angle, 20.0);  // ...within about 15 degrees
  for (size_t f = 0; f < s.poses.size(); f += 37) {
    for (int a : rigid) {
      for (int b : rigid) {
        if (a < b) {
          ASSERT_NEAR(Distance(s.raw, f, a, b), Distance(s.raw, 0, a, b), 1e-3);
        }
      }
    }
  }
}

TEST(Stage, SwapLogMatchesTheData) {
  const Staged s = Stage(HeadMotionOnly(4), 9);
  ASSERT_FALSE(s.swaps.empty());
  // Without the swaps, the same head motion: compare marker by marker.
  const Staged clean = Stage(HeadMotionOnly(), 9);
  const FaceModel& face = DefaultFace();
  const size_t m = face.markers.size();
  std::vector<std::vector<bool>> swapped(s.poses.size(), std::vector<bool>(m, false));
  for (const Swap& w : s.swaps) {
    const int a = face.Index(w.a), b = face.Index(w.b);
    for (int64_t f = w.first; f <= w.last; ++f) {
      swapped[static_cast<size_t>(f)][static_cast<size_t>(a)] =
          !swapped[static_cast<size_t>(f)][static_cast<size_t>(a)];
      swapped[static_cast<size_t>(f)][static_cast<size_t>(b)] =
          !swapped[static_cast<size_t>(f)][static_cast<size_t>(b)];
    }
  }
  size_t differing = 0, logged = 0;
  for (size_t f = 0; f < s.poses.size(); ++f) {
    for (size_t i = 0; i < m; ++i) {
      const bool same = s.raw[(f * m + i) * 3] == clean.raw[(f * m + i) * 3];
      differing += !same;
      logged += swapped[f][i];
      if (!swapped[f][i]) {
        ASSERT_TRUE(same) << "frame " << f << " marker " << face.markers[i].name;
      }
    }
  }
  EXPECT_GT(differing, 0u);
  EXPECT_LE(differing, logged);
}

TEST(Stage, OcclusionsFallMostlyOnUnreliableMarkers) {
  const Staged s = Stage(StageFaults{}, 21, 120 * 30);
  const FaceModel& face = DefaultFace();
  const size_t m = face.markers.size();
  size_t unreliable = 0, other = 0;
  for (size_t i = 0; i < s.raw.size(); i += 3) {
    if (!std::isnan(s.raw[i])) continue;
    (face.markers[(i / 3) % m].role == devices::MarkerRole::kUnreliable ? unreliable : other)++;
  }
  EXPECT_GT(unreliable, 0u);
  EXPECT_GT(unreliable, 3 * other);
}

TEST(Stage, AutomaticAlignmentIsCloseButNotExact) {
  std::vector<Segment> truth;
  for (int i = 0; i < 40; ++i) truth.push_back({i % 2 ? "aa" : "t", 0.1 * i, 0.1 * (i + 1)});
  std::mt19937_64 rng(5);
  const std::vector<Segment> automatic = AutomaticAlignment(truth, rng);
  ASSERT_EQ(automatic.size(), truth.size());
  double moved = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    EXPECT_LT(std::abs(automatic[i].end_s - truth[i].end_s), 0.09);
    EXPECT_GE(automatic[i].end_s - automatic[i].start_s, 0.0099);
    moved += std::abs(automatic[i].end_s - truth[i].end_s);
  }
  EXPECT_GT(moved / static_cast<double>(truth.size()), 0.004);  // tens of ms, on average
}

}  // namespace
}  // namespace efase::sim
