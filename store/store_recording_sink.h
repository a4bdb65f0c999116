#pragma once

// A RecordingSink that appends to a recording in the database's store, so that a recorder's
// frames survive a crash of the program.

#include <cstdint>
#include <string>

#include "base/status.h"
#include "ingest/recording_sink.h"

#include "store/store.h"

namespace efase::store {

// Appends to recording `recording` of `store` (which must outlive the sink), keeping track of
// the recording's end so that gaps start where the frames stop. Not thread-safe by itself (one
// recorder thread calls it); the store serializes its own calls.
class StoreRecordingSink : public ingest::RecordingSink {
 public:
  // `end_frame`: frames the recording has already (0 for one just begun; RecordingSummary::frames
  // to continue an interrupted one).
  StoreRecordingSink(RecordingStore* store, int64_t recording, int64_t end_frame = 0);

  // Store::AppendRecordingFrames; appending 0 frames does nothing. `xyz` holds frames × the
  // recording's markers × 3 floats.
  Status Append(const float* xyz, int64_t frames) override;
  // Store::AppendRecordingGap at the current end; a gap of 0 frames does nothing.
  Status AppendGap(int64_t frames, const std::string& reason) override;

  int64_t recording() const { return recording_; }
  // Frames appended so far, gaps included (the recording's end).
  int64_t frames() const { return end_frame_; }

 private:
  RecordingStore* store_;
  int64_t recording_;
  int64_t end_frame_;
};

}  // namespace efase::store
