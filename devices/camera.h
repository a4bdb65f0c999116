#pragma once

// The stage's reference camera: the video beside the face (the paper's video window). A camera
// delivers timed frames, YUYV or MJPEG as the device gives them, each stamped on the host's
// CLOCK_MONOTONIC (the clock the marker receiver stamps arrivals with), so a take's video can be
// lined up with its markers. Two kinds: a V4L2 device (/dev/videoN: format negotiation,
// memory-mapped streaming buffers, the driver's timestamps) and a simulated camera for tests
// and for stages without one.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"

namespace efase::devices {

// A pixel format as V4L2 names it: "YUYV" (4:2:2, 2 bytes a pixel) or "MJPG" (each frame a JPEG).
struct CameraFormat {
  std::string fourcc;
  int width = 0;
  int height = 0;
  double fps = 0;  // frames a second; 0 when the device does not say
};

// What a device is and can do.
struct CameraInfo {
  std::string path;      // "/dev/video0", or "sim"
  std::string name;      // the card's name
  std::string driver;    // "uvcvideo", "sim"
  std::string bus;       // "usb-0000:00:14.0-1"
  bool capture = false;  // a video capture device with streaming I/O (metadata nodes are not)
  std::vector<CameraFormat> formats;  // each pixel format at each discrete size, largest rate
};

struct CameraFrame {
  int64_t sequence = 0;  // the device's frame counter: a jump means frames were dropped
  double time_s = 0;     // when the frame was captured, CLOCK_MONOTONIC seconds
  int width = 0;
  int height = 0;
  std::string fourcc;         // "YUYV" or "MJPG"
  std::vector<uint8_t> data;  // YUYV: width × height × 2 bytes; MJPG: one JPEG
};

struct CameraStatus {
  bool streaming = false;
  int64_t frames = 0;      // frames delivered
  int64_t dropped = 0;     // sequence gaps
  std::string last_error;  // why it stopped ("device disappeared"), empty while streaming
};

class Camera {
 public:
  virtual ~Camera() = default;
  // What was negotiated.
  virtual CameraFormat format() const = 0;
  virtual CameraInfo info() const = 0;
  // The next frame, waiting up to `timeout_s`; nullopt on timeout. Errors: the device failed or
  // disappeared (unplugged mid-take): the camera has stopped and every later call fails too.
  // `frame` is reused: its buffer keeps its capacity from call to call.
  virtual Result<bool> Next(double timeout_s, CameraFrame& frame) = 0;
  virtual CameraStatus status() const = 0;
};

struct CameraOptions {
  // "/dev/videoN", or "sim" for the simulated camera.
  std::string device = "/dev/video0";
  std::string fourcc = "auto";  // "YUYV", "MJPG", or "auto" (MJPG when offered, else YUYV)
  int width = 640;
  int height = 480;
  double fps = 30;
  int buffers = 4;  // memory-mapped streaming buffers to ask the driver for

  Status Check() const;
};

// The simulated camera's picture: frame `sequence`, captured at `time_s`, drawn into a BGR image
// (width × height × 3 bytes, row after row). Tests draw what the stage shows at that moment.
using SimulatedScene =
    std::function<void(int64_t sequence, double time_s, int width, int height, uint8_t* bgr)>;

struct SimulatedCameraOptions {
  int width = 320;
  int height = 240;
  double fps = 30;
  std::string fourcc = "MJPG";  // or "YUYV"
  SimulatedScene scene;         // empty: a moving test pattern with the frame number in it
  // The camera is unplugged after this many frames (-1: never): Next fails as a V4L2 device that
  // disappears does.
  int64_t unplug_after_frames = -1;
  // MJPG frames without their Huffman tables, as many UVC cameras send them.
  bool omit_huffman_tables = false;
  // Every Nth frame (0: none) arrives damaged: its first bytes are not a JPEG's.
  int64_t damage_every = 0;
};

// Opens a V4L2 capture device: queries it, negotiates the format nearest the options (the
// device may change the size and rate; format() says what it chose), maps the streaming buffers
// and starts streaming. Errors: no such device, not a capture device, no YUYV or MJPG format,
// the device busy (another program streams from it).
Result<std::unique_ptr<Camera>> OpenV4l2Camera(const CameraOptions& options);

// A camera that produces frames at `fps` on CLOCK_MONOTONIC, as a device would.
Result<std::unique_ptr<Camera>> OpenSimulatedCamera(const SimulatedCameraOptions& options);

// "sim" opens a simulated camera at the options' size and rate, anything else a V4L2 device.
Result<std::unique_ptr<Camera>> OpenCamera(const CameraOptions& options);

// What the V4L2 device at `path` is (its formats included). Errors: cannot open or query it.
Result<CameraInfo> QueryV4l2Camera(const std::string& path);

// Every /dev/videoN that answers a query, capture devices or not, sorted by N.
std::vector<CameraInfo> ListV4l2Cameras();

// A 32-bit number drawn into the top 16 rows of a BGR picture at least 256 pixels wide (each
// bit an 8 × 8 cell, its complement below it), and read back from a picture that went through
// JPEG: how the simulated camera stamps its frames so a test can tell which one it sees.
void DrawFrameCode(uint32_t value, int width, int height, uint8_t* bgr);
std::optional<uint32_t> ReadFrameCode(const uint8_t* bgr, int width, int height);

// A YUYV frame as BGR (width × height × 3 bytes) into `bgr`, resized as needed.
void YuyvToBgr(const uint8_t* yuyv, int width, int height, std::vector<uint8_t>& bgr);

}  // namespace efase::devices
