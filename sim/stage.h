#pragma once

#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "base/frame_buffer.h"
#include "devices/head_pose.h"
#include "devices/take.h"
#include "sim/articulation.h"
#include "sim/face.h"

namespace efase::sim {

// Head pose of one frame: world_from_head, a unit quaternion and a translation (mm).
using devices::HeadPose;

// How an emotion looks at rest and how it moves the face while speaking.
struct EmotionStyle {
  FaceControls rest;       // expression fields only (smile, brow_lower, ...)
  double amplitude = 1.0;  // articulation scale
};
EmotionStyle StyleFor(devices::Emotion emotion);

// Adds the emotion's resting expression (varied a little per take) plus the actor's own
// (`actor_rest`'s expression fields) and blinks to `controls`.
void AddExpression(devices::Emotion emotion,
                   double rate_hz,
                   std::vector<FaceControls>& controls,
                   std::mt19937_64& rng,
                   const FaceControls& actor_rest = {});

// Smooth head motion: rotations within about ±15°, translations within about ±30 mm around a
// seated actor's head, with nods tied to the jaw (speech). One pose per frame.
std::vector<HeadPose> MakeHeadMotion(const std::vector<FaceControls>& controls,
                                     double rate_hz,
                                     std::mt19937_64& rng);

// A label swap the stage made: markers `a` and `b` exchanged on frames first..last.
struct Swap {
  std::string a, b;
  int64_t first = 0, last = 0;
};

struct StageFaults {
  double noise_mm = 0.15;              // sensor noise, standard deviation per coordinate
  double gaps_per_s_unreliable = 0.5;  // occlusions per second on an unreliable marker
  double gaps_per_s_other = 0.01;      // on the others
  int max_gap_frames = 100;
  double swaps_per_take = 0.8;  // mean number of label swaps
};

// The stage's view: clean head-frame markers (frames × markers × 3) moved by the head poses,
// with noise, occlusion gaps (NaN) and label swaps between neighbouring markers. The swaps
// made are appended to `swaps`.
FloatBuffer RecordStage(const FaceModel& face,
                        const FloatBuffer& clean,
                        const std::vector<HeadPose>& poses,
                        const StageFaults& faults,
                        std::mt19937_64& rng,
                        std::vector<Swap>& swaps);

// The "automatic" alignment a stage hands to linguists: boundaries moved by tens of ms, an
// occasional phone replaced by a look-alike.
std::vector<Segment> AutomaticAlignment(const std::vector<Segment>& truth, std::mt19937_64& rng);

}  // namespace efase::sim
