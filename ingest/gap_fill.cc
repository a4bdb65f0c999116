#include "ingest/gap_fill.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace efase::ingest {
namespace {

// Ridge term of the neighbour regression, mm² per frame: about the sensor noise variance per
// coordinate (0.15 mm)² doubled, so that a neighbour coordinate which barely moves cannot get a
// large coefficient that only amplifies its noise.
constexpr double kRidgeMm2 = 0.05;
// Residuals of the neighbour prediction averaged at each end of a gap to blend it onto the
// present samples.
constexpr int kBlendSamples = 3;

// A read-only view of frames × markers × 3 samples.
struct Samples {
  const float* xyz = nullptr;
  int64_t frames = 0;
  int markers = 0;

  const float* at(int64_t f, int m) const { return xyz + (f * markers + m) * 3; }
  bool present(int64_t f, int m) const { return !std::isnan(at(f, m)[0]); }
  // Consecutive present samples of marker m from frame f stepping by `step` (±1), at most `limit`.
  int Run(int64_t f, int m, int step, int limit) const {
    int n = 0;
    while (n < limit && f >= 0 && f < frames && present(f, m)) ++n, f += step;
    return n;
  }
};

struct Gap {
  int marker = 0;
  int64_t first = 0, last = 0;
  int64_t frames() const { return last - first + 1; }
};

// The missing runs of the markers in `fill`, by marker then frame. One pass over the frames.
void FindGaps(const Samples& s, const std::vector<int>& fill, std::vector<Gap>& gaps) {
  std::vector<int64_t> open(fill.size(), -1);
  for (int64_t f = 0; f < s.frames; ++f) {
    const float* frame = s.at(f, 0);
    for (size_t i = 0; i < fill.size(); ++i) {
      const bool missing = std::isnan(frame[3 * fill[i]]);
      if (missing && open[i] < 0) {
        open[i] = f;
      } else if (!missing && open[i] >= 0) {
        gaps.push_back({fill[i], open[i], f - 1});
        open[i] = -1;
      }
    }
  }
  for (size_t i = 0; i < fill.size(); ++i) {
    if (open[i] >= 0) gaps.push_back({fill[i], open[i], s.frames - 1});
  }
  std::sort(gaps.begin(), gaps.end(), [](const Gap& a, const Gap& b) {
    return a.marker != b.marker ? a.marker < b.marker : a.first < b.first;
  });
}

// Fills the gap with a cubic fitted by least squares to `left` present samples before it and
// `right` after it (per coordinate, time scaled to about -1..1 for conditioning). Writes
// gap.frames() × 3 values into `out`. The fit averages the noise of the context instead of
// passing through its last samples; on simulated speech with 0.15 mm noise and 6 samples each
// side it was the most accurate of the curves tried (0.14, 0.19, 0.32 mm RMS on gaps of 2, 5
// and 10 frames, against 0.21, 0.25, 0.35 mm for a cubic Hermite through one-sided line fits).
void SplineFill(const Samples& s, const Gap& g, int left, int right, float* out) {
  const double center = 0.5 * static_cast<double>(g.first + g.last);
  const double scale = 0.5 * static_cast<double>(g.last - g.first + left + right + 2);
  Eigen::Matrix4d a = Eigen::Matrix4d::Zero();
  Eigen::Matrix<double, 4, 3> b = Eigen::Matrix<double, 4, 3>::Zero();
  auto add = [&](int64_t f) {
    const double t = (static_cast<double>(f) - center) / scale;
    const Eigen::Vector4d phi(1.0, t, t * t, t * t * t);
    a.noalias() += phi * phi.transpose();
    const float* p = s.at(f, g.marker);
    b.noalias() += phi * Eigen::RowVector3d(p[0], p[1], p[2]);
  };
  for (int64_t f = g.first - left; f < g.first; ++f) add(f);
  for (int64_t f = g.last + 1; f <= g.last + right; ++f) add(f);
  const Eigen::Matrix<double, 4, 3> c = a.ldlt().solve(b);
  for (int64_t f = g.first; f <= g.last; ++f) {
    const double t = (static_cast<double>(f) - center) / scale;
    const Eigen::RowVector3d v = Eigen::RowVector4d(1.0, t, t * t, t * t * t) * c;
    float* o = out + (f - g.first) * 3;
    for (int k = 0; k < 3; ++k) o[k] = static_cast<float>(v[k]);
  }
}

// Buffers reused across the neighbour fills of one call.
struct Workspace {
  std::vector<int> candidates;
  std::vector<double> moments;  // per candidate: kMoments sums
  std::vector<std::pair<double, int>> ranked;
  std::vector<int64_t> rows;  // frames of the regression
};

// Per candidate: n, Σx(3), Σy(3), Σxxᵀ(9), Σxyᵀ(9), Σy²(3).
constexpr int kMoments = 28;
// Frames of the window used to rank the candidate neighbours.
constexpr int64_t kRankFrames = 120;

void Accumulate(const float* x, const float* y, double* m) {
  m[0] += 1;
  for (int i = 0; i < 3; ++i) {
    m[1 + i] += x[i];
    m[4 + i] += y[i];
    m[25 + i] += static_cast<double>(y[i]) * y[i];
    for (int j = 0; j < 3; ++j) {
      m[7 + 3 * i + j] += static_cast<double>(x[i]) * x[j];
      m[16 + 3 * i + j] += static_cast<double>(x[i]) * y[j];
    }
  }
}

// Share of the target's variance that a ridge regression on one candidate explains.
double ExplainedShare(const double* m) {
  const double n = m[0];
  Eigen::Matrix3d sxx, sxy;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      sxx(i, j) = m[7 + 3 * i + j] - m[1 + i] * m[1 + j] / n;
      sxy(i, j) = m[16 + 3 * i + j] - m[1 + i] * m[4 + j] / n;
    }
  }
  double total = 0;
  for (int i = 0; i < 3; ++i) total += m[25 + i] - m[4 + i] * m[4 + i] / n;
  sxx.diagonal().array() += kRidgeMm2 * n;
  const double explained = (sxy.transpose() * sxx.ldlt().solve(sxy)).trace();
  return explained / std::max(total, 1e-9);
}

