// Boundary corrections learned from corrected alignments (align/boundary_corrections.h): what
// they learn from examples with known habits, how they move an alignment's boundaries, and on a
// real synthetic voice (flite's awb) with its own segment times, that the corrections learned
// from some of its sentences bring the aligner closer to the truth on others.

#include "align/boundary_corrections.h"

#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "align/audio.h"
#include "align/auto_align.h"
#include "align/boundary_accuracy.h"
#include "align/pronounce.h"

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"
#include "tests/support/test_voices.h"

namespace efase::align {
namespace {

// Examples of a voice whose nasal-to-vowel boundaries the aligner puts 30 ms late and whose
// vowel-to-fricative ones 8 ms early, other boundaries right, each with ±4 ms of scatter.
std::vector<BoundaryExample> HabitExamples(int each) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> scatter(-0.004, 0.004);
  std::vector<BoundaryExample> out;
  const std::vector<std::pair<std::string, std::string>> nasal_vowel = {
      {"M", "AA"}, {"N", "IY"}, {"M", "EH"}, {"N", "AE"}};
  const std::vector<std::pair<std::string, std::string>> vowel_fricative = {
      {"AA", "S"}, {"IY", "Z"}, {"EH", "F"}, {"AE", "SH"}};
  const std::vector<std::pair<std::string, std::string>> right = {
      {"T", "AA"}, {"S", "IY"}, {"K", "EH"}, {"D", "AE"}};
  double t = 1;
  for (int i = 0; i < each; ++i) {
    const auto& a = nasal_vowel[i % 4];
    out.push_back({a.first, a.second, t + 0.030 + scatter(rng), t});
    const auto& b = vowel_fricative[i % 4];
    out.push_back({b.first, b.second, t - 0.008 + scatter(rng), t});
    const auto& c = right[i % 4];
    out.push_back({c.first, c.second, t + scatter(rng), t});
    t += 0.5;
  }
  return out;
}

TEST(BoundaryCorrections, LearnsAVoicesHabitsAndLeavesWhatItHasNotSeen) {
  const BoundaryCorrections c = BoundaryCorrections::Learn(HabitExamples(60), 12).value();
  EXPECT_EQ(c.examples(), 180);
  EXPECT_EQ(c.takes(), 12);
  EXPECT_NEAR(c.Offset("M", "AA"), -0.030, 0.005);
  EXPECT_NEAR(c.Offset("N", "OW"), -0.030, 0.008);  // a vowel not seen after a nasal
  EXPECT_NEAR(c.Offset("IY", "Z"), 0.008, 0.004);
  EXPECT_NEAR(c.Offset("T", "AA"), 0.0, 0.004);
  EXPECT_EQ(c.Offset("CH", "W"), 0.0);   // neither phone nor their classes' pair seen
  EXPECT_EQ(c.Offset("XX", "AA"), 0.0);  // not a model phone
  EXPECT_THAT(c.Describe(), HasSubstr("180 boundaries of 12 takes")) << c.Describe();
  EXPECT_EQ(BoundaryClass("NG"), "nasal");
  EXPECT_EQ(BoundaryClass("SIL"), "silence");
  EXPECT_EQ(BoundaryClass("pau"), "");
}

TEST(BoundaryCorrections, FewExamplesMoveLittleAndGrossErrorsTeachNothing) {
  // Two examples of a 30 ms habit move that boundary clearly less than 30 ms (sixty: nearly all
  // of it, above).
  const BoundaryCorrections few =
      BoundaryCorrections::Learn({{"M", "AA", 1.03, 1.0}, {"M", "AA", 2.03, 2.0}}, 1).value();
  EXPECT_LT(std::fabs(few.Offset("M", "AA")), 0.025);
  EXPECT_GT(std::fabs(few.Offset("M", "AA")), 0.005);
  // A boundary 300 ms off is a gross error of one take, not a habit.
  std::vector<BoundaryExample> examples = HabitExamples(20);
  for (int i = 0; i < 10; ++i) examples.push_back({"T", "AA", 5.3, 5.0});
  const BoundaryCorrections c = BoundaryCorrections::Learn(examples, 4).value();
  EXPECT_EQ(c.examples(), 60);
  EXPECT_NEAR(c.Offset("T", "AA"), 0.0, 0.004);
  // Offsets are limited.
  std::vector<BoundaryExample> far;
  for (int i = 0; i < 50; ++i) far.push_back({"M", "AA", i + 0.075, i + 0.0});
  EXPECT_DOUBLE_EQ(BoundaryCorrections::Learn(far, 5).value().Offset("M", "AA"), -0.05);
  // Nothing learned, nothing moved; bad options refused.
  EXPECT_TRUE(BoundaryCorrections::Learn({}, 0).value().empty());
  CorrectionOptions bad;
  bad.rounds = 0;
  EXPECT_FALSE(BoundaryCorrections::Learn(examples, 4, bad).ok());
  bad = {};
  bad.min_phone_s = 0;
  EXPECT_THAT(BoundaryCorrections::Learn(examples, 4, bad).message(), HasSubstr("min_phone_s"));
}

TEST(BoundaryCorrections, PausesAreTaughtByEnoughExamplesNextToThem) {
  // Vowel → fricative boundaries, and boundaries into a pause 20 ms late, from two and then
  // three examples (one more 90 ms off: a gross error, which does not count).
  std::vector<BoundaryExample> examples;
  for (int i = 0; i < 20; ++i) examples.push_back({"AA", "S", i + 0.0, i + 0.0});
  examples.push_back({"S", "SIL", 30.0, 30.09});
  for (int i = 0; i < 2; ++i) examples.push_back({"S", "SIL", 40.0 + i, 40.02 + i});
  const BoundaryCorrections two = BoundaryCorrections::Learn(examples, 3).value();
  EXPECT_FALSE(two.TeachesPauses());
  EXPECT_EQ(two.Offset("S", "SIL"), 0.0);  // left out, not learned a little
  EXPECT_EQ(two.examples(), 20);
  examples.push_back({"Z", "SIL", 50.0, 50.02});
  const BoundaryCorrections three = BoundaryCorrections::Learn(examples, 3).value();
  EXPECT_TRUE(three.TeachesPauses());
  EXPECT_GT(three.Offset("S", "SIL"), 0.005);
  CorrectionOptions fewer;
  fewer.min_pause_examples = 2;
  EXPECT_TRUE(BoundaryCorrections::Learn(
                  std::vector<BoundaryExample>(examples.begin(), examples.end() - 1), 3, fewer)
                  ->TeachesPauses());
  fewer.min_pause_examples = 0;
  EXPECT_THAT(BoundaryCorrections::Learn(examples, 3, fewer).message(),
              HasSubstr("min_pause_examples"));
}

TEST(BoundaryCorrections, MovesBoundariesKeepingEveryPhoneAndTheWordsWithThem) {
  std::vector<BoundaryExample> examples;
  for (int i = 0; i < 100; ++i) {
    examples.push_back({"M", "AA", i + 0.03, i + 0.0});  // nasal → vowel: 30 ms earlier
    examples.push_back({"AA", "P", i - 0.02, i + 0.0});  // vowel → stop: 20 ms later
  }
  const BoundaryCorrections c = BoundaryCorrections::Learn(examples, 10).value();
  Alignment a;
  a.phones = {{"pau", 0, 0.2, 0},
              {"m", 0.2, 0.215, 0},  // 15 ms: cannot lose 30 ms
              {"aa", 0.215, 0.4, 0},
              {"p", 0.4, 0.41, 0},
              {"pau", 0.41, 0.6, 0}};
  a.words = {{"mop", 0.2, 0.41, 0}};
  c.Apply(a);
  ASSERT_EQ(a.phones.size(), 5u);
  EXPECT_DOUBLE_EQ(a.phones.front().start, 0);
  EXPECT_DOUBLE_EQ(a.phones.back().end, 0.6);
  for (size_t i = 0; i < a.phones.size(); ++i) {
    SCOPED_TRACE(a.phones[i].label);
    EXPECT_GE(a.phones[i].end - a.phones[i].start, 0.01 - 1e-12);
    if (i > 0) {
      EXPECT_DOUBLE_EQ(a.phones[i].start, a.phones[i - 1].end);
    }
  }
  EXPECT_NEAR(a.phones[2].start, 0.21, 1e-9);  // m keeps 10 ms
  // aa → p moves 20 ms later but p keeps its 10 ms: at most 0.4 (p's own end stays 0.41).
  EXPECT_NEAR(a.phones[3].start, 0.4, 1e-9);
  EXPECT_DOUBLE_EQ(a.words[0].start, a.phones[1].start);
  EXPECT_DOUBLE_EQ(a.words[0].end, a.phones[3].end);
  // The automatic and corrected phones of one take give one example per boundary both have.
  std::vector<BoundaryExample> pairs;
  Alignment corrected = a;
  corrected.phones[2].start = corrected.phones[1].end = 0.23;
  BoundaryCorrections::AddExamples(a.phones, corrected.phones, pairs);
  // Phones that kept no frames' starts (an alignment made before the aligner kept them): the
  // boundaries next to pauses, which the loudness may have moved, teach nothing.
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0].left, "M");
  EXPECT_EQ(pairs[0].right, "AA");
  EXPECT_NEAR(pairs[0].corrected_s - pairs[0].automatic_s, 0.02, 1e-9);
  // Phones that did: every boundary, each from where the frames put it.
  a.phones[2].frames_start = 0.205;
  pairs.clear();
  BoundaryCorrections::AddExamples(a.phones, corrected.phones, pairs);
  ASSERT_EQ(pairs.size(), 4u);
  EXPECT_EQ(pairs[1].left, "M");
  EXPECT_EQ(pairs[1].right, "AA");
  EXPECT_NEAR(pairs[1].corrected_s - pairs[1].automatic_s, 0.025, 1e-9);
  EXPECT_EQ(pairs[0].left, "SIL");
}

