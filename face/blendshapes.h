#pragma once

// ARKit-style blendshape curves from a deformed face: the 52 ARKit shape names, weights fitted
// per frame by non-negative least squares against a model's blendshape set (each shape a
// displacement of every vertex from the neutral mesh), and the curves written the way Epic's
// Live Link Face app exports a take (CSV: Timecode, BlendShapeCount, the 52 curves in the
// app's order, then head and eye rotations), which Unreal, Maya and Blender importers read.

#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace efase::face {

// The 52 names in Live Link Face's column order ("EyeBlinkLeft", ..., "TongueOut").
const std::vector<std::string>& ArkitShapeNames();
// -1 when `name` is not one (case-insensitive: "jawOpen" and "JawOpen" are the same).
int ArkitShapeIndex(std::string_view name);

struct BlendshapeSet {
  std::vector<std::string> names;  // ARKit names (others are fitted and not exported)
  std::vector<float> deltas;       // shapes × V × 3, mm: each shape's displacement at weight 1
  int vertices = 0;
};

// Weights w >= 0 minimizing |sum_k w_k delta_k - d|^2 (Lawson-Hanson active set), then at most 1
// each, for one frame's displacement `d` (V × 3, mm). Errors: sizes that do not agree.
Result<std::vector<double>> FitBlendshapeWeights(const BlendshapeSet& set,
                                                 const std::vector<float>& displacement);

struct LiveLinkFrame {
  std::vector<double> weights;                         // 52, in ArkitShapeNames() order, 0..1
  double head_yaw = 0, head_pitch = 0, head_roll = 0;  // radians (eye rotations are written 0)
};

// The CSV: a header and one row a frame; the timecode HH:MM:SS:FF.mmm at `rate_hz` (frames
// within the second, then the fraction of a frame), starting at 00:00:00:00.000.
Result<std::string> WriteLiveLinkCsv(const std::vector<LiveLinkFrame>& frames, double rate_hz);

}  // namespace efase::face
