#include "sim/stage.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "sim/phones.h"
#include "sim/smooth_signal.h"

namespace efase::sim {

EmotionStyle StyleFor(devices::Emotion emotion) {
  EmotionStyle s;
  switch (emotion) {
    case devices::Emotion::kNeutral:
      break;
    case devices::Emotion::kHappy:
      s.rest.smile = 0.8;
      s.rest.cheek_raise = 0.6;
      s.amplitude = 1.1;
      break;
    case devices::Emotion::kAngry:
      s.rest.brow_lower = 0.85;
      s.rest.lip_press = 0.5;
      s.amplitude = 1.2;
      break;
    case devices::Emotion::kSad:
      s.rest.inner_brow_raise = 0.75;
      s.rest.corner_depress = 0.7;
      s.amplitude = 0.8;
      break;
  }
  return s;
}

void AddExpression(devices::Emotion emotion,
                   double rate_hz,
                   std::vector<FaceControls>& controls,
                   std::mt19937_64& rng,
                   const FaceControls& actor_rest) {
  const EmotionStyle style = StyleFor(emotion);
  std::normal_distribution<double> vary(1.0, 0.1);
  const double k = std::max(0.0, vary(rng));
  // Blinks: about every 2-6 s, 150 ms each, a smooth close and open.
  std::vector<double> blink(controls.size(), 0.0);
  std::uniform_real_distribution<double> gap_s(2.0, 6.0);
  const auto blink_frames = static_cast<int64_t>(0.15 * rate_hz);
  for (double t = gap_s(rng) * 0.5; t * rate_hz < static_cast<double>(controls.size());
       t += gap_s(rng)) {
    const auto start = static_cast<int64_t>(t * rate_hz);
    for (int64_t i = 0; i < blink_frames && start + i < static_cast<int64_t>(blink.size()); ++i) {
      blink[static_cast<size_t>(start + i)] =
          std::sin(M_PI * static_cast<double>(i) / blink_frames);
    }
  }
  for (size_t f = 0; f < controls.size(); ++f) {
    FaceControls& c = controls[f];
    c.smile = k * style.rest.smile + actor_rest.smile;
    c.cheek_raise = k * style.rest.cheek_raise + actor_rest.cheek_raise;
    c.brow_lower = k * style.rest.brow_lower + actor_rest.brow_lower;
    c.lip_press = k * style.rest.lip_press + actor_rest.lip_press;
    c.inner_brow_raise = k * style.rest.inner_brow_raise + actor_rest.inner_brow_raise;
    c.corner_depress = k * style.rest.corner_depress + actor_rest.corner_depress;
    c.blink = blink[f];
  }
}

std::vector<HeadPose> MakeHeadMotion(const std::vector<FaceControls>& controls,
                                     double rate_hz,
                                     std::mt19937_64& rng) {
  const SmoothSignal yaw(12, rng), pitch(8, rng), roll(5, rng);
  const SmoothSignal tx(20, rng), ty(10, rng), tz(20, rng);
  std::vector<HeadPose> poses(controls.size());
  double nod = 0;  // the jaw's opening, low-passed: the head dips a little with stressed syllables
  for (size_t f = 0; f < controls.size(); ++f) {
    const double t = static_cast<double>(f) / rate_hz;
    nod += (controls[f].jaw_deg - nod) * 0.05;
    const double deg = M_PI / 180.0;
    const Eigen::Quaterniond q =
        Eigen::AngleAxisd(yaw.At(t) * deg, Eigen::Vector3d::UnitY()) *
        Eigen::AngleAxisd((pitch.At(t) + 0.25 * nod) * deg, Eigen::Vector3d::UnitX()) *
        Eigen::AngleAxisd(roll.At(t) * deg, Eigen::Vector3d::UnitZ());
    poses[f].q = {q.w(), q.x(), q.y(), q.z()};
    // A seated actor's head, 1.2 m above the capture volume's floor.
    poses[f].t = {tx.At(t), 1200.0 + ty.At(t), tz.At(t)};
  }
  return poses;
}

namespace {

// For each marker, its nearest neighbour on the neutral face (the marker a tracker confuses it
// with).
std::vector<int> NearestNeighbours(const FaceModel& face) {
  const size_t n = face.markers.size();
  std::vector<int> nearest(n, -1);
  for (size_t i = 0; i < n; ++i) {
    double best = 1e300;
    for (size_t j = 0; j < n; ++j) {
      if (i == j) continue;
      double d = 0;
      for (int k = 0; k < 3; ++k) {
        const double e = face.markers[i].neutral[k] - face.markers[j].neutral[k];
        d += e * e;
      }
      if (d < best) best = d, nearest[i] = static_cast<int>(j);
    }
  }
  return nearest;
}

void MoveByHead(const FloatBuffer& clean,
                const std::vector<HeadPose>& poses,
                int markers,
                FloatBuffer& raw) {
  raw.resize(clean.size());
  for (size_t f = 0; f < poses.size(); ++f) {
    const HeadPose& p = poses[f];
    const Eigen::Matrix3d r = Eigen::Quaterniond(p.q[0], p.q[1], p.q[2], p.q[3]).toRotationMatrix();
    const Eigen::Vector3d t(p.t[0], p.t[1], p.t[2]);
    for (int m = 0; m < markers; ++m) {
      const size_t at = (f * static_cast<size_t>(markers) + static_cast<size_t>(m)) * 3;
      const Eigen::Vector3d x(clean[at], clean[at + 1], clean[at + 2]);
      const Eigen::Vector3d y = r * x + t;
      for (int k = 0; k < 3; ++k) raw[at + static_cast<size_t>(k)] = static_cast<float>(y[k]);
    }
  }
}

}  // namespace

FloatBuffer RecordStage(const FaceModel& face,
                        const FloatBuffer& clean,
                        const std::vector<HeadPose>& poses,
                        const StageFaults& faults,
                        std::mt19937_64& rng,
                        std::vector<Swap>& swaps) {
  const int markers = static_cast<int>(face.markers.size());
  const auto frames = static_cast<int64_t>(poses.size());
  FloatBuffer raw;
  MoveByHead(clean, poses, markers, raw);
  std::normal_distribution<double> noise(0.0, faults.noise_mm);
  for (float& v : raw) v += static_cast<float>(noise(rng));
  // Label swaps between neighbours, a few frames long.
  const std::vector<int> nearest = NearestNeighbours(face);
  std::poisson_distribution<int> swap_count(faults.swaps_per_take);
  std::uniform_int_distribution<int> pick(0, markers - 1), length(3, 24);
  for (int s = swap_count(rng); s > 0 && frames > 30; --s) {
    const int a = pick(rng);
    const int b = nearest[static_cast<size_t>(a)];
    const int64_t first = std::uniform_int_distribution<int64_t>(0, frames - 25)(rng);
    const int64_t last = first + length(rng) - 1;
    for (int64_t f = first; f <= last; ++f) {
      for (int k = 0; k < 3; ++k) {
        std::swap(raw[static_cast<size_t>((f * markers + a) * 3 + k)],
                  raw[static_cast<size_t>((f * markers + b) * 3 + k)]);
      }
    }
    swaps.push_back({face.markers[static_cast<size_t>(a)].name,
                     face.markers[static_cast<size_t>(b)].name,
                     first,
                     last});
  }
  // Occlusion gaps, mostly on the unreliable markers; lengths 1..max, most of them short.
  const double seconds = static_cast<double>(frames) / 120.0;
  std::geometric_distribution<int> gap_length(1.0 / 12.0);
  for (int m = 0; m < markers; ++m) {
    const bool unreliable =
        face.markers[static_cast<size_t>(m)].role == devices::MarkerRole::kUnreliable;
    std::poisson_distribution<int> gaps(
        seconds * (unreliable ? faults.gaps_per_s_unreliable : faults.gaps_per_s_other));
    for (int g = gaps(rng); g > 0 && frames > 0; --g) {
      const int64_t first = std::uniform_int_distribution<int64_t>(0, frames - 1)(rng);
      const int64_t n = std::min<int64_t>(1 + gap_length(rng), faults.max_gap_frames);
      for (int64_t f = first; f < std::min(frames, first + n); ++f) {
        for (int k = 0; k < 3; ++k) raw[static_cast<size_t>((f * markers + m) * 3 + k)] = NAN;
      }
    }
  }
  return raw;
}

std::vector<Segment> AutomaticAlignment(const std::vector<Segment>& truth, std::mt19937_64& rng) {
  std::vector<Segment> out = truth;
  std::normal_distribution<double> jitter(0.0, 0.018);
  for (size_t i = 0; i + 1 < out.size(); ++i) {
    // Move the boundary between i and i+1, keeping both at least 10 ms long.
    const double lo = out[i].start_s + 0.01;
    const double hi = out[i + 1].end_s - 0.01;
    const double b = std::clamp(out[i].end_s + jitter(rng), lo, std::max(lo, hi));
    out[i].end_s = b;
    out[i + 1].start_s = b;
  }
  std::uniform_real_distribution<double> chance(0, 1);
  for (Segment& s : out) {
    if (s.phone == "pau" || chance(rng) > 0.03) continue;
    const PhoneTarget* t = FindPhone(s.phone);
    std::vector<std::string_view> alike;
    for (const PhoneTarget& o : PhoneTargets()) {
      if (t != nullptr && o.viseme == t->viseme && o.phone != s.phone) alike.push_back(o.phone);
    }
    if (!alike.empty()) {
      s.phone = std::string(alike[std::uniform_int_distribution<size_t>(0, alike.size() - 1)(rng)]);
    }
  }
  return out;
}

}  // namespace efase::sim