// Mean boundary error (ms) of the aligner on `samples` with `options`.
double MeanErrorMs(const std::vector<testing::VoiceSample>& samples,
                   const std::vector<Pronunciation>& pronunciations,
                   const AutoAlignOptions& options,
                   std::vector<BoundaryExample>* examples = nullptr) {
  const auto model = AcousticModel::Default().value();
  BoundaryErrors errors;
  for (size_t i = 0; i < samples.size(); ++i) {
    const Audio audio = ReadWav(samples[i].wav_path).value();
    const AutoAlignment a = AutoAlign(audio, pronunciations[i], *model, options).value();
    CompareBoundaries(samples[i].truth, a.alignment.phones, errors);
    if (examples) BoundaryCorrections::AddExamples(a.alignment.phones, samples[i].truth, *examples);
  }
  std::vector<double> all = errors.between_phones_ms;
  all.insert(all.end(), errors.next_to_silence_ms.begin(), errors.next_to_silence_ms.end());
  return Summarize(all).mean_ms;
}

TEST(BoundaryCorrections, LearnedFromSomeSentencesOfAVoiceHelpOnOthers) {
  const std::vector<std::string> texts = {"The birch canoe slid on the smooth planks.",
                                          "Glue the sheet to the dark blue background.",
                                          "It is easy to tell the depth of a well.",
                                          "These days a chicken leg is a rare dish.",
                                          "Rice is often served in round bowls.",
                                          "The juice of lemons makes fine punch.",
                                          "The box was thrown beside the parked truck.",
                                          "The hogs were fed chopped corn and garbage.",
                                          "Four hours of steady work faced us.",
                                          "A large size in stockings is hard to sell.",
                                          "The boy was there when the sun rose.",
                                          "A rod is used to catch pink salmon.",
                                          "The source of the huge river is the clear spring.",
                                          "Kick the ball straight and follow through."};
  const std::filesystem::path dir = testing::CreateTestDir() / "awb";
  std::filesystem::create_directories(dir);
  Result<std::vector<testing::VoiceSample>> spoken =
      testing::SpeakWith(testing::TestVoice::kFliteAwb, texts, dir.string());
  if (!spoken.ok()) GTEST_SKIP() << "flite's awb voice: " << spoken.message();
  std::vector<Pronunciation> pronunciations;
  std::vector<Result<Pronunciation>> pronounced = PronounceEach(texts).value();
  for (Result<Pronunciation>& p : pronounced) pronunciations.push_back(p.value());
  const std::vector<testing::VoiceSample> lessons(spoken->begin(), spoken->begin() + 10);
  const std::vector<testing::VoiceSample> tests(spoken->begin() + 10, spoken->end());
  const std::vector<Pronunciation> lesson_p(pronunciations.begin(), pronunciations.begin() + 10);
  const std::vector<Pronunciation> test_p(pronunciations.begin() + 10, pronunciations.end());

  std::vector<BoundaryExample> examples;
  MeanErrorMs(lessons, lesson_p, {}, &examples);
  AutoAlignOptions taught;
  taught.corrections =
      std::make_shared<const BoundaryCorrections>(BoundaryCorrections::Learn(examples, 10).value());
  const double before = MeanErrorMs(tests, test_p, {});
  const double after = MeanErrorMs(tests, test_p, taught);
  EXPECT_LT(after, before - 1) << after << " ms taught, " << before << " ms as it comes";
}

}  // namespace
}  // namespace efase::align
