#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "base/status.h"
#include "sim/face.h"

namespace efase::sim {

// One phone of an utterance on the take's clock.
struct Segment {
  std::string phone;  // Festival's US English set
  double start_s = 0;
  double end_s = 0;
};

struct ArticulationOptions {
  double rate_hz = 120;         // frames per second
  double decay_per_s = 28;      // how fast a phone's dominance falls off outside its interval, 1/s
  double amplitude = 1.0;       // scales jaw, opening, rounding, spreading (emotion: sad < 1)
  double target_jitter = 0.06;  // relative spread of each phone's targets between repetitions
  // A person between words is not still: before speech resumes the lips part and the jaw
  // drops for a breath; after it stops the lips close and the jaw settles; and the face drifts
  // a little all the while. False: a pause only relaxes towards the rest pose.
  bool pause_motion = true;
  // The pause motion's own random numbers (breath depths, drift) come from this seed, not from
  // the take's generator, so that adding it changed nothing else a take draws.
  uint64_t pause_seed = 1;

  Status Check() const;
};

// Articulation over time: each phone's targets blended by its dominance (Cohen-Massaro: a
// phone holds its shape most inside its interval and its influence decays exponentially
// outside it, so every shape depends on the neighbours); in pauses, with pause_motion, the
// breath before speech, the lips closing after it and a slow drift, in proportion to the
// pause's share of the dominance. Returns `frames` controls, frame i at
// i / rate_hz seconds; expression fields are left at zero. `rng` draws the repetition's target
// variation. Errors: an unknown phone, invalid options.
Result<std::vector<FaceControls>> Articulate(const std::vector<Segment>& segments,
                                             int64_t frames,
                                             const ArticulationOptions& options,
                                             std::mt19937_64& rng);

}  // namespace efase::sim
