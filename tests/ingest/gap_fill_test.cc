// Gap filling: contracts on small synthetic takes, accuracy on a simulated session's truth.

#include "ingest/gap_fill.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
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

// frames × markers × 3 samples of a small synthetic face: every marker a different mix of two
// smooth signals around its own rest position, so each one is predicted exactly by the others.
std::vector<float> Synthetic(int64_t frames, int markers) {
  std::vector<float> xyz(static_cast<size_t>(frames * markers * 3));
  for (int64_t f = 0; f < frames; ++f) {
    const double t = static_cast<double>(f) / 120.0;
    const double u = std::sin(2 * M_PI * 1.3 * t), v = std::cos(2 * M_PI * 0.7 * t + 0.4);
    for (int m = 0; m < markers; ++m) {
      for (int k = 0; k < 3; ++k) {
        const double w = 1.0 + 0.3 * m + 0.2 * k;
        xyz[static_cast<size_t>((f * markers + m) * 3 + k)] =
            static_cast<float>(10.0 * m + 5.0 * k + 4.0 * w * u + (3.0 - 0.5 * k) * v);
      }
    }
  }
  return xyz;
}

std::vector<int> AllMarkers(int markers) {
  std::vector<int> all(static_cast<size_t>(markers));
  for (int m = 0; m < markers; ++m) all[static_cast<size_t>(m)] = m;
  return all;
}

// The largest 3-D distance between a and b over marker `marker`'s frames first..last.
double MaxError(const std::vector<float>& a,
                const std::vector<float>& b,
                int markers,
                int marker,
                int64_t first,
                int64_t last) {
  double worst = 0;
  for (int64_t f = first; f <= last; ++f) {
    double d = 0;
    for (int k = 0; k < 3; ++k) {
      const size_t i = static_cast<size_t>((f * markers + marker) * 3 + k);
      d += (a[i] - b[i]) * (a[i] - b[i]);
    }
    worst = std::max(worst, std::sqrt(d));
  }
  return worst;
}

TEST(GapFill, Nominal) {
  const int markers = 6;
  const std::vector<float> truth = Synthetic(600, markers);
  std::vector<float> xyz = truth;
  Cut(xyz, markers, 2, 100, 107);  // short: spline
  Cut(xyz, markers, 3, 300, 359);  // long: neighbours
  std::vector<SampleEdit> edits;
  FillGaps(xyz.data(), 600, markers, AllMarkers(markers), GapFillOptions(), edits);
  ASSERT_EQ(edits.size(), 2u);
  EXPECT_EQ(edits[0].kind, EditKind::kSplineFill);
  EXPECT_EQ(edits[0].marker, 2);
  EXPECT_EQ(edits[0].first, 100);
  EXPECT_EQ(edits[0].last, 107);
  EXPECT_EQ(edits[1].kind, EditKind::kNeighbourFill);
  EXPECT_EQ(edits[1].marker, 3);
  EXPECT_EQ(edits[1].first, 300);
  EXPECT_EQ(edits[1].last, 359);
  EXPECT_LT(MaxError(xyz, truth, markers, 2, 100, 107), 0.05);
  EXPECT_LT(MaxError(xyz, truth, markers, 3, 300, 359), 0.05);
}

TEST(GapFill, NoGapNoEdit) {
  std::vector<float> xyz = Synthetic(200, 4);
  const std::vector<float> before = xyz;
  std::vector<SampleEdit> edits;
  FillGaps(xyz.data(), 200, 4, AllMarkers(4), GapFillOptions(), edits);
  EXPECT_TRUE(edits.empty());
  EXPECT_EQ(xyz, before);
}

