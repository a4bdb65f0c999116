#include "devices/video_codec.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace efase::devices {
namespace {

class OpenCvVideoWriter final : public VideoFileWriter {
 public:
  OpenCvVideoWriter(std::string path, int width, int height)
      : path_(std::move(path)), width_(width), height_(height) {}

  Status Open(double fps) {
    // OpenCV's own MJPEG AVI writer: no codec library needed.
    writer_.open(path_,
                 cv::CAP_OPENCV_MJPEG,
                 cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                 fps,
                 cv::Size(width_, height_),
                 true);
    if (!writer_.isOpened()) return Status::Error(path_ + ": cannot create the video file");
    return Status::Ok();
  }

  Status Add(const uint8_t* bgr, int width, int height) override {
    if (!writer_.isOpened()) return Status::Error(path_ + ": the video file is closed");
    const cv::Mat frame(height, width, CV_8UC3, const_cast<uint8_t*>(bgr));
    if (width == width_ && height == height_) {
      writer_.write(frame);
    } else {
      cv::resize(frame, scaled_, cv::Size(width_, height_));
      writer_.write(scaled_);
    }
    ++frames_;
    return Status::Ok();
  }

  Status Close() override {
    writer_.release();
    return Status::Ok();
  }

  int64_t frames() const override { return frames_; }

 private:
  const std::string path_;
  const int width_, height_;
  cv::VideoWriter writer_;
  cv::Mat scaled_;
  int64_t frames_ = 0;
};

}  // namespace

Result<std::vector<uint8_t>> EncodeJpeg(const uint8_t* bgr, int width, int height, int quality) {
  if (width <= 0 || height <= 0) return Status::Error("cannot encode an empty picture");
  const cv::Mat frame(height, width, CV_8UC3, const_cast<uint8_t*>(bgr));
  std::vector<uint8_t> out;
  if (!cv::imencode(".jpg", frame, out, {cv::IMWRITE_JPEG_QUALITY, quality})) {
    return Status::Error("JPEG encoding failed");
  }
  return out;
}

Status DecodeJpeg(const std::vector<uint8_t>& jpeg,
                  std::vector<uint8_t>& bgr,
                  int& width,
                  int& height) {
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(jpeg, cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    decoded.release();
  }
  if (decoded.empty()) return Status::Error("not a JPEG picture");
  width = decoded.cols;
  height = decoded.rows;
  bgr.assign(decoded.data, decoded.data + decoded.total() * 3);
  return Status::Ok();
}

Result<std::unique_ptr<VideoFileWriter>> VideoFileWriter::Create(const std::string& path,
                                                                 int width,
                                                                 int height,
                                                                 double fps) {
  if (width < 16 || height < 16 || width > 8192 || height > 8192) {
    return Status::Error("a video of " + std::to_string(width) + " x " + std::to_string(height) +
                         " pixels is not possible (16 to 8192 each way)");
  }
  if (!(fps > 0 && fps <= 1000)) return Status::Error("a video's rate must be in (0, 1000] fps");
  auto writer = std::make_unique<OpenCvVideoWriter>(path, width, height);
  EFASE_RETURN_IF_ERROR(writer->Open(fps));
  return std::unique_ptr<VideoFileWriter>(std::move(writer));
}

Result<VideoFrames> ReadVideoFrames(const std::string& path, int quality) {
  cv::VideoCapture capture(path, cv::CAP_OPENCV_MJPEG);
  if (!capture.isOpened()) return Status::Error(path + ": not a video file this program reads");
  VideoFrames out;
  out.fps = capture.get(cv::CAP_PROP_FPS);
  cv::Mat frame;
  while (capture.read(frame)) {
    if (frame.empty()) break;
    out.width = frame.cols;
    out.height = frame.rows;
    std::vector<uint8_t> jpeg;
    if (!cv::imencode(".jpg", frame, jpeg, {cv::IMWRITE_JPEG_QUALITY, quality})) {
      return Status::Error(path + ": re-encoding a frame failed");
    }
    out.jpegs.push_back(std::move(jpeg));
  }
  return out;
}

}  // namespace efase::devices
