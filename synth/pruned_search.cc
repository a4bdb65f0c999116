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

#include "base/check.h"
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
  std::vector<uint8_t> has_pre;  // targets: whether the signature part counts
  const float* row(size_t i) const { return values.data() + i * width; }
};

Rows SourceRows(const NodeLibrary& lib, const std::vector<int>& slots, const CostOptions& o) {
  Rows r;
  const int s = lib.signature_size(), k = lib.dims();
  r.width = s + 2 * k;
  r.signature = s;
  r.values.resize(slots.size() * r.width);
  const float ws = static_cast<float>(std::sqrt(o.smoothing));
  const float wp = static_cast<float>(std::sqrt(o.position));
  const float wv = static_cast<float>(std::sqrt(o.velocity));
  for (size_t i = 0; i < slots.size(); ++i) {
    float* row = r.values.data() + i * r.width;
    const int a = slots[i];
    for (int d = 0; d < s; ++d) row[d] = ws * lib.signature(a)[d];
    for (int d = 0; d < k; ++d) row[s + d] = wp * lib.predicted(a)[d];
    for (int d = 0; d < k; ++d) row[s + k + d] = wv * lib.last_velocity(a)[d];
  }
  return r;
}

Rows TargetRows(const NodeLibrary& lib, const std::vector<int>& slots, const CostOptions& o) {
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
    const int b = slots[i];
    const int pre = lib.node(b).predecessor;
    r.has_pre[i] = pre >= 0;
    for (int d = 0; d < s; ++d) row[d] = pre >= 0 ? ws * lib.signature(pre)[d] : 0.0f;
    for (int d = 0; d < k; ++d) row[s + d] = wp * lib.first(b)[d];
    for (int d = 0; d < k; ++d) row[s + k + d] = wv * lib.first_velocity(b)[d];
  }
  return r;
}

// Σ (x − y)² over [from, to).
inline float SquaredDistance(const float* x, const float* y, int from, int to) {
  float sum = 0;
  for (int d = from; d < to; ++d) {
    const float e = x[d] - y[d];
    sum += e * e;
  }
  return sum;
}

// One step: next[b] = min_a (phi[a] + TC(a, b)) + unary[b], arg[b] its a.
void PrunedStep(const Rows& x,
                const Rows& y,
                const std::vector<float>& phi,
                const std::vector<float>& unary,
                float no_predecessor,
                std::vector<float>& next,
                int32_t* arg,
                int max_threads,
                PrunedStats* stats) {
  const size_t rows = phi.size(), cols = unary.size();
  std::vector<int> order;
  for (size_t a = 0; a < rows; ++a) {
    if (phi[a] != kInf) order.push_back(static_cast<int>(a));
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return phi[a] < phi[b]; });
  // Pivots: sources spread over the order (the cheapest first), and every source's distance
  // to them.
  const int pivots = std::min<int>(kPivots, static_cast<int>(order.size()));
  std::vector<const float*> pivot(pivots);
  for (int q = 0; q < pivots; ++q) pivot[q] = x.row(order[q * order.size() / pivots]);
  std::vector<float> dx(rows * pivots, 0.0f);
  for (const int a : order) {
    for (int q = 0; q < pivots; ++q) {
      dx[a * pivots + q] = std::sqrt(SquaredDistance(x.row(a), pivot[q], 0, x.width));
    }
  }
  next.assign(cols, kInf);
  // The targets are independent: split among the threads, each with its own counts.
  const auto targets = [&](size_t from, size_t to, PrunedStats& counts) {
    std::vector<float> dy(pivots);
    for (size_t b = from; b < to; ++b) {
      if (unary[b] == kInf) continue;  // constrained away: never on the path
      const float* yb = y.row(b);
      const bool full = y.has_pre[b] != 0;
      const int begin = full ? 0 : x.signature;
      const float constant = full ? 0.0f : no_predecessor;
      for (int q = 0; full && q < pivots; ++q) {
        dy[q] = std::sqrt(SquaredDistance(yb, pivot[q], 0, x.width));
      }
      float best = kInf;
      int best_a = -1;
      for (const int a : order) {
        if (phi[a] + constant > best) break;
        ++counts.scanned;
        if (full) {
          float bound = 0;
          for (int q = 0; q < pivots; ++q) {
            bound = std::max(bound, std::abs(dx[a * pivots + q] - dy[q]));
          }
          // A margin for the rounding of the distances: a pair within it is computed.
          if (phi[a] + bound * bound * 0.9999f > best) continue;
        }
        ++counts.exact;
        const float v = phi[a] + constant + SquaredDistance(x.row(a), yb, begin, x.width);
        if (v < best || (v == best && a < best_a)) {
          best = v;
          best_a = a;
        }
      }
      next[b] = best + unary[b];
      if (arg != nullptr) arg[b] = best_a;
    }
  };
  // Threads only where a step is large enough to pay for starting them.
  const size_t work = order.size() * cols;
  const int threads =
      work < (size_t{1} << 16) ? 1 : std::max(1, std::min(max_threads, static_cast<int>(cols)));
  std::vector<PrunedStats> counts(threads);
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) {
    pool.emplace_back(targets, cols * i / threads, cols * (i + 1) / threads, std::ref(counts[i]));
  }
  targets(0, cols / threads, counts[0]);
  for (std::thread& t : pool) t.join();
  if (stats) {
    for (const PrunedStats& c : counts) {
      stats->scanned += c.scanned;
      stats->exact += c.exact;
    }
  }
  if (stats) stats->pairs += static_cast<int64_t>(rows * cols);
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
      const Rows x = SourceRows(lib, plan.set(t - 1).slots, options);
      const Rows y = TargetRows(lib, plan.set(t).slots, options);
      PrunedStep(x, y, phi, unary, no_predecessor, next, arg[t].data(), threads, stats);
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
