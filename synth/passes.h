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
#include <functional>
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

  // Computes and keeps the forward pass of `plan` (same candidates), then its backward pass
  // (when `backward`), step by step, asking `go_on` before each step and stopping when it says
  // no; the steps done stay kept. For a search the caller expects to be asked for next (the
  // phrase in another emotion); `go_on` may let other calls run meanwhile. The forward pass
  // alone answers the search; the backward one, recommendations and changes to part of the
  // phrase. Returns whether it finished.
  bool Prepare(const Plan& plan, const std::function<bool()>& go_on, bool backward = true);
  int steps_prepared() const { return prepared_; }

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

  // The costs a pass is computed for and the keys of its steps: the last search's, or those of
  // a plan being prepared.
  struct View {
    const std::vector<PlanStep>* steps;
    const std::vector<Key>* prefix;  // per step: what g_t depends on
    const std::vector<Key>* suffix;  // per step: what β_t depends on
  };
  View Current() const { return {&plan_.steps, &prefix_, &suffix_}; }
  // The keys of `steps`' passes.
  void KeysOf(const std::vector<PlanStep>& steps,
              std::vector<Key>& digest,
              std::vector<Key>& prefix,
              std::vector<Key>& suffix) const;
  // Takes `plan`'s costs: the digests of the passes they need, and the first step changed.
  void Update(const Plan& plan);
  // The kept g_t (forward) or β_t (backward) for the view's costs, or null.
  const Entry* Find(const View& v, bool forward, int t);
  // g_t and β_t, also at a segment's ends (zeros); they must be known.
  const std::vector<float>& G(const View& v, int t);
  const std::vector<float>& Beta(const View& v, int t);
  // How far the kept passes reach in `seg`: g known for t ≤ forward, β for t ≥ backward.
  std::pair<int, int> Reach(const View& v, const Segment& seg);
  // Computes g from step `from` + 1 to `to`, or β from `from` − 1 down to `to`.
  void Forward(const View& v, int from, int to);
  void Backward(const View& v, int from, int to);
  // Makes both passes known at some step of `seg` and returns it.
  int Meet(const Segment& seg);
  // The best candidate of `seg` at a step where both passes are known, and its total.
  std::pair<int, double> BestAt(int step);
  void Unary(const View& v, int step, bool free, std::vector<float>& out) const;
  bool First(int t) const { return t == 0 || plan_.steps[t].starts_segment; }
  bool Last(int t) const {
    return t + 1 == static_cast<int>(plan_.steps.size()) || plan_.steps[t + 1].starts_segment;
  }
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
  int prepared_ = 0;
};

}  // namespace efase::synth
