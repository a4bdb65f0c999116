#pragma once

// Forced alignment of a phone sequence to a take's features: the phones' HMMs (triphones of
// align/acoustic_model.h, chosen by each phone's neighbours on the path taken) chained into one
// left-to-right network, some phones optional (pauses between words) and some with alternative
// model phones, and the most likely path through it (Viterbi) over the frames. Also the free
// phone loop (any base phone after any other) that a forced path's score is compared with.

#include <cstdint>
#include <string>
#include <vector>

#include "align/acoustic_model.h"
#include "align/acoustic_scores.h"
#include "base/status.h"

namespace efase::align {

// One position of the sequence to align.
struct PhoneSlot {
  std::vector<int> phones;  // the model phones it may be (the first is its context for others)
  bool optional = false;    // may be left out (a pause that the speaker may not have made)
  int word = -1;            // the word it belongs to (-1: none, e.g. a pause)
  WordPosition position = WordPosition::kInternal;
};

// Where one slot of the sequence went.
struct AlignedSlot {
  bool present = true;  // false: an optional slot left out (then no frames)
  int phone = -1;       // the model phone chosen among the slot's alternatives
  int first_frame = 0;  // its frames are [first_frame, end_frame)
  int end_frame = 0;
  float acoustic = 0;  // sum of its frames' senone log-likelihoods
};

struct ViterbiPath {
  std::vector<AlignedSlot> slots;  // one per PhoneSlot
  double score = 0;                // log-likelihood of the path, transitions included
};

struct ViterbiLimits {
  // The most frames × states the search may hold (one byte each for the way back).
  int64_t max_cells = 100'000'000;
};

// The network's senones: every senone any alternative of any slot may use in any context.
std::vector<int> NetworkSenones(const AcousticModel& model, const std::vector<PhoneSlot>& slots);

// The most likely path of `slots` through `scores`' frames (which must hold NetworkSenones).
// Errors: no slot; fewer frames than the sequence needs (each phone takes at least as many
// frames as its HMM's shortest path); the search larger than `limits` allow.
Result<ViterbiPath> ForcedAlign(const AcousticModel& model,
                                const std::vector<PhoneSlot>& slots,
                                const SenoneScores& scores,
                                const ViterbiLimits& limits = {});

// The base phones' senones (what PhoneLoop scores).
std::vector<int> BaseSenones(const AcousticModel& model);

// The free phone loop's best path: log-likelihood of its frames from 0 up to each frame,
// cumulative[t] for frames [0, t) (frames + 1 values; {0} without frames), senone scores only.
// `insertion_penalty` (natural log, ≤ 0) is paid for every phone entered.
std::vector<double> PhoneLoop(const AcousticModel& model,
                              const SenoneScores& scores,
                              double insertion_penalty);

}  // namespace efase::align
