#include "ingest/clean.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "ingest/markers.h"

namespace efase::ingest {
namespace {

// The per-marker median position over up to 63 frames spread over the take (NaN when never
// seen there): the face at rest, for choosing which markers are neighbours. Frames are read in
// order, each whole, so the cost is a small fraction of the take's.
void MedianShape(const FloatBuffer& xyz,
                 int64_t frames,
                 int markers,
                 std::vector<float>& samples,
                 std::vector<float>& out) {
  constexpr int64_t kSamples = 63;
  const int64_t step = std::max<int64_t>(1, frames / kSamples);
  const int64_t n = (frames + step - 1) / step;
  const size_t values = static_cast<size_t>(markers) * 3;
  samples.resize(values * static_cast<size_t>(n));
  for (int64_t s = 0; s < n; ++s) {
    const float* row = xyz.data() + s * step * static_cast<int64_t>(values);
    for (size_t v = 0; v < values; ++v)
      samples[v * static_cast<size_t>(n) + static_cast<size_t>(s)] = row[v];
  }
  out.assign(values, std::numeric_limits<float>::quiet_NaN());
  for (size_t v = 0; v < values; ++v) {
    float* begin = samples.data() + v * static_cast<size_t>(n);
    float* end = std::remove_if(begin, begin + n, [](float x) { return std::isnan(x); });
    if (end == begin) continue;
    float* mid = begin + (end - begin) / 2;
    std::nth_element(begin, mid, end);
    out[v] = *mid;
  }
}

}  // namespace

Status CleanOptions::Check() const {
  EFASE_RETURN_IF_ERROR(pose.Check());
  EFASE_RETURN_IF_ERROR(swaps.Check());
  EFASE_RETURN_IF_ERROR(spikes.Check());
  return gaps.Check();
}

Result<CleanTake> Clean(const devices::Take& take,
                        const devices::MarkerLayout& layout,
                        const HeadModel& model,
                        const CleanOptions& o,
                        CleanScratch* scratch) {
  EFASE_RETURN_IF_ERROR(o.Check());
  const int64_t frames = take.frames();
  const int markers = take.markers();
  if (frames == 0 || markers == 0) return Status::Error("the take has no frames");
  if (take.units != "mm") return Status::Error("the take is in " + take.units + ", not mm");
  Result<std::vector<int>> kept = MapLayout(layout, take);
  if (!kept.ok()) return kept.status();
  CleanScratch local;
  CleanScratch& s = scratch ? *scratch : local;
  CleanTake out;
  PoseFitStats pose_stats;
  Result<std::vector<HeadPose>> poses =
      RemoveHeadMotion(take, model, o.pose, s.head, out.edits, &pose_stats);
  if (!poses.ok()) return poses.status();
  out.poses = std::move(*poses);
  float* head = s.head.data();
  MedianShape(s.head, frames, markers, s.samples, s.reference);
  RepairSwaps(head, frames, markers, s.reference.data(), o.swaps, out.edits);
  RemoveSpikes(head, frames, markers, *kept, o.spikes, out.edits);
  FillGaps(head, frames, markers, *kept, o.gaps, out.edits);
  // The database layout's markers.
  const size_t k = kept->size();
  out.clean.resize(static_cast<size_t>(frames) * k * 3);
  for (int64_t f = 0; f < frames; ++f) {
    const float* in = head + f * markers * 3;
    float* o3 = out.clean.data() + static_cast<size_t>(f) * k * 3;
    for (size_t i = 0; i < k; ++i) {
      const float* x = in + 3 * (*kept)[i];
      o3[3 * i] = x[0], o3[3 * i + 1] = x[1], o3[3 * i + 2] = x[2];
    }
  }
  CleanStats& st = out.stats;
  st.frames = frames;
  st.rigid_outliers = pose_stats.outliers;
  st.pose_rms_mm = pose_stats.rms_mm;
  for (const SampleEdit& e : out.edits) {
    switch (e.kind) {
      case EditKind::kSwapRepaired:
        ++st.swaps_repaired;
        break;
      case EditKind::kSpikeRemoved:
        st.spike_samples += e.frames();
        break;
      case EditKind::kSplineFill:
        st.spline_samples += e.frames();
        break;
      case EditKind::kNeighbourFill:
        st.neighbour_samples += e.frames();
        break;
      case EditKind::kExcluded:
        st.excluded_samples += e.frames();
        break;
      case EditKind::kPoseInterpolated:
        st.pose_interpolated += e.frames();
        break;
    }
  }
  return out;
}

}  // namespace efase::ingest
