#pragma once

// Where speech starts and stops next to a pause, placed on the signal's loudness rather than on
// the acoustic model's frames. A frame-based aligner sees a 25.6 ms window every 10 ms: a window
// that covers a little speech and a lot of silence is already louder than any silence, so the
// frames' model takes speech to start about half a window early and to stop about half a window
// late (measured on five synthetic voices: the boundary before a pause 23–29 ms late, after one
// 6–21 ms early). The signal itself says better: in a short window (8 ms, every 1 ms) the
// loudness crosses from the pause's level to the phone's within a few milliseconds.
//
// For every boundary between a pause and a phone, the refinement finds the pause's level (the
// median of its windows away from the boundary) and the phone's (its loudest window), and moves
// the boundary to where the loudness first rises above (after a pause) or last falls below
// (before one) a level `rise` (after) or `fall` (before) of the way from the one to the other,
// searching within `reach` of the boundary found and keeping every interval at least
// `min_interval_s` long. A boundary whose two sides differ by less than `min_contrast_db` (a stop's
// closure after a pause, speech over noise) is left where it was.

#include <vector>

#include "align/alignment.h"

namespace efase::align {

struct SilenceEdgeOptions {
  double window_s = 0.008;  // loudness window
  double hop_s = 0.001;     // and step
  double reach_s = 0.04;    // how far a boundary may move
  // The threshold's place between the pause's level and the phone's, after a pause (speech
  // starts abruptly) and before one (it dies away).
  double rise = 0.3;
  double fall = 0.5;
  double min_contrast_db = 15;  // sides closer than this: the boundary stays
  double hold_s = 0.005;        // the loudness stays on its side of the threshold this long
  double min_interval_s = 0.01;
};

// Moves the boundaries between "pau" and other phones of `alignment` (contiguous, on the
// timeline of `mono`, a signal at `rate` Hz) as described above; words follow their first and
// last phones. Returns how many boundaries moved.
int RefineSilenceEdges(const std::vector<float>& mono,
                       int rate,
                       Alignment& alignment,
                       const SilenceEdgeOptions& options = {});

}  // namespace efase::align
