// SearchBestPruned (synth/search.h): the optimum of SearchBest without the dense transition
// matrices.
//
// The transition cost is a squared distance between two feature rows: TC(a, b) = |X(a) − Y(b)|²
// with X(a) = [√s·sig(a), √p·predicted(a), √v·v_last(a)] and Y(b) = [√s·sig(pre(b)),
// √p·first(b), √v·v_first(b)] (synth/costs.h; for a node without a captured predecessor the
// signature part is left out and the constant s·no_predecessor_cost added instead). One step of
// the dynamic programming is ψ(b) = min_a φ(a) + TC(a, b). Every TC is ≥ 0, so for a target b
// the sources can be taken in increasing φ and the scan stopped once φ(a) passes the best found;
// and by the triangle inequality TC(a, b) ≥ (|X(a) − q| − |Y(b) − q|)² for any pivot row q, so
// most of the sources scanned are ruled out by a few distances computed once per source and
// once per target. What is left is computed exactly. Ties go to the source first in its set, as
// in SearchBest.

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <thread>
#include <vector>

#include "synth/search.h"

namespace efase::synth {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int kPivots = 8;

// The feature rows of one step's sources (X) or targets (Y), `width` floats each.
struct Rows {
  int width = 0;
  int signature = 0;  // the leading floats that are the signature part
  std::vector<float> values;
  std::vector<uint8_t>
      has_pre;  // per row: a captured predecessor (for targets, the signature part counts)
  const float* row(size_t i) const { return values.data() + i * width; }
};

// The rows of `slots`: as sources X, or as targets Y (`target`), with has_pre filled in.
Rows FeatureRows(const NodeLibrary& lib,
                 const std::vector<int>& slots,
                 const CostOptions& o,
                 bool target) {
  Rows r;
  const int s = lib.signature_size(), k = lib.dims();
  r.width = s + 2 * k;
  r.signature = s;
  r.values.resize(slots.size() * r.width);
  r.has_pre.resize(slots.size());
  const float ws = static_cast<float>(std::sqrt(o.smoothing));
  const float wp = static_cast<float>(std::sqrt(o.position));
  const float wv = static_cast<float>(std::sqrt(o.velocity));
  for (size_t i = 0; i < slots.size(); ++i) {
    float* row = r.values.data() + i * r.width;
    const int slot = slots[i];
    const int pre = lib.node(slot).predecessor;
    r.has_pre[i] = pre >= 0;
    const float* sig = target ? (pre >= 0 ? lib.signature(pre) : nullptr) : lib.signature(slot);
    const float* junction = target ? lib.first(slot) : lib.predicted(slot);
    const float* velocity = target ? lib.first_velocity(slot) : lib.last_velocity(slot);
    for (int d = 0; d < s; ++d) row[d] = sig != nullptr ? ws * sig[d] : 0.0f;
    for (int d = 0; d < k; ++d) row[s + d] = wp * junction[d];
    for (int d = 0; d < k; ++d) row[s + k + d] = wv * velocity[d];
  }
  return r;
}

// Σ (x − y)² over [from, to), in eight independent lanes so that the compiler vectorizes it
// (one running sum would need reassociation, which it may not do).
inline float SquaredDistance(const float* x, const float* y, int from, int to) {
  float lane[8] = {};
  int d = from;
  for (; d + 8 <= to; d += 8) {
    for (int l = 0; l < 8; ++l) {
      const float e = x[d + l] - y[d + l];
      lane[l] += e * e;
    }
  }
  float sum =
      ((lane[0] + lane[4]) + (lane[1] + lane[5])) + ((lane[2] + lane[6]) + (lane[3] + lane[7]));
  for (; d < to; ++d) {
    const float e = x[d] - y[d];
    sum += e * e;
  }
  return sum;
}

constexpr int kBlock = 8;  // sources bounded at a time (one vector of floats)

// The sources of one step in increasing cost: their costs, rows and distances to the pivots
// laid out in that order (padded to whole blocks), so that a target's scan reads them in
// sequence and bounds a block of them at once.
struct Sources {
  int width = 0, signature = 0;
  std::vector<int> order;           // k-th cheapest → source index
  std::vector<float> phi;           // by k; +inf in the padding
  Rows rows;                        // by k
  std::vector<const float*> pivot;  // rows of the pivots
  std::vector<float> dx;            // pivot q's distances at [q · padded + k]
  size_t padded = 0;