// The window of frames around a gap used to choose and fit the neighbours.
struct Window {
  int64_t first = 0, last = 0;
};

Window WindowAround(const Samples& s, const Gap& g, const GapFillOptions& o) {
  return {std::max<int64_t>(0, g.first - o.regression_window),
          std::min<int64_t>(s.frames - 1, g.last + o.regression_window)};
}

// The markers present across the whole gap and at the present samples next to it, ranked by how
// well each alone explains the target's motion over the window; the best `options.neighbours`
// are left in w.ranked.
void RankNeighbours(
    const Samples& s, const Gap& g, const GapFillOptions& o, const Window& win, Workspace& w) {
  w.candidates.clear();
  const int64_t lo = std::max<int64_t>(0, g.first - 1), hi = std::min(s.frames - 1, g.last + 1);
  for (int c = 0; c < s.markers; ++c) {
    if (c == g.marker || s.Run(lo, c, 1, static_cast<int>(hi - lo + 1)) != hi - lo + 1) continue;
    w.candidates.push_back(c);
  }
  w.moments.assign(w.candidates.size() * kMoments, 0.0);
  // Ranking needs an ordering, not a fit: about kRankFrames frames of the window do.
  const int64_t step = std::max<int64_t>(1, (win.last - win.first + 1) / kRankFrames);
  for (int64_t f = win.first; f <= win.last; f += step) {
    if ((f >= g.first && f <= g.last) || !s.present(f, g.marker)) continue;
    const float* y = s.at(f, g.marker);
    for (size_t i = 0; i < w.candidates.size(); ++i) {
      const float* x = s.at(f, w.candidates[i]);
      if (!std::isnan(x[0])) Accumulate(x, y, &w.moments[i * kMoments]);
    }
  }
  w.ranked.clear();
  for (size_t i = 0; i < w.candidates.size(); ++i) {
    const double* m = &w.moments[i * kMoments];
    if (m[0] * static_cast<double>(step) < o.min_regression_frames) continue;
    w.ranked.push_back({ExplainedShare(m), w.candidates[i]});
  }
  const size_t k = std::min<size_t>(w.ranked.size(), static_cast<size_t>(o.neighbours));
  std::partial_sort(w.ranked.begin(),
                    w.ranked.begin() + static_cast<std::ptrdiff_t>(k),
                    w.ranked.end(),
                    [](const auto& a, const auto& b) { return a.first > b.first; });
  w.ranked.resize(k);
}

bool AllPresent(const Samples& s,
                int64_t f,
                int target,
                const std::vector<std::pair<double, int>>& n) {
  if (!s.present(f, target)) return false;
  for (const auto& c : n) {
    if (!s.present(f, c.second)) return false;
  }
  return true;
}

