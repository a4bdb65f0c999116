#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <queue>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "ingest/outliers.h"
#include "ingest/outliers_internal.h"

namespace efase::ingest {
namespace {

using internal::Distance2;
using internal::Positive;
using internal::Samples;

// --- Spikes ------------------------------------------------------------------------------------
//
// One pass screens every sample against the midpoint of its neighbours (a few operations per
// sample); only around the rare candidates are samples judged against a robust line through
// their neighbours (the repeated median, indifferent to speech's own velocity and to up to half
// the neighbours being spikes), worst first, and each flagged run is confirmed as an excursion
// that comes back to a smooth path before it is removed.

constexpr int kMaxHalfWindow = 64;
// Candidates for a spike: samples further than this share of the threshold from the midpoint of
// their neighbours (see ScreenSpikes).
constexpr double kScreen = 0.4;
// An excursion's context must fit its curve to within this share of the threshold (RMS): about
// twice what speech motion with the stage's noise gives, a third of what a level change of twice
// the threshold gives.
constexpr double kMaxContextRms = 0.2;

// Samples near the screened candidates of one marker, judged together.
struct SpikeRegion {
  int marker = 0;
  int64_t first = 0, last = 0;   // frames, inclusive
  std::vector<uint8_t> flagged;  // per frame of the region
  std::vector<double> residual;  // per frame: distance from the neighbours' prediction

