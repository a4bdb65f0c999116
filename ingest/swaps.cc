#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>
#include <vector>

#include "ingest/outliers.h"
#include "ingest/outliers_internal.h"

namespace efase::ingest {
namespace {

using internal::Distance2;
using internal::Number;
using internal::Positive;
using internal::Samples;

// --- Label swaps -------------------------------------------------------------------------------
//
// A swap shows as a jump of both markers (or of the one present) by about their distance, at
// its first frame and back at the frame after its last, while exchanging the labels there makes
// both trajectories continue smoothly. Each pair of neighbours is followed through only the
// frames where one of them jumps or reappears (a list per marker, from one scan of its samples), so
// the cost is one scan per marker plus a few operations per pair and jump. Frames where exchanging
// is much cheaper toggle the pair's state; the toggles cut the take into segments of alternating
// labelling, and the reference shape (the pair's rest offset a − b) says which alternate is the
// exchanged one, so that a swap from frame 0 or to the end is repaired too. Pairs are taken
// nearest first and a repaired pair's jump lists are made again, so one swap is repaired once.

// How far back a marker's last present sample may lie to predict where it is now, and for how
// many frames its velocity is extrapolated (beyond that the last position is kept: a velocity
// extrapolated further predicts worse than none on speech motion).
constexpr int kMaxLookback = 30;
constexpr int kMaxExtrapolation = 3;

struct Pair {
  int a = 0, b = 0;
  double distance_mm = 0;
  std::array<double, 3> rest{};  // reference a - b, mm
};

// Markers whose reference positions coincide cannot be told apart by the reference shape.
constexpr double kMinPairDistanceMm = 1e-3;

// Marker pairs closer than `max_distance` on the reference, nearest first.
std::vector<Pair> NeighbourPairs(const float* reference, int markers, double max_distance) {
  std::vector<Pair> pairs;
  for (int a = 0; a < markers; ++a) {
    if (std::isnan(reference[3 * a])) continue;
    for (int b = a + 1; b < markers; ++b) {
      if (std::isnan(reference[3 * b])) continue;
      const double d = std::sqrt(Distance2(reference + 3 * a, reference + 3 * b));
      if (d >= max_distance || d < kMinPairDistanceMm) continue;
      Pair p{a, b, d, {}};
      for (int k = 0; k < 3; ++k) p.rest[k] = reference[3 * a + k] - reference[3 * b + k];
      pairs.push_back(p);
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& x, const Pair& y) {
    return x.distance_mm < y.distance_mm;
  });
  return pairs;
}

// The frames where marker m moved at least `min_jump` from its previous present sample, or
// reappears after a gap (a swap may end while one of the pair is missing: the other then comes
// back where it belongs, without a jump of its own).
void FindJumps(const Samples& s, int m, double min_jump, std::vector<int64_t>& jumps) {
  jumps.clear();
  const double min2 = min_jump * min_jump;
  const float* last = nullptr;
  bool missing = false;
  for (int64_t f = 0; f < s.frames; ++f) {
    const float* p = s.at(f, m);
    if (std::isnan(p[0])) {
      missing = true;
      continue;
    }
    if (missing || (last != nullptr && Distance2(p, last) >= min2)) jumps.push_back(f);
    last = p;
    missing = false;
  }
}

// Follows one pair through the frames where either of them jumps, keeping track of whether the
// labels are exchanged, and lists the frames where they become exchanged or straight again.
class PairTracker {
 public:
  PairTracker(const Samples& s, const Pair& pair, const SwapOptions& o)
      : s_(s), pair_(pair), o_(o) {}

  // Considers frame f (candidates in increasing order); records a toggle when exchanging the
  // labels from f on explains the motion far better than keeping them.
  void Consider(int64_t f) {
    double pa[3] = {0, 0, 0}, pb[3] = {0, 0, 0};
    const bool has_pa = Predict(0, f, pa), has_pb = Predict(1, f, pb);
    const float* ta = Observed(0, f);
    const float* tb = Observed(1, f);
    double keep = 0, exchange = 0;
    int keep_terms = 0, exchange_terms = 0;
    if (has_pa && ta != nullptr) keep += Distance2(ta, pa), ++keep_terms;
    if (has_pb && tb != nullptr) keep += Distance2(tb, pb), ++keep_terms;
    if (has_pa && tb != nullptr) exchange += Distance2(tb, pa), ++exchange_terms;
    if (has_pb && ta != nullptr) exchange += Distance2(ta, pb), ++exchange_terms;
    if (keep_terms == 0 || keep_terms != exchange_terms) return;
    if (keep < o_.min_jump_mm * o_.min_jump_mm) return;
    if (exchange < o_.max_cost_ratio * keep) toggles_.push_back(f);
  }

