#pragma once

#include <string>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "sim/articulation.h"

namespace efase::sim {

// A picture of take `take_id`'s mouth over time (PNG, 1000 pixels wide; base/plot.h: a title, a
// time axis in seconds at `rate_hz`, a legend): three traces in their own bands, top to bottom,
// the inner-lip opening (red), the chin's drop (green) and the mouth's width (blue), each scaled
// to its band with an axis in mm; phone starts as gray lines, bilabials shaded blue, rounded
// phones shaded yellow. `clean`: frames × 102 × 3, mm, head frame (DefaultFace()). Errors:
// fewer than two frames, the file.
Status PlotMouth(const std::string& path,
                 const std::string& take_id,
                 const FloatBuffer& clean,
                 const std::vector<Segment>& segments,
                 double rate_hz);

}  // namespace efase::sim
