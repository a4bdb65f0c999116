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
#include <atomic>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <thread>
#include <vector>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "synth/search.h"
#include "synth/search_steps.h"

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

constexpr int kBlock = 8;  // rows bounded at a time (one vector of floats)

std::atomic<bool> generic_kernels{false};

// The candidates of one side of a step in increasing cost (the sources of a forward step, or
// the targets of a backward one): their costs, rows and distances to the pivots over the
// floats [begin, width) laid out in that order (padded to whole blocks), so that a query's
// scan reads them in sequence and bounds a block of them at once. Candidates of infinite cost
// are left out.
struct Sources {
  int width = 0, signature = 0, begin = 0;
  std::vector<int> order;           // k-th cheapest → candidate index
  std::vector<float> phi;           // by k; +inf in the padding
  Rows rows;                        // by k
  std::vector<const float*> pivot;  // rows of the pivots
  std::vector<float> dx;            // pivot q's distances at [q · padded + k]
  size_t padded = 0;

  // `target`: the rows are targets' (Y), else sources' (X); `from_float`: the first float the
  // pivot distances are measured from.
  Sources(const NodeLibrary& lib,
          const std::vector<int>& slots,
          const std::vector<float>& costs,
          const CostOptions& o,
          bool target,
          int from_float) {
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
    rows = FeatureRows(lib, sorted, o, target);
    width = rows.width;
    signature = rows.signature;
    begin = from_float;
    // Pivots spread over the order, the cheapest first.
    const int pivots = std::min<int>(kPivots, static_cast<int>(n));
    for (int q = 0; q < pivots; ++q) pivot.push_back(row(q * n / pivots));
    dx.assign(pivots * padded, 0.0f);
    for (int q = 0; q < pivots; ++q) {
      for (size_t k = 0; k < n; ++k) {
        dx[q * padded + k] = std::sqrt(SquaredDistance(row(k), pivot[q], begin, width));
      }
    }
  }
  const float* row(size_t k) const { return rows.row(k); }
  int pivots() const { return static_cast<int>(pivot.size()); }
};

