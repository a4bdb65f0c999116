#pragma once

#include <string>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "sim/articulation.h"

namespace efase::sim {

// A picture of a take's mouth over time (PNG, 1000 × 480): three traces in their own bands,
// top to bottom, the inner-lip opening (red), the chin's drop (green) and the mouth's width
// (blue), each scaled to its band; phone boundaries as gray lines, bilabials shaded blue,
// rounded phones shaded yellow. `clean`: frames × 102 × 3, mm, head frame (DefaultFace()).
Status PlotMouth(const std::string& path,
                 const FloatBuffer& clean,
                 const std::vector<Segment>& segments,
                 double rate_hz);

}  // namespace efase::sim