TEST(GapFill, PresentSamplesUntouched) {
  const int markers = 8;
  std::vector<float> xyz = Synthetic(1000, markers);
  std::mt19937_64 rng(3);
  std::normal_distribution<float> noise(0.0f, 0.15f);
  for (float& v : xyz) v += noise(rng);
  std::uniform_int_distribution<int> marker(0, markers - 1), length(1, 60);
  std::uniform_int_distribution<int64_t> start(0, 990);
  for (int i = 0; i < 40; ++i) {
    const int64_t first = start(rng);
    Cut(xyz, markers, marker(rng), first, std::min<int64_t>(999, first + length(rng) - 1));
  }
  const std::vector<float> before = xyz;
  std::vector<SampleEdit> edits;
  FillGaps(xyz.data(), 1000, markers, AllMarkers(markers), GapFillOptions(), edits);
  EXPECT_FALSE(edits.empty());
  for (size_t i = 0; i < xyz.size(); ++i) {
    if (!std::isnan(before[i])) {
      ASSERT_EQ(xyz[i], before[i]) << "sample " << i;
    }
  }
  // Every missing sample is either filled (all three coordinates) or named by a kExcluded edit.
  for (const SampleEdit& e : edits) {
    for (int64_t f = e.first; f <= e.last; ++f) {
      const float* p = xyz.data() + (f * markers + e.marker) * 3;
      if (e.kind == EditKind::kExcluded) {
        EXPECT_TRUE(std::isnan(p[0]) && std::isnan(p[1]) && std::isnan(p[2]));
      } else {
        EXPECT_FALSE(std::isnan(p[0]) || std::isnan(p[1]) || std::isnan(p[2]));
      }
    }
  }
}

TEST(GapFill, TooLittleContextGoesToNeighbourFill) {
  const int markers = 5;
  const std::vector<float> truth = Synthetic(400, markers);
  std::vector<float> xyz = truth;
  // Two present samples between two gaps: less than min_context (3) on that side.
  Cut(xyz, markers, 1, 100, 104);
  Cut(xyz, markers, 1, 107, 110);
  std::vector<SampleEdit> edits;
  FillGaps(xyz.data(), 400, markers, {1}, GapFillOptions(), edits);
  ASSERT_EQ(edits.size(), 2u);
  EXPECT_EQ(edits[0].kind, EditKind::kNeighbourFill);
  EXPECT_EQ(edits[1].kind, EditKind::kNeighbourFill);
  EXPECT_LT(MaxError(xyz, truth, markers, 1, 100, 110), 0.05);
}

TEST(GapFill, TooLittleContextAndNoNeighbourIsExcluded) {
  std::vector<float> xyz = Synthetic(400, 1);
  Cut(xyz, 1, 0, 100, 104);
  Cut(xyz, 1, 0, 107, 110);
  std::vector<SampleEdit> edits;
  FillGaps(xyz.data(), 400, 1, {0}, GapFillOptions(), edits);
  ASSERT_EQ(edits.size(), 2u);
  EXPECT_EQ(edits[0].kind, EditKind::kExcluded);
  EXPECT_EQ(edits[1].kind, EditKind::kExcluded);
  EXPECT_TRUE(std::isnan(xyz[100 * 3]));
  EXPECT_TRUE(std::isnan(xyz[110 * 3]));
}

TEST(GapFill, GapsAtTheEnds) {
  const int markers = 5;
  const std::vector<float> truth = Synthetic(500, markers);
  std::vector<float> xyz = truth;
  Cut(xyz, markers, 0, 0, 5);
  Cut(xyz, markers, 4, 450, 499);
  std::vector<SampleEdit> edits;
  FillGaps(xyz.data(), 500, markers, AllMarkers(markers), GapFillOptions(), edits);
  ASSERT_EQ(edits.size(), 2u);
  EXPECT_EQ(edits[0].kind, EditKind::kNeighbourFill);
  EXPECT_EQ(edits[0].first, 0);
  EXPECT_EQ(edits[0].last, 5);
  EXPECT_EQ(edits[1].kind, EditKind::kNeighbourFill);
  EXPECT_EQ(edits[1].first, 450);
  EXPECT_EQ(edits[1].last, 499);
  EXPECT_LT(MaxError(xyz, truth, markers, 0, 0, 5), 0.05);
  EXPECT_LT(MaxError(xyz, truth, markers, 4, 450, 499), 0.05);
}

TEST(GapFill, MarkerMissingEntirelyIsExcluded) {
  const int markers = 4;
  std::vector<float> xyz = Synthetic(300, markers);
  Cut(xyz, markers, 2, 0, 299);
  std::vector<SampleEdit> edits;
  GapFillOptions o;
  o.max_gap = 1000;
  FillGaps(xyz.data(), 300, markers, AllMarkers(markers), o, edits);
  ASSERT_EQ(edits.size(), 1u);
  EXPECT_EQ(edits[0].kind, EditKind::kExcluded);
  EXPECT_EQ(edits[0].marker, 2);
  EXPECT_EQ(edits[0].first, 0);
  EXPECT_EQ(edits[0].last, 299);
  for (int64_t f = 0; f < 300; ++f) EXPECT_TRUE(std::isnan(xyz[(f * markers + 2) * 3]));
}