  const std::vector<int64_t>& toggles() const { return toggles_; }

 private:
  bool Exchanged(int64_t f) const {
    const auto n = std::upper_bound(toggles_.begin(), toggles_.end(), f) - toggles_.begin();
    return (n & 1) != 0;
  }
  // Marker `label` (0: a, 1: b) at frame f as the labels stand before f is decided; nullptr
  // when missing.
  const float* Observed(int label, int64_t f) const {
    const bool exchanged = (toggles_.size() & 1) != 0;
    const int m = (label == 1) != exchanged ? pair_.b : pair_.a;
    const float* p = s_.at(f, m);
    return std::isnan(p[0]) ? nullptr : p;
  }
  // Marker `label` at frame g < f under the labels decided so far.
  const float* Decided(int label, int64_t g) const {
    const int m = (label == 1) != Exchanged(g) ? pair_.b : pair_.a;
    const float* p = s_.at(g, m);
    return std::isnan(p[0]) ? nullptr : p;
  }
  // Where marker `label` should be at frame f: its last present position plus its velocity.
  bool Predict(int label, int64_t f, double* out) const {
    int64_t g1 = f - 1;
    const float* p1 = nullptr;
    for (; g1 >= 0 && g1 >= f - kMaxLookback; --g1) {
      if ((p1 = Decided(label, g1)) != nullptr) break;
    }
    if (p1 == nullptr) return false;
    const float* p2 = nullptr;
    int64_t g2 = g1 - 1;
    for (; g2 >= 0 && g2 >= g1 - 2; --g2) {
      if ((p2 = Decided(label, g2)) != nullptr) break;
    }
    const double steps = static_cast<double>(std::min<int64_t>(f - g1, kMaxExtrapolation));
    for (int k = 0; k < 3; ++k) {
      const double v = p2 != nullptr ? (p1[k] - p2[k]) / static_cast<double>(g1 - g2) : 0.0;
      out[k] = p1[k] + v * steps;
    }
    return true;
  }

