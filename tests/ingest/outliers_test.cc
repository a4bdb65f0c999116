// Label-swap repair and spike removal: contracts on small cases, accuracy on a simulated
// session's truth with the stage's noise and injected faults.

#include "ingest/outliers.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "sim/face.h"

#include "tests/ingest/session_truth.h"
#include "tests/support/sim_session.h"

namespace efase::ingest {
namespace {

using testing::Cut;
using testing::ReadSessionTakes;
using testing::SessionTake;

const std::vector<SessionTake>& Session() { return testing::SmallSession(); }

// The longest take of the session.
const devices::Take& LongestTake() {
  const SessionTake* best = &Session().front();
  for (const SessionTake& t : Session()) {
    if (t.truth.frames() > best->truth.frames()) best = &t;
  }
  return best->truth;
}

devices::MarkerRole RoleOf(int marker) {
  return sim::DefaultFace().markers[static_cast<size_t>(marker)].role;
}

// A take's truth with the stage's sensor noise (0.15 mm per coordinate).
std::vector<float> Noisy(const devices::Take& truth, std::mt19937_64& rng) {
  std::normal_distribution<float> noise(0.0f, 0.15f);
  std::vector<float> xyz(truth.xyz.begin(), truth.xyz.end());
  for (float& v : xyz) v += noise(rng);
  return xyz;
}

// markers × 3: each marker's median position over the take (a rest shape computed from the
// data itself, swaps and all, as cleaning does).
std::vector<float> Reference(const std::vector<float>& xyz, int markers) {
  const int64_t frames = static_cast<int64_t>(xyz.size()) / (3 * markers);
  std::vector<float> ref(static_cast<size_t>(3 * markers), NAN);
  std::vector<float> v;
  for (int m = 0; m < markers; ++m) {
    for (int k = 0; k < 3; ++k) {
      v.clear();
      for (int64_t f = 0; f < frames; ++f) {
        const float x = xyz[static_cast<size_t>((f * markers + m) * 3 + k)];
        if (!std::isnan(x)) v.push_back(x);
      }
      if (v.empty()) continue;
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
      ref[static_cast<size_t>(3 * m + k)] = v[v.size() / 2];
    }
  }
  return ref;
}

// The marker nearest to `m` on the neutral face (whom the stage swaps it with).
int Nearest(int m) {
  const sim::FaceModel& face = sim::DefaultFace();
  int best = -1;
  double best_d = 1e300;
  for (int j = 0; j < static_cast<int>(face.markers.size()); ++j) {
    if (j == m) continue;
    double d = 0;
    for (int k = 0; k < 3; ++k) {
      const double e = face.markers[static_cast<size_t>(m)].neutral[static_cast<size_t>(k)] -
                       face.markers[static_cast<size_t>(j)].neutral[static_cast<size_t>(k)];
      d += e * e;
    }
    if (d < best_d) best_d = d, best = j;
  }
  return best;
}

float* At(std::vector<float>& xyz, int markers, int64_t f, int m) {
  return xyz.data() + (f * markers + m) * 3;
}

void Swap(std::vector<float>& xyz, int markers, int a, int b, int64_t first, int64_t last) {
  for (int64_t f = first; f <= last; ++f) {
    std::swap_ranges(At(xyz, markers, f, a), At(xyz, markers, f, a) + 3, At(xyz, markers, f, b));
  }
}

// Cuts `gaps` random occlusions of 1..30 frames into random markers of the take.
void CutGaps(std::vector<float>& xyz, int markers, int64_t frames, int gaps, std::mt19937_64& rng) {
  std::uniform_int_distribution<int> marker(0, markers - 1), length(1, 30);
  std::uniform_int_distribution<int64_t> start(0, frames - 1);
  for (int g = 0; g < gaps; ++g) {
    const int64_t f = start(rng);
    Cut(xyz, markers, marker(rng), f, std::min(frames - 1, f + length(rng) - 1));
  }
}

double Distance(const float* p, const float* q) {
  double d = 0;
  for (int k = 0; k < 3; ++k) d += (p[k] - q[k]) * (p[k] - q[k]);
  return std::sqrt(d);
}

// --- Swaps -------------------------------------------------------------------------------------

struct Injected {
  int a = 0, b = 0;
  int64_t first = 0, last = 0;
};

// [first, last] trimmed to the frames where a or b is present, the pair in edit order.
Injected Trimmed(const std::vector<float>& xyz, int markers, int a, int b, int64_t f0, int64_t f1) {
  auto present = [&](int64_t f) {
    return !std::isnan(xyz[static_cast<size_t>((f * markers + a) * 3)]) ||
           !std::isnan(xyz[static_cast<size_t>((f * markers + b) * 3)]);
  };
  while (f0 <= f1 && !present(f0)) ++f0;
  while (f1 >= f0 && !present(f1)) --f1;
  return {std::min(a, b), std::max(a, b), f0, f1};
}

bool Matches(const SampleEdit& e, const Injected& s, int64_t tolerance) {
  return e.kind == EditKind::kSwapRepaired && e.marker == s.a && e.other_marker == s.b &&
         std::abs(e.first - s.first) <= tolerance && std::abs(e.last - s.last) <= tolerance;
}

void SortByFirst(std::vector<SampleEdit>& edits) {
  std::sort(edits.begin(), edits.end(), [](const SampleEdit& x, const SampleEdit& y) {
    return x.first < y.first;
  });
}

TEST(SwapRepair, Nominal) {
  const devices::Take& truth = LongestTake();
  std::mt19937_64 rng(1);
  const std::vector<float> clean = Noisy(truth, rng);
  std::vector<float> xyz = clean;
  const int markers = truth.markers();
  const int a = *truth.layout.Find("LLO1_L"), b = Nearest(a);
  Swap(xyz, markers, a, b, 100, 111);
  const std::vector<float> ref = Reference(xyz, markers);
  std::vector<SampleEdit> edits;
  RepairSwaps(xyz.data(), truth.frames(), markers, ref.data(), SwapOptions(), edits);
  ASSERT_EQ(edits.size(), 1u);
  EXPECT_EQ(edits[0].kind, EditKind::kSwapRepaired);
  EXPECT_EQ(edits[0].marker, std::min(a, b));
  EXPECT_EQ(edits[0].other_marker, std::max(a, b));
  EXPECT_EQ(edits[0].first, 100);
  EXPECT_EQ(edits[0].last, 111);
  EXPECT_EQ(xyz, clean);
}

TEST(SwapRepair, AtTheStartAndAtTheEnd) {
  const devices::Take& truth = LongestTake();
  std::mt19937_64 rng(2);
  const std::vector<float> clean = Noisy(truth, rng);
  std::vector<float> xyz = clean;
  const int markers = truth.markers();
  const int64_t frames = truth.frames();
  const int a = *truth.layout.Find("CHK4a_R"), b = Nearest(a);
  const int c = *truth.layout.Find("ULO2_L"), d = Nearest(c);
  Swap(xyz, markers, a, b, 0, 15);
  Swap(xyz, markers, c, d, frames - 20, frames - 1);
  const std::vector<float> ref = Reference(xyz, markers);
  std::vector<SampleEdit> edits;
  RepairSwaps(xyz.data(), frames, markers, ref.data(), SwapOptions(), edits);
  ASSERT_EQ(edits.size(), 2u);
  SortByFirst(edits);
  EXPECT_TRUE(Matches(edits[0], {std::min(a, b), std::max(a, b), 0, 15}, 0));
  EXPECT_TRUE(Matches(edits[1], {std::min(c, d), std::max(c, d), frames - 20, frames - 1}, 0));
  EXPECT_EQ(xyz, clean);
}

TEST(SwapRepair, GapsInsideAndAtTheEdges) {
  const devices::Take& truth = LongestTake();
  std::mt19937_64 rng(3);
  std::vector<float> clean = Noisy(truth, rng);
  const int markers = truth.markers();
  const int a = *truth.layout.Find("LLO_C"), b = Nearest(a);
  const int c = *truth.layout.Find("CHIN_L"), d = Nearest(c);
  const int e = *truth.layout.Find("LC_R"), g = Nearest(e);
  Cut(clean, markers, a, 105, 108);  // inside
  Cut(clean, markers, c, 197, 202);  // across the start
  Cut(clean, markers, e, 290, 299);  // across the end, one marker
  Cut(clean, markers, g, 297, 301);  // and the other: the swap's last frames are lost
  std::vector<float> xyz = clean;
  Swap(xyz, markers, a, b, 100, 115);
  Swap(xyz, markers, c, d, 200, 210);
  Swap(xyz, markers, e, g, 285, 299);
  const std::vector<float> ref = Reference(xyz, markers);
  std::vector<SampleEdit> edits;
  RepairSwaps(xyz.data(), truth.frames(), markers, ref.data(), SwapOptions(), edits);
  ASSERT_EQ(edits.size(), 3u);
  SortByFirst(edits);
  EXPECT_TRUE(Matches(edits[0], Trimmed(xyz, markers, a, b, 100, 115), 0));
  EXPECT_TRUE(Matches(edits[1], Trimmed(xyz, markers, c, d, 200, 210), 0));
  EXPECT_TRUE(Matches(edits[2], Trimmed(xyz, markers, e, g, 285, 296), 0));
  for (size_t i = 0; i < xyz.size(); ++i) {
    if (!std::isnan(clean[i])) {
      ASSERT_EQ(xyz[i], clean[i]) << "sample " << i;
    }
  }
}

TEST(SwapRepair, IgnoresMarkersWithoutReference) {
  const devices::Take& truth = LongestTake();
  std::mt19937_64 rng(4);
  std::vector<float> xyz = Noisy(truth, rng);
  const int markers = truth.markers();
  const int a = *truth.layout.Find("JAW3_L"), b = Nearest(a);
  Swap(xyz, markers, a, b, 100, 111);
  std::vector<float> ref = Reference(xyz, markers);
  std::fill_n(ref.begin() + 3 * a, 3, NAN);
  const std::vector<float> before = xyz;
  std::vector<SampleEdit> edits;
  RepairSwaps(xyz.data(), truth.frames(), markers, ref.data(), SwapOptions(), edits);
  EXPECT_TRUE(edits.empty());
  EXPECT_EQ(xyz, before);
}

TEST(SwapRepair, LeavesCleanSpeechAlone) {
  std::mt19937_64 rng(5);
  int64_t frames = 0;
  for (int round = 0; round < 3; ++round) {
    for (const SessionTake& take : Session()) {
      const int markers = take.truth.markers();
      std::vector<float> xyz = Noisy(take.truth, rng);
      if (round > 0) CutGaps(xyz, markers, take.truth.frames(), 30, rng);
      const std::vector<float> before = xyz;
      const std::vector<float> ref = Reference(xyz, markers);
      std::vector<SampleEdit> edits;
      RepairSwaps(xyz.data(), take.truth.frames(), markers, ref.data(), SwapOptions(), edits);
      for (const SampleEdit& e : edits) {
        ADD_FAILURE() << take.id << ": a swap of markers " << e.marker << " and " << e.other_marker
                      << " on frames " << e.first << ".." << e.last;
      }
      frames += take.truth.frames();
    }
  }
  std::printf("swap repair on clean speech (with and without occlusions): %ld frames\n",
              static_cast<long>(frames));
}

TEST(SwapRepair, SpikesAreNoSwaps) {
  // A spike on one marker of a pair jumps, but exchanging the labels explains nothing.
  std::mt19937_64 rng(8);
  std::normal_distribution<float> dir(0.0f, 1.0f);
  std::uniform_real_distribution<float> size(5.0f, 15.0f);
  std::uniform_int_distribution<int> length(1, 3);
  for (const SessionTake& take : Session()) {
    const int markers = take.truth.markers();
    std::vector<float> xyz = Noisy(take.truth, rng);
    std::uniform_int_distribution<int> marker(0, markers - 1);
    for (int64_t f = 5; f + 5 < take.truth.frames(); f += 7) {
      const int m = marker(rng);
      float d[3] = {dir(rng), dir(rng), dir(rng)};
      const float scale = size(rng) / std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      const int len = length(rng);
      for (int64_t g = f; g < f + len; ++g) {
        for (int k = 0; k < 3; ++k) At(xyz, markers, g, m)[k] += d[k] * scale;
      }
    }
    const std::vector<float> ref = Reference(xyz, markers);
    std::vector<SampleEdit> edits;
    RepairSwaps(xyz.data(), take.truth.frames(), markers, ref.data(), SwapOptions(), edits);
    EXPECT_TRUE(edits.empty()) << take.id << ": " << edits.size() << " swaps";
  }
}

struct SwapFigures {
  int injected = 0, exact = 0, within_one = 0, spurious = 0;
  int64_t samples = 0, restored = 0;  // present samples of swapped pairs on their swap's frames

