// The V4L2 camera path: what works without a device (clear errors), and a real capture where a
// camera is attached (skipped, saying so, where none is).

#include <chrono>
#include <cmath>

#include <gtest/gtest.h>

#include "devices/camera.h"

#include "tests/support/matchers.h"

namespace efase::devices {
namespace {

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

TEST(V4l2Camera, MissingDeviceIsAClearError) {
  CameraOptions o;
  o.device = "/dev/video-none";
  Result<std::unique_ptr<Camera>> camera = OpenV4l2Camera(o);
  ASSERT_FALSE(camera.ok());
  EXPECT_THAT(camera.message(), HasSubstr("/dev/video-none: cannot open the camera"))
      << camera.message();
}

TEST(V4l2Camera, NonVideoDeviceIsRefused) {
  CameraOptions o;
  o.device = "/dev/null";
  Result<std::unique_ptr<Camera>> camera = OpenV4l2Camera(o);
  ASSERT_FALSE(camera.ok());
  EXPECT_THAT(camera.message(), HasSubstr("not a V4L2 device")) << camera.message();
  EXPECT_FALSE(QueryV4l2Camera("/dev/null").ok());
}

TEST(V4l2Camera, BadOptionsAreRefused) {
  CameraOptions o;
  o.fourcc = "H264";
  EXPECT_FALSE(OpenCamera(o).ok());
  o.fourcc = "auto";
  o.width = 4;
  EXPECT_FALSE(OpenCamera(o).ok());
}

TEST(V4l2Camera, CapturesTimedFramesFromAnAttachedCamera) {
  std::string path;
  for (const CameraInfo& c : ListV4l2Cameras()) {
    if (c.capture && !c.formats.empty()) {
      path = c.path;
      break;
    }
  }
  if (path.empty()) GTEST_SKIP() << "no V4L2 capture device is attached here (/dev/videoN)";
  CameraOptions o;
  o.device = path;
  o.width = 640;
  o.height = 480;
  Result<std::unique_ptr<Camera>> camera = OpenV4l2Camera(o);
  ASSERT_TRUE(camera.ok()) << camera.message();
  const CameraFormat f = (*camera)->format();
  EXPECT_TRUE(f.fourcc == "MJPG" || f.fourcc == "YUYV") << f.fourcc;
  CameraFrame frame;
  double last = 0;
  int got = 0;
  const double end = Now() + 5;
  while (got < 10 && Now() < end) {
    Result<bool> next = (*camera)->Next(1.0, frame);
    ASSERT_TRUE(next.ok()) << next.message();
    if (!*next) continue;
    ++got;
    EXPECT_EQ(frame.width, f.width);
    EXPECT_GT(frame.time_s, last) << "timestamps increase";
    EXPECT_LT(std::abs(frame.time_s - Now()), 1.0) << "on CLOCK_MONOTONIC";
    last = frame.time_s;
    if (frame.fourcc == "YUYV") {
      EXPECT_EQ(frame.data.size(), size_t(f.width) * f.height * 2);
    } else {
      EXPECT_EQ(frame.data[0], 0xFF);
    }
  }
  EXPECT_EQ(got, 10);
}

}  // namespace
}  // namespace efase::devices
