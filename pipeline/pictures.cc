#include "pipeline/pictures.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

#include "base/plot.h"

namespace efase::pipeline {
namespace {

using Quat = std::array<double, 4>;  // w, x, y, z

Quat Multiply(const Quat& a, const Quat& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

Quat Conjugate(const Quat& q) { return {q[0], -q[1], -q[2], -q[3]}; }

// x_world -> x_head: R(q)ᵀ (x - t).
std::array<double, 3> ToHead(const ingest::HeadPose& p, const float* x) {
  const Quat v = {0, x[0] - p.t[0], x[1] - p.t[1], x[2] - p.t[2]};
  const Quat r = Multiply(Multiply(Conjugate(p.q), v), p.q);
  return {r[1], r[2], r[3]};
}

const PlotColor kAxis[3] = {{200, 30, 30}, {30, 150, 30}, {30, 60, 200}};
const PlotColor kLight[3] = {{240, 170, 170}, {170, 220, 170}, {170, 185, 240}};

PlotColor EditColor(ingest::EditKind kind) {
  switch (kind) {
    case ingest::EditKind::kSplineFill:
      return {215, 240, 215};
    case ingest::EditKind::kNeighbourFill:
      return {250, 228, 195};
    case ingest::EditKind::kSwapRepaired:
      return {250, 210, 210};
    case ingest::EditKind::kSpikeRemoved:
      return {230, 210, 245};
    case ingest::EditKind::kExcluded:
      return {210, 210, 210};
    case ingest::EditKind::kPoseInterpolated:
      return {235, 235, 200};
  }
  return {230, 230, 230};
}

// "spline fill" for kSplineFill: the legend's name of an edit.
std::string EditLabel(ingest::EditKind kind) {
  std::string name(ingest::EditKindName(kind));
  std::replace(name.begin(), name.end(), '_', ' ');
  return name;
}

const char* const kAxisName[3] = {"x", "y", "z"};

// Raw marker `m` of take `r` (clean marker `c`) in head coordinates, x y z, raw samples light and
// clean ones dark, each axis around its clean median; shaded where cleaning changed it.
PlotBand CleaningBand(const store::TakeRecord& r, int m, int c, int clean_markers) {
  const std::string& name = r.raw_layout.names[static_cast<size_t>(m)];
  const int64_t frames = r.frames();
  PlotBand band;
  band.label = name;
  band.unit = "mm";
  band.min_range = 4;  // mm: a still marker shows its noise small
  for (int axis = 0; axis < 3; ++axis) {
    PlotTrace raw{{}, kLight[axis], "raw " + name + " " + kAxisName[axis]};
    PlotTrace clean{{}, kAxis[axis], "clean " + name + " " + kAxisName[axis]};
    for (int64_t f = 0; f < frames; ++f) {
      const float* x = r.raw.data() + (f * r.raw_layout.size() + m) * 3;
      raw.values.push_back(std::isnan(x[0]) ? NAN
                                            : ToHead(r.poses[static_cast<size_t>(f)], x)[axis]);
      clean.values.push_back(r.clean[static_cast<size_t>((f * clean_markers + c) * 3 + axis)]);
    }
    // Around the clean trace's median, so that the three axes share one scale of motion.
    std::vector<double> sorted;
    for (double v : clean.values) {
      if (std::isfinite(v)) sorted.push_back(v);
    }
    if (!sorted.empty()) {
      std::nth_element(sorted.begin(),
                       sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                       sorted.end());
      const double median = sorted[sorted.size() / 2];
      for (double& v : raw.values) v -= median;
      for (double& v : clean.values) v -= median;
    }
    band.traces.push_back(std::move(raw));
    band.traces.push_back(std::move(clean));
  }
  for (const ingest::SampleEdit& e : r.edits) {
    if (e.marker == m || e.other_marker == m) {
      band.spans.push_back({static_cast<double>(e.first),
                            static_cast<double>(e.last),
                            EditColor(e.kind),
                            EditLabel(e.kind)});
    }
  }
  return band;
}

}  // namespace

Status PlotCleaning(store::Store& store,
                    const std::string& id,
                    const std::string& path,
                    int markers) {
  Result<store::TakeRecord> r = store.LoadTake(id);
  if (!r.ok()) return r.status();
  if (r->state != store::TakeState::kClean)
    return Status::Error("take \"" + id + "\" is not cleaned");
  Result<std::optional<devices::MarkerLayout>> layout = store.Layout();
  if (!layout.ok()) return layout.status();
  if (!layout->has_value()) return Status::Error("the database has no layout");
  const devices::MarkerLayout& db = **layout;
  const devices::MarkerLayout& raw_layout = r->raw_layout;
  const int64_t frames = r->frames();
  // The kept markers cleaning changed most.
  std::map<int, int64_t> changed;
  for (const ingest::SampleEdit& e : r->edits) {
    if (e.marker < 0 || e.kind == ingest::EditKind::kExcluded) continue;
    if (db.Find(raw_layout.names[static_cast<size_t>(e.marker)])) changed[e.marker] += e.frames();
    if (e.other_marker >= 0 && db.Find(raw_layout.names[static_cast<size_t>(e.other_marker)])) {
      changed[e.other_marker] += e.frames();
    }
  }
  std::vector<std::pair<int64_t, int>> order;
  for (const auto& [m, n] : changed) order.push_back({-n, m});
  std::sort(order.begin(), order.end());
  if (order.empty()) order.push_back({0, *raw_layout.Find(db.names[0])});
  Plot plot;
  plot.samples = static_cast<double>(frames);
  plot.sample_rate = r->meta.rate_hz;
  plot.title = "take " + id + ": how cleaning changed its markers (head frame, mm around the " +
               "clean median)";
  for (size_t k = 0; k < order.size() && static_cast<int>(k) < markers; ++k) {
    const int m = order[k].second;
    const int c = *db.Find(raw_layout.names[static_cast<size_t>(m)]);
    plot.bands.push_back(CleaningBand(*r, m, c, db.size()));
  }
  return WritePlot(path, plot);
}

Status PlotPose(const std::vector<ingest::HeadPose>& poses,
                const std::vector<ingest::SampleEdit>& edits,
                double rate_hz,
                const std::string& take_id,
                const std::string& path) {
  if (poses.size() < 2) return Status::Error(path + ": fewer than two head poses");
  Plot plot;
  plot.sample_rate = rate_hz;
  plot.title = "take " + take_id + ": head motion relative to the first frame";
  PlotBand rotation{{}, {}, 0, "rotation", "°"}, translation{{}, {}, 0, "translation", "mm"};
  for (int axis = 0; axis < 3; ++axis) {
    rotation.traces.push_back({{}, kAxis[axis], std::string("rotation ") + kAxisName[axis]});
    translation.traces.push_back({{}, kAxis[axis], std::string("translation ") + kAxisName[axis]});
  }
  const Quat first_inverse = Conjugate(poses[0].q);
  for (const ingest::HeadPose& p : poses) {
    Quat d = Multiply(p.q, first_inverse);
    if (d[0] < 0) d = {-d[0], -d[1], -d[2], -d[3]};
    const double s = std::sqrt(d[1] * d[1] + d[2] * d[2] + d[3] * d[3]);
    const double angle = 2 * std::atan2(s, d[0]) * 180.0 / M_PI;
    for (int axis = 0; axis < 3; ++axis) {
      rotation.traces[static_cast<size_t>(axis)].values.push_back(
          s > 0 ? d[static_cast<size_t>(axis) + 1] / s * angle : 0.0);
      translation.traces[static_cast<size_t>(axis)].values.push_back(
          p.t[static_cast<size_t>(axis)] - poses[0].t[static_cast<size_t>(axis)]);
    }
  }
  for (const ingest::SampleEdit& e : edits) {
    if (e.kind != ingest::EditKind::kPoseInterpolated) continue;
    plot.spans.push_back({static_cast<double>(e.first),
                          static_cast<double>(e.last),
                          EditColor(e.kind),
                          EditLabel(e.kind)});
  }
  plot.bands = {std::move(rotation), std::move(translation)};
  return WritePlot(path, plot);
}

}  // namespace efase::pipeline
