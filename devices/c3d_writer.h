#pragma once

#include <ostream>
#include <string>

#include "base/status.h"
#include "devices/take.h"

namespace efase::devices {

struct C3dWriteOptions {
  // Float storage (IEEE, POINT:SCALE = -1) keeps every sample bit for bit. Integer storage
  // scales each coordinate to an int16 step of `int_scale` file units: half a step is the
  // largest error a round trip makes.
  bool float_storage = true;
  // Units per int16 step for integer storage; 0 picks the smallest step that holds the largest
  // coordinate (|x| ≤ 32000 steps).
  double int_scale = 0;

  // Names the first invalid field.
  Status Check() const;
};

// Writes `take` as an Intel C3D file: header, parameter section (POINT, ANALOG, EVENT, TRIAL,
// MANUFACTURER and an EFASE group with the take's tags), then the frames. Point labels over 255
// continue in POINT:LABELS2, LABELS3 ...; more than 65535 frames go in TRIAL:ACTUAL_*_FIELD.
// Analog channels are written in physical units (float storage: SCALE 1, OFFSET 0; integer
// storage: a per-channel scale). Only the take is written: parameter groups of a source file
// (FORCE_PLATFORM, SUBJECTS, ...) are not carried over. Errors: a take whose sizes disagree
// (CheckShape), a label that is not printable ASCII or is over 255 characters, more events or
// longer tags than a parameter holds, a coordinate that does not fit the integer scale, a
// stream failure. Repeated labels are written as they are (files from other tools have them).
Status WriteC3d(std::ostream& out,
                const Take& take,
                const C3dWriteOptions& options,
                const std::string& name);
Status WriteC3dFile(const std::string& path, const Take& take, const C3dWriteOptions& options = {});

}  // namespace efase::devices
