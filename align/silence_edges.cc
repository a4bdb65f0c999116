#include "align/silence_edges.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>

namespace efase::align {
namespace {

// Loudness in dB of windows of `window` samples centred every `hop` samples over a span of a
// signal, from running sums of squares.
class Loudness {
 public:
  Loudness(const std::vector<float>& mono, int rate, const SilenceEdgeOptions& options)
      : rate_(rate),
        half_(std::max<int64_t>(1, std::lround(options.window_s * rate / 2))),
        hop_(std::max<int64_t>(1, std::lround(options.hop_s * rate))) {
    sums_.resize(mono.size() + 1, 0);
    for (size_t i = 0; i < mono.size(); ++i) sums_[i + 1] = sums_[i] + double{mono[i]} * mono[i];
  }

  // The window index nearest to `t` seconds and the time of window `k`.
  int64_t Index(double t) const { return std::llround(t * rate_ / hop_); }
  double Time(int64_t k) const { return static_cast<double>(k * hop_) / rate_; }

  double Db(int64_t k) const {
    const int64_t n = static_cast<int64_t>(sums_.size()) - 1;
    const int64_t a = std::clamp<int64_t>(k * hop_ - half_, 0, n);
    const int64_t b = std::clamp<int64_t>(k * hop_ + half_, 0, n);
    const double mean = b > a ? (sums_[b] - sums_[a]) / static_cast<double>(b - a) : 0;
    return 10 * std::log10(std::max(mean, 1e-12));
  }

  // The median (or, with `loudest`, the maximum) loudness of windows centred in [t0, t1].
  double Level(double t0, double t1, bool loudest) const {
    std::vector<double> db;
    for (int64_t k = Index(t0); k <= Index(t1); ++k) db.push_back(Db(k));
    if (db.empty()) return -120;
    if (loudest) return *std::max_element(db.begin(), db.end());
    std::nth_element(db.begin(), db.begin() + db.size() / 2, db.end());
    return db[db.size() / 2];
  }

 private:
  int rate_;
  int64_t half_, hop_;
  std::vector<double> sums_;
};

// Where the loudness crosses `threshold` between windows `lo` and `hi`: with `rising`, the
// first window that stays at or above it for `hold` windows after one below it; otherwise the
// last window that was at or above it for `hold` windows before one below it. None without
// such a crossing.
std::optional<int64_t> Crossing(
    const Loudness& loud, int64_t lo, int64_t hi, double threshold, int64_t hold, bool rising) {
  auto above = [&](int64_t k) { return loud.Db(k) >= threshold; };
  auto held = [&](int64_t k, int64_t step) {
    for (int64_t j = 0; j < hold; ++j) {
      if (!above(k + step * j)) return false;
    }
    return true;
  };
  bool seen_below = false;
  if (rising) {
    for (int64_t k = lo; k <= hi; ++k) {
      if (!above(k))
        seen_below = true;
      else if (seen_below && held(k, 1))
        return k;
    }
  } else {
    for (int64_t k = hi; k >= lo; --k) {
      if (!above(k))
        seen_below = true;
      else if (seen_below && held(k, -1))
        return k;
    }
  }
  return std::nullopt;
}

// The new place of the boundary between `before` and `after` (one of them a pause), or none.
std::optional<double> Refined(const Loudness& loud,
                              const Interval& before,
                              const Interval& after,
                              const SilenceEdgeOptions& options) {
  const bool rising = before.label == "pau";
  const Interval& pause = rising ? before : after;
  const Interval& phone = rising ? after : before;
  const double b = after.start;
  // The pause's level away from the boundary, where it is long enough to leave some.
  double p0 = pause.start, p1 = pause.end;
  if (p1 - p0 > options.reach_s + 0.02) {
    if (rising)
      p1 -= options.reach_s;
    else
      p0 += options.reach_s;
  }
  const double pause_db = loud.Level(p0, p1, false);
  const double phone_db = loud.Level(phone.start, phone.end, true);
  if (phone_db - pause_db < options.min_contrast_db) return std::nullopt;
  const double threshold =
      pause_db + (rising ? options.rise : options.fall) * (phone_db - pause_db);
  const double lo = std::max(b - options.reach_s, before.start + options.min_interval_s);
  const double hi = std::min(b + options.reach_s, after.end - options.min_interval_s);
  if (hi <= lo) return std::nullopt;
  const int64_t hold = std::max<int64_t>(1, loud.Index(options.hold_s));
  std::optional<int64_t> k =
      Crossing(loud, loud.Index(lo), loud.Index(hi), threshold, hold, rising);
  if (!k) return std::nullopt;
  return std::clamp(loud.Time(*k), lo, hi);
}

}  // namespace

int RefineSilenceEdges(const std::vector<float>& mono,
                       int rate,
                       Alignment& alignment,
                       const SilenceEdgeOptions& options) {
  std::vector<Interval>& phones = alignment.phones;
  if (phones.size() < 2 || rate <= 0) return 0;
  const Loudness loud(mono, rate, options);
  std::vector<std::pair<double, double>> moved;  // old boundary, new boundary
  for (size_t i = 1; i < phones.size(); ++i) {
    if ((phones[i - 1].label == "pau") == (phones[i].label == "pau")) continue;
    std::optional<double> t = Refined(loud, phones[i - 1], phones[i], options);
    if (!t || std::fabs(*t - phones[i].start) < 1e-9) continue;
    moved.emplace_back(phones[i].start, *t);
    phones[i - 1].end = phones[i].start = *t;
  }
  for (Interval& w : alignment.words) {
    for (const auto& [from, to] : moved) {
      if (std::fabs(w.start - from) < 1e-9) w.start = to;
      if (std::fabs(w.end - from) < 1e-9) w.end = to;
    }
  }
  return static_cast<int>(moved.size());
}

}  // namespace efase::align
