#pragma once

// Senone log-likelihoods of a take's features under the acoustic model (align/acoustic_model.h):
// for each stream, every density of the senone's codebook is a diagonal Gaussian; the senone's
// stream likelihood is its weighted sum, and the senone's score the sum of the streams' logs.

#include <vector>

#include "align/acoustic_model.h"
#include "align/features.h"

namespace efase::align {

// Scores of a chosen set of senones on every frame.
struct SenoneScores {
  std::vector<int> senones;  // the senones scored, in column order
  int frames = 0;
  std::vector<float> values;  // frames × senones.size(), row-major, natural log

  float at(int frame, int column) const {
    return values[static_cast<size_t>(frame) * senones.size() + column];
  }
};

// Scores `senones` (ids of `model`, each once) on every frame of `features`. Only the codebooks
// of those senones are evaluated. Thread-safe for a shared model.
SenoneScores ScoreSenones(const AcousticModel& model,
                          const Features& features,
                          const std::vector<int>& senones);

}  // namespace efase::align
