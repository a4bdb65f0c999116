#pragma once

// Pictures of a stored take for people to look at (PNG).

#include <string>
#include <vector>

#include "base/status.h"

#include "store/store.h"

namespace efase::pipeline {

// How a take was cleaned (base/plot.h: titled "take ID: ...", a time axis in seconds, a legend):
// one band for each of the (up to `markers`) markers cleaning changed most, labelled with the
// marker's name, holding its x, y, z over time (red, green, blue) in head coordinates in mm
// around the clean median, the raw samples light ("raw NAME x") and the clean ones dark ("clean
// NAME x"); shaded where samples were filled by spline (green), from neighbours (orange),
// repaired from a label swap (red) or removed as spikes (violet), each shade named under the
// time axis. Errors: no such take, a take that is not clean, the file.
Status PlotCleaning(store::Store& store,
                    const std::string& id,
                    const std::string& path,
                    int markers = 4);

// Take `take_id`'s head motion, one pose a frame at `rate_hz` (the time axis in seconds; 0:
// in frames): the rotation (rotation vector relative to the take's first frame, x y z in
// degrees: red, green, blue) in the top band and the translation (mm, relative to the first
// frame) below, each curve named in the legend; shaded where the pose was interpolated.
// Errors: fewer than two poses, the file.
Status PlotPose(const std::vector<ingest::HeadPose>& poses,
                const std::vector<ingest::SampleEdit>& edits,
                double rate_hz,
                const std::string& take_id,
                const std::string& path);

}  // namespace efase::pipeline
