// The V4L2 reference camera: a video capture device with memory-mapped streaming I/O.

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <mutex>

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include "devices/camera.h"

namespace efase::devices {
namespace {

std::string FourccName(uint32_t f) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) s[i] = static_cast<char>((f >> (8 * i)) & 0xff);
  return s;
}

uint32_t FourccCode(const std::string& s) { return v4l2_fourcc(s[0], s[1], s[2], s[3]); }

// ioctl, again while a signal interrupts it.
int Ioctl(int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = ioctl(fd, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

std::string Errno(const std::string& what) { return what + ": " + std::strerror(errno); }

double Monotonic() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

std::string CString(const uint8_t* text, size_t size) {
  return std::string(reinterpret_cast<const char*>(text),
                     strnlen(reinterpret_cast<const char*>(text), size));
}

// The largest rate the device offers for a format at a size; 0 when it does not say.
double MaxRate(int fd, uint32_t pixelformat, uint32_t width, uint32_t height) {
  double best = 0;
  v4l2_frmivalenum ival{};
  ival.pixel_format = pixelformat;
  ival.width = width;
  ival.height = height;
  for (ival.index = 0; Ioctl(fd, VIDIOC_ENUM_FRAMEINTERVALS, &ival) == 0; ++ival.index) {
    const v4l2_fract f =
        ival.type == V4L2_FRMIVAL_TYPE_DISCRETE ? ival.discrete : ival.stepwise.min;
    if (f.numerator > 0) best = std::max(best, static_cast<double>(f.denominator) / f.numerator);
    if (ival.type != V4L2_FRMIVAL_TYPE_DISCRETE) break;
  }
  return best;
}

// Every capture format at every discrete size (a stepwise range: its smallest and largest).
std::vector<CameraFormat> ListFormats(int fd) {
  std::vector<CameraFormat> formats;
  v4l2_fmtdesc desc{};
  desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  for (desc.index = 0; Ioctl(fd, VIDIOC_ENUM_FMT, &desc) == 0; ++desc.index) {
    v4l2_frmsizeenum size{};
    size.pixel_format = desc.pixelformat;
    bool any = false;
    for (size.index = 0; Ioctl(fd, VIDIOC_ENUM_FRAMESIZES, &size) == 0; ++size.index) {
      any = true;
      if (size.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        formats.push_back(
            {FourccName(desc.pixelformat),
             static_cast<int>(size.discrete.width),
             static_cast<int>(size.discrete.height),
             MaxRate(fd, desc.pixelformat, size.discrete.width, size.discrete.height)});
      } else {
        for (const auto& [w, h] : {std::pair{size.stepwise.min_width, size.stepwise.min_height},
                                   std::pair{size.stepwise.max_width, size.stepwise.max_height}}) {
          formats.push_back({FourccName(desc.pixelformat),
                             static_cast<int>(w),
                             static_cast<int>(h),
                             MaxRate(fd, desc.pixelformat, w, h)});
        }
        break;
      }
    }
    if (!any) formats.push_back({FourccName(desc.pixelformat), 0, 0, 0});
  }
  return formats;
}

Result<CameraInfo> Query(int fd, const std::string& path) {
  v4l2_capability cap{};
  if (Ioctl(fd, VIDIOC_QUERYCAP, &cap) != 0) {
    return Status::Error(Errno(path + ": not a V4L2 device (VIDIOC_QUERYCAP)"));
  }
  const uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  CameraInfo info;
  info.path = path;
  info.name = CString(cap.card, sizeof cap.card);
  info.driver = CString(cap.driver, sizeof cap.driver);
  info.bus = CString(cap.bus_info, sizeof cap.bus_info);
  info.capture = (caps & V4L2_CAP_VIDEO_CAPTURE) && (caps & V4L2_CAP_STREAMING);
  if (info.capture) info.formats = ListFormats(fd);
  return info;
}

class V4l2Camera final : public Camera {
 public:
  ~V4l2Camera() override { Shutdown(); }

  Status Open(const CameraOptions& o) {
    path_ = o.device;
    fd_ = open(o.device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) return Status::Error(Errno(o.device + ": cannot open the camera"));
    Result<CameraInfo> info = Query(fd_, o.device);
    if (!info.ok()) return info.status();
    info_ = *info;
    if (!info_.capture) {
      return Status::Error(o.device + " (" + info_.name +
                           ") is not a video capture device with streaming I/O");
    }
    EFASE_RETURN_IF_ERROR(Negotiate(o));
    return StartStreaming(o.buffers);
  }

  CameraFormat format() const override { return format_; }
  CameraInfo info() const override { return info_; }

  CameraStatus status() const override {
    std::lock_guard lock(mu_);
    return status_;
  }

  Result<bool> Next(double timeout_s, CameraFrame& frame) override {
    if (failed_) return *failed_;
    const double deadline = Monotonic() + std::max(0.0, timeout_s);
    for (;;) {
      v4l2_buffer buf{};
      buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buf.memory = V4L2_MEMORY_MMAP;
      if (Ioctl(fd_, VIDIOC_DQBUF, &buf) == 0) {
        const bool kept = Deliver(buf, frame);
        if (Ioctl(fd_, VIDIOC_QBUF, &buf) != 0) return Fail(Errno("VIDIOC_QBUF"));
        if (kept) return true;
        continue;
      }
      if (errno != EAGAIN)
        return Fail(errno == ENODEV ? "the camera disappeared (unplugged?)"
                                    : Errno("VIDIOC_DQBUF"));
      const double left = deadline - Monotonic();
      if (left <= 0) return false;
      pollfd p{fd_, POLLIN, 0};
      const int r = poll(&p, 1, static_cast<int>(std::ceil(left * 1000)));
      if (r < 0 && errno != EINTR) return Fail(Errno("poll"));
      if (r > 0 && (p.revents & (POLLERR | POLLHUP | POLLNVAL)) && !(p.revents & POLLIN)) {
        return Fail("the camera disappeared (unplugged?)");
      }
    }
  }

 private:
  struct Mapped {
    void* start = MAP_FAILED;
    size_t length = 0;
  };

  Status Negotiate(const CameraOptions& o) {
    bool has_mjpg = false, has_yuyv = false;
    for (const CameraFormat& f : info_.formats) {
      has_mjpg = has_mjpg || f.fourcc == "MJPG";
      has_yuyv = has_yuyv || f.fourcc == "YUYV";
    }
    std::string want = o.fourcc;
    if (want == "auto") want = has_mjpg ? "MJPG" : "YUYV";
    if ((want == "MJPG" && !has_mjpg) || (want == "YUYV" && !has_yuyv)) {
      std::string offered;
      for (const CameraFormat& f : info_.formats) {
        if (offered.find(f.fourcc) == std::string::npos) offered += " " + f.fourcc;
      }
      return Status::Error(path_ + " (" + info_.name + ") does not offer " + want + " (it offers" +
                           (offered.empty() ? " nothing" : offered) + ")");
    }
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<uint32_t>(o.width);
    fmt.fmt.pix.height = static_cast<uint32_t>(o.height);
    fmt.fmt.pix.pixelformat = FourccCode(want);
    fmt.fmt.pix.field = V4L2_FIELD_ANY;
    if (Ioctl(fd_, VIDIOC_S_FMT, &fmt) != 0) {
      return Status::Error(Errno(path_ + ": setting " + want + " " + std::to_string(o.width) + "x" +
                                 std::to_string(o.height) +
                                 (errno == EBUSY ? " (another program streams from it)" : "")));
    }
    // The driver may pick another size (the nearest it has) and must keep a format it offers.
    format_.fourcc = FourccName(fmt.fmt.pix.pixelformat);
    format_.width = static_cast<int>(fmt.fmt.pix.width);
    format_.height = static_cast<int>(fmt.fmt.pix.height);
    bytes_per_line_ = fmt.fmt.pix.bytesperline;
    if (format_.fourcc != want) {
      return Status::Error(path_ + ": asked for " + want + ", the driver chose " + format_.fourcc);
    }
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Ioctl(fd_, VIDIOC_G_PARM, &parm) == 0 &&
        (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
      parm.parm.capture.timeperframe.numerator = 1000;
      parm.parm.capture.timeperframe.denominator = static_cast<uint32_t>(std::lround(o.fps * 1000));
      (void)Ioctl(fd_, VIDIOC_S_PARM, &parm);  // a rate it cannot do: it keeps its own
    }
    format_.fps = o.fps;
    if (Ioctl(fd_, VIDIOC_G_PARM, &parm) == 0 && parm.parm.capture.timeperframe.numerator > 0) {
      format_.fps = static_cast<double>(parm.parm.capture.timeperframe.denominator) /
                    parm.parm.capture.timeperframe.numerator;
    }
    return Status::Ok();
  }

  Status StartStreaming(int count) {
    v4l2_requestbuffers req{};
    req.count = static_cast<uint32_t>(count);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (Ioctl(fd_, VIDIOC_REQBUFS, &req) != 0) {
      return Status::Error(Errno(path_ + ": asking for streaming buffers (VIDIOC_REQBUFS)"));
    }
    if (req.count < 2) return Status::Error(path_ + ": the driver gave fewer than 2 buffers");
    for (uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer buf{};
      buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buf.memory = V4L2_MEMORY_MMAP;
      buf.index = i;
      if (Ioctl(fd_, VIDIOC_QUERYBUF, &buf) != 0)
        return Status::Error(Errno(path_ + ": VIDIOC_QUERYBUF"));
      Mapped m;
      m.length = buf.length;
      m.start = mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, buf.m.offset);
      if (m.start == MAP_FAILED) return Status::Error(Errno(path_ + ": mapping a buffer"));
      buffers_.push_back(m);
      if (Ioctl(fd_, VIDIOC_QBUF, &buf) != 0) return Status::Error(Errno(path_ + ": VIDIOC_QBUF"));
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Ioctl(fd_, VIDIOC_STREAMON, &type) != 0) {
      return Status::Error(Errno(path_ + ": starting the stream (VIDIOC_STREAMON)"));
    }
    streaming_ = true;
    std::lock_guard lock(mu_);
    status_.streaming = true;
    return Status::Ok();
  }

  // Copies a dequeued buffer into `frame`; false for a buffer the driver marked as corrupt.
  bool Deliver(const v4l2_buffer& buf, CameraFrame& frame) {
    if ((buf.flags & V4L2_BUF_FLAG_ERROR) || buf.index >= buffers_.size() || buf.bytesused == 0) {
      return false;
    }
    const auto* bytes = static_cast<const uint8_t*>(buffers_[buf.index].start);
    const size_t used = std::min<size_t>(buf.bytesused, buffers_[buf.index].length);
    if (format_.fourcc == "YUYV") {
      // Rows may be padded (bytesperline); a short buffer is a broken frame, not a picture.
      const size_t row = static_cast<size_t>(format_.width) * 2;
      const size_t stride = std::max(row, bytes_per_line_);
      if (used < stride * (format_.height - 1) + row) return false;
      frame.data.resize(row * format_.height);
      for (int y = 0; y < format_.height; ++y) {
        std::memcpy(frame.data.data() + row * y, bytes + stride * y, row);
      }
    } else {
      frame.data.assign(bytes, bytes + used);
    }
    frame.width = format_.width;
    frame.height = format_.height;
    frame.fourcc = format_.fourcc;
    frame.sequence = buf.sequence;
    // The driver's timestamp is on CLOCK_MONOTONIC when it says so; otherwise now is the best.
    const bool monotonic =
        (buf.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    frame.time_s = monotonic && (buf.timestamp.tv_sec || buf.timestamp.tv_usec)
                       ? static_cast<double>(buf.timestamp.tv_sec) +
                             static_cast<double>(buf.timestamp.tv_usec) * 1e-6
                       : Monotonic();
    std::lock_guard lock(mu_);
    if (status_.frames > 0 && frame.sequence > last_sequence_ + 1) {
      status_.dropped += frame.sequence - last_sequence_ - 1;
    }
    last_sequence_ = frame.sequence;
    ++status_.frames;
    return true;
  }

  Status Fail(const std::string& why) {
    failed_ = Status::Error(path_ + ": " + why);
    {
      std::lock_guard lock(mu_);
      status_.streaming = false;
      status_.last_error = failed_->message();
    }
    Shutdown();
    return *failed_;
  }

  void Shutdown() {
    if (fd_ < 0) return;
    if (streaming_) {
      v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      (void)Ioctl(fd_, VIDIOC_STREAMOFF, &type);
      streaming_ = false;
    }
    for (const Mapped& m : buffers_) {
      if (m.start != MAP_FAILED) munmap(m.start, m.length);
    }
    buffers_.clear();
    close(fd_);
    fd_ = -1;
  }

  std::string path_;
  int fd_ = -1;
  bool streaming_ = false;
  CameraInfo info_;
  CameraFormat format_;
  size_t bytes_per_line_ = 0;
  std::vector<Mapped> buffers_;
  std::optional<Status> failed_;
  int64_t last_sequence_ = 0;
  mutable std::mutex mu_;
  CameraStatus status_;
};

}  // namespace

Result<std::unique_ptr<Camera>> OpenV4l2Camera(const CameraOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  auto camera = std::make_unique<V4l2Camera>();
  EFASE_RETURN_IF_ERROR(camera->Open(options));
  return std::unique_ptr<Camera>(std::move(camera));
}

Result<CameraInfo> QueryV4l2Camera(const std::string& path) {
  const int fd = open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return Status::Error(Errno(path + ": cannot open"));
  Result<CameraInfo> info = Query(fd, path);
  close(fd);
  return info;
}

std::vector<CameraInfo> ListV4l2Cameras() {
  std::vector<std::pair<int, std::string>> nodes;
  std::error_code ec;
  for (std::filesystem::directory_iterator it("/dev", ec);
       !ec && it != std::filesystem::directory_iterator();
       it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.rfind("video", 0) != 0 || name.size() == 5) continue;
    const std::string digits = name.substr(5);
    if (digits.size() > 6 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    nodes.emplace_back(std::stoi(digits), it->path().string());
  }
  std::sort(nodes.begin(), nodes.end());
  std::vector<CameraInfo> cameras;
  for (const auto& [n, path] : nodes) {
    Result<CameraInfo> info = QueryV4l2Camera(path);
    if (info.ok()) cameras.push_back(std::move(info).value());
  }
  return cameras;
}

}  // namespace efase::devices