  Sources(const NodeLibrary& lib,
          const std::vector<int>& slots,
          const std::vector<float>& costs,
          const CostOptions& o) {
    for (size_t a = 0; a < costs.size(); ++a) {
      if (costs[a] != kInf) order.push_back(static_cast<int>(a));
    }
    std::stable_sort(order.begin(), order.end(), [&](int i, int j) { return costs[i] < costs[j]; });
    const size_t n = order.size();
    padded = (n + kBlock - 1) / kBlock * kBlock;
    phi.assign(padded, kInf);
    std::vector<int> sorted(n);
    for (size_t k = 0; k < n; ++k) {
      phi[k] = costs[order[k]];
      sorted[k] = slots[order[k]];
    }
    rows = FeatureRows(lib, sorted, o, false);
    width = rows.width;
    signature = rows.signature;
    // Pivots spread over the order, the cheapest first.
    const int pivots = std::min<int>(kPivots, static_cast<int>(n));
    for (int q = 0; q < pivots; ++q) pivot.push_back(row(q * n / pivots));
    dx.assign(pivots * padded, 0.0f);
    for (int q = 0; q < pivots; ++q) {
      for (size_t k = 0; k < n; ++k) {
        dx[q * padded + k] = std::sqrt(SquaredDistance(row(k), pivot[q], 0, width));
      }
    }
  }
  const float* row(size_t k) const { return rows.row(k); }
  int pivots() const { return static_cast<int>(pivot.size()); }
};

// The best source of target row `yb`: its cost φ(a) + TC(a, b) and a (−1 when none).
std::pair<float, int> BestSource(const Sources& s,
                                 const float* yb,
                                 bool has_pre,
                                 float no_predecessor,
                                 std::vector<float>& dy,
                                 PrunedStats& counts) {
  const int pivots = s.pivots(), width = s.width;
  const int begin = has_pre ? 0 : s.signature;
  const float constant = has_pre ? 0.0f : no_predecessor;
  for (int q = 0; has_pre && q < pivots; ++q) {
    dy[q] = std::sqrt(SquaredDistance(yb, s.pivot[q], 0, width));
  }
  float best = kInf;
  int best_a = -1;
  float bound[kBlock];
  for (size_t k0 = 0; k0 < s.order.size(); k0 += kBlock) {
    if (s.phi[k0] + constant > best) break;
    // The triangle bound of the whole block, pivot by pivot.
    std::fill(bound, bound + kBlock, 0.0f);
    for (int q = 0; has_pre && q < pivots; ++q) {
      const float* d = &s.dx[q * s.padded + k0];
      for (int j = 0; j < kBlock; ++j) bound[j] = std::max(bound[j], std::abs(d[j] - dy[q]));
    }
    // Which of the block need computing, against the best so far (a later, lower best only
    // makes a computed pair unnecessary, never a skipped one necessary): a mask, so that the
    // decision costs no branch per source.
    const size_t k1 = std::min(k0 + kBlock, s.order.size());
    unsigned need = 0;
    for (int j = 0; j < kBlock; ++j) {
      const float phi = s.phi[k0 + j];
      // A margin for the rounding of the distances: a pair within it is computed.
      const bool alive = (phi + constant <= best) & (k0 + j < k1);
      need |= static_cast<unsigned>(alive & (phi + bound[j] * bound[j] * 0.9999f <= best)) << j;
      counts.scanned += alive;
    }
    for (; need != 0; need &= need - 1) {
      const size_t k = k0 + static_cast<size_t>(__builtin_ctz(need));
      ++counts.exact;
      const float v = s.phi[k] + constant + SquaredDistance(s.row(k), yb, begin, width);
      const int a = s.order[k];
      if (v < best || (v == best && a < best_a)) {
        best = v;
        best_a = a;
      }
    }
  }
  return {best, best_a};
}

// One step: next[b] = min_a (phi[a] + TC(a, b)) + unary[b], arg[b] its a.
void PrunedStep(const Sources& sources,
                const Rows& y,
                const std::vector<float>& phi,
                const std::vector<float>& unary,
                float no_predecessor,
                std::vector<float>& next,
                int32_t* arg,
                int max_threads,
                PrunedStats* stats) {
  const size_t cols = unary.size();
  next.assign(cols, kInf);
  // The targets are independent: thread i takes every `step`-th from i (their costs vary
  // along the set), each with its own counts.
  const auto targets = [&](size_t first, size_t step, PrunedStats& counts) {
    std::vector<float> dy(sources.pivots());
    for (size_t b = first; b < cols; b += step) {
      if (unary[b] == kInf) continue;  // constrained away: never on the path
      const auto [best, a] =
          BestSource(sources, y.row(b), y.has_pre[b] != 0, no_predecessor, dy, counts);
      next[b] = best + unary[b];
      if (arg != nullptr) arg[b] = a;
    }
  };
  // Threads only where a step is large enough to pay for starting them.
  const size_t work = sources.order.size() * cols;
  const int threads =
      work < (size_t{1} << 16) ? 1 : std::max(1, std::min(max_threads, static_cast<int>(cols)));
  std::vector<PrunedStats> counts(threads);
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) {
    pool.emplace_back(
        targets, static_cast<size_t>(i), static_cast<size_t>(threads), std::ref(counts[i]));
  }
  targets(0, static_cast<size_t>(threads), counts[0]);
  for (std::thread& t : pool) t.join();
  if (stats == nullptr) return;
  for (const PrunedStats& c : counts) {
    stats->scanned += c.scanned;
    stats->exact += c.exact;
  }
  stats->pairs += static_cast<int64_t>(phi.size() * cols);
}

}  // namespace