TEST(GapFill, LongerThanMaxGapIsExcluded) {
  const int markers = 4;
  std::vector<float> xyz = Synthetic(800, markers);
  Cut(xyz, markers, 1, 200, 200 + 240);  // 241 frames
  std::vector<SampleEdit> edits;
  FillGaps(xyz.data(), 800, markers, AllMarkers(markers), GapFillOptions(), edits);
  ASSERT_EQ(edits.size(), 1u);
  EXPECT_EQ(edits[0].kind, EditKind::kExcluded);
  EXPECT_EQ(edits[0].frames(), 241);
  EXPECT_TRUE(std::isnan(xyz[(300 * markers + 1) * 3]));
}

TEST(GapFill, ReadsButDoesNotFillUnlistedMarkers) {
  const int markers = 4;
  const std::vector<float> truth = Synthetic(400, markers);
  std::vector<float> xyz = truth;
  Cut(xyz, markers, 0, 50, 54);
  Cut(xyz, markers, 3, 200, 260);
  std::vector<SampleEdit> edits;
  FillGaps(xyz.data(), 400, markers, {3}, GapFillOptions(), edits);
  ASSERT_EQ(edits.size(), 1u);
  EXPECT_EQ(edits[0].marker, 3);
  EXPECT_TRUE(std::isnan(xyz[(50 * markers + 0) * 3]));
  EXPECT_LT(MaxError(xyz, truth, markers, 3, 200, 260), 0.05);
}

TEST(GapFill, NeighboursMissingAcrossTheGapAreNotUsed) {
  const int markers = 3;
  const std::vector<float> truth = Synthetic(400, markers);
  std::vector<float> xyz = truth;
  Cut(xyz, markers, 0, 100, 160);
  Cut(xyz, markers, 1, 150, 150);
  Cut(xyz, markers, 2, 130, 131);
  std::vector<SampleEdit> edits;
  FillGaps(xyz.data(), 400, markers, {0}, GapFillOptions(), edits);
  ASSERT_EQ(edits.size(), 1u);
  EXPECT_EQ(edits[0].kind, EditKind::kExcluded);
}

TEST(GapFillOptions, CheckNamesTheField) {
  EXPECT_TRUE(GapFillOptions().Check().ok());
  struct Case {
    void (*set)(GapFillOptions&);
    const char* message;
  };
  const Case cases[] = {
      {[](GapFillOptions& o) { o.max_spline_gap = 0; },
       "GapFillOptions.max_spline_gap must be 1..max_gap, got 0"},
      {[](GapFillOptions& o) { o.max_spline_gap = 300; },
       "GapFillOptions.max_spline_gap must be 1..max_gap, got 300"},
      {[](GapFillOptions& o) { o.max_gap = 0; },
       "GapFillOptions.max_gap must be 1..16777216, got 0"},
      {[](GapFillOptions& o) { o.spline_context = 1; },
       "GapFillOptions.spline_context must be 2..1000, got 1"},
      {[](GapFillOptions& o) { o.min_context = 7; },
       "GapFillOptions.min_context must be 2..spline_context, got 7"},
      {[](GapFillOptions& o) { o.neighbours = 0; },
       "GapFillOptions.neighbours must be 1..32, got 0"},
      {[](GapFillOptions& o) { o.regression_window = -5; },
       "GapFillOptions.regression_window must be 1..16777216, got -5"},
      {[](GapFillOptions& o) { o.min_regression_frames = 0; },
       "GapFillOptions.min_regression_frames must be 1..2·regression_window, got 0"},
  };
  for (const Case& c : cases) {
    GapFillOptions o;
    c.set(o);
    const Status s = o.Check();
    EXPECT_FALSE(s.ok()) << c.message;
    EXPECT_EQ(s.message(), c.message);
  }
}

// --- Accuracy on speech motion -----------------------------------------------------------------

bool IsFace(int marker) {
  return sim::DefaultFace().markers[static_cast<size_t>(marker)].role == devices::MarkerRole::kFace;
}

std::string RegionOf(int marker) {
  const std::string& name = sim::DefaultFace().markers[static_cast<size_t>(marker)].name;
  for (const char* lip : {"ULO", "LLO", "LC_"}) {
    if (name.rfind(lip, 0) == 0) return "lips";
  }
  if (name.rfind("CHK", 0) == 0) return "cheeks";
  return "other";
}

