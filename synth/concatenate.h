#pragma once

// Concatenation (the end of paper section 6.2): the chosen nodes, each time-warped onto its
// phone's interval, one after the other on the input's clock, their junctions blended, the PCA
// coefficients projected back to the database's markers.
//
// Output frame k is the instant k / rate from the phrase's start (the audio's clock), for every
// instant before the last phone's end; a phone owns the frames whose instants fall in its
// interval (database/motion_nodes.h's rule). Within a phone at relative time r ∈ [0, 1) the node
// is sampled where its own frames' relative times put r (linear between frames, held at the
// ends), so a node is stretched or squeezed evenly to the target duration.
//
// A pause rests: from the value the phrase had when the pause began it relaxes towards the rest
// pose of its emotion (the average pause frame of the database), and it moves towards the next
// phone's first value as the pause ends, both with time constant `rest_time_constant_s`.
//
// At every junction the two sides' values at the boundary differ by d; the frames before it get
// + d/2 and the frames after − d/2 at the boundary, fading smoothly (smoothstep) to nothing
// `blend_s` away on either side, so the curve is continuous and each node keeps its own shape
// away from its ends. One junction's correction is continuous everywhere but at its own
// boundary, so the corrections of close junctions (around a phone shorter than the window) add
// up without making a jump of their own.

#include <cstdint>
#include <string>
#include <vector>

#include "devices/take.h"
#include "synth/library.h"

namespace efase::synth {

struct ConcatOptions {
  double rate_hz = 0;                  // the output's frame rate; 0: the database's
  double blend_s = 0.04;               // how far a junction's blend reaches on either side
  double rest_time_constant_s = 0.08;  // how fast a pause relaxes and the next phone arrives
};

// One input phone: a node (library slot) or a pause (slot −1), on the output clock.
struct Piece {
  double start_s = 0;
  double end_s = 0;
  int slot = -1;
  std::string emotion = "neutral";  // a pause's rest pose
};

// The coefficients (frames × dims) of the pieces' motion. Pieces must be in time order and not
// overlap; time before the first and between pieces is a pause.
std::vector<float> Concatenate(const NodeLibrary& library,
                               const std::vector<Piece>& pieces,
                               const ConcatOptions& options);

// The frames' markers (database layout, mm, head frame) as a take at `rate_hz`.
devices::Take ToTake(const NodeLibrary& library,
                     const std::vector<float>& coefficients,
                     double rate_hz);

}  // namespace efase::synth
