#pragma once

// The search's forward and backward passes over one plan's candidates, kept between searches so
// that synthesizing again recomputes only what the changed costs reach.
//
// For step t of a segment, g_t(j) is the best cost of a path from the segment's start to
// candidate j, without j's own cost; β_t(j) the best cost of the rest of the segment after j.
// g_t depends only on the costs of the steps before t, β_t only on those after it, so where
// both are known at a step c the optimum is min_j g_c(j) + u_c(j) + β_c(j) with any costs u_c
// at c — a new constraint or emotion there costs no search — and the min-marginals of c
// (section 6.1) are that sum per candidate. Every g_t and β_t computed is kept, keyed by a
// digest of the costs it depends on, so a search takes g from the segment's start as far as its
// costs have been seen before and β from the end likewise, and computes only the steps between
// (towards the first step changed since the last search, so that changing it again, the next
// constraint tried there, costs no search). Another emotion and back again, or a constraint
// tried and taken off, costs nothing; an emotion given to part of the phrase meets the passes
// of the emotions on either side. The kept passes have a byte budget; the least recently used
// go first.
//
// The steps run over the dense transition matrices of a TransitionCache or without them (the
// pruned search of synth/pruned_search.cc): the same optimum either way, to float rounding.

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "base/digest.h"
#include "synth/costs.h"
#include "synth/search.h"

namespace efase::synth {

class SearchPasses {
 public:
  // `dense`: the cache holding `plan`'s matrices (Prepared; it must outlive the passes and keep
  // them), or null for the pruned search on `threads` threads (0: the machine's cores).
  SearchPasses(const Plan& plan,
               const CostOptions& options,
               const TransitionCache* dense,
               int threads = 0,
               size_t budget_bytes = size_t{256} << 20);

  // Whether `plan` has this one's candidates step for step (its costs and constraints may
  // differ): then Best and MinMarginals take it.
  bool SameCandidates(const Plan& plan) const;

  // The optimum of `plan` (eq. 2–10), as SearchBest finds it.
  Path Best(const Plan& plan);
  // For every candidate of `step`: the cost of the best complete path through it, the step's
  // own constraint ignored (as MinMarginals in search.h).
  std::vector<double> MinMarginals(const Plan& plan, int step);

  bool dense() const { return dense_ != nullptr; }
  // Steps of either pass computed by the last call (0: it only read kept ones).
  int steps_computed() const { return computed_; }
  size_t bytes() const { return bytes_; }

  using Key = Digest128;

 private:
  struct KeyHash {
    size_t operator()(const Key& k) const { return static_cast<size_t>(k.a); }
  };
  struct Entry {
    std::vector<float> values;  // g_t or β_t per candidate
    std::vector<int32_t> arg;   // g_t only: the candidate before of each minimum
    uint64_t used = 0;
  };
  using Table = std::unordered_map<Key, Entry, KeyHash>;
  struct Segment {
    int first = 0, end = 0;  // steps [first, end)
  };

  // Takes `plan`'s costs: the digests of the passes they need, and the first step changed.
  void Update(const Plan& plan);
  // The kept g_t (forward) or β_t (backward) for the current costs, or null.
  const Entry* Find(bool forward, int t);
  // How far the kept passes reach in `seg`: g known for t ≤ forward, β for t ≥ backward.
  std::pair<int, int> Reach(const Segment& seg);
  // Computes g from step `from` + 1 to `to` and β from `from_back` − 1 down to `to_back`.
  void Forward(int from, int to);
  void Backward(int from, int to);
  // Makes both passes known at some step of `seg` and returns it.
  int Meet(const Segment& seg);
  // The best candidate of `seg` at a step where both passes are known, and its total.
  std::pair<int, double> BestAt(int step);
  void Unary(int step, bool free, std::vector<float>& out) const;
  void Evict();

  Plan plan_;
  CostOptions options_;
  const TransitionCache* dense_;
  int threads_;
  size_t budget_;
  std::vector<Segment> segments_;
  std::vector<Key> digest_;                // per step: its costs
  std::vector<Key> prefix_, suffix_;       // per step: what g_t and β_t depend on
  std::vector<int> changed_;               // per segment: the first step changed, or −1
  std::vector<std::vector<float>> zeros_;  // g at a segment's first step, β at its last
  Table forward_, backward_;
  size_t bytes_ = 0;
  uint64_t clock_ = 0;
  int computed_ = 0;
};

}  // namespace efase::synth