  double Detected() const { return static_cast<double>(within_one) / injected; }
  double Exact() const { return static_cast<double>(exact) / injected; }
  double Restored() const { return static_cast<double>(restored) / static_cast<double>(samples); }
};

// One take's swaps as the stage makes them (a random marker and its nearest neighbour, 3..24
// frames, some from frame 0 or to the end) in disjoint time slots, four in ten with a gap in
// one of the pair inside or across an edge of the swap (cut into `clean`). Without
// `unreliable`, no pair has an unreliable marker.
std::vector<Injected> PlanSwaps(
    int64_t frames, int markers, bool unreliable, std::vector<float>& clean, std::mt19937_64& rng) {
  std::vector<Injected> plan;
  std::uniform_int_distribution<int> marker(0, markers - 1), length(3, 24), chance(0, 9);
  std::uniform_int_distribution<int> gap_length(1, 6), gap_offset(-4, 24);
  auto allowed = [&](int m) {
    return unreliable || (RoleOf(m) != devices::MarkerRole::kUnreliable &&
                          RoleOf(Nearest(m)) != devices::MarkerRole::kUnreliable);
  };
  const auto slots = static_cast<int>(frames / 36);
  for (int slot = 0; slot < slots; ++slot) {
    if (chance(rng) < 3) continue;
    int a = marker(rng);
    while (!allowed(a)) a = marker(rng);
    const int b = Nearest(a);
    const int64_t len = length(rng);
    int64_t first = slot * 36 + 6;
    if (slot == 0 && chance(rng) < 5) first = 0;
    if (slot == slots - 1 && chance(rng) < 5) first = frames - len;
    const int64_t last = std::min(frames - 1, first + len - 1);
    if (chance(rng) < 4) {
      const int m = chance(rng) < 5 ? a : b;
      const int64_t g0 = std::clamp<int64_t>(first + gap_offset(rng), 0, frames - 1);
      Cut(clean, markers, m, g0, std::min(frames - 1, g0 + gap_length(rng) - 1));
    }
    plan.push_back({a, b, first, last});
  }
  return plan;
}

// Adds a take's repair to the figures: each planned swap found (exact or ±1 frame), the swapped
// pairs' samples back within 1 mm of `clean`, and edits that match no swap.
void Score(const SessionTake& take,
           const std::vector<Injected>& plan,
           const std::vector<Injected>& trimmed,
           const std::vector<float>& clean,
           std::vector<float>& xyz,
           const std::vector<SampleEdit>& edits,
           SwapFigures& out) {
  const int markers = take.truth.markers();
  const std::vector<std::string>& names = take.truth.layout.names;
  std::vector<bool> used(edits.size(), false);
  for (size_t s = 0; s < plan.size(); ++s) {
    if (trimmed[s].first > trimmed[s].last) continue;  // the whole swap fell into gaps
    ++out.injected;
    bool exact = false, near = false;
    for (size_t i = 0; i < edits.size(); ++i) {
      if (Matches(edits[i], trimmed[s], 0)) exact = true, used[i] = true;
      if (Matches(edits[i], trimmed[s], 1)) near = true, used[i] = true;
    }
    out.exact += exact ? 1 : 0;
    out.within_one += near ? 1 : 0;
    if (!near) {
      std::printf("missed swap: %s %s-%s frames %ld..%ld\n",
                  take.id.c_str(),
                  names[static_cast<size_t>(plan[s].a)].c_str(),
                  names[static_cast<size_t>(plan[s].b)].c_str(),
                  static_cast<long>(plan[s].first),
                  static_cast<long>(plan[s].last));
    }
    for (int64_t f = plan[s].first; f <= plan[s].last; ++f) {
      for (int m : {plan[s].a, plan[s].b}) {
        const float* p = At(xyz, markers, f, m);
        if (std::isnan(p[0])) continue;
        ++out.samples;
        out.restored += Distance(p, clean.data() + (f * markers + m) * 3) <= 1.0 ? 1 : 0;
      }
    }
  }
  for (size_t i = 0; i < edits.size(); ++i) {
    if (used[i]) continue;
    ++out.spurious;
    std::printf("spurious swap: %s %s-%s frames %ld..%ld\n",
                take.id.c_str(),
                names[static_cast<size_t>(edits[i].marker)].c_str(),
                names[static_cast<size_t>(edits[i].other_marker)].c_str(),
                static_cast<long>(edits[i].first),
                static_cast<long>(edits[i].last));
  }
}

// Injects swaps into every take's noisy truth `rounds` times over, repairs, and scores.
SwapFigures MeasureSwaps(bool unreliable, int rounds, uint64_t seed) {
  std::mt19937_64 rng(seed);
  SwapFigures figures;
  for (int round = 0; round < rounds; ++round) {
    for (const SessionTake& take : Session()) {
      const int markers = take.truth.markers();
      const int64_t frames = take.truth.frames();
      std::vector<float> clean = Noisy(take.truth, rng);
      const std::vector<Injected> plan = PlanSwaps(frames, markers, unreliable, clean, rng);
      std::vector<float> xyz = clean;
      std::vector<Injected> trimmed;
      for (const Injected& s : plan) {
        Swap(xyz, markers, s.a, s.b, s.first, s.last);
        trimmed.push_back(Trimmed(xyz, markers, s.a, s.b, s.first, s.last));
      }
      const std::vector<float> ref = Reference(xyz, markers);
      std::vector<SampleEdit> edits;
      RepairSwaps(xyz.data(), frames, markers, ref.data(), SwapOptions(), edits);
      Score(take, plan, trimmed, clean, xyz, edits, figures);
    }
  }
  std::printf(
      "swaps (%s): %d injected, %.1f %% found with exact boundaries, %.1f %% within one frame, "
      "%d spurious edits; %.2f %% of the swapped pairs' samples within 1 mm of the truth after "
      "repair\n",
      unreliable ? "all markers, as the stage picks them" : "face and rigid markers",
      figures.injected,
      100.0 * figures.Exact(),
      100.0 * figures.Detected(),
      figures.spurious,
      100.0 * figures.Restored());
  return figures;
}

TEST(SwapRepair, AccuracyOnSpeech) {
  const SwapFigures f = MeasureSwaps(false, 5, 6);
  ::testing::Test::RecordProperty("swap_detected_permille", static_cast<int>(1000 * f.Detected()));
  EXPECT_GE(f.injected, 200);
  EXPECT_GE(f.Detected(), 0.95);
  EXPECT_GE(f.Exact(), 0.9);
  EXPECT_LE(f.spurious, f.injected / 100);
  EXPECT_GE(f.Restored(), 0.99);
}

TEST(SwapRepair, AccuracyWithTheUnreliableMarkers) {
  // Inner lips lie on top of each other when the mouth is closed: a swap there may be invisible
  // (and harmless) at its start or end.
  const SwapFigures f = MeasureSwaps(true, 5, 7);
  EXPECT_GE(f.injected, 200);
  EXPECT_GE(f.Detected(), 0.85);
  EXPECT_GE(f.Restored(), 0.95);
}

TEST(SwapOptions, CheckNamesTheField) {
  EXPECT_TRUE(SwapOptions().Check().ok());
  SwapOptions o;
  o.max_pair_distance_mm = 0;
  EXPECT_EQ(o.Check().message(), "SwapOptions.max_pair_distance_mm must be > 0, got 0");
  o = SwapOptions();
  o.min_jump_mm = -1.5;
  EXPECT_EQ(o.Check().message(), "SwapOptions.min_jump_mm must be > 0, got -1.5");
  o = SwapOptions();
  o.max_cost_ratio = 1.5;
  EXPECT_EQ(o.Check().message(), "SwapOptions.max_cost_ratio must be in (0, 1), got 1.5");
  o.max_cost_ratio = NAN;
  EXPECT_FALSE(o.Check().ok());
}

// --- Spikes ------------------------------------------------------------------------------------

std::vector<int> FaceMarkers(int markers) {
  std::vector<int> out;
  for (int m = 0; m < markers; ++m) {
    if (RoleOf(m) == devices::MarkerRole::kFace) out.push_back(m);
  }
  return out;
}

void Offset(
    std::vector<float>& xyz, int markers, int m, int64_t first, int64_t last, const float* d) {
  for (int64_t f = first; f <= last; ++f) {
    for (int k = 0; k < 3; ++k) At(xyz, markers, f, m)[k] += d[k];
  }
}

TEST(SpikeRemoval, Nominal) {
  const devices::Take& truth = LongestTake();
  ASSERT_GT(truth.frames(), 300);
  std::mt19937_64 rng(11);
  const std::vector<float> clean = Noisy(truth, rng);
  std::vector<float> xyz = clean;
  const int markers = truth.markers();
  const int m = *truth.layout.Find("LLO2_R");
  const float d[3] = {0.0f, 4.0f, -3.0f};
  Offset(xyz, markers, m, 150, 150, d);
  Offset(xyz, markers, m, 250, 252, d);
  std::vector<SampleEdit> edits;
  RemoveSpikes(xyz.data(), truth.frames(), markers, FaceMarkers(markers), SpikeOptions(), edits);
  ASSERT_EQ(edits.size(), 2u);
  EXPECT_EQ(edits[0].kind, EditKind::kSpikeRemoved);
  EXPECT_EQ(edits[0].marker, m);
  EXPECT_EQ(edits[0].first, 150);
  EXPECT_EQ(edits[0].last, 150);
  EXPECT_EQ(edits[1].marker, m);
  EXPECT_EQ(edits[1].first, 250);
  EXPECT_EQ(edits[1].last, 252);
  for (size_t i = 0; i < xyz.size(); ++i) {
    const int64_t f = static_cast<int64_t>(i) / (3 * markers);
    const bool spike = static_cast<int>(i / 3 % static_cast<size_t>(markers)) == m &&
                       (f == 150 || (f >= 250 && f <= 252));
    if (spike) {
      EXPECT_TRUE(std::isnan(xyz[i]));
    } else {
      ASSERT_EQ(xyz[i], clean[i]) << "sample " << i;
    }
  }
}

TEST(SpikeRemoval, LongerRunsAreMotion) {
  const devices::Take& truth = LongestTake();
  std::mt19937_64 rng(12);
  std::vector<float> xyz = Noisy(truth, rng);
  const int markers = truth.markers();
  const int m = *truth.layout.Find("CHK3b_L");
  const float d[3] = {6.0f, 0.0f, 0.0f};
  Offset(xyz, markers, m, 150, 161, d);      // a level held for 12 frames
  Offset(xyz, markers, m, 200, 200 + 5, d);  // 6 frames: more than max_spike_frames
  std::vector<SampleEdit> edits;
  RemoveSpikes(xyz.data(), truth.frames(), markers, {m}, SpikeOptions(), edits);
  EXPECT_TRUE(edits.empty());
}

TEST(SpikeRemoval, OnlyTheListedMarkers) {
  const devices::Take& truth = LongestTake();
  std::mt19937_64 rng(13);
  std::vector<float> xyz = Noisy(truth, rng);
  const int markers = truth.markers();
  const int m = *truth.layout.Find("CHIN_C"), n = *truth.layout.Find("CHIN_L");
  const float d[3] = {6.0f, 0.0f, 0.0f};
  Offset(xyz, markers, m, 150, 150, d);
  Offset(xyz, markers, n, 150, 150, d);
  std::vector<SampleEdit> edits;
  RemoveSpikes(xyz.data(), truth.frames(), markers, {n}, SpikeOptions(), edits);
  ASSERT_EQ(edits.size(), 1u);
  EXPECT_EQ(edits[0].marker, n);
  EXPECT_FALSE(std::isnan(At(xyz, markers, 150, m)[0]));
}

TEST(SpikeRemoval, NextToGapsAndTheEnds) {
  const devices::Take& truth = LongestTake();
  std::mt19937_64 rng(14);
  std::vector<float> xyz = Noisy(truth, rng);
  const int markers = truth.markers();
  const int64_t frames = truth.frames();
  const int m = *truth.layout.Find("LLO_C");
  Cut(xyz, markers, m, 100, 110);
  const float d[3] = {0.0f, 0.0f, 7.0f};
  Offset(xyz, markers, m, 99, 99, d);                  // right before a gap
  Offset(xyz, markers, m, 111, 111, d);                // right after it
  Offset(xyz, markers, m, 0, 0, d);                    // the first frame
  Offset(xyz, markers, m, frames - 2, frames - 1, d);  // the last two
  std::vector<SampleEdit> edits;
  RemoveSpikes(xyz.data(), frames, markers, {m}, SpikeOptions(), edits);
  ASSERT_EQ(edits.size(), 4u);
  EXPECT_EQ(edits[0].first, 0);
  EXPECT_EQ(edits[1].first, 99);
  EXPECT_EQ(edits[2].first, 111);
  EXPECT_EQ(edits[3].first, frames - 2);
  EXPECT_EQ(edits[3].last, frames - 1);
}

TEST(SpikeRemoval, LeavesCleanSpeechAlone) {
  std::mt19937_64 rng(15);
  int64_t samples = 0, removed = 0;
  for (int round = 0; round < 3; ++round) {
    for (const SessionTake& take : Session()) {
      const int markers = take.truth.markers();
      const int64_t frames = take.truth.frames();
      std::vector<float> xyz = Noisy(take.truth, rng);
      CutGaps(xyz, markers, frames, 30, rng);  // gap edges are judged too
      std::vector<SampleEdit> edits;
      const std::vector<int> check = FaceMarkers(markers);
      RemoveSpikes(xyz.data(), frames, markers, check, SpikeOptions(), edits);
      for (const SampleEdit& e : edits) {
        removed += e.frames();
        std::printf("false spike: %s %s frames %ld..%ld\n",
                    take.id.c_str(),
                    take.truth.layout.names[static_cast<size_t>(e.marker)].c_str(),
                    static_cast<long>(e.first),
                    static_cast<long>(e.last));
      }
      samples += frames * static_cast<int64_t>(check.size());
    }
  }
  const double rate = static_cast<double>(removed) / static_cast<double>(samples);
  std::printf("spikes on clean speech: %ld of %ld samples removed (%.2g)\n",
              static_cast<long>(removed),
              static_cast<long>(samples),
              rate);
  EXPECT_LE(rate, 1e-5);
}

struct SpikeFigures {
  int injected = 0, caught = 0, exact = 0;
  int64_t extra = 0;  // samples removed that were no spike