// A linear prediction of the target from the chosen neighbours: y = ȳ + (x - x̄)·β.
struct Regression {
  Eigen::VectorXd x_mean;
  Eigen::RowVector3d y_mean;
  Eigen::MatrixXd beta;  // 3k × 3

  Eigen::RowVector3d Predict(const Samples& s,
                             int64_t f,
                             const std::vector<std::pair<double, int>>& n) const {
    Eigen::RowVector3d y = y_mean;
    for (size_t i = 0; i < n.size(); ++i) {
      const float* x = s.at(f, n[i].second);
      for (int k = 0; k < 3; ++k) {
        const Eigen::Index r = static_cast<Eigen::Index>(3 * i) + k;
        y += (x[k] - x_mean[r]) * beta.row(r);
      }
    }
    return y;
  }
};

// Fits the ridge regression on the window's frames where the target and all neighbours are
// present; false when there are fewer than options.min_regression_frames of them.
bool FitRegression(const Samples& s,
                   const Gap& g,
                   const GapFillOptions& o,
                   const Window& win,
                   Workspace& w,
                   Regression& r) {
  w.rows.clear();
  for (int64_t f = win.first; f <= win.last; ++f) {
    if (f == g.first) f = g.last + 1;
    if (f <= win.last && AllPresent(s, f, g.marker, w.ranked)) w.rows.push_back(f);
  }
  if (static_cast<int64_t>(w.rows.size()) < o.min_regression_frames) return false;
  const auto dims = static_cast<Eigen::Index>(3 * w.ranked.size());
  const auto n = static_cast<Eigen::Index>(w.rows.size());
  Eigen::MatrixXd x(n, dims), y(n, 3);
  for (Eigen::Index row = 0; row < n; ++row) {
    const int64_t f = w.rows[static_cast<size_t>(row)];
    for (size_t i = 0; i < w.ranked.size(); ++i) {
      const float* p = s.at(f, w.ranked[i].second);
      for (int k = 0; k < 3; ++k) x(row, static_cast<Eigen::Index>(3 * i) + k) = p[k];
    }
    const float* t = s.at(f, g.marker);
    y.row(row) << t[0], t[1], t[2];
  }
  r.x_mean = x.colwise().mean().transpose();
  r.y_mean = y.colwise().mean();
  x.rowwise() -= r.x_mean.transpose();
  y.rowwise() -= r.y_mean;
  Eigen::MatrixXd normal = x.transpose() * x;
  normal.diagonal().array() += kRidgeMm2 * static_cast<double>(n);
  r.beta = normal.ldlt().solve(x.transpose() * y);
  return true;
}

// The mean residual (target - prediction) over up to kBlendSamples frames from `from` stepping
// by `step` where everything is present; false when there is none within 2·kBlendSamples.
bool EdgeResidual(const Samples& s,
                  const Gap& g,
                  const Workspace& w,
                  const Regression& r,
                  int64_t from,
                  int step,
                  Eigen::RowVector3d& residual) {
  residual.setZero();
  int used = 0;
  for (int64_t f = from, i = 0;
       i < 2 * kBlendSamples && used < kBlendSamples && f >= 0 && f < s.frames;
       f += step, ++i) {
    if (!AllPresent(s, f, g.marker, w.ranked)) continue;
    const float* t = s.at(f, g.marker);
    residual += Eigen::RowVector3d(t[0], t[1], t[2]) - r.Predict(s, f, w.ranked);
    ++used;
  }
  if (used > 0) residual /= used;
  return used > 0;
}

// Fills the gap from its correlated neighbours; false when too few are present across it or
// too few frames fit the regression. Writes gap.frames() × 3 values into `out`.
bool NeighbourFill(
    const Samples& s, const Gap& g, const GapFillOptions& o, Workspace& w, float* out) {
  const Window win = WindowAround(s, g, o);
  RankNeighbours(s, g, o, win, w);
  Regression r;
  while (!w.ranked.empty() && !FitRegression(s, g, o, win, w, r)) w.ranked.pop_back();
  if (w.ranked.empty()) return false;
  Eigen::RowVector3d before = Eigen::RowVector3d::Zero(), after = Eigen::RowVector3d::Zero();
  const bool has_before = g.first > 0 && EdgeResidual(s, g, w, r, g.first - 1, -1, before);
  const bool has_after = g.last + 1 < s.frames && EdgeResidual(s, g, w, r, g.last + 1, 1, after);
  if (!has_before && !has_after) return false;
  if (!has_before) before = after;
  if (!has_after) after = before;
  const double span = static_cast<double>(g.frames() + 1);
  for (int64_t f = g.first; f <= g.last; ++f) {
    const double u = static_cast<double>(f - g.first + 1) / span;
    const Eigen::RowVector3d v = r.Predict(s, f, w.ranked) + (1.0 - u) * before + u * after;
    float* p = out + (f - g.first) * 3;
    for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(v[k]);
  }
  return true;
}