  bool Flagged(int64_t f) const {
    return f >= first && f <= last && flagged[static_cast<size_t>(f - first)] != 0;
  }
};

// A sample that may serve as a neighbour: present and not flagged.
bool Usable(const Samples& s, const SpikeRegion& r, int64_t f) {
  return s.present(f, r.marker) && !r.Flagged(f);
}

double Median(double* v, int n) {
  std::sort(v, v + n);
  return (n % 2) != 0 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The repeated-median line (Siegel) through (t, x) evaluated at t = 0: robust to almost half the
// points being outliers, and unbiased on linear motion whatever the points' spacing.
double RepeatedMedianAtZero(const double* t, const double* x, int n) {
  std::array<double, 2 * kMaxHalfWindow> slopes{}, inner{};
  for (int i = 0; i < n; ++i) {
    int k = 0;
    for (int j = 0; j < n; ++j) {
      if (j != i) inner[static_cast<size_t>(k++)] = (x[j] - x[i]) / (t[j] - t[i]);
    }
    slopes[static_cast<size_t>(i)] = Median(inner.data(), k);
  }
  const double slope = Median(slopes.data(), n);
  for (int i = 0; i < n; ++i) inner[static_cast<size_t>(i)] = x[i] - slope * t[i];
  return Median(inner.data(), n);
}

// The distance of sample f from what its nearest usable neighbours predict: up to half_window
// on each side, looking up to half_window + max_spike_frames frames away (past flagged or
// missing samples); 0 when fewer than three are found.
double SpikeResidual(const Samples& s, const SpikeRegion& r, int64_t f, const SpikeOptions& o) {
  std::array<double, 2 * kMaxHalfWindow> t{};
  std::array<std::array<double, 2 * kMaxHalfWindow>, 3> x{};
  int n = 0;
  const int64_t reach = o.half_window + o.max_spike_frames;
  for (const int step : {-1, 1}) {
    int found = 0;
    for (int64_t g = f + step;
         found < o.half_window && g >= 0 && g < s.frames && std::abs(g - f) <= reach;
         g += step) {
      if (!Usable(s, r, g)) continue;
      t[static_cast<size_t>(n)] = static_cast<double>(g - f);
      for (int k = 0; k < 3; ++k) {
        x[static_cast<size_t>(k)][static_cast<size_t>(n)] = s.at(g, r.marker)[k];
      }
      ++n, ++found;
    }
  }
  if (n < 3) return 0;
  double d2 = 0;
  for (int k = 0; k < 3; ++k) {
    const double e =
        s.at(f, r.marker)[k] - RepeatedMedianAtZero(t.data(), x[static_cast<size_t>(k)].data(), n);
    d2 += e * e;
  }
  return std::sqrt(d2);
}

// Flags the region's samples one at a time, the worst first, each judged without the ones
// already flagged: a run of spikes then cannot hide itself or its neighbours.
void FlagWorstFirst(const Samples& s, const SpikeOptions& o, SpikeRegion& r) {
  const auto n = static_cast<size_t>(r.last - r.first + 1);
  r.flagged.assign(n, 0);
  r.residual.assign(n, 0.0);
  // Samples over the threshold, worst on top; an entry whose residual has changed since it was
  // pushed is stale and skipped.
  std::priority_queue<std::pair<double, size_t>> worst;
  auto judge = [&](int64_t f) {
    const size_t i = static_cast<size_t>(f - r.first);
    if (r.flagged[i] != 0 || !s.present(f, r.marker)) return;
    r.residual[i] = SpikeResidual(s, r, f, o);
    if (r.residual[i] > o.threshold_mm) worst.push({r.residual[i], i});
  };
  for (int64_t f = r.first; f <= r.last; ++f) judge(f);
  while (!worst.empty()) {
    const auto [residual, i] = worst.top();
    worst.pop();
    if (r.flagged[i] != 0 || residual != r.residual[i]) continue;
    r.flagged[i] = 1;
    // The samples that may have had this one among their neighbours.
    const int64_t at = r.first + static_cast<int64_t>(i);
    const int64_t reach = o.half_window + o.max_spike_frames;
    const int64_t hi = std::min(r.last, at + reach);
    for (int64_t f = std::max(r.first, at - reach); f <= hi; ++f) judge(f);
  }
}

// The usable samples around a flagged run that a smooth path is fitted to: up to 2·half_window
// on each side, within 3·half_window + max_spike_frames frames, for a cubic; next to a gap or
// an end of the take, the three nearest of the one side for a line. False when neither fits.
struct PathContext {
  std::array<int64_t, 4 * kMaxHalfWindow> frames{};
  int n = 0;
  int degree = 3;
};

bool GatherContext(const Samples& s,
                   const SpikeRegion& r,
                   int64_t first,
                   int64_t last,
                   const SpikeOptions& o,
                   PathContext& c) {
  std::array<int64_t, 2 * kMaxHalfWindow> before{}, after{};
  int left = 0, right = 0;
  const int per_side = 2 * o.half_window;
  const int64_t reach = 3 * o.half_window + o.max_spike_frames;
  for (int64_t f = first - 1; f >= std::max<int64_t>(0, first - reach) && left < per_side; --f) {
    if (Usable(s, r, f)) before[static_cast<size_t>(left++)] = f;
  }
  for (int64_t f = last + 1; f <= std::min(s.frames - 1, last + reach) && right < per_side; ++f) {
    if (Usable(s, r, f)) after[static_cast<size_t>(right++)] = f;
  }
  c.degree = 3;
  if (left < 2 || right < 2) {
    const bool use_left = left >= right;
    if ((use_left ? left : right) < 3) return false;
    c.degree = 1;
    left = use_left ? 3 : 0;
    right = use_left ? 0 : 3;
  }
  c.n = 0;
  for (int i = 0; i < left; ++i)
    c.frames[static_cast<size_t>(c.n++)] = before[static_cast<size_t>(i)];
  for (int i = 0; i < right; ++i)
    c.frames[static_cast<size_t>(c.n++)] = after[static_cast<size_t>(i)];
  return true;
}

// A polynomial path of degree 1..3 through a marker's samples, least squares per coordinate.
class PathFit {
 public:
  PathFit(const Samples& s, int marker, const PathContext& c, double center, double scale)
      : s_(s), marker_(marker), degree_(c.degree), center_(center), scale_(scale) {
    Eigen::Matrix4d a = Eigen::Matrix4d::Zero();
    for (int k = degree_ + 1; k < 4; ++k) a(k, k) = 1;
    Eigen::Matrix<double, 4, 3> b = Eigen::Matrix<double, 4, 3>::Zero();
    for (int i = 0; i < c.n; ++i) {
      const Eigen::Vector4d phi = Basis(c.frames[static_cast<size_t>(i)]);
      const float* p = s_.at(c.frames[static_cast<size_t>(i)], marker_);
      a.noalias() += phi * phi.transpose();
      b.noalias() += phi * Eigen::RowVector3d(p[0], p[1], p[2]);
    }
    coefficients_ = a.ldlt().solve(b);
  }

  // The distance of the sample at frame f from the path.
  double Miss(int64_t f) const {
    const Eigen::RowVector3d fit = Basis(f).transpose() * coefficients_;
    const float* p = s_.at(f, marker_);
    return (Eigen::RowVector3d(p[0], p[1], p[2]) - fit).norm();
  }

 private:
  Eigen::Vector4d Basis(int64_t f) const {
    const double t = (static_cast<double>(f) - center_) / scale_;
    return {1.0, t, degree_ > 1 ? t * t : 0.0, degree_ > 2 ? t * t * t : 0.0};
  }

  const Samples& s_;
  int marker_;
  int degree_;
  double center_, scale_;
  Eigen::Matrix<double, 4, 3> coefficients_;
};

// Whether the flagged run first..last is an excursion from a smooth path: the path through its
// context (GatherContext) fits the context well and misses every sample of the run by more
// than half the threshold, one of them by more than the threshold. A level change (the path
// does not come back) fits badly and is left alone.
bool IsExcursion(
    const Samples& s, const SpikeRegion& r, int64_t first, int64_t last, const SpikeOptions& o) {
  PathContext c;
  if (!GatherContext(s, r, first, last, o, c)) return false;
  const PathFit path(s,
                     r.marker,
                     c,
                     0.5 * static_cast<double>(first + last),
                     static_cast<double>(3 * o.half_window + o.max_spike_frames));
  double context2 = 0;
  for (int i = 0; i < c.n; ++i)
    context2 += std::pow(path.Miss(c.frames[static_cast<size_t>(i)]), 2);
  if (std::sqrt(context2 / c.n) > kMaxContextRms * o.threshold_mm) return false;
  double worst = 0;
  for (int64_t f = first; f <= last; ++f) {
    if (!s.present(f, r.marker)) continue;
    const double miss = path.Miss(f);
    if (miss < 0.5 * o.threshold_mm) return false;
    worst = std::max(worst, miss);
  }
  return worst > o.threshold_mm;
}

// (marker, frame) of every present sample further than `screen` from the midpoint of its two
// neighbours in time (from its one neighbour next to a gap or an end; every sample without a
// present neighbour): a spike run of height h shows at least h/2 there at one of its ends,
// less half the path's own second difference (up to about 0.5 mm on the lower lip), while the
// sensor noise rarely reaches 1 mm. One pass over the frames.
void ScreenSpikes(const Samples& s,
                  const std::vector<int>& check,
                  double screen,
                  std::vector<std::pair<int, int64_t>>& candidates) {
  const double screen2 = screen * screen;
  for (int64_t f = 0; f < s.frames; ++f) {
    for (const int m : check) {
      const float* p = s.at(f, m);
      if (std::isnan(p[0])) continue;
      const float* before = f > 0 ? s.at(f - 1, m) : nullptr;
      const float* after = f + 1 < s.frames ? s.at(f + 1, m) : nullptr;
      if (before != nullptr && std::isnan(before[0])) before = nullptr;
      if (after != nullptr && std::isnan(after[0])) after = nullptr;
      double d2 = 0;
      if (before != nullptr && after != nullptr) {
        for (int k = 0; k < 3; ++k) {
          const double e = p[k] - 0.5 * (static_cast<double>(before[k]) + after[k]);
          d2 += e * e;
        }
      } else if (before != nullptr || after != nullptr) {
        d2 = Distance2(p, before != nullptr ? before : after);
      } else {
        d2 = screen2 + 1;
      }
      if (d2 > screen2) candidates.push_back({m, f});
    }
  }
  std::sort(candidates.begin(), candidates.end());
}

// Removes the confirmed runs of flagged samples of one region.
void RemoveFlagged(const Samples& s,
                   const SpikeRegion& r,
                   const SpikeOptions& o,
                   std::vector<SampleEdit>& edits) {
  for (int64_t f = r.first; f <= r.last;) {
    if (!r.Flagged(f)) {
      ++f;
      continue;
    }
    int64_t last = f;
    while (r.Flagged(last + 1)) ++last;
    if (last - f + 1 <= o.max_spike_frames && IsExcursion(s, r, f, last, o)) {
      for (int64_t g = f; g <= last; ++g) std::fill_n(s.at(g, r.marker), 3, NAN);
      edits.push_back({EditKind::kSpikeRemoved, r.marker, -1, f, last});
    }
    f = last + 1;
  }
}

Status IntRange(const char* type, const char* field, int value, int lo, int hi) {
  if (value >= lo && value <= hi) return Status::Ok();
  return Status::Error(std::string(type) + "." + field + " must be " + std::to_string(lo) + ".." +
                       std::to_string(hi) + ", got " + std::to_string(value));
}

}  // namespace

Status SpikeOptions::Check() const {
  EFASE_RETURN_IF_ERROR(Positive("SpikeOptions", "threshold_mm", threshold_mm));
  EFASE_RETURN_IF_ERROR(IntRange("SpikeOptions", "half_window", half_window, 2, kMaxHalfWindow));
  EFASE_RETURN_IF_ERROR(
      IntRange("SpikeOptions", "max_spike_frames", max_spike_frames, 1, kMaxHalfWindow));
  return Status::Ok();
}

void RemoveSpikes(float* xyz,
                  int64_t frames,
                  int markers,
                  const std::vector<int>& check,
                  const SpikeOptions& options,
                  std::vector<SampleEdit>& edits) {
  const Status valid = options.Check();
  EFASE_CHECK(valid.ok()) << valid.message();
  EFASE_CHECK(frames >= 0 && markers >= 0) << "frames " << frames << ", markers " << markers;
  std::vector<int> targets = check;
  std::sort(targets.begin(), targets.end());
  targets.erase(std::unique(targets.begin(), targets.end()), targets.end());
  EFASE_CHECK(targets.empty() || (targets.front() >= 0 && targets.back() < markers))
      << "marker index out of 0.." << markers - 1;
  const Samples s{xyz, frames, markers};
  std::vector<std::pair<int, int64_t>> candidates;
  ScreenSpikes(s, targets, kScreen * options.threshold_mm, candidates);
  // Regions: each candidate with the frames a spike run through it may cover and the ones whose
  // judgement it changes, merged per marker.
  const int64_t reach = options.max_spike_frames + options.half_window;
  std::vector<SpikeRegion> regions;
  for (const auto& [m, c] : candidates) {
    const int64_t lo = std::max<int64_t>(0, c - reach), hi = std::min(frames - 1, c + reach);
    if (!regions.empty() && regions.back().marker == m && lo <= regions.back().last + 1) {
      regions.back().last = std::max(regions.back().last, hi);
    } else {
      SpikeRegion r;
      r.marker = m;
      r.first = lo;
      r.last = hi;
      regions.push_back(std::move(r));
    }
  }
  // Judge every region before removing anything, so that one removal does not change how the
  // next region's samples look.
  for (SpikeRegion& r : regions) FlagWorstFirst(s, options, r);
  for (const SpikeRegion& r : regions) RemoveFlagged(s, r, options, edits);
}

}  // namespace efase::ingest