  double Caught() const { return static_cast<double>(caught) / injected; }
  double Exact() const { return static_cast<double>(exact) / injected; }
};

// Injects spikes of 1..3 frames and min_mm..max_mm in a random direction, one every 20 frames
// on a random face marker, into every take's noisy truth `rounds` times over (with 30 random
// occlusions per take when `gaps`), removes them, and scores.
SpikeFigures MeasureSpikes(float min_mm, float max_mm, bool gaps, int rounds, uint64_t seed) {
  std::mt19937_64 rng(seed);
  SpikeFigures out;
  for (int round = 0; round < rounds; ++round) {
    for (const SessionTake& take : Session()) {
      const int markers = take.truth.markers();
      const int64_t frames = take.truth.frames();
      std::vector<float> xyz = Noisy(take.truth, rng);
      if (gaps) CutGaps(xyz, markers, frames, 30, rng);
      const std::vector<int> check = FaceMarkers(markers);
      std::uniform_int_distribution<size_t> pick(0, check.size() - 1);
      std::uniform_int_distribution<int> length(1, 3);
      std::uniform_real_distribution<float> size(min_mm, max_mm);
      std::normal_distribution<float> dir(0.0f, 1.0f);
      std::vector<Injected> spikes;  // marker in a
      for (int64_t f = 10; f + 10 < frames; f += 20) {
        const int m = check[pick(rng)];
        const int64_t last = f + length(rng) - 1;
        float d[3] = {dir(rng), dir(rng), dir(rng)};
        const float scale = size(rng) / std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        for (float& v : d) v *= scale;
        Offset(xyz, markers, m, f, last, d);
        spikes.push_back({m, m, f, last});
      }
      std::vector<SampleEdit> edits;
      RemoveSpikes(xyz.data(), frames, markers, check, SpikeOptions(), edits);
      int64_t removed = 0;
      for (const SampleEdit& e : edits) removed += e.frames();
      for (const Injected& s : spikes) {
        ++out.injected;
        bool all = true;
        for (int64_t f = s.first; f <= s.last; ++f) {
          all = all && std::isnan(At(xyz, markers, f, s.a)[0]);
        }
        out.caught += all ? 1 : 0;
        for (const SampleEdit& e : edits) {
          const bool same = e.marker == s.a && e.first == s.first && e.last == s.last;
          out.exact += same ? 1 : 0;
          removed -= same ? e.frames() : 0;
        }
      }
      out.extra += removed;
    }
  }
  std::printf(
      "spikes of 1..3 frames, %.0f..%.0f mm%s: %d injected, %.2f %% removed, %.2f %% exactly "
      "(one edit, the spike's frames); %ld other samples removed\n",
      min_mm,
      max_mm,
      gaps ? ", among occlusions" : "",
      out.injected,
      100.0 * out.Caught(),
      100.0 * out.Exact(),
      static_cast<long>(out.extra));
  return out;
}

TEST(SpikeRemoval, CatchesInjectedSpikes) {
  const SpikeFigures f = MeasureSpikes(5, 10, false, 3, 16);
  ::testing::Test::RecordProperty("spikes_caught_permille", static_cast<int>(1000 * f.Caught()));
  EXPECT_GE(f.injected, 500);
  EXPECT_GE(f.Caught(), 0.99);
  EXPECT_GE(f.Exact(), 0.98);
  EXPECT_LE(f.extra, f.injected / 100);
}

TEST(SpikeRemoval, CatchesInjectedSpikesAmongOcclusions) {
  const SpikeFigures f = MeasureSpikes(5, 10, true, 3, 17);
  EXPECT_GE(f.Caught(), 0.97);
  EXPECT_LE(f.extra, f.injected / 50);
}

TEST(SpikeRemoval, SmallerSpikes) {
  // 1.2 to 2 thresholds: most, not all (the lower lip's own motion can hide part of one).
  const SpikeFigures f = MeasureSpikes(3, 5, false, 3, 18);
  EXPECT_GE(f.Caught(), 0.8);
}

TEST(SpikeOptions, CheckNamesTheField) {
  EXPECT_TRUE(SpikeOptions().Check().ok());
  SpikeOptions o;
  o.threshold_mm = 0;
  EXPECT_EQ(o.Check().message(), "SpikeOptions.threshold_mm must be > 0, got 0");
  o = SpikeOptions();
  o.half_window = 1;
  EXPECT_EQ(o.Check().message(), "SpikeOptions.half_window must be 2..64, got 1");
  o = SpikeOptions();
  o.max_spike_frames = 0;
  EXPECT_EQ(o.Check().message(), "SpikeOptions.max_spike_frames must be 1..64, got 0");
}

}  // namespace
}  // namespace efase::ingest
