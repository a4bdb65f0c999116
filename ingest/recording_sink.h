#pragma once

// Durable storage a Recorder appends frames to while a take is being recorded (the database's
// store implements it).

#include <cstdint>
#include <string>

#include "base/status.h"

namespace efase::ingest {

class RecordingSink {
 public:
  virtual ~RecordingSink() = default;
  // Appends `frames` frames (frames × markers × 3 floats, mm, NaN = missing) durably: when this
  // returns, a crash does not lose them.
  virtual Status Append(const float* xyz, int64_t frames) = 0;
  // Appends `frames` missing frames and records why (a lost connection, frames the sender
  // skipped).
  virtual Status AppendGap(int64_t frames, const std::string& reason) = 0;
};

}  // namespace efase::ingest
