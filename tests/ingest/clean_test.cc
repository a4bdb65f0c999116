// The whole cleaning of simulated sessions against their ground truth: head rotation, clean
// marker error, gap fills, label swaps, and that every changed sample is accounted for.

#include "ingest/clean.h"

#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "ingest/markers.h"
#include "sim/face.h"

#include "tests/ingest/session_metrics.h"
#include "tests/ingest/session_truth.h"
#include "tests/support/matchers.h"
#include "tests/support/sim_session.h"

namespace efase::ingest {
namespace {

using testing::Percentile;
using testing::SessionTake;

struct Cleaned {
  std::vector<SessionTake> takes;
  HeadModel model;
  MarkerSelection selection;
  std::vector<CleanTake> clean;
};

const Cleaned& Session() {
  static const Cleaned c = [] {
    Cleaned out;
    out.takes = testing::ReadSessionTakes(efase::testing::CachedSession(10, 3));
    std::vector<const devices::Take*> raw;
    for (const SessionTake& t : out.takes) raw.push_back(&t.raw);
    Result<HeadModel> model = BuildHeadModel(raw, {});
    EXPECT_TRUE(model.ok()) << model.message();
    out.model = *model;
    MarkerSelectionOptions so;
    so.always_keep = out.model.rigid;
    Result<MarkerSelection> sel = SelectMarkers(raw, so);
    EXPECT_TRUE(sel.ok()) << sel.message();
    out.selection = *sel;
    CleanScratch scratch;
    for (const SessionTake& t : out.takes) {
      Result<CleanTake> c = Clean(t.raw, out.selection.layout, out.model, {}, &scratch);
      EXPECT_TRUE(c.ok()) << c.message();
      out.clean.push_back(std::move(*c));
    }
    return out;
  }();
  return c;
}

// The one rigid transform from the clean frames' head coordinates onto the truth's.
testing::Alignment AlignAll(const Cleaned& s) {
  std::vector<const FloatBuffer*> est;
  std::vector<const devices::Take*> truth;
  for (size_t k = 0; k < s.clean.size(); ++k) {
    est.push_back(&s.clean[k].clean);
    truth.push_back(&s.takes[k].truth);
  }
  return testing::AlignToTruth(est, s.selection.layout, truth);
}

bool Covered(const std::vector<SampleEdit>& edits,
             int marker,
             int64_t f,
             std::set<EditKind> kinds) {
  for (const SampleEdit& e : edits) {
    if (kinds.count(e.kind) && (e.marker == marker || e.other_marker == marker) && f >= e.first &&
        f <= e.last) {
      return true;
    }
  }
  return false;
}

TEST(Clean, KeepsTheReliableMarkers) {
  const Cleaned& s = Session();
  const sim::FaceModel& face = sim::DefaultFace();
  EXPECT_EQ(s.selection.layout.size(), 90);
  for (const std::string& name : s.selection.layout.names) {
    EXPECT_NE(face.markers[static_cast<size_t>(face.Index(name))].role,
              devices::MarkerRole::kUnreliable)
        << name;
  }
}

TEST(Clean, HeadRotationMatchesTruth) {
  const Cleaned& s = Session();
  std::vector<const std::vector<HeadPose>*> est, truth;
  for (size_t k = 0; k < s.clean.size(); ++k) {
    est.push_back(&s.clean[k].poses);
    truth.push_back(&s.takes[k].poses);
  }
  const std::vector<double> e = testing::RotationErrorsDeg(est, truth);
  const double median = Percentile(e, 50), p99 = Percentile(e, 99);
  std::printf("head rotation error, %zu frames: median %.3f deg, p99 %.3f deg, max %.3f deg\n",
              e.size(),
              median,
              p99,
              Percentile(e, 100));
  EXPECT_LT(median, 0.3);
  EXPECT_LT(p99, 1.0);
}

TEST(Clean, CleanMarkersMatchTruth) {
  const Cleaned& s = Session();
  const devices::MarkerLayout& layout = s.selection.layout;
  const testing::Alignment a = AlignAll(s);
  std::vector<double> all, measured, short_fill, long_fill;
  int64_t missing = 0;
  for (size_t k = 0; k < s.clean.size(); ++k) {
    const SessionTake& t = s.takes[k];
    const CleanTake& c = s.clean[k];
    for (int m = 0; m < layout.size(); ++m) {
      const std::string& name = layout.names[static_cast<size_t>(m)];
      if (!testing::Reliable(name)) continue;
      const int raw_m = *t.raw.layout.Find(name);
      for (int64_t f = 0; f < t.raw.frames(); ++f) {
        const double e = testing::ErrorMm(a, c.clean, layout, f, m, t.truth);
        if (std::isnan(e)) {
          ++missing;
          continue;
        }
        all.push_back(e);
        const bool was_missing = std::isnan(t.raw.frame(f)[3 * raw_m]);
        if (!was_missing) {
          measured.push_back(e);
          continue;
        }
        // The length of the raw gap this sample was in.
        int64_t lo = f, hi = f;
        while (lo > 0 && std::isnan(t.raw.frame(lo - 1)[3 * raw_m])) --lo;
        while (hi + 1 < t.raw.frames() && std::isnan(t.raw.frame(hi + 1)[3 * raw_m])) ++hi;
        (hi - lo + 1 <= 10 ? short_fill : long_fill).push_back(e);
      }
    }
  }
  const double rms = testing::Rms(all);
  std::printf(
      "clean markers vs truth (reliable markers, one global rigid alignment): RMS %.3f mm "
      "over %zu samples (measured %.3f mm; filled in gaps <= 10 frames: %.3f mm over %zu; "
      "longer gaps: %.3f mm over %zu; %lld left missing)\n",
      rms,
      all.size(),
      testing::Rms(measured),
      testing::Rms(short_fill),
      short_fill.size(),
      testing::Rms(long_fill),
      long_fill.size(),
      static_cast<long long>(missing));
  EXPECT_LT(rms, 0.5);
  ASSERT_GT(short_fill.size(), 100u);
  EXPECT_LT(testing::Rms(short_fill), 1.0);
  EXPECT_LT(static_cast<double>(missing), 0.001 * static_cast<double>(all.size()));
}

TEST(Clean, RepairsInjectedSwaps) {
  const Cleaned& s = Session();
  const devices::MarkerLayout& layout = s.selection.layout;
  const testing::Alignment a = AlignAll(s);
  int injected = 0, detected = 0, left = 0;
  double worst = 0;
  for (size_t k = 0; k < s.clean.size(); ++k) {
    const SessionTake& t = s.takes[k];
    const CleanTake& c = s.clean[k];
    for (const testing::TruthSwap& sw : t.swaps) {
      ++injected;
      const int ra = *t.raw.layout.Find(sw.a), rb = *t.raw.layout.Find(sw.b);
      bool found = false;
      for (const SampleEdit& e : c.edits) {
        found = found ||
                (e.kind == EditKind::kSwapRepaired && std::min(ra, rb) == e.marker &&
                 std::max(ra, rb) == e.other_marker && e.first <= sw.last && e.last >= sw.first);
      }
      detected += found ? 1 : 0;
      if (!found)
        std::printf("swap not detected: %s %s frames %lld..%lld of %s\n",
                    sw.a.c_str(),
                    sw.b.c_str(),
                    static_cast<long long>(sw.first),
                    static_cast<long long>(sw.last),
                    t.id.c_str());
      // Whatever was detected, the clean data the synthesis uses holds no swapped sample.
      for (const std::string& name : {sw.a, sw.b}) {
        const std::optional<int> m = layout.Find(name);
        if (!m) continue;
        for (int64_t f = sw.first; f <= sw.last; ++f) {
          const double e = testing::ErrorMm(a, c.clean, layout, f, *m, t.truth);
          if (std::isnan(e)) continue;
          worst = std::max(worst, e);
          left += e > 2.0 ? 1 : 0;
        }
      }
    }
  }
  std::printf(
      "label swaps: %d injected, %d detected (%.1f %%); worst clean sample on a swap's "
      "frames %.2f mm; %d samples over 2 mm\n",
      injected,
      detected,
      100.0 * detected / std::max(1, injected),
      worst,
      left);
  ASSERT_GE(injected, 15);
  EXPECT_GE(detected, 0.9 * injected);
  EXPECT_EQ(left, 0);
}

TEST(Clean, EveryChangedSampleIsRecorded) {
  const Cleaned& s = Session();
  const devices::MarkerLayout& layout = s.selection.layout;
  const std::set<EditKind> fills = {
      EditKind::kSplineFill, EditKind::kNeighbourFill, EditKind::kExcluded};
  int64_t checked = 0;
  for (size_t k = 0; k < s.clean.size(); ++k) {
    const SessionTake& t = s.takes[k];
    const CleanTake& c = s.clean[k];
    for (int m = 0; m < layout.size(); ++m) {
      const int raw_m = *t.raw.layout.Find(layout.names[static_cast<size_t>(m)]);
      for (int64_t f = 0; f < t.raw.frames(); ++f) {
        const bool raw_missing = std::isnan(t.raw.frame(f)[3 * raw_m]);
        const bool clean_missing =
            std::isnan(c.clean[static_cast<size_t>((f * layout.size() + m) * 3)]);
        if (raw_missing) {
          // A sample the stage did not see is either filled by a recorded fill or left missing
          // by a recorded exclusion (or came from a swap partner).
          ++checked;
          EXPECT_TRUE(Covered(c.edits, raw_m, f, fills) ||
                      Covered(c.edits, raw_m, f, {EditKind::kSwapRepaired}))
              << layout.names[static_cast<size_t>(m)] << " frame " << f << " of " << t.id;
        }
        if (clean_missing) {
          EXPECT_TRUE(Covered(c.edits, raw_m, f, {EditKind::kExcluded}))
              << layout.names[static_cast<size_t>(m)] << " frame " << f << " of " << t.id;
        }
      }
    }
  }
  EXPECT_GT(checked, 100);
}

TEST(Clean, Errors) {
  const Cleaned& s = Session();
  devices::Take take = s.takes[0].raw;
  take.layout.names[50] = "ELSEWHERE";
  const std::string lost = s.takes[0].raw.layout.names[50];
  Result<CleanTake> mismatch = Clean(take, s.selection.layout, s.model, {});
  ASSERT_FALSE(mismatch.ok());
  EXPECT_THAT(mismatch.message(), HasSubstr(lost)) << mismatch.message();
  devices::Take empty = s.takes[0].raw;
  empty.xyz.clear();
  Result<CleanTake> none = Clean(empty, s.selection.layout, s.model, {});
  ASSERT_FALSE(none.ok());
  EXPECT_THAT(none.message(), HasSubstr("no frames"));
  devices::Take metres = s.takes[0].raw;
  metres.units = "m";
  EXPECT_FALSE(Clean(metres, s.selection.layout, s.model, {}).ok());
  CleanOptions bad;
  bad.pose.scale_mm = 0;
  EXPECT_FALSE(Clean(s.takes[0].raw, s.selection.layout, s.model, bad).ok());
}

TEST(SelectMarkers, DropsMarkersMissingTooOften) {
  const Cleaned& s = Session();
  for (const MarkerStats& m : s.selection.markers) {
    EXPECT_EQ(
        m.kept,
        (m.missing_fraction <= 0.05 && m.gaps_per_s <= 0.1) ||
            std::find(s.model.rigid.begin(), s.model.rigid.end(), m.name) != s.model.rigid.end())
        << m.name;
  }
  EXPECT_FALSE(SelectMarkers({}, {}).ok());
  MarkerSelectionOptions none;
  none.max_missing_fraction = -1;
  EXPECT_FALSE(SelectMarkers({&s.takes[0].raw}, none).ok());
}

}  // namespace
}  // namespace efase::ingest
