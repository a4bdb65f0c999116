#pragma once

// The capture stage as the server runs it: the stage device (the simulated stage on loopback,
// or a marker stream at tcp://HOST:PORT), a recorder draining it all the time, every frame
// published live as a "frame" event, the device's status once a second as a "status" event,
// and recording: Start opens a live recording in the database with the take's tags, Stop closes
// it and queues a job that cleans it into a take and brings the motion database up to date.
// With a reference camera, each take also gets its video (attachment "video", an MJPEG AVI) and
// the video's frame times against the take's markers ("video_times", ingest/take_video.h).

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "base/status.h"
#include "devices/take.h"
#include "devices/trigger.h"
#include "preview/events.h"
#include "preview/jobs.h"

namespace efase::preview {

struct StageOptions {
  std::string db;              // the database file (the stage opens its own connection)
  std::string device = "sim";  // "sim", "tcp://A.B.C.D:PORT" or "none"
  uint64_t seed = 1;           // the simulated stage's sentence
  double status_interval_s = 1.0;
  // The reference camera: "none", "sim" (films the simulated stage: its markers from the front,
  // each picture stamped with the stream frame it shows; "sim:unplug=N": lost after N frames
  // each time it is plugged in, and opened again a second later) or a V4L2 device "/dev/videoN".
  std::string camera = "none";
  // The record trigger: "none", "sim" (a simulated pedal, pressed through simulated_trigger())
  // or "usb:VID:PID[,keys=..][,actions=..]" (devices/trigger.h). Its buttons start and stop
  // recording the armed take (Arm) and mark moments of it.
  std::string trigger = "none";
  std::string camera_format = "auto";  // V4L2: YUYV, MJPG or auto
  int camera_width = 640;
  int camera_height = 480;
  double camera_fps = 30;
};

// The tags of a take to record.
struct RecordRequest {
  devices::TakeMetadata meta;  // id required; sentence, text, emotion, actor, session
  std::string notes;
};

class Stage {
 public:
  // Starts the device (for "sim", generates the simulated stage's take first: about a second).
  // Errors: an unknown device, a bad address, the simulated stage failing.
  static Result<std::unique_ptr<Stage>> Open(const StageOptions& options,
                                             EventHub& hub,
                                             Jobs& jobs);
  ~Stage();
  Stage(const Stage&) = delete;
  Stage& operator=(const Stage&) = delete;

  // device {kind, address, connected, rate_hz, nominal_rate_hz, frames_received, frames_lost,
  // frames_dropped, markers, missing_markers, last_error}, recording {active, take, recording,
  // frames, seconds, gaps, gap_frames, marks}, camera {kind, name, streaming, width, height,
  // fps, format, frames, dropped, last_error}, trigger {kind, name, attached, presses,
  // attaches, detaches, last_error, armed} — what the stage page shows.
  nlohmann::json Report() const;
  // The device's markers: names and the latest frame (null samples where missing); empty when
  // the device has not announced itself.
  nlohmann::json Layout() const;
  // The camera's latest picture as a JPEG; nullopt without a camera or before its first frame.
  std::optional<std::vector<uint8_t>> CameraJpeg() const;

  // Errors (for a 4xx answer): no device, already recording, a take id in use, no id, the
  // device not streaming yet.
  Result<nlohmann::json> StartRecording(const RecordRequest& request);
  // The tags the trigger records its next take with (the stage page sends its form's); when
  // the id is taken already, the next free "<id>_2", "<id>_3", ... is used. Without one, the
  // trigger's takes are named take_<UTC date and time>.
  void Arm(const RecordRequest& request);
  // The simulated pedal when the trigger is "sim" (null otherwise), for tests and demos.
  devices::SimulatedTrigger* simulated_trigger() const;
  // Stops and queues the ingest job; returns {take, recording, frames, seconds, gaps, job}.
  // Error when not recording.
  Result<nlohmann::json> StopRecording();

 private:
  struct State;
  explicit Stage(std::unique_ptr<State> state);
  static Status OpenCamera(State& state);
  void RunTrigger();
  std::unique_ptr<State> state_;
};

// One frame as the "frame" event's data: {"i": index, "t": wall-clock ms when it arrived,
// "m": [x, y, z, ...]} (mm to 0.01, null for a missing sample).
std::string FrameEventJson(int64_t index, double wall_ms, const float* xyz, int markers);

}  // namespace efase::preview
