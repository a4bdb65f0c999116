#include "align/silence_edges.h"

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace efase::align {
namespace {

constexpr int kRate = 16000;

// Quiet noise with a vowel-like buzz from `on` to `off` seconds that dies away over `decay_s`
// after `off` (a filter ringing out), `seconds` long.
std::vector<float> Buzz(double seconds, double on, double off, double decay_s, double noise) {
  std::mt19937 random(7);
  std::normal_distribution<float> gauss(0, static_cast<float>(noise));
  std::vector<float> out(static_cast<size_t>(seconds * kRate));
  for (size_t i = 0; i < out.size(); ++i) {
    const double t = static_cast<double>(i) / kRate;
    double gain = 0;
    if (t >= on && t < off) gain = 0.3;
    if (t >= off) gain = 0.3 * std::exp(-(t - off) / decay_s * 5);  // −43 dB after decay_s
    const double voice =
        std::sin(2 * std::numbers::pi * 150 * t) + 0.5 * std::sin(2 * std::numbers::pi * 700 * t);
    out[i] = static_cast<float>(gain * voice) + gauss(random);
  }
  return out;
}

Alignment PauseVowelPause(double b1, double b2, double end) {
  Alignment a;
  a.phones = {{"pau", 0, b1}, {"aa", b1, b2}, {"pau", b2, end}};
  a.words = {{"", 0, b1}, {"ah", b1, b2}, {"", b2, end}};
  return a;
}

TEST(SilenceEdges, BoundariesMoveToWhereTheSoundStartsAndStops) {
  // The sound (−12 dBFS over noise at −50) from 0.300 to 0.700 s; the frames' aligner put it
  // 20 ms early and 25 ms late. Found within half a loudness window.
  const std::vector<float> mono = Buzz(1.0, 0.300, 0.700, 0.005, 3e-3);
  Alignment a = PauseVowelPause(0.280, 0.725, 1.0);
  EXPECT_EQ(RefineSilenceEdges(mono, kRate, a), 2);
  EXPECT_NEAR(a.phones[1].start, 0.300, 0.005);
  EXPECT_NEAR(a.phones[1].end, 0.700, 0.005);
  // Contiguous, and the words follow their phones.
  EXPECT_EQ(a.phones[0].end, a.phones[1].start);
  EXPECT_EQ(a.phones[2].start, a.phones[1].end);
  EXPECT_EQ(a.words[1].start, a.phones[1].start);
  EXPECT_EQ(a.words[1].end, a.phones[1].end);
  EXPECT_EQ(a.words[0].end, a.phones[1].start);
}

TEST(SilenceEdges, ADecayingTailStaysOutsideThePhone) {
  // The buzz stops at 0.700 s and rings out for 30 ms: the phone ends where it starts dying,
  // not where the tail reaches the pause's level.
  const std::vector<float> mono = Buzz(1.0, 0.300, 0.700, 0.030, 3e-3);
  Alignment a = PauseVowelPause(0.300, 0.735, 1.0);
  RefineSilenceEdges(mono, kRate, a);
  EXPECT_GT(a.phones[1].end, 0.695);
  EXPECT_LT(a.phones[1].end, 0.715);
}

TEST(SilenceEdges, BoundariesFarFromAnyChangeOrWithoutContrastStay) {
  // Sound too far away to reach (60 ms, reach 40 ms).
  const std::vector<float> mono = Buzz(1.0, 0.300, 0.700, 0.005, 3e-3);
  Alignment far = PauseVowelPause(0.240, 0.700, 1.0);
  RefineSilenceEdges(mono, kRate, far);
  EXPECT_DOUBLE_EQ(far.phones[1].start, 0.240);
  // Speech 10 dB above noise: too little contrast to trust the loudness.
  const std::vector<float> noisy = Buzz(1.0, 0.300, 0.700, 0.005, 0.3 / std::sqrt(2.0) / 2.5);
  Alignment a = PauseVowelPause(0.280, 0.725, 1.0);
  EXPECT_EQ(RefineSilenceEdges(noisy, kRate, a), 0);
  EXPECT_DOUBLE_EQ(a.phones[1].start, 0.280);
  EXPECT_DOUBLE_EQ(a.phones[1].end, 0.725);
}

TEST(SilenceEdges, EveryIntervalKeepsItsShortestLength) {
  // A pause of 15 ms before sound that starts at 10 ms: the pause keeps 10 ms.
  const std::vector<float> mono = Buzz(0.5, 0.005, 0.300, 0.005, 3e-3);
  Alignment a = PauseVowelPause(0.015, 0.300, 0.5);
  SilenceEdgeOptions options;
  RefineSilenceEdges(mono, kRate, a, options);
  EXPECT_GE(a.phones[0].end - a.phones[0].start, options.min_interval_s - 1e-9);
  // Phones next to each other (no pause) are never moved.
  Alignment b;
  b.phones = {{"s", 0, 0.28}, {"aa", 0.28, 0.5}};
  EXPECT_EQ(RefineSilenceEdges(mono, kRate, b), 0);
  EXPECT_DOUBLE_EQ(b.phones[1].start, 0.28);
}

}  // namespace
}  // namespace efase::align
