// The camera options, the simulated camera, and the pixel helpers shared by both kinds.

#include "devices/camera.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include "devices/video_codec.h"

namespace efase::devices {
namespace {

double Monotonic() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

uint8_t Clamp(double v) { return static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

// A moving bar over a gradient, stamped with the frame number.
void TestPattern(int64_t sequence, double, int width, int height, uint8_t* bgr) {
  const int bar = static_cast<int>((sequence * 4) % width);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      uint8_t* p = bgr + 3 * (static_cast<size_t>(y) * width + x);
      const bool on_bar = x >= bar && x < bar + 12;
      p[0] = on_bar ? 255 : static_cast<uint8_t>(64 + 128 * y / height);
      p[1] = on_bar ? 255 : static_cast<uint8_t>(48 + 96 * x / width);
      p[2] = on_bar ? 255 : 40;
    }
  }
  if (width >= 256 && height >= 16) {
    DrawFrameCode(static_cast<uint32_t>(sequence), width, height, bgr);
  }
}

// BGR to YUYV (BT.601, studio range), two pixels at a time.
void BgrToYuyv(const uint8_t* bgr, int width, int height, std::vector<uint8_t>& out) {
  out.resize(static_cast<size_t>(width) * height * 2);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x + 1 < width; x += 2) {
      const uint8_t* p = bgr + 3 * (static_cast<size_t>(y) * width + x);
      double yy[2], u = 0, v = 0;
      for (int k = 0; k < 2; ++k) {
        const double b = p[3 * k], g = p[3 * k + 1], r = p[3 * k + 2];
        yy[k] = 16 + 0.257 * r + 0.504 * g + 0.098 * b;
        u += (128 - 0.148 * r - 0.291 * g + 0.439 * b) / 2;
        v += (128 + 0.439 * r - 0.368 * g - 0.071 * b) / 2;
      }
      uint8_t* q = out.data() + 2 * (static_cast<size_t>(y) * width + x);
      q[0] = Clamp(yy[0]);
      q[1] = Clamp(u);
      q[2] = Clamp(yy[1]);
      q[3] = Clamp(v);
    }
  }
}

class SimulatedCamera final : public Camera {
 public:
  explicit SimulatedCamera(const SimulatedCameraOptions& o) : options_(o), start_(Monotonic()) {
    if (!options_.scene) options_.scene = TestPattern;
    bgr_.resize(static_cast<size_t>(o.width) * o.height * 3);
    status_.streaming = true;
  }

  CameraFormat format() const override {
    return {options_.fourcc, options_.width, options_.height, options_.fps};
  }
  CameraInfo info() const override {
    CameraInfo i;
    i.path = "sim";
    i.name = "simulated reference camera";
    i.driver = "sim";
    i.bus = "none";
    i.capture = true;
    i.formats = {format()};
    return i;
  }
  CameraStatus status() const override {
    std::lock_guard lock(mu_);
    return status_;
  }

  Result<bool> Next(double timeout_s, CameraFrame& frame) override {
    {
      std::lock_guard lock(mu_);
      if (!status_.last_error.empty()) return Status::Error(status_.last_error);
      if (options_.unplug_after_frames >= 0 && next_ >= options_.unplug_after_frames) {
        status_.streaming = false;
        status_.last_error = "sim: the camera disappeared (unplugged)";
        return Status::Error(status_.last_error);
      }
    }
    // Frame n is exposed at start + n / fps and ready then, as a device's would be.
    const double due = start_ + static_cast<double>(next_) / options_.fps;
    const double now = Monotonic();
    if (due > now + timeout_s) {
      std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, timeout_s)));
      return false;
    }
    if (due > now) std::this_thread::sleep_for(std::chrono::duration<double>(due - now));
    options_.scene(next_, due, options_.width, options_.height, bgr_.data());
    frame.sequence = next_;
    frame.time_s = due;
    frame.width = options_.width;
    frame.height = options_.height;
    frame.fourcc = options_.fourcc;
    if (options_.fourcc == "MJPG") {
      Result<std::vector<uint8_t>> jpeg =
          EncodeJpeg(bgr_.data(), options_.width, options_.height, 90);
      if (!jpeg.ok()) return jpeg.status();
      frame.data = std::move(jpeg).value();
      if (options_.omit_huffman_tables) StripHuffmanTables(frame.data);
      if (options_.damage_every > 0 && next_ % options_.damage_every == options_.damage_every - 1) {
        std::fill(frame.data.begin(), frame.data.begin() + 4, uint8_t{0});
      }
    } else {
      BgrToYuyv(bgr_.data(), options_.width, options_.height, frame.data);
    }
    ++next_;
    std::lock_guard lock(mu_);
    ++status_.frames;
    return true;
  }

 private:
  SimulatedCameraOptions options_;
  const double start_;
  int64_t next_ = 0;
  std::vector<uint8_t> bgr_;
  mutable std::mutex mu_;
  CameraStatus status_;
};

}  // namespace