Path SearchBestPruned(const Plan& plan,
                      const CostOptions& options,
                      PrunedStats* stats,
                      int threads) {
  const NodeLibrary& lib = *plan.library;
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  Path path;
  path.choice.assign(plan.steps.size(), 0);
  const float no_predecessor = static_cast<float>(options.smoothing * options.no_predecessor_cost);
  std::vector<float> phi, next, unary;
  std::vector<std::vector<int32_t>> arg(plan.steps.size());
  const auto fill = [&](const PlanStep& s, std::vector<float>& out) {
    out.resize(s.observation.size());
    for (size_t j = 0; j < out.size(); ++j) {
      const bool away = s.constrained >= 0 && static_cast<int>(j) != s.constrained;
      out[j] = away ? kInf : s.observation[j] + s.emotion[j];
    }
  };
  const int steps = static_cast<int>(plan.steps.size());
  int first = 0;
  while (first < steps) {
    int end = first + 1;
    while (end < steps && !plan.steps[end].starts_segment) ++end;
    fill(plan.steps[first], phi);
    for (int t = first + 1; t < end; ++t) {
      fill(plan.steps[t], unary);
      arg[t].assign(unary.size(), 0);
      const Sources sources(lib, plan.set(t - 1).slots, phi, options);
      const Rows y = FeatureRows(lib, plan.set(t).slots, options, true);
      PrunedStep(sources, y, phi, unary, no_predecessor, next, arg[t].data(), threads, stats);
      phi.swap(next);
    }
    int j = static_cast<int>(std::min_element(phi.begin(), phi.end()) - phi.begin());
    for (int t = end - 1; t >= first; --t) {
      path.choice[t] = j;
      if (t > first) j = arg[t][j];
    }
    first = end;
  }
  path.cost = CostOf(plan, path.choice, options);
  return path;
}

}  // namespace efase::synth