// How one gap is filled: kSplineFill, kNeighbourFill or kExcluded; the values go to `out`.
EditKind FillOne(
    const Samples& s, const Gap& g, const GapFillOptions& o, Workspace& w, float* out) {
  if (g.frames() > o.max_gap) return EditKind::kExcluded;
  if (g.frames() <= o.max_spline_gap) {
    const int left = s.Run(g.first - 1, g.marker, -1, o.spline_context);
    const int right = s.Run(g.last + 1, g.marker, 1, o.spline_context);
    if (left >= o.min_context && right >= o.min_context) {
      SplineFill(s, g, left, right, out);
      return EditKind::kSplineFill;
    }
  }
  return NeighbourFill(s, g, o, w, out) ? EditKind::kNeighbourFill : EditKind::kExcluded;
}

Status Range(const char* field, int64_t value, int64_t lo, int64_t hi, const char* range) {
  if (value >= lo && value <= hi) return Status::Ok();
  return Status::Error(std::string("GapFillOptions.") + field + " must be " + range + ", got " +
                       std::to_string(value));
}

}  // namespace

Status GapFillOptions::Check() const {
  EFASE_RETURN_IF_ERROR(Range("max_gap", max_gap, 1, 1 << 24, "1..16777216"));
  EFASE_RETURN_IF_ERROR(Range("max_spline_gap", max_spline_gap, 1, max_gap, "1..max_gap"));
  EFASE_RETURN_IF_ERROR(Range("spline_context", spline_context, 2, 1000, "2..1000"));
  EFASE_RETURN_IF_ERROR(Range("min_context", min_context, 2, spline_context, "2..spline_context"));
  EFASE_RETURN_IF_ERROR(Range("neighbours", neighbours, 1, 32, "1..32"));
  EFASE_RETURN_IF_ERROR(Range("regression_window", regression_window, 1, 1 << 24, "1..16777216"));
  EFASE_RETURN_IF_ERROR(Range("min_regression_frames",
                              min_regression_frames,
                              1,
                              2 * static_cast<int64_t>(regression_window),
                              "1..2·regression_window"));
  return Status::Ok();
}

void FillGaps(float* xyz,
              int64_t frames,
              int markers,
              const std::vector<int>& fill,
              const GapFillOptions& options,
              std::vector<SampleEdit>& edits) {
  const Status valid = options.Check();
  EFASE_CHECK(valid.ok()) << valid.message();
  EFASE_CHECK(frames >= 0 && markers >= 0) << "frames " << frames << ", markers " << markers;
  std::vector<int> targets = fill;
  std::sort(targets.begin(), targets.end());
  targets.erase(std::unique(targets.begin(), targets.end()), targets.end());
  EFASE_CHECK(targets.empty() || (targets.front() >= 0 && targets.back() < markers))
      << "marker index out of 0.." << markers - 1;
  const Samples s{xyz, frames, markers};
  std::vector<Gap> gaps;
  FindGaps(s, targets, gaps);
  if (gaps.empty()) return;
  // Every gap is filled from the samples as they came in, never from another gap's fill: the
  // values wait in `filled` until all gaps are done.
  int64_t total = 0;
  for (const Gap& g : gaps) total += g.frames() <= options.max_gap ? g.frames() : 0;
  std::vector<float> filled(static_cast<size_t>(total) * 3);
  std::vector<EditKind> kinds(gaps.size());
  Workspace w;
  int64_t at = 0;
  for (size_t i = 0; i < gaps.size(); ++i) {
    kinds[i] = FillOne(s, gaps[i], options, w, filled.data() + at * 3);
    if (gaps[i].frames() <= options.max_gap) at += gaps[i].frames();
  }
  at = 0;
  for (size_t i = 0; i < gaps.size(); ++i) {
    const Gap& g = gaps[i];
    edits.push_back({kinds[i], g.marker, -1, g.first, g.last});
    if (g.frames() > options.max_gap) continue;
    if (kinds[i] != EditKind::kExcluded) {
      for (int64_t f = g.first; f <= g.last; ++f) {
        std::copy_n(filled.data() + (at + f - g.first) * 3, 3, xyz + (f * markers + g.marker) * 3);
      }
    }
    at += g.frames();
  }
}

}  // namespace efase::ingest
