#include "devices/video_codec.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <turbojpeg.h>

#include "devices/avi.h"

namespace efase::devices {
namespace {

constexpr int kMaxSide = 8192;  // what the video writer takes
constexpr int kVideoQuality = 90;

// A libjpeg-turbo handle per thread and direction, made when first needed.
struct TurboHandle {
  tjhandle handle = nullptr;
  explicit TurboHandle(bool compress) : handle(compress ? tjInitCompress() : tjInitDecompress()) {}
  ~TurboHandle() {
    if (handle) tjDestroy(handle);
  }
};
tjhandle Compressor() {
  thread_local TurboHandle h(true);
  return h.handle;
}
tjhandle Decompressor() {
  thread_local TurboHandle h(false);
  return h.handle;
}

class MjpegVideoWriter final : public VideoFileWriter {
 public:
  MjpegVideoWriter(std::unique_ptr<AviWriter> avi, int width, int height)
      : avi_(std::move(avi)), width_(width), height_(height) {}

  Status Add(const uint8_t* bgr, int width, int height) override {
    const uint8_t* pixels = bgr;
    if (width != width_ || height != height_) {
      const cv::Mat frame(height, width, CV_8UC3, const_cast<uint8_t*>(bgr));
      cv::resize(frame, scaled_, cv::Size(width_, height_));
      pixels = scaled_.data;
    }
    Result<std::vector<uint8_t>> jpeg = EncodeJpeg(pixels, width_, height_, kVideoQuality);
    if (!jpeg.ok()) return jpeg.status();
    return avi_->Add(jpeg->data(), jpeg->size());
  }

  Status AddJpeg(const std::vector<uint8_t>& jpeg, int width, int height) override {
    if (width == width_ && height == height_ && JpegHasHuffmanTables(jpeg.data(), jpeg.size())) {
      return avi_->Add(jpeg.data(), jpeg.size());
    }
    int w = 0, h = 0;
    EFASE_RETURN_IF_ERROR(DecodeJpeg(jpeg, bgr_, w, h));
    return Add(bgr_.data(), w, h);
  }

  Status Close() override { return avi_->Close(); }
  int64_t frames() const override { return avi_->frames(); }
  bool full() const override { return avi_->full(); }

 private:
  std::unique_ptr<AviWriter> avi_;
  const int width_, height_;
  cv::Mat scaled_;
  std::vector<uint8_t> bgr_;
};

}  // namespace

Result<std::vector<uint8_t>> EncodeJpeg(const uint8_t* bgr, int width, int height, int quality) {
  if (width <= 0 || height <= 0) return Status::Error("cannot encode an empty picture");
  tjhandle tj = Compressor();
  if (!tj) return Status::Error("JPEG encoding failed: libjpeg-turbo did not start");
  unsigned char* out = nullptr;
  unsigned long size = 0;
  if (tjCompress2(tj,
                  bgr,
                  width,
                  0,
                  height,
                  TJPF_BGR,
                  &out,
                  &size,
                  TJSAMP_420,
                  std::clamp(quality, 1, 100),
                  0) != 0) {
    tjFree(out);
    return Status::Error(std::string("JPEG encoding failed: ") + tjGetErrorStr2(tj));
  }
  std::vector<uint8_t> jpeg(out, out + size);
  tjFree(out);
  return jpeg;
}

Status JpegSize(const std::vector<uint8_t>& jpeg, int& width, int& height) {
  tjhandle tj = Decompressor();
  int subsampling = 0, colourspace = 0;
  if (!tj || jpeg.empty() ||
      tjDecompressHeader3(
          tj, jpeg.data(), jpeg.size(), &width, &height, &subsampling, &colourspace) != 0 ||
      width <= 0 || height <= 0 || width > kMaxSide || height > kMaxSide) {
    return Status::Error("not a JPEG picture");
  }
  return Status::Ok();
}

Status DecodeJpeg(const std::vector<uint8_t>& jpeg,
                  std::vector<uint8_t>& bgr,
                  int& width,
                  int& height) {
  EFASE_RETURN_IF_ERROR(JpegSize(jpeg, width, height));
  bgr.resize(static_cast<size_t>(width) * height * 3);
  tjhandle tj = Decompressor();
  // A damaged picture that still decodes (libjpeg-turbo's warnings) is shown as it decodes.
  if (tjDecompress2(tj, jpeg.data(), jpeg.size(), bgr.data(), width, 0, height, TJPF_BGR, 0) != 0 &&
      tjGetErrorCode(tj) != TJERR_WARNING) {
    return Status::Error(std::string("not a JPEG picture: ") + tjGetErrorStr2(tj));
  }
  return Status::Ok();
}

bool JpegHasHuffmanTables(const uint8_t* jpeg, size_t size) {
  if (size < 4 || jpeg[0] != 0xFF || jpeg[1] != 0xD8) return false;
  size_t at = 2;
  while (at + 4 <= size) {
    if (jpeg[at] != 0xFF) return false;
    const uint8_t marker = jpeg[at + 1];
    if (marker == 0xFF) {  // fill byte
      ++at;
      continue;
    }
    if (marker == 0xC4) return true;
    if (marker == 0xDA || marker == 0xD9) return false;  // the scan, or the end, came first
    at += 2 + (size_t{jpeg[at + 2]} << 8 | jpeg[at + 3]);
  }
  return false;
}

void StripHuffmanTables(std::vector<uint8_t>& jpeg) {
  size_t at = 2;
  while (at + 4 <= jpeg.size() && jpeg[at] == 0xFF && jpeg[at + 1] != 0xDA) {
    const size_t length = 2 + (size_t{jpeg[at + 2]} << 8 | jpeg[at + 3]);
    if (at + length > jpeg.size()) return;
    if (jpeg[at + 1] == 0xC4) {
      jpeg.erase(jpeg.begin() + static_cast<long>(at),
                 jpeg.begin() + static_cast<long>(at + length));
    } else {
      at += length;
    }
  }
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
  Result<std::unique_ptr<AviWriter>> avi = AviWriter::Create(path, width, height, fps);
  if (!avi.ok()) return avi.status();
  return std::unique_ptr<VideoFileWriter>(
      std::make_unique<MjpegVideoWriter>(std::move(avi).value(), width, height));
}

Result<VideoFrames> ReadVideoFrames(const std::string& path, int quality) {
  VideoFrames out;
  std::vector<uint8_t> bgr;
  std::vector<uint8_t> jpeg;
  Result<AviInfo> info = ReadAviFile(path, [&](const uint8_t* data, size_t size) -> Status {
    if (JpegHasHuffmanTables(data, size)) {
      out.jpegs.emplace_back(data, data + size);
      return Status::Ok();
    }
    jpeg.assign(data, data + size);
    int w = 0, h = 0;
    if (!DecodeJpeg(jpeg, bgr, w, h).ok()) {
      // A damaged frame shows the one before, so that later frames keep their times.
      if (!out.jpegs.empty()) out.jpegs.push_back(out.jpegs.back());
      return Status::Ok();
    }
    Result<std::vector<uint8_t>> again = EncodeJpeg(bgr.data(), w, h, quality);
    if (!again.ok()) return again.status().WithContext(path + ": re-encoding a frame");
    out.jpegs.push_back(std::move(again).value());
    return Status::Ok();
  });
  if (!info.ok()) return info.status();
  out.fps = info->fps;
  out.width = info->width;
  out.height = info->height;
  if ((out.width <= 0 || out.height <= 0) && !out.jpegs.empty()) {
    (void)JpegSize(out.jpegs.front(), out.width, out.height);
  }
  return out;
}

}  // namespace efase::devices
