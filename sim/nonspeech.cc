#include "sim/nonspeech.h"

#include <algorithm>
#include <cmath>

#include "sim/smooth_signal.h"

namespace efase::sim {
namespace {

constexpr double kRestS = 0.4;
constexpr int kAudioRate = 16000;

// 0 outside the event, rising smoothly over `ramp` of its length, holding, falling at its end.
double Envelope(double u, double ramp) {
  if (u <= 0 || u >= 1) return 0;
  const double x = std::min({1.0, u / ramp, (1 - u) / ramp});
  return x * x * (3 - 2 * x);
}

void Perform(NonSpeech kind, double u, FaceControls& c) {
  switch (kind) {
    case NonSpeech::kSmile: {
      const double e = Envelope(u, 0.3);
      c.smile += 0.8 * e;
      c.cheek_raise += 0.6 * e;
      c.spread += 0.2 * e;
      c.lip_open += 0.05 * e;
      break;
    }
    case NonSpeech::kSigh: {
      const double in = Bump(u, 0.2, 0.2), out = Bump(u, 0.6, 0.35), e = Envelope(u, 0.25);
      c.jaw_deg += 4.0 * in + 1.5 * out;
      c.lip_open += 0.25 * in + 0.15 * out;
      c.round += 0.15 * out;
      c.inner_brow_raise += 0.35 * e;
      c.corner_depress += 0.15 * e;
      break;
    }
    case NonSpeech::kYawn: {
      const double e = Envelope(u, 0.35);
      c.jaw_deg += 24.0 * e;
      c.lip_open += 0.7 * e;
      c.spread += 0.3 * e;
      c.inner_brow_raise += 0.4 * e;
      c.blink = std::max(c.blink, 0.9 * std::clamp((e - 0.6) / 0.4, 0.0, 1.0));
      break;
    }
    case NonSpeech::kListening: {
      const double e = Envelope(u, 0.2);
      c.smile += 0.2 * e;
      c.closure = std::min(1.0, c.closure + 0.3 * e);
      c.inner_brow_raise += 0.25 * (Bump(u, 0.3, 0.12) + Bump(u, 0.7, 0.12));
      break;
    }
  }
}

}  // namespace

std::string_view NonSpeechName(NonSpeech kind) {
  switch (kind) {
    case NonSpeech::kSmile:
      return "smile";
    case NonSpeech::kSigh:
      return "sigh";
    case NonSpeech::kYawn:
      return "yawn";
    case NonSpeech::kListening:
      return "listening";
  }
  return "";
}

std::optional<NonSpeech> ParseNonSpeech(std::string_view name) {
  for (NonSpeech k : AllNonSpeech()) {
    if (NonSpeechName(k) == name) return k;
  }
  return std::nullopt;
}

const std::vector<NonSpeech>& AllNonSpeech() {
  static const std::vector<NonSpeech> all = {
      NonSpeech::kSmile, NonSpeech::kSigh, NonSpeech::kYawn, NonSpeech::kListening};
  return all;
}

std::vector<Segment> NonSpeechSegments(NonSpeech kind, std::mt19937_64& rng) {
  double lo = 2.0, hi = 2.6;
  if (kind == NonSpeech::kSigh) lo = 1.6, hi = 2.2;
  if (kind == NonSpeech::kYawn) lo = 2.5, hi = 3.2;
  if (kind == NonSpeech::kListening) lo = 3.0, hi = 4.0;
  const double length = std::uniform_real_distribution<double>(lo, hi)(rng);
  return {{"pau", 0, kRestS},
          {std::string(NonSpeechName(kind)), kRestS, kRestS + length},
          {"pau", kRestS + length, 2 * kRestS + length}};
}

void AddNonSpeech(NonSpeech kind,
                  const Segment& event,
                  double rate_hz,
                  std::vector<FaceControls>& controls) {
  const double length = event.end_s - event.start_s;
  if (!(length > 0)) return;
  for (size_t f = 0; f < controls.size(); ++f) {
    const double u = (static_cast<double>(f) / rate_hz - event.start_s) / length;
    if (u > 0 && u < 1) Perform(kind, u, controls[f]);
  }
}

std::vector<float> NonSpeechAudio(NonSpeech kind,
                                  const Segment& event,
                                  double seconds,
                                  std::mt19937_64& rng) {
  std::normal_distribution<double> noise(0.0, 1.0);
  const auto n = static_cast<size_t>(std::max(0.0, seconds) * kAudioRate);
  std::vector<float> out(n);
  const double length = event.end_s - event.start_s;
  double low = 0;  // a one-pole low-pass: breath is dull, not hiss
  for (size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / kAudioRate;
    const double u = length > 0 ? (t - event.start_s) / length : -1;
    double level = 3e-4;  // the room
    if (kind == NonSpeech::kSigh) level += 0.03 * Bump(u, 0.2, 0.2) + 0.06 * Bump(u, 0.6, 0.35);
    if (kind == NonSpeech::kYawn) level += 0.04 * Envelope(u, 0.35);
    low += 0.25 * (noise(rng) - low);
    out[i] = static_cast<float>(std::clamp(level * 2.5 * low, -1.0, 1.0));
  }
  return out;
}

}  // namespace efase::sim
