#pragma once

// The acoustic model's features of 16 kHz mono speech: 13 mel cepstra a frame from Sphinx's own
// front end (sphinxbase `fe`, with the settings of the model's feat.params), their mean removed
// over the whole utterance (feat.params' "-cmn batch"), and the model's "1s_c_d_dd" dynamic
// features: deltas c[t+2] − c[t−2] and double deltas (c[t+3] − c[t−1]) − (c[t+1] − c[t−3]), the
// edge frames repeated at both ends.

#include <cstdint>
#include <vector>

#include "align/acoustic_model.h"
#include "base/status.h"

namespace efase::align {

struct FeatureOptions {
  // The frame grid starts this far into the audio, seconds, in [0, 0.01]: the aligner decodes
  // on several shifted grids to place boundaries finer than the 10 ms frame.
  double offset_s = 0;
  // Seed of the front end's dither (one least significant bit of noise, which keeps digital
  // silence from giving minus infinity); the same seed gives the same features.
  uint32_t seed = 1;
};

struct Features {
  int frames = 0;
  std::vector<float> values;  // frames × 39, row-major: cepstra, deltas, double deltas
  // Frame t's window is centred at first_center_s + t · shift_s seconds of the audio.
  double first_center_s = 0;
  double shift_s = 0.01;
  // Frame t's log energy (the cepstrum's c0 before the mean was removed).
  std::vector<float> energy;
};

// `samples` (16 kHz mono, -1..1) as features. Errors: fewer samples than one frame needs,
// the front end refusing its settings.
Result<Features> ComputeFeatures(const AcousticModel& model,
                                 const std::vector<float>& samples,
                                 const FeatureOptions& options = {});

}  // namespace efase::align
