#pragma once

// A take's reference video. The recorder drains the camera all the time on its own thread (the
// latest frame is there for a live view) and, between Start and Stop, writes the frames to an
// MJPEG AVI file and keeps each frame's capture time (CLOCK_MONOTONIC, the clock marker arrivals
// are stamped with). When the camera fails mid-take (unplugged), the video ends cleanly at its
// last frame, why and when are kept (the gap runs from then to the take's end), and the markers
// go on; the recorder opens the camera again once a second, so a camera plugged back in serves
// the next take.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/camera.h"

namespace efase::ingest {

// What a take's video holds.
struct TakeVideo {
  std::string path;             // the AVI file
  int width = 0, height = 0;    // pixels
  double fps = 0;               // the camera's nominal rate
  std::vector<double> times_s;  // each frame's capture time, CLOCK_MONOTONIC seconds
  int64_t dropped = 0;          // frames the camera dropped during the take
  double started_s = 0;         // Start and Stop, CLOCK_MONOTONIC seconds
  double stopped_s = 0;
  std::string ended;   // why the video ended before the take did; empty if it did not
  double ended_s = 0;  // when, CLOCK_MONOTONIC seconds
  std::string camera;  // the camera's name

  int64_t frames() const { return static_cast<int64_t>(times_s.size()); }
};

using CameraOpener = std::function<Result<std::unique_ptr<devices::Camera>>()>;

class TakeVideoRecorder {
 public:
  // Opens the camera with `open` (and again with it after a failure). Errors: the first open's.
  static Result<std::unique_ptr<TakeVideoRecorder>> Create(CameraOpener open);
  ~TakeVideoRecorder();
  TakeVideoRecorder(const TakeVideoRecorder&) = delete;
  TakeVideoRecorder& operator=(const TakeVideoRecorder&) = delete;

  // Starts writing frames to `path` (an .avi). Errors: already recording, the file.
  Status Start(const std::string& path);
  // Stops and closes the file. Error when not recording.
  Result<TakeVideo> Stop();

  bool recording() const;
  // The latest frame as a JPEG, for a live view; nullopt before the first.
  std::optional<std::vector<uint8_t>> LatestJpeg() const;
  devices::CameraInfo info() const;
  devices::CameraFormat format() const;  // what the camera negotiated when it was last opened
  devices::CameraStatus camera_status() const;

 private:
  struct State;
  explicit TakeVideoRecorder(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

// The video's frame times as a take attachment ("video_times", JSON): times relative to the
// take's frame 0, which was captured at `take_start_s` (CLOCK_MONOTONIC), so video frame j shows
// the face at marker frame time_s[j] · rate. {version, fps, width, height, frames, time_s [..],
// dropped, ended, ended_at_s, camera, rate}.
std::string VideoTimesJson(const TakeVideo& video, double take_start_s, double rate_hz);

// Estimates when a take's frame 0 was captured from its frames' arrivals: arrivals can only be
// late, so the earliest (received − k / rate) is the best guess. Feed it (k, received_s) pairs.
class TakeClock {
 public:
  void Add(int64_t frame, double received_s, double rate_hz);
  bool known() const { return known_; }
  double start_s() const { return start_s_; }

 private:
  bool known_ = false;
  double start_s_ = 0;
};

}  // namespace efase::ingest