// The best of `s` for the query row `yb`: min over k of φ(k) + constant + |row(k) − yb|² over
// the floats [begin, width), lowering `best` and `best_a` (a candidate index; ties go to the
// lower index). The pivots bound the distance only where they were measured over the same floats.
void BestOfGeneric(const Sources& s,
                   const float* yb,
                   int begin,
                   float constant,
                   std::vector<float>& dy,
                   PrunedStats& counts,
                   float& best,
                   int& best_a) {
  const int width = s.width;
  const int pivots = begin == s.begin ? s.pivots() : 0;
  for (int q = 0; q < pivots; ++q) {
    dy[q] = std::sqrt(SquaredDistance(yb, s.pivot[q], begin, width));
  }
  float bound[kBlock];
  for (size_t k0 = 0; k0 < s.order.size(); k0 += kBlock) {
    if (s.phi[k0] + constant > best) break;
    // The triangle bound of the whole block, pivot by pivot.
    std::fill(bound, bound + kBlock, 0.0f);
    for (int q = 0; q < pivots; ++q) {
      const float* d = &s.dx[q * s.padded + k0];
      for (int j = 0; j < kBlock; ++j) bound[j] = std::max(bound[j], std::abs(d[j] - dy[q]));
    }
    // Which of the block need computing, against the best so far (a later, lower best only
    // makes a computed pair unnecessary, never a skipped one necessary): a mask, so that the
    // decision costs no branch per candidate.
    const size_t k1 = std::min(k0 + kBlock, s.order.size());
    unsigned need = 0;
    for (int j = 0; j < kBlock; ++j) {
      const float phi = s.phi[k0 + j];
      // A margin for the rounding of the distances: a pair within it is computed.
      const bool alive = (phi + constant <= best) & (k0 + j < k1);
      const float lower = phi + constant + bound[j] * bound[j] * 0.9999f;
      need |= static_cast<unsigned>(alive & (lower <= best)) << j;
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
}

#if defined(__x86_64__)
// Σ (x − y)² over [from, to) with the lanes of SquaredDistance in one AVX register: the same
// sums in the same order, so the same result.
__attribute__((target("avx2"))) inline float SquaredDistanceAvx2(const float* x,
                                                                 const float* y,
                                                                 int from,
                                                                 int to) {
  __m256 acc = _mm256_setzero_ps();
  int d = from;
  for (; d + 8 <= to; d += 8) {
    const __m256 e = _mm256_sub_ps(_mm256_loadu_ps(x + d), _mm256_loadu_ps(y + d));
    acc = _mm256_add_ps(acc, _mm256_mul_ps(e, e));
  }
  // (l0 + l4, l1 + l5, l2 + l6, l3 + l7), then ((·0 + ·1) + (·2 + ·3)).
  const __m128 half = _mm_add_ps(_mm256_castps256_ps128(acc), _mm256_extractf128_ps(acc, 1));
  alignas(16) float h[4];
  _mm_store_ps(h, half);
  float sum = (h[0] + h[1]) + (h[2] + h[3]);
  for (; d < to; ++d) {
    const float e = x[d] - y[d];
    sum += e * e;
  }
  return sum;
}

// BestOfGeneric with a block's bounds and decisions in AVX registers.
__attribute__((target("avx2"))) void BestOfAvx2(const Sources& s,
                                                const float* yb,
                                                int begin,
                                                float constant,
                                                std::vector<float>& dy,
                                                PrunedStats& counts,
                                                float& best,
                                                int& best_a) {
  const int width = s.width;
  const int pivots = begin == s.begin ? s.pivots() : 0;
  for (int q = 0; q < pivots; ++q) {
    dy[q] = std::sqrt(SquaredDistanceAvx2(yb, s.pivot[q], begin, width));
  }
  const __m256 sign = _mm256_set1_ps(-0.0f);
  const __m256 lane = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256 margin = _mm256_set1_ps(0.9999f);
  const __m256 add = _mm256_set1_ps(constant);
  const size_t n = s.order.size();
  for (size_t k0 = 0; k0 < n; k0 += kBlock) {
    if (s.phi[k0] + constant > best) break;
    __m256 bound = _mm256_setzero_ps();
    for (int q = 0; q < pivots; ++q) {
      const __m256 d =
          _mm256_sub_ps(_mm256_loadu_ps(&s.dx[q * s.padded + k0]), _mm256_set1_ps(dy[q]));
      bound = _mm256_max_ps(bound, _mm256_andnot_ps(sign, d));
    }
    const __m256 limit = _mm256_set1_ps(best);
    const __m256 phi = _mm256_add_ps(_mm256_loadu_ps(&s.phi[k0]), add);
    const __m256 inside = _mm256_cmp_ps(lane, _mm256_set1_ps(float(n - k0)), _CMP_LT_OQ);
    const __m256 alive = _mm256_and_ps(_mm256_cmp_ps(phi, limit, _CMP_LE_OQ), inside);
    const __m256 lower = _mm256_add_ps(phi, _mm256_mul_ps(_mm256_mul_ps(bound, bound), margin));
    unsigned need = static_cast<unsigned>(
        _mm256_movemask_ps(_mm256_and_ps(alive, _mm256_cmp_ps(lower, limit, _CMP_LE_OQ))));
    counts.scanned += __builtin_popcount(static_cast<unsigned>(_mm256_movemask_ps(alive)));
    for (; need != 0; need &= need - 1) {
      const size_t k = k0 + static_cast<size_t>(__builtin_ctz(need));
      ++counts.exact;
      const float v = s.phi[k] + constant + SquaredDistanceAvx2(s.row(k), yb, begin, width);
      const int a = s.order[k];
      if (v < best || (v == best && a < best_a)) {
        best = v;
        best_a = a;
      }
    }
  }
}
#endif

// The best of `s` for the query row `yb` (BestOfGeneric), with the machine's widest vectors.
void BestOf(const Sources& s,
            const float* yb,
            int begin,
            float constant,
            std::vector<float>& dy,
            PrunedStats& counts,
            float& best,
            int& best_a) {
#if defined(__x86_64__)
  static const bool avx2 = __builtin_cpu_supports("avx2");
  if (avx2 && !generic_kernels.load(std::memory_order_relaxed)) {
    return BestOfAvx2(s, yb, begin, constant, dy, counts, best, best_a);
  }
#endif
  BestOfGeneric(s, yb, begin, constant, dy, counts, best, best_a);
}

// Runs `one(query, counts)` for every query in [0, queries), shared among up to `max_threads`
// threads where the step (`work` pairs) is large enough to pay for starting them; thread i
// takes every threads-th query from i (their costs vary along a set), each with its own counts.
template <typename One>
void ForEachQuery(size_t queries, size_t work, int max_threads, PrunedStats* stats, One one) {
  const int threads =
      work < (size_t{1} << 16) ? 1 : std::max(1, std::min(max_threads, static_cast<int>(queries)));
  std::vector<PrunedStats> counts(threads);
  const auto run = [&](size_t first, PrunedStats& c) {
    for (size_t q = first; q < queries; q += static_cast<size_t>(threads)) one(q, c);
  };
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i)
    pool.emplace_back(run, static_cast<size_t>(i), std::ref(counts[i]));
  run(0, counts[0]);
  for (std::thread& t : pool) t.join();
  if (stats == nullptr) return;
  for (const PrunedStats& c : counts) {
    stats->scanned += c.scanned;
    stats->exact += c.exact;
  }
}

}  // namespace

void steps::UseGenericKernels(bool generic) { generic_kernels = generic; }

