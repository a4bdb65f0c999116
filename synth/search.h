#pragma once

// The constrained search for the best path of motion nodes (paper section 6.2, eq. 2–10).
//
// A plan holds, for every phone utterance of the input but pauses, its candidate nodes (the
// nodes of its phone; for a phone the database lacks, those of its viseme class) with their
// observation and emotion costs. Only a phone's own nodes can express it, so restricting each
// step to them gives the same optimum as the paper's recursion over all N nodes with an
// infinite observation cost elsewhere, in Σ N_t−1 · N_t instead of N² · T. A motion-node
// constraint (eq. 8–10) gives every other candidate of its step an infinite cost. A pause
// splits the input into segments as it splits captured sentences: nodes are linked only within
// a segment, so each segment is searched on its own.
//
// The transition costs between two consecutive steps are one dense matrix (synth/costs.h),
// computed once per pair of candidate sets and kept in a TransitionCache, so that another
// search with other emotions or constraints computes no transition cost again.

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "base/status.h"
#include "synth/costs.h"
#include "synth/library.h"

namespace efase::synth {

// The nodes one utterance may take: a phone's own, or its viseme class's for a phone the
// database lacks (`substitute`).
struct CandidateSet {
  std::string key;         // the phone, or "~" + the phone for its substitutes
  std::vector<int> slots;  // library slots, sorted
  bool substitute = false;
};

struct PlanStep {
  int index = 0;  // the utterance's index in the input's phone list (pauses counted)
  Utterance utterance;
  int set = 0;                     // into Plan::sets
  std::vector<float> observation;  // per candidate: OC
  std::vector<float> emotion;      // per candidate: EMP
  int constrained = -1;            // the constrained candidate's position in its set, or −1
  bool starts_segment = false;     // first step after a pause (or of the input)
};

struct Plan {
  std::shared_ptr<const NodeLibrary> library;
  std::vector<CandidateSet> sets;
  std::vector<PlanStep> steps;
  std::vector<std::string> warnings;  // substitutions
  const CandidateSet& set(int step) const { return sets[steps[step].set]; }
  int64_t candidates() const;  // Σ over steps of their candidate count
};

// The plan of `utterances` (index: each one's position in the input phone list; `segment`: it
// follows a pause) with `constraints` (input phone index → node id). Errors: an empty library,
// a phone with no node and no substitute, a constraint on an index that is not an utterance, a
// node that is not in the library, deleted, left out, or of another phone.
struct PlanInput {
  std::vector<Utterance> utterances;
  std::vector<int> indices;       // per utterance: its input phone index
  std::vector<bool> after_pause;  // per utterance: a pause (or the start) precedes it
  std::map<int, int64_t> constraints;
  int input_phones = 0;  // the input's phone count, pauses included
};
Result<Plan> MakePlan(std::shared_ptr<const NodeLibrary> library,
                      const PlanInput& input,
                      const CostOptions& options);

// (Re)computes the observation and emotion costs of every step from its utterance (after its
// emotion changed, say), keeping the candidates.
void ComputeStepCosts(Plan& plan, const CostOptions& options);

class TransitionCache {
 public:
  // `budget_bytes`: when the matrices a plan needs would pass it, the cache is emptied first.
  TransitionCache(std::shared_ptr<const NodeLibrary> library,
                  const CostOptions& options,
                  size_t budget_bytes = size_t{2} << 30);
  ~TransitionCache();
  TransitionCache(const TransitionCache&) = delete;
  TransitionCache& operator=(const TransitionCache&) = delete;

  // New transition weights: the matrices are dropped when they change the transition costs.
  void SetOptions(const CostOptions& options);
  // Another library (the same nodes measured otherwise): every matrix is dropped.
  void SetLibrary(std::shared_ptr<const NodeLibrary> library);
  // Computes the matrices between consecutive steps of `plan` that are not there yet, on
  // `threads` threads (0: the machine's cores). Returns how many it computed.
  int Prepare(const Plan& plan, int threads = 0);
  // The matrix from one set to the next (rows: `from`'s slots), after Prepare.
  const float* Get(const CandidateSet& from, const CandidateSet& to) const;

  int matrices() const { return static_cast<int>(index_.size()); }
  size_t bytes() const { return used_; }

 private:
  struct Slab;
  float* Allocate(size_t floats);
  void Clear();

  std::shared_ptr<const NodeLibrary> library_;
  CostOptions options_;
  size_t budget_;
  size_t used_ = 0;
  std::vector<std::unique_ptr<Slab>> slabs_;
  size_t slab_in_use_ = 0;
  std::unordered_map<std::string, const float*> index_;
};

// The costs of a path by term.
struct PathCost {
  double total = 0;
  double transition = 0;
  double smoothing = 0;          // the DSC part of `transition`, weighted
  double position_velocity = 0;  // the PVC part
  double observation = 0;
  double emotion = 0;
};

// One candidate position per step.
struct Path {
  std::vector<int> choice;
  PathCost cost;
};

// The cost of a path by term, from the plan's costs and the scalar transition cost.
PathCost CostOf(const Plan& plan, const std::vector<int>& choice, const CostOptions& options);

// The optimum (eq. 2–10). Ties go to the candidate first in its set.
Path SearchBest(const Plan& plan, const TransitionCache& cache, const CostOptions& options);
// Baselines: at every step the best next node given the one chosen before (greedy), or a
// uniformly random candidate (constraints are kept by both).
Path SearchGreedy(const Plan& plan, const TransitionCache& cache, const CostOptions& options);
Path ChooseRandom(const Plan& plan, uint64_t seed, const CostOptions& options);

// What SearchBestPruned touched: of the dense pairs Σ N_t−1 · N_t, the ones it scanned (took in
// order of their source's cost) and the ones it computed exactly (no bound ruled them out).
struct PrunedStats {
  int64_t pairs = 0, scanned = 0, exact = 0;
};

// The optimum of SearchBest (the same path and cost, to float rounding) without the dense
// transition matrices: per step, the sources are taken in increasing cost and each pair is
// ruled out by bounds (every transition cost is ≥ 0; it is a squared distance, so the triangle
// inequality against a few pivot nodes bounds it) before it is computed (synth/pruned_search.cc);
// a step's targets are shared among `threads` threads (0: the machine's cores).
Path SearchBestPruned(const Plan& plan,
                      const CostOptions& options,
                      PrunedStats* stats = nullptr,
                      int threads = 0);

// For every candidate of `step`: the cost of the best complete path through it (a
// min-marginal, by a forward and a backward pass), keeping the other steps' constraints and
// ignoring the step's own, so a constraint's effect shows before it is set.
std::vector<double> MinMarginals(const Plan& plan, const TransitionCache& cache, int step);

}  // namespace efase::synth