struct Figures {
  double squared = 0;
  int64_t samples = 0;
  void Add(double d2) { squared += d2, ++samples; }
  double Rms() const { return samples > 0 ? std::sqrt(squared / samples) : NAN; }
};

// Cuts `gaps` random gaps of min_len..max_len frames into the face markers of every take's
// truth with 0.15 mm noise, fills them, and adds each filled sample's squared 3-D error against
// the truth to the figures of its edit kind and region.
void MeasureFill(const GapFillOptions& options,
                 int gaps,
                 int min_len,
                 int max_len,
                 uint64_t seed,
                 Figures& spline,
                 std::map<std::string, Figures>& neighbour,
                 int& excluded) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.15f);
  for (const SessionTake& take : Session()) {
    const devices::Take& truth = take.truth;
    const int markers = truth.markers();
    const int64_t frames = truth.frames();
    std::vector<float> xyz(truth.xyz.begin(), truth.xyz.end());
    for (float& v : xyz) v += noise(rng);
    std::uniform_int_distribution<int> marker(0, markers - 1), length(min_len, max_len);
    std::uniform_int_distribution<int64_t> start(0, frames - 1);
    for (int g = 0; g < gaps;) {
      const int m = marker(rng);
      if (!IsFace(m)) continue;
      const int64_t first = start(rng);
      Cut(xyz, markers, m, first, std::min(frames - 1, first + length(rng) - 1));
      ++g;
    }
    std::vector<SampleEdit> edits;
    FillGaps(xyz.data(), frames, markers, AllMarkers(markers), options, edits);
    for (const SampleEdit& e : edits) {
      if (e.kind == EditKind::kExcluded) {
        ++excluded;
        continue;
      }
      for (int64_t f = e.first; f <= e.last; ++f) {
        const float* p = xyz.data() + (f * markers + e.marker) * 3;
        const float* q = truth.frame(f) + 3 * e.marker;
        double d2 = 0;
        for (int k = 0; k < 3; ++k) d2 += (p[k] - q[k]) * (p[k] - q[k]);
        if (e.kind == EditKind::kSplineFill) spline.Add(d2);
        if (e.kind == EditKind::kNeighbourFill) {
          neighbour[RegionOf(e.marker)].Add(d2);
          neighbour["all"].Add(d2);
        }
      }
    }
  }
}

TEST(GapFillAccuracy, ShortGapsBySpline) {
  Figures spline;
  std::map<std::string, Figures> neighbour;
  int excluded = 0;
  MeasureFill(GapFillOptions(), 40, 1, 10, 7, spline, neighbour, excluded);
  std::printf("spline fill, gaps of 1..10 frames: RMS %.3f mm over %ld samples\n",
              spline.Rms(),
              static_cast<long>(spline.samples));
  ::testing::Test::RecordProperty("spline_rms_um", static_cast<int>(spline.Rms() * 1000));
  EXPECT_GT(spline.samples, 1000);
  EXPECT_LT(spline.Rms(), 1.0);
  EXPECT_LT(spline.Rms(), 0.4);  // measured 0.24 mm: a guard against losing accuracy
}

TEST(GapFillAccuracy, LongGapsByNeighbours) {
  Figures spline;
  std::map<std::string, Figures> neighbour;
  int excluded = 0;
  MeasureFill(GapFillOptions(), 10, 20, 100, 9, spline, neighbour, excluded);
  for (const auto& [region, f] : neighbour) {
    std::printf("neighbour fill, gaps of 20..100 frames, %s: RMS %.3f mm over %ld samples\n",
                region.c_str(),
                f.Rms(),
                static_cast<long>(f.samples));
  }
  std::printf("excluded gaps: %d\n", excluded);
  ::testing::Test::RecordProperty("neighbour_rms_um",
                                  static_cast<int>(neighbour["all"].Rms() * 1000));
  EXPECT_GT(neighbour["all"].samples, 5000);
  // Measured 0.53 mm on the lips, 0.14 mm on the cheeks, 0.28 mm over all: the simulated face
  // moves almost linearly with a few controls, which neighbours predict well.
  EXPECT_LT(neighbour["lips"].Rms(), 1.2);
  EXPECT_LT(neighbour["cheeks"].Rms(), 0.4);
  EXPECT_LT(neighbour["all"].Rms(), 0.6);
}

}  // namespace
}  // namespace efase::ingest
