#pragma once

// The synthesis cost (paper eq. 1): a path of motion nodes o_1 … o_T for the phone utterances
// P_1 … P_T with emotions E_1 … E_T costs
//
//   Σ_t TC(o_t, o_t+1) + Σ_t OC(P_t, o_t) + EMP(E_t, o_t)
//
// Every term is a small function below, its weights in CostOptions; distances are in the
// library's normalized units (synth/library.h: two unrelated frames are about 2 apart), so the
// weights compare terms of the same size.
//
// Transition cost TC(a, b) = smoothing · DSC(a, pre(b)) + PVC(a, b):
//   DSC, the direct smoothing cost: 0 when a is b's captured predecessor (they were recorded one
//        after the other); otherwise |sig(a) − sig(pre(b))|², how far a is from the node that
//        really preceded b, both time-normalized; `no_predecessor_cost` when b has none (it
//        followed a pause, or was drawn);
//   PVC, the position-velocity cost at the junction: position · |first(b) − predicted(a)|² +
//        velocity · |v_first(b) − v_last(a)|², where predicted(a) is where a's last velocity
//        carries its last frame one frame on.
// Observation cost OC(P, o) = substitute (when o is not of phone P but of its viseme class, for
//   a phone the database has no node of) + context · Σ over both sides (1 − similarity of the
//   utterance's neighbour and the node's, align/phone_features.h) + duration · ln(d_P / d_o)²
//   (+ pause_place for a pause node from another place in the sentence than the pause's, and
//   again for one more than twice or less than half the pause's length).
// Emotion mismatch penalty EMP(E, o) = 0 when o's emotion is E, `emotion` otherwise.

#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "synth/library.h"

namespace efase::synth {

struct CostOptions {
  // Transition cost.
  double smoothing = 1.0;            // weight of DSC
  double no_predecessor_cost = 1.0;  // DSC when the next node has no captured predecessor
  double position = 1.0;             // PVC: the jump in position at the junction
  double velocity = 0.1;             // PVC: the jump in velocity
  // Observation cost.
  double context = 1.0;     // per side, times (1 − phone similarity)
  double duration = 0.5;    // times ln(target / node duration)²
  double substitute = 2.0;  // a node of another phone of the same viseme class
  // A pause node from another place in its sentence than the pause it stands for (start, end,
  // between words; SynthesisOptions.pause_nodes), and again one stretched or squeezed past
  // twice or half its length.
  double pause_place = 4.0;
  // Emotion mismatch penalty.
  double emotion = 3.0;
  // Marker weights in the transition costs: how much each region's markers count in the
  // distances between frames (NodeLibrary::Weighted); markers of no region count 1. All 1: every
  // marker alike, as the paper. Regions by marker name: lips ULO*, ULI*, LLO*, LLI*, LC*; jaw
  // CHIN*, JAW*, ML*; cheeks CHK*, NL*; brows BR*.
  double lips = 1.0, jaw = 1.0, cheeks = 1.0, brows = 1.0;

  // Each weight is finite and ≥ 0.
  Status Check() const;
  // Whether two options give the same transition costs (so cached matrices stay valid).
  bool SameTransitions(const CostOptions& other) const;
  // Whether any region's marker weight is not 1.
  bool HasMarkerWeights() const;
  bool SameMarkerWeights(const CostOptions& other) const;
  // The weight of every marker of `layout`, by its region.
  std::vector<double> MarkerWeights(const devices::MarkerLayout& layout) const;
};

// Sets weights from "name=value,name=value" (names as the fields above: smoothing,
// no_predecessor_cost, position, velocity, context, duration, substitute, emotion, pause_place,
// lips, jaw, cheeks, brows). Errors: an
// unknown name, a value that is not a number, a weight that fails Check().
Status ParseCostWeights(std::string_view spec, CostOptions& options);

// One phone of the input: what the observation and emotion costs compare a node with.
struct Utterance {
  std::string phone;         // Festival phone, not "pau"
  std::string prev = "pau";  // its neighbours in the input ("pau" at a pause or an end)
  std::string next = "pau";
  double start_s = 0;
  double end_s = 0;
  std::string emotion = "neutral";
};

// Phones as indices into align::FestivalPhones() (−1 for an unknown phone), and their
// similarity (align::PhoneSimilarity) from a table, for costs over many nodes.
int PhoneIndex(std::string_view phone);
double PhoneSimilarity(int a, int b);

double DirectSmoothingCost(const NodeLibrary& library, int from, int to, const CostOptions& o);
double PositionVelocityCost(const NodeLibrary& library, int from, int to, const CostOptions& o);
// smoothing · DSC + PVC.
double TransitionCost(const NodeLibrary& library, int from, int to, const CostOptions& o);
// `substitute`: the node stands in for a phone the database lacks.
double ObservationCost(const Utterance& u,
                       const MotionNode& node,
                       bool substitute,
                       const CostOptions& o);
// The same with the utterance's and node's context phones as indices (PhoneIndex).
double ObservationCost(const Utterance& u,
                       int u_prev,
                       int u_next,
                       const MotionNode& node,
                       int node_prev,
                       int node_next,
                       bool substitute,
                       const CostOptions& o);
double EmotionPenalty(const Utterance& u, const MotionNode& node, const CostOptions& o);

// The transition costs from every slot of `from` (sorted) to every slot of `to` as one dense matrix
// (from.size() × to.size(), row-major, written to `out`), by the squared-distance expansion
// |x − y|² = |x|² + |y|² − 2 x·y, whose cross terms are one matrix product. Equal to
// TransitionCost within float rounding, and exactly PVC where `from` holds `to`'s predecessor.
void TransitionMatrix(const NodeLibrary& library,
                      const std::vector<int>& from,
                      const std::vector<int>& to,
                      const CostOptions& o,
                      float* out);

}  // namespace efase::synth
