#pragma once

// Recording takes from a live marker source. The recorder drains its source all the time (the
// latest frame is there for a live view) and, between Start and Stop, appends the frames to a
// RecordingSink at least every flush interval, so a crash loses at most that much. Frames the
// sender skipped or that a lost connection kept away are appended as marked gaps (missing
// frames), so the take keeps its clock.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "devices/marker_source.h"
#include "ingest/recording_sink.h"

namespace efase::ingest {

struct RecorderOptions {
  // Frames are handed to the sink at least this often while recording, seconds.
  double flush_interval_s = 0.25;
  // How long one wait for the source's next frame may take, seconds (Stop answers within it).
  double poll_s = 0.02;
  // A gap after the last frame longer than this when Stop comes (the connection is down) is
  // appended as missing frames up to the stop, seconds.
  double trailing_gap_s = 0.1;
  // Called on the recorder's thread with every frame that arrives (recording or not), before it
  // becomes latest(): a live view's feed. It must return quickly and not call the recorder.
  std::function<void(const devices::StreamFrame&)> on_frame;

  Status Check() const;
};

struct RecorderStatus {
  bool recording = false;
  int64_t frames = 0;          // frames of the current (or last) take, gaps included
  int64_t gap_frames = 0;      // of those, missing because of gaps
  int64_t gaps = 0;            // gaps marked
  int64_t frames_flushed = 0;  // frames the sink holds durably
  double seconds = 0;          // frames / rate
  int64_t first_index = -1;    // the sender's index of the take's first frame; -1 before it
  std::string last_error;      // the sink's or the source's latest error; empty if none
};

class Recorder {
 public:
  // `source` must outlive the recorder, and nothing else may call its Next().
  static Result<std::unique_ptr<Recorder>> Create(devices::MarkerSource& source,
                                                  const RecorderOptions& options = {});
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // The source's layout and rate once known (empty layout / 0 before the first hello).
  devices::MarkerLayout layout() const;
  double rate_hz() const;
  // Waits up to `timeout_s` for the source's layout; false when it did not come.
  bool WaitForLayout(double timeout_s) const;

  // Starts a take: frames received from now on go to `sink` (which must outlive Stop). Errors:
  // already recording, the source's layout or rate not known yet.
  Status Start(RecordingSink& sink);
  // Stops the take: appends what is buffered (and a trailing gap while disconnected) and returns
  // the take's numbers; an error when the sink failed during the take (frames up to the failure
  // are in the sink). Error when not recording.
  Result<RecorderStatus> Stop();

  RecorderStatus status() const;
  // The latest frame received (recording or not).
  std::optional<devices::StreamFrame> latest() const;

 private:
  struct State;
  explicit Recorder(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace efase::ingest