  const Samples& s_;
  const Pair& pair_;
  const SwapOptions& o_;
  std::vector<int64_t> toggles_;
};

// How much the pair at frame f looks like the reference (+1) or exchanged (-1); 0 when either
// sample is missing.
double Agreement(const Samples& s, const Pair& pair, int64_t f) {
  const float* a = s.at(f, pair.a);
  const float* b = s.at(f, pair.b);
  if (std::isnan(a[0]) || std::isnan(b[0])) return 0;
  double dot = 0;
  for (int k = 0; k < 3; ++k) dot += (a[k] - b[k]) * pair.rest[k];
  return std::clamp(dot / (pair.distance_mm * pair.distance_mm), -1.0, 1.0);
}

// The segments between toggles: [starts[i], starts[i+1]), the first from frame 0.
struct Segments {
  std::vector<int64_t> starts;    // segment i starts here; its parity is i % 2
  std::vector<double> agreement;  // per segment: Σ Agreement
  std::vector<int> both_present;  // per segment: frames with both samples present
};

Segments Split(const Samples& s, const Pair& pair, const std::vector<int64_t>& toggles) {
  Segments seg;
  seg.starts.push_back(0);
  seg.starts.insert(seg.starts.end(), toggles.begin(), toggles.end());
  seg.starts.push_back(s.frames);
  seg.agreement.assign(seg.starts.size() - 1, 0.0);
  seg.both_present.assign(seg.starts.size() - 1, 0);
  for (size_t i = 0; i + 1 < seg.starts.size(); ++i) {
    for (int64_t f = seg.starts[i]; f < seg.starts[i + 1]; ++f) {
      const double g = Agreement(s, pair, f);
      seg.agreement[i] += g;
      seg.both_present[i] += g != 0 ? 1 : 0;
    }
  }
  return seg;
}

// Exchanges the pair's samples on first..last and records the edit, trimmed to the frames where
// either sample is present.
void Exchange(const Samples& s,
              const Pair& pair,
              int64_t first,
              int64_t last,
              std::vector<SampleEdit>& edits) {
  while (first <= last && !s.present(first, pair.a) && !s.present(first, pair.b)) ++first;
  while (last >= first && !s.present(last, pair.a) && !s.present(last, pair.b)) --last;
  if (first > last) return;
  for (int64_t f = first; f <= last; ++f) {
    std::swap_ranges(s.at(f, pair.a), s.at(f, pair.a) + 3, s.at(f, pair.b));
  }
  edits.push_back({EditKind::kSwapRepaired, pair.a, pair.b, first, last});
}

// Undoes the exchanged segments of one pair; true when anything changed. Continuity gives the
// segments and their alternation; the reference shape decides which alternate is the exchanged
// one (a swap may begin at frame 0 or run to the end) and vetoes a segment that looks straight.
bool Repair(const Samples& s,
            const Pair& pair,
            const std::vector<int64_t>& toggles,
            std::vector<SampleEdit>& edits) {
  const Segments seg = Split(s, pair, toggles);
  double straight = 0;  // agreement of the labels with segment 0 taken as straight
  for (size_t i = 0; i < seg.agreement.size(); ++i) {
    straight += (i % 2 == 0 ? 1 : -1) * seg.agreement[i];
  }
  const size_t flip = straight < 0 ? 1 : 0;
  bool changed = false;
  for (size_t i = 0; i < seg.agreement.size(); ++i) {
    if ((i + flip) % 2 == 0) continue;
    if (seg.both_present[i] > 0 && seg.agreement[i] > 0) continue;
    const size_t before = edits.size();
    Exchange(s, pair, seg.starts[i], seg.starts[i + 1] - 1, edits);
    changed = changed || edits.size() > before;
  }
  return changed;
}

}  // namespace

Status SwapOptions::Check() const {
  EFASE_RETURN_IF_ERROR(Positive("SwapOptions", "max_pair_distance_mm", max_pair_distance_mm));
  EFASE_RETURN_IF_ERROR(Positive("SwapOptions", "min_jump_mm", min_jump_mm));
  if (!(max_cost_ratio > 0 && max_cost_ratio < 1)) {
    return Status::Error("SwapOptions.max_cost_ratio must be in (0, 1), got " +
                         Number(max_cost_ratio));
  }
  return Status::Ok();
}

void RepairSwaps(float* xyz,
                 int64_t frames,
                 int markers,
                 const float* reference,
                 const SwapOptions& options,
                 std::vector<SampleEdit>& edits) {
  const Status valid = options.Check();
  EFASE_CHECK(valid.ok()) << valid.message();
  EFASE_CHECK(frames >= 0 && markers >= 0) << "frames " << frames << ", markers " << markers;
  const Samples s{xyz, frames, markers};
  const std::vector<Pair> pairs = NeighbourPairs(reference, markers, options.max_pair_distance_mm);
  if (pairs.empty() || frames < 2) return;
  std::vector<std::vector<int64_t>> jumps(static_cast<size_t>(markers));
  std::vector<bool> listed(static_cast<size_t>(markers), false);
  for (const Pair& p : pairs) {
    listed[static_cast<size_t>(p.a)] = listed[static_cast<size_t>(p.b)] = true;
  }
  for (int m = 0; m < markers; ++m) {
    if (listed[static_cast<size_t>(m)]) {
      FindJumps(s, m, options.min_jump_mm, jumps[static_cast<size_t>(m)]);
    }
  }
  std::vector<int64_t> candidates;
  for (const Pair& p : pairs) {
    const std::vector<int64_t>& ja = jumps[static_cast<size_t>(p.a)];
    const std::vector<int64_t>& jb = jumps[static_cast<size_t>(p.b)];
    if (ja.empty() && jb.empty()) continue;
    candidates.clear();
    std::set_union(ja.begin(), ja.end(), jb.begin(), jb.end(), std::back_inserter(candidates));
    PairTracker tracker(s, p, options);
    for (int64_t f : candidates) tracker.Consider(f);
    if (tracker.toggles().empty() || !Repair(s, p, tracker.toggles(), edits)) continue;
    FindJumps(s, p.a, options.min_jump_mm, jumps[static_cast<size_t>(p.a)]);
    FindJumps(s, p.b, options.min_jump_mm, jumps[static_cast<size_t>(p.b)]);
  }
}

}  // namespace efase::ingest
