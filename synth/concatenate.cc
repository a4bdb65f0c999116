#include "synth/concatenate.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "database/motion_nodes.h"
#include "database/pca.h"

namespace efase::synth {
namespace {

// A piece with what sampling it needs.
struct Live {
  Piece piece;
  database::FrameRange frames;
  std::vector<double> times;  // the node's frames' relative times (nodes only)
};

// The node's value at relative time r ∈ [0, 1] (held before its first and after its last frame).
void SampleNode(const NodeLibrary& lib, const Live& p, double r, float* out) {
  const int dims = lib.dims();
  const float* c = lib.node(p.piece.slot).coefficients;
  const std::vector<double>& t = p.times;
  const int n = static_cast<int>(t.size());
  if (n == 1 || r <= t.front()) {
    std::copy(c, c + dims, out);
    return;
  }
  if (r >= t.back()) {
    std::copy(c + static_cast<size_t>(n - 1) * dims, c + static_cast<size_t>(n) * dims, out);
    return;
  }
  const int k = static_cast<int>(std::upper_bound(t.begin(), t.end(), r) - t.begin());
  const double w = (r - t[k - 1]) / (t[k] - t[k - 1]);
  const float* a = c + static_cast<size_t>(k - 1) * dims;
  for (int d = 0; d < dims; ++d) out[d] = static_cast<float>(a[d] + w * (a[dims + d] - a[d]));
}

const std::vector<float>& RestPose(const NodeLibrary& lib, const std::string& emotion) {
  auto it = lib.rest().by_emotion.find(emotion);
  return it != lib.rest().by_emotion.end() ? it->second : lib.rest().overall;
}

double Smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

}  // namespace

namespace {

// The pieces with the gaps between them as pauses, neighbouring pauses joined; `end`: where the
// last one ends.
std::vector<Piece> WithPauses(const std::vector<Piece>& pieces, double& end) {
  std::vector<Piece> all;
  double t = 0;
  for (const Piece& p : pieces) {
    if (p.start_s > t + 1e-9) all.push_back({t, p.start_s, -1, p.emotion});
    if (p.slot < 0 && !all.empty() && all.back().slot < 0) {
      all.back().end_s = p.end_s;
    } else {
      all.push_back(p);
    }
    t = std::max(t, p.end_s);
  }
  end = t;
  return all;
}

// The pieces that get at least one of the `frames` output frames at `rate`, with their frames
// and (nodes) their frames' relative times.
std::vector<Live> LivePieces(const NodeLibrary& library,
                             const std::vector<Piece>& all,
                             double rate,
                             int64_t frames) {
  std::vector<Live> live;
  for (const Piece& p : all) {
    Live l{p, database::FramesOf(p.start_s, p.end_s, rate, frames), {}};
    if (l.frames.end <= l.frames.first) continue;  // shorter than a frame: no frame of its own
    if (p.slot >= 0) {
      const MotionNode& node = library.node(p.slot).node;
      for (int64_t j = 0; j < node.frames; ++j)
        l.times.push_back(database::RelativeTime(node, j, library.rate_hz()));
    }
    live.push_back(std::move(l));
  }
  return live;
}

}  // namespace

std::vector<float> Concatenate(const NodeLibrary& library,
                               const std::vector<Piece>& pieces,
                               const ConcatOptions& options) {
  const double rate = options.rate_hz > 0 ? options.rate_hz : library.rate_hz();
  const int dims = library.dims();
  if (pieces.empty()) return {};
  // Gaps become pauses; neighbouring pauses become one.
  double t = 0;
  const std::vector<Piece> all = WithPauses(pieces, t);
  const int64_t frames = database::FramesOf(0, t, rate, std::numeric_limits<int64_t>::max()).end;
  const std::vector<Live> live = LivePieces(library, all, rate, frames);
  std::vector<float> out(static_cast<size_t>(frames) * dims, 0.0f);
  // The value of piece i at the instant `time` (a pause: by its neighbours' boundary values).
  std::vector<float> a(dims), c(dims);
  auto value = [&](size_t i, double time, float* v) {
    const Live& p = live[i];
    const double length = p.piece.end_s - p.piece.start_s;
    if (p.piece.slot >= 0) {
      SampleNode(library, p, (time - p.piece.start_s) / length, v);
      return;
    }
    const std::vector<float>& rest = RestPose(library, p.piece.emotion);
    const double tau = options.rest_time_constant_s;
    const double from_prev = tau > 0 ? std::exp(-(time - p.piece.start_s) / tau) : 0.0;
    const double to_next = tau > 0 ? std::exp(-(p.piece.end_s - time) / tau) : 0.0;
    const bool prev = i > 0 && live[i - 1].piece.slot >= 0;
    const bool next = i + 1 < live.size() && live[i + 1].piece.slot >= 0;
    if (prev) SampleNode(library, live[i - 1], 1.0, a.data());
    if (next) SampleNode(library, live[i + 1], 0.0, c.data());
    for (int d = 0; d < dims; ++d) {
      double x = rest[d];
      if (prev) x += (a[d] - rest[d]) * from_prev;
      if (next) x += (c[d] - rest[d]) * to_next;
      v[d] = static_cast<float>(x);
    }
  };
  for (size_t i = 0; i < live.size(); ++i) {
    for (int64_t k = live[i].frames.first; k < live[i].frames.end; ++k) {
      value(i, k / rate, &out[static_cast<size_t>(k) * dims]);
    }
  }
  // Junctions: spread each boundary's jump over both sides.
  std::vector<float> left(dims), right(dims);
  for (size_t i = 0; i + 1 < live.size(); ++i) {
    const Live& l = live[i];
    const Live& r = live[i + 1];
    const double boundary = r.piece.start_s;
    value(i, l.piece.end_s, left.data());
    value(i + 1, boundary, right.data());
    const double reach = options.blend_s;
    if (!(reach > 0)) continue;
    const int64_t span = static_cast<int64_t>(std::ceil(reach * rate)) + 1;
    const int64_t first = std::max<int64_t>(0, r.frames.first - span);
    const int64_t end = std::min<int64_t>(frames, r.frames.first + span);
    for (int64_t k = first; k < end; ++k) {
      const double time = k / rate;
      const bool before = k < r.frames.first;
      const double distance = before ? boundary - time : time - boundary;
      if (distance >= reach) continue;
      const double w = 0.5 * Smoothstep(1.0 - std::max(distance, 0.0) / reach);
      float* v = &out[static_cast<size_t>(k) * dims];
      for (int d = 0; d < dims; ++d) {
        const double jump = right[d] - left[d];
        v[d] += static_cast<float>(before ? jump * w : -jump * w);
      }
    }
  }
  return out;
}

devices::Take ToTake(const NodeLibrary& library,
                     const std::vector<float>& coefficients,
                     double rate_hz) {
  devices::Take take;
  take.layout = library.layout();
  take.meta.rate_hz = rate_hz;
  take.units = "mm";
  take.first_frame = 1;
  const int64_t frames =
      library.dims() > 0 ? static_cast<int64_t>(coefficients.size()) / library.dims() : 0;
  std::vector<float> xyz;
  database::Reconstruct(library.basis(), coefficients.data(), frames, xyz);
  take.xyz.assign(xyz.begin(), xyz.end());
  return take;
}

}  // namespace efase::synth