void steps::PrunedIncoming(const NodeLibrary& lib,
                           const std::vector<int>& from,
                           const std::vector<float>& prev,
                           const std::vector<int>& to,
                           const CostOptions& options,
                           std::vector<float>& in,
                           int32_t* arg,
                           int threads,
                           PrunedStats* stats) {
  const Sources sources(lib, from, prev, options, false, 0);
  const Rows y = FeatureRows(lib, to, options, true);
  const float no_predecessor = static_cast<float>(options.smoothing * options.no_predecessor_cost);
  in.assign(to.size(), kInf);
  ForEachQuery(to.size(),
               sources.order.size() * to.size(),
               threads,
               stats,
               [&](size_t b, PrunedStats& counts) {
                 thread_local std::vector<float> dy;
                 dy.resize(kPivots);
                 const bool pre = y.has_pre[b] != 0;
                 float best = kInf;
                 int best_a = -1;
                 BestOf(sources,
                        y.row(b),
                        pre ? 0 : y.signature,
                        pre ? 0.0f : no_predecessor,
                        dy,
                        counts,
                        best,
                        best_a);
                 in[b] = best;
                 if (arg != nullptr) arg[b] = best_a;
               });
  if (stats != nullptr) stats->pairs += static_cast<int64_t>(prev.size() * to.size());
}

void steps::PrunedOutgoing(const NodeLibrary& lib,
                           const std::vector<int>& from,
                           const std::vector<int>& to,
                           const std::vector<float>& w,
                           const CostOptions& options,
                           std::vector<float>& out,
                           int threads,
                           PrunedStats* stats) {
  // The targets in two groups: with a captured predecessor (every float counts) and without
  // (the signature part left out, a constant added instead).
  std::vector<float> with(w), without(w);
  for (size_t b = 0; b < to.size(); ++b) {
    (lib.node(to[b]).predecessor >= 0 ? without : with)[b] = kInf;
  }
  const Sources pre(lib, to, with, options, true, 0);
  const Sources none(lib, to, without, options, true, lib.signature_size());
  const Rows x = FeatureRows(lib, from, options, false);
  const float no_predecessor = static_cast<float>(options.smoothing * options.no_predecessor_cost);
  out.assign(from.size(), kInf);
  ForEachQuery(from.size(),
               (pre.order.size() + none.order.size()) * from.size(),
               threads,
               stats,
               [&](size_t a, PrunedStats& counts) {
                 thread_local std::vector<float> dy;
                 dy.resize(kPivots);
                 float best = kInf;
                 int best_b = -1;
                 BestOf(pre, x.row(a), 0, 0.0f, dy, counts, best, best_b);
                 BestOf(none, x.row(a), none.begin, no_predecessor, dy, counts, best, best_b);
                 out[a] = best;
               });
  if (stats != nullptr) stats->pairs += static_cast<int64_t>(from.size() * to.size());
}

int steps::BestNext(const NodeLibrary& lib,
                    int a,
                    const std::vector<int>& to,
                    const std::vector<float>& w,
                    const CostOptions& options) {
  // Every transition cost is ≥ 0: only a target whose w is below the best so far can win.
  int best_b = -1;
  double best = std::numeric_limits<double>::infinity();
  const auto consider = [&](size_t b) {
    const double v = double(w[b]) + TransitionCost(lib, a, to[b], options);
    if (v < best) {
      best = v;
      best_b = static_cast<int>(b);
    }
  };
  const size_t first = std::min_element(w.begin(), w.end()) - w.begin();
  if (first == w.size() || w[first] == kInf) return -1;
  consider(first);
  for (size_t b = 0; b < w.size(); ++b) {
    if (b != first && w[b] < best) consider(b);
  }
  return best_b;
}

Path SearchBestPruned(const Plan& plan,
                      const CostOptions& options,
                      PrunedStats* stats,
                      int threads) {
  const NodeLibrary& lib = *plan.library;
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  Path path;
  path.choice.assign(plan.steps.size(), 0);
  std::vector<float> phi, in;
  std::vector<std::vector<int32_t>> arg(plan.steps.size());
  const auto add = [](const PlanStep& s, std::vector<float>& out) {
    out.resize(s.observation.size(), 0.0f);
    for (size_t j = 0; j < out.size(); ++j) {
      const bool away = s.constrained >= 0 && static_cast<int>(j) != s.constrained;
      out[j] = away ? kInf : out[j] + s.observation[j] + s.emotion[j];
    }
  };
  const int steps = static_cast<int>(plan.steps.size());
  int first = 0;
  while (first < steps) {
    int end = first + 1;
    while (end < steps && !plan.steps[end].starts_segment) ++end;
    phi.clear();
    add(plan.steps[first], phi);
    for (int t = first + 1; t < end; ++t) {
      arg[t].assign(plan.set(t).slots.size(), 0);
      steps::PrunedIncoming(lib,
                            plan.set(t - 1).slots,
                            phi,
                            plan.set(t).slots,
                            options,
                            in,
                            arg[t].data(),
                            threads,
                            stats);
      add(plan.steps[t], in);
      phi.swap(in);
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
