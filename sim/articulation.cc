#include "sim/articulation.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "sim/phones.h"
#include "sim/smooth_signal.h"

namespace efase::sim {
namespace {

constexpr int kControls = 7;  // jaw, open, round, spread, closure, tuck, upper_raise

std::array<double, kControls> AsArray(const FaceControls& c) {
  return {c.jaw_deg, c.lip_open, c.round, c.spread, c.closure, c.tuck, c.upper_raise};
}

void FromArray(const std::array<double, kControls>& a, FaceControls& c) {
  c.jaw_deg = a[0];
  c.lip_open = a[1];
  c.round = a[2];
  c.spread = a[3];
  c.closure = a[4];
  c.tuck = a[5];
  c.upper_raise = a[6];
}

// One phone's targets and per-control dominance strengths for this repetition.
struct Gesture {
  double start_s, end_s;
  bool pause = false;
  std::array<double, kControls> target;
  std::array<double, kControls> strength;
};

Result<std::vector<Gesture>> MakeGestures(const std::vector<Segment>& segments,
                                          const ArticulationOptions& o,
                                          std::mt19937_64& rng) {
  std::normal_distribution<double> jitter(0.0, o.target_jitter);
  std::vector<Gesture> gestures;
  for (const Segment& s : segments) {
    const PhoneTarget* t = FindPhone(s.phone);
    if (t == nullptr) return Status::Error("phone '" + s.phone + "' is not in the simulator's set");
    Gesture g{s.start_s, s.end_s, s.phone == "pau", AsArray(t->target), {}};
    for (int k = 0; k < kControls; ++k) {
      // Jaw, opening, rounding and spreading carry the speaking style; closure and tuck do not
      // (a /p/ closes the lips however softly it is spoken).
      const double style = k < 4 ? o.amplitude : 1.0;
      g.target[k] *= style * std::max(0.0, 1.0 + jitter(rng));
      g.strength[k] = t->dominance;
    }
    g.target[4] = std::min(g.target[4], 1.0);
    g.target[5] = std::min(g.target[5], 1.0);
    g.strength[2] *= t->round_dominance;
    g.strength[4] *= t->closure_dominance;
    g.strength[5] *= t->tuck_dominance;
    gestures.push_back(g);
  }
  return gestures;
}

// What a pause adds to the articulation at time t, before its share is applied: a breath in
// before speech resumes (lips part, jaw drops), the lips closing after speech stops, and drift.
class PauseMotion {
 public:
  PauseMotion(const std::vector<Segment>& segments, std::mt19937_64& rng)
      : jaw_drift_(0.6, rng, 0.1, 0.5), open_drift_(0.03, rng, 0.1, 0.5) {
    std::uniform_real_distribution<double> depth(0.6, 1.2);
    for (size_t i = 0; i < segments.size(); ++i) {
      const Segment& s = segments[i];
      const double d = s.end_s - s.start_s;
      if (s.phone != "pau") continue;
      if (i + 1 < segments.size() && d >= 0.15) {  // a breath before the next phrase
        breaths_.push_back(
            {s.end_s - std::min(0.18, 0.4 * d), std::min(0.25, 0.45 * d), depth(rng)});
      }
      if (i > 0 && d >= 0.2) {  // the lips come together once speech stops
        closings_.push_back(
            {s.start_s + std::min(0.3, 0.5 * d), std::min(0.2, 0.4 * d), depth(rng)});
      }
    }
  }

  void Add(double t, double share, std::array<double, kControls>& value) const {
    double breath = 0, closing = 0;
    for (const Event& e : breaths_) breath += e.depth * Bump(t, e.center, e.half_width);
    for (const Event& e : closings_) closing += e.depth * Bump(t, e.center, e.half_width);
    value[0] = std::max(0.0, value[0] + share * (3.0 * breath - 0.5 * closing + jaw_drift_.At(t)));
    value[1] = std::max(0.0, value[1] + share * (0.18 * breath + open_drift_.At(t)));
    value[4] = std::min(1.0, value[4] + share * 0.5 * closing * (1 - std::min(1.0, breath)));
  }

 private:
  struct Event {
    double center, half_width, depth;
  };
  std::vector<Event> breaths_, closings_;
  SmoothSignal jaw_drift_, open_drift_;
};

}  // namespace

Status ArticulationOptions::Check() const {
  if (!(rate_hz > 0)) return Status::Error("ArticulationOptions.rate_hz must be > 0");
  if (!(decay_per_s > 0)) return Status::Error("ArticulationOptions.decay_per_s must be > 0");
  if (!(amplitude >= 0)) return Status::Error("ArticulationOptions.amplitude must be >= 0");
  if (!(target_jitter >= 0)) return Status::Error("ArticulationOptions.target_jitter must be >= 0");
  return Status::Ok();
}

Result<std::vector<FaceControls>> Articulate(const std::vector<Segment>& segments,
                                             int64_t frames,
                                             const ArticulationOptions& options,
                                             std::mt19937_64& rng) {
  EFASE_RETURN_IF_ERROR(options.Check());
  Result<std::vector<Gesture>> gestures = MakeGestures(segments, options, rng);
  if (!gestures.ok()) return gestures.status();
  std::vector<FaceControls> out(static_cast<size_t>(std::max<int64_t>(frames, 0)));
  std::optional<PauseMotion> pause_motion;
  std::mt19937_64 pause_rng(options.pause_seed);
  if (options.pause_motion) pause_motion.emplace(segments, pause_rng);
  for (int64_t f = 0; f < frames; ++f) {
    const double t = static_cast<double>(f) / options.rate_hz;
    std::array<double, kControls> sum{}, weight{};
    double pause_weight = 0;  // the pauses' part of the jaw's dominance
    for (const Gesture& g : *gestures) {
      const double d = std::max({0.0, g.start_s - t, t - g.end_s});
      const double falloff = std::exp(-options.decay_per_s * d);
      if (falloff < 1e-4) continue;
      for (int k = 0; k < kControls; ++k) {
        const double w = g.strength[k] * falloff;
        sum[k] += w * g.target[k];
        weight[k] += w;
      }
      if (g.pause) pause_weight += g.strength[0] * falloff;
    }
    std::array<double, kControls> value{};
    for (int k = 0; k < kControls; ++k) value[k] = weight[k] > 0 ? sum[k] / weight[k] : 0.0;
    if (pause_motion && weight[0] > 0) pause_motion->Add(t, pause_weight / weight[0], value);
    FromArray(value, out[static_cast<size_t>(f)]);
  }
  return out;
}

}  // namespace efase::sim
