#pragma once

// The simulated stage's actors: each has a face of its own shape (the default face's markers
// moved: wider or narrower, longer or shorter, a wider or narrower mouth), a speaking style
// (how far the jaw and lips move, how far one phone's shape spreads into its neighbours, how
// fast they speak) and a resting expression of their own, added to every emotion's.

#include <cstdint>
#include <string>
#include <vector>

#include "sim/face.h"

namespace efase::sim {

struct SimulatedActor {
  std::string name;
  FaceModel face;
  double amplitude = 1.0;   // multiplies the articulation's amplitude
  double decay_per_s = 28;  // ArticulationOptions.decay_per_s: lower spreads each phone further
  double tempo = 1.0;       // multiplies each take's duration stretch
  FaceControls rest;        // expression fields added at rest (smile, brow_lower, ...)
};

// `count` actors for a session seeded `seed`. The first is always the default face and style
// ("actor 1" or, alone, "simulated actor"), so a one-actor session is the stage's usual one; the
// others differ from it by a few to ten per cent in every respect.
std::vector<SimulatedActor> MakeActors(int count, uint64_t seed);

}  // namespace efase::sim