Status CameraOptions::Check() const {
  if (device.empty()) return Status::Error("camera: give a device (/dev/videoN or sim)");
  if (fourcc != "auto" && fourcc != "YUYV" && fourcc != "MJPG") {
    return Status::Error("camera: format " + fourcc + " (expected auto, YUYV or MJPG)");
  }
  if (width < 16 || height < 16 || width > 8192 || height > 8192) {
    return Status::Error("camera: a size of " + std::to_string(width) + " x " +
                         std::to_string(height) + " (16 to 8192 pixels each way)");
  }
  if (!(fps > 0 && fps <= 1000)) return Status::Error("camera: a rate in (0, 1000] fps");
  if (buffers < 2 || buffers > 32) return Status::Error("camera: 2 to 32 buffers");
  return Status::Ok();
}

Result<std::unique_ptr<Camera>> OpenSimulatedCamera(const SimulatedCameraOptions& options) {
  if (options.width < 16 || options.height < 16 || options.width % 2 != 0 || options.width > 4096 ||
      options.height > 4096) {
    return Status::Error("sim camera: an even width and a height of 16 to 4096 pixels");
  }
  if (!(options.fps > 0 && options.fps <= 1000)) {
    return Status::Error("sim camera: a rate in (0, 1000] fps");
  }
  if (options.fourcc != "MJPG" && options.fourcc != "YUYV") {
    return Status::Error("sim camera: format " + options.fourcc + " (expected MJPG or YUYV)");
  }
  return std::unique_ptr<Camera>(std::make_unique<SimulatedCamera>(options));
}

Result<std::unique_ptr<Camera>> OpenCamera(const CameraOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  if (options.device == "sim") {
    SimulatedCameraOptions sim;
    sim.width = options.width;
    sim.height = options.height;
    sim.fps = options.fps;
    sim.fourcc = options.fourcc == "auto" ? "MJPG" : options.fourcc;
    return OpenSimulatedCamera(sim);
  }
  return OpenV4l2Camera(options);
}

void DrawFrameCode(uint32_t value, int width, int height, uint8_t* bgr) {
  if (width < 256 || height < 16) return;
  for (int bit = 0; bit < 32; ++bit) {
    const bool one = (value >> bit) & 1;
    for (int row = 0; row < 2; ++row) {
      const uint8_t shade = (one != (row == 1)) ? 255 : 0;
      for (int y = 8 * row; y < 8 * row + 8; ++y) {
        uint8_t* p = bgr + 3 * (static_cast<size_t>(y) * width + 8 * bit);
        std::fill(p, p + 24, shade);
      }
    }
  }
}

std::optional<uint32_t> ReadFrameCode(const uint8_t* bgr, int width, int height) {
  if (width < 256 || height < 16) return std::nullopt;
  uint32_t value = 0;
  for (int bit = 0; bit < 32; ++bit) {
    int shade[2];
    for (int row = 0; row < 2; ++row) {
      int sum = 0;
      for (int y = 8 * row + 2; y < 8 * row + 6; ++y) {
        for (int x = 8 * bit + 2; x < 8 * bit + 6; ++x) {
          const uint8_t* p = bgr + 3 * (static_cast<size_t>(y) * width + x);
          sum += p[0] + p[1] + p[2];
        }
      }
      shade[row] = sum / 48;
    }
    const bool one = shade[0] > 128, complement = shade[1] > 128;
    if (one == complement) return std::nullopt;  // not a code, or damaged
    if (one) value |= uint32_t{1} << bit;
  }
  return value;
}

void YuyvToBgr(const uint8_t* yuyv, int width, int height, std::vector<uint8_t>& bgr) {
  bgr.resize(static_cast<size_t>(width) * height * 3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x + 1 < width; x += 2) {
      const uint8_t* q = yuyv + 2 * (static_cast<size_t>(y) * width + x);
      const double u = q[1] - 128.0, v = q[3] - 128.0;
      for (int k = 0; k < 2; ++k) {
        const double c = 1.164 * (q[2 * k] - 16.0);
        uint8_t* p = bgr.data() + 3 * (static_cast<size_t>(y) * width + x + k);
        p[0] = Clamp(c + 2.018 * u);
        p[1] = Clamp(c - 0.813 * v - 0.391 * u);
        p[2] = Clamp(c + 1.596 * v);
      }
    }
  }
}

}  // namespace efase::devices
