#pragma once

// Pictures of a stored take for people to look at (PNG).

#include <string>
#include <vector>

#include "base/status.h"

#include "store/store.h"

namespace efase::pipeline {

// How a take was cleaned: one band for each of the (up to `markers`) markers cleaning changed
// most, holding its x, y, z over time (red, green, blue) in head coordinates, the raw samples
// light and the clean ones dark; shaded where samples were filled by spline (green), from
// neighbours (orange), repaired from a label swap (red) or removed as spikes (violet). Errors:
// no such take, a take that is not clean, the file.
Status PlotCleaning(store::Store& store,
                    const std::string& id,
                    const std::string& path,
                    int markers = 4);

// A take's head motion: the rotation (rotation vector relative to the take's first frame, x y z
// in degrees: red, green, blue) in the top band and the translation (mm, relative to the first
// frame) below; shaded where the pose was interpolated.
Status PlotPose(const std::vector<ingest::HeadPose>& poses,
                const std::vector<ingest::SampleEdit>& edits,
                const std::string& path);

}  // namespace efase::pipeline
