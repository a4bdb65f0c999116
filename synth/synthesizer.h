#pragma once

// The animator's engine: input → plan → search → concatenation → markers, with the transition
// matrices kept between calls so that synthesizing again with other emotions or constraints
// only searches again; and the recommendations of paper section 6.1 for a phone utterance.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/take.h"
#include "synth/concatenate.h"
#include "synth/costs.h"
#include "synth/input.h"
#include "synth/library.h"
#include "synth/passes.h"
#include "synth/search.h"

namespace efase::synth {

enum class SearchMethod {
  kBest,    // the constrained dynamic programming (eq. 2–10)
  kGreedy,  // the best next node only (a baseline)
  kRandom,  // any node of the phone (a baseline)
};

struct SynthesisOptions {
  CostOptions costs;
  ConcatOptions concat;
  SearchMethod method = SearchMethod::kBest;
  uint64_t seed = 1;  // kRandom
  int threads = 0;    // for the transition costs; 0: the machine's cores
  // A plan with at most this many transitions (Σ N_t−1 · N_t) is searched over dense transition
  // matrices, kept in a cache; a bigger one with the pruned search, which computes a few
  // percent of them (synth/passes.h). Both find the same path.
  int64_t dense_pairs = int64_t{64} << 20;
  // Pauses searched like phones, among the library's pause nodes (synth/library.h), instead of
  // relaxing towards the rest pose; a library without pause nodes relaxes as before.
  bool pause_nodes = false;
};

// One phone of the result.
struct ChosenNode {
  int index = 0;  // input phone index (pauses counted)
  std::string phone;
  double start_s = 0, end_s = 0;
  std::string target_emotion;
  int64_t node = 0;        // the node chosen (0 for a pause, < 0 a pause node)
  std::string node_phone;  // its phone (another one for a substitute)
  std::string emotion;     // its emotion
  std::string take;        // where it was captured ("" for drawn)
  int64_t first_frame = 0;
  int64_t frames = 0;
  bool constrained = false;
  double observation = 0, emotion_cost = 0, transition = 0;  // transition: into this node
};

struct SynthesisTimings {
  double load_ms = 0;  // reading the database (set by whoever loaded it; 0 when it was loaded)
  double plan_ms = 0;
  double matrices_ms = 0;  // transition matrices computed (0 when all were cached)
  double search_ms = 0;    // matrices + dynamic programming
  double concat_ms = 0;    // concatenation and markers
  double total_ms = 0;
  int matrices_computed = 0;
  std::string search;      // "dense" or "pruned" (kBest), "" for a baseline
  int steps_computed = 0;  // steps of the passes computed (0: the passes kept answered)
  double peak_rss_mb = 0;  // the process's peak resident memory when the synthesis ended
};

struct Synthesis {
  std::vector<ChosenNode> path;  // every input phone, pauses included
  PathCost cost;
  int64_t candidates = 0;
  std::vector<std::string> warnings;
  SynthesisTimings timings;
  double rate_hz = 0;
  std::vector<float> coefficients;  // frames × dims
  devices::Take take;               // the markers (database layout, mm, head frame)
};

// A candidate node of one utterance as the preview shows it (section 6.1).
struct Recommendation {
  int64_t node = 0;
  double cost = 0;               // the best complete path through it
  bool context_correct = false;  // same triphone context as the utterance
  int time_correct_frame = 0;    // its frame nearest the relative time (0-based in the node)
  std::string emotion;
  bool chosen = false;  // on the current best path
};

struct Recommendations {
  int index = 0;
  std::string phone;
  double relative_time = 0;
  std::vector<Recommendation> nodes;  // every candidate, cheapest first
  double best_cost = 0;
};

class Synthesizer {
 public:
  explicit Synthesizer(std::shared_ptr<const NodeLibrary> library,
                       const SynthesisOptions& options = {});

  void SetOptions(const SynthesisOptions& options);
  const SynthesisOptions& options() const { return options_; }
  // The library searched: the one given, measured with the costs' marker weights when they
  // have any (NodeLibrary::Weighted; a library whose markers cannot be weighted is searched
  // unweighted, and every result says so in its warnings).
  const NodeLibrary& library() const { return *library_; }

  // Errors: bad input (input.h, search.h), with a message that names it.
  Result<Synthesis> Synthesize(const SynthesisInput& input);
  // The path only (no concatenation): for baselines and tests.
  Result<std::pair<Plan, Path>> Search(const SynthesisInput& input, SynthesisTimings* timings);
  // The recommendations for input phone `index` at relative time `relative_time` ∈ [0, 1].
  // Errors: the input's, an index that is not an utterance.
  Result<Recommendations> Recommend(const SynthesisInput& input, int index, double relative_time);

  // After a search with the pruned search (synth/passes.h): computes the passes of the same
  // phrase with the same constraints in each emotion over the whole of it, so that a change to
  // any of them is read off the kept passes instead of searched. Asks `go_on` before every step
  // (which may let other calls of this synthesizer run meanwhile) and stops when it says no, or
  // when the synthesizer has dropped those passes meanwhile. Does nothing for a phrase searched
  // over dense matrices (its search in another emotion takes milliseconds) or not the last one
  // searched. Returns the steps computed.
  int PrepareEmotions(const SynthesisInput& input, const std::function<bool()>& go_on);

  const TransitionCache& cache() const { return cache_; }

 private:
  // The passes of `plan`'s candidates, kept from the last search when it had the same ones;
  // `matrices` counts the dense matrices computed for them.
  SearchPasses& PassesFor(const Plan& plan, int* matrices);
  // Whether pauses are searched: asked for, and the library has pause nodes.
  bool SearchesPauses() const;

  std::shared_ptr<const NodeLibrary> given_;    // the library as it was given
  std::shared_ptr<const NodeLibrary> library_;  // given_, or given_ with marker weights
  SynthesisOptions options_;
  TransitionCache cache_;
  std::string weights_warning_;  // why the marker weights do not apply, when they do not
  std::shared_ptr<SearchPasses> passes_;
  double matrices_ms_ = 0;  // the last Prepare's time
};

}  // namespace efase::synth
