#include "devices/avi.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <vector>

#include "base/check.h"

namespace efase::devices {
namespace {

// The layout this writer gives every file: the headers' chunks at fixed places, so that Close
// can fill in what is known only at the end.
constexpr long kRiffSizeAt = 4;
constexpr long kAvihAt = 24;  // the 'avih' chunk's header
constexpr long kStrhAt = 100;
constexpr long kMoviSizeAt = 216;
constexpr long kMoviAt = 220;  // the 'movi' list type: idx1 offsets count from here
constexpr long kFramesAt = 224;
constexpr long kAvihTotalFrames = kAvihAt + 8 + 16;
constexpr long kAvihBufferSize = kAvihAt + 8 + 28;
constexpr long kStrhLength = kStrhAt + 8 + 32;
constexpr long kStrhBufferSize = kStrhAt + 8 + 36;
constexpr uint32_t kAvifHasIndex = 0x10;
constexpr uint32_t kAviifKeyframe = 0x10;
constexpr size_t kMaxFrameBytes = size_t{64} << 20;
constexpr int kMaxDepth = 8;

void Put16(std::vector<uint8_t>& out, uint32_t v) {
  out.push_back(static_cast<uint8_t>(v));
  out.push_back(static_cast<uint8_t>(v >> 8));
}
void Put32(std::vector<uint8_t>& out, uint32_t v) {
  for (int s = 0; s < 32; s += 8) out.push_back(static_cast<uint8_t>(v >> s));
}
void PutId(std::vector<uint8_t>& out, const char* id) { out.insert(out.end(), id, id + 4); }
uint32_t Get32(const uint8_t* p) {
  return uint32_t{p[0]} | uint32_t{p[1]} << 8 | uint32_t{p[2]} << 16 | uint32_t{p[3]} << 24;
}

// The frame rate as rate / scale in whole numbers (29.97 as 29970 / 1000).
std::pair<uint32_t, uint32_t> RateAndScale(double fps) {
  uint32_t rate = static_cast<uint32_t>(std::lround(fps * 1000));
  uint32_t scale = 1000;
  const uint32_t d = std::gcd(rate, scale);
  return {rate / d, scale / d};
}

// Everything before the first frame; the counts and sizes stay 0 until Close.
std::vector<uint8_t> Headers(int width, int height, double fps) {
  const auto [rate, scale] = RateAndScale(fps);
  std::vector<uint8_t> h;
  PutId(h, "RIFF");
  Put32(h, 0);
  PutId(h, "AVI ");
  PutId(h, "LIST");
  Put32(h, 192);
  PutId(h, "hdrl");
  PutId(h, "avih");
  Put32(h, 56);
  Put32(h, static_cast<uint32_t>(std::lround(1e6 / fps)));  // microseconds a frame
  Put32(h, 0);                                              // bytes a second at most
  Put32(h, 0);                                              // padding granularity
  Put32(h, kAvifHasIndex);
  Put32(h, 0);  // frames
  Put32(h, 0);  // initial frames
  Put32(h, 1);  // streams
  Put32(h, 0);  // suggested buffer size
  Put32(h, static_cast<uint32_t>(width));
  Put32(h, static_cast<uint32_t>(height));
  for (int i = 0; i < 4; ++i) Put32(h, 0);
  PutId(h, "LIST");
  Put32(h, 116);
  PutId(h, "strl");
  PutId(h, "strh");
  Put32(h, 56);
  PutId(h, "vids");
  PutId(h, "MJPG");
  Put32(h, 0);  // flags
  Put16(h, 0);  // priority
  Put16(h, 0);  // language
  Put32(h, 0);  // initial frames
  Put32(h, scale);
  Put32(h, rate);
  Put32(h, 0);           // start
  Put32(h, 0);           // length in frames
  Put32(h, 0);           // suggested buffer size
  Put32(h, 0xFFFFFFFF);  // quality: the default
  Put32(h, 0);           // sample size: frames vary
  Put16(h, 0);
  Put16(h, 0);
  Put16(h, static_cast<uint32_t>(width));
  Put16(h, static_cast<uint32_t>(height));
  PutId(h, "strf");
  Put32(h, 40);  // BITMAPINFOHEADER
  Put32(h, 40);
  Put32(h, static_cast<uint32_t>(width));
  Put32(h, static_cast<uint32_t>(height));
  Put16(h, 1);   // planes
  Put16(h, 24);  // bits a pixel once decoded
  PutId(h, "MJPG");
  Put32(h, static_cast<uint32_t>(uint64_t{static_cast<uint32_t>(width)} * height * 3));
  for (int i = 0; i < 4; ++i) Put32(h, 0);
  PutId(h, "LIST");
  Put32(h, 0);
  PutId(h, "movi");
  return h;
}

}  // namespace

struct AviWriter::State {
  std::string path;
  std::FILE* file = nullptr;
  uint64_t limit = 0;
  uint64_t end = 0;  // bytes written so far
  uint32_t largest = 0;
  std::vector<uint8_t> index;  // idx1 entries, 16 bytes a frame
  int64_t frames = 0;
  bool full = false;

  Status Fail(const std::string& what) {
    if (file) std::fclose(file);
    file = nullptr;
    return Status::Error(path + ": " + what);
  }
  bool Patch(long at, uint32_t value) {
    std::vector<uint8_t> b;
    Put32(b, value);
    return std::fseek(file, at, SEEK_SET) == 0 && std::fwrite(b.data(), 1, 4, file) == 4;
  }
};

AviWriter::AviWriter(std::unique_ptr<State> state) : state_(std::move(state)) {}

AviWriter::~AviWriter() {
  if (state_->file) (void)Close();
}

Result<std::unique_ptr<AviWriter>> AviWriter::Create(
    const std::string& path, int width, int height, double fps, uint64_t max_bytes) {
  if (width <= 0 || height <= 0 || width > 65535 || height > 65535 || !(fps > 0 && fps <= 1000)) {
    return Status::Error(path + ": a video of " + std::to_string(width) + " x " +
                         std::to_string(height) + " pixels at " + std::to_string(fps) +
                         " fps cannot be written");
  }
  auto state = std::make_unique<State>();
  state->path = path;
  state->limit = std::min(max_bytes, kAviMaxBytes);
  state->file = std::fopen(path.c_str(), "wb");
  if (!state->file) return Status::Error(path + ": cannot create the video file");
  const std::vector<uint8_t> headers = Headers(width, height, fps);
  EFASE_CHECK(headers.size() == static_cast<size_t>(kFramesAt)) << headers.size();
  if (std::fwrite(headers.data(), 1, headers.size(), state->file) != headers.size()) {
    return state->Fail("cannot write the video file");
  }
  state->end = headers.size();
  return std::unique_ptr<AviWriter>(new AviWriter(std::move(state)));
}

Status AviWriter::Add(const uint8_t* jpeg, size_t size) {
  State& s = *state_;
  if (!s.file) return Status::Error(s.path + ": the video file is closed");
  const uint64_t padded = size + (size & 1);
  // Room for this frame, the index with its entry, and nothing more.
  if (s.end + 8 + padded + 8 + s.index.size() + 16 > s.limit) {
    s.full = true;
    return Status::Error(s.path + ": the video reached the " + std::to_string(s.limit >> 20) +
                         " MiB an AVI file can hold; it ends after " + std::to_string(s.frames) +
                         " frames");
  }
  std::vector<uint8_t> header;
  PutId(header, "00dc");
  Put32(header, static_cast<uint32_t>(size));
  const uint8_t pad = 0;
  if (std::fwrite(header.data(), 1, 8, s.file) != 8 || std::fwrite(jpeg, 1, size, s.file) != size ||
      ((size & 1) && std::fwrite(&pad, 1, 1, s.file) != 1)) {
    return s.Fail("cannot write a video frame (is the disk full?)");
  }
  PutId(s.index, "00dc");
  Put32(s.index, kAviifKeyframe);
  Put32(s.index, static_cast<uint32_t>(s.end - kMoviAt));
  Put32(s.index, static_cast<uint32_t>(size));
  s.end += 8 + padded;
  s.largest = std::max(s.largest, static_cast<uint32_t>(size));
  ++s.frames;
  return Status::Ok();
}

Status AviWriter::Close() {
  State& s = *state_;
  if (!s.file) return Status::Error(s.path + ": the video file is closed");
  std::vector<uint8_t> index;
  PutId(index, "idx1");
  Put32(index, static_cast<uint32_t>(s.index.size()));
  if (std::fwrite(index.data(), 1, 8, s.file) != 8 ||
      std::fwrite(s.index.data(), 1, s.index.size(), s.file) != s.index.size()) {
    return s.Fail("cannot write the video's index");
  }
  const uint64_t movi_end = s.end;
  s.end += 8 + s.index.size();
  const uint32_t frames = static_cast<uint32_t>(s.frames);
  if (!s.Patch(kRiffSizeAt, static_cast<uint32_t>(s.end - 8)) ||
      !s.Patch(kMoviSizeAt, static_cast<uint32_t>(movi_end - kMoviAt)) ||
      !s.Patch(kAvihTotalFrames, frames) || !s.Patch(kStrhLength, frames) ||
      !s.Patch(kAvihBufferSize, s.largest + 8) || !s.Patch(kStrhBufferSize, s.largest + 8)) {
    return s.Fail("cannot finish the video file");
  }
  const bool closed = std::fclose(s.file) == 0;
  s.file = nullptr;
  if (!closed) return Status::Error(s.path + ": cannot finish the video file");
  return Status::Ok();
}

int64_t AviWriter::frames() const { return state_->frames; }
bool AviWriter::full() const { return state_->full; }

namespace {

// Where the reader gets bytes: a file read piece by piece, or bytes in memory.
class Source {
 public:
  virtual ~Source() = default;
  virtual uint64_t size() const = 0;
  // `n` bytes at `at` into `out`; false when they are not there.
  virtual bool Read(uint64_t at, size_t n, uint8_t* out) = 0;
};

class FileSource final : public Source {
 public:
  FileSource(std::FILE* f, uint64_t size) : f_(f), size_(size) {}
  ~FileSource() override { std::fclose(f_); }
  uint64_t size() const override { return size_; }
  bool Read(uint64_t at, size_t n, uint8_t* out) override {
    if (at + n > size_) return false;
    if (at != pos_ && std::fseek(f_, static_cast<long>(at), SEEK_SET) != 0) return false;
    const bool ok = std::fread(out, 1, n, f_) == n;
    pos_ = ok ? at + n : ~uint64_t{0};
    return ok;
  }

 private:
  std::FILE* f_;
  uint64_t size_;
  uint64_t pos_ = 0;
};

class MemorySource final : public Source {
 public:
  MemorySource(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  uint64_t size() const override { return size_; }
  bool Read(uint64_t at, size_t n, uint8_t* out) override {
    if (at + n > size_) return false;
    std::memcpy(out, data_ + at, n);
    return true;
  }

 private:
  const uint8_t* data_;
  size_t size_;
};

bool IsMjpeg(const std::string& codec) {
  std::string upper = codec;
  std::transform(upper.begin(), upper.end(), upper.begin(), [](unsigned char c) {
    return static_cast<char>(std::toupper(c));
  });
  return upper == "MJPG" || upper == "JPEG" || upper == "AVRN" || upper == "DMB1";
}

// A four-character code for messages: printable as it is, else in hex.
std::string Printable(const uint8_t* id) {
  std::string out;
  for (int i = 0; i < 4; ++i) {
    if (id[i] < 0x20 || id[i] > 0x7E) {
      char hex[16];
      std::snprintf(hex, sizeof hex, "0x%08X", Get32(id));
      return hex;
    }
    out.push_back(static_cast<char>(id[i]));
  }
  return out;
}

class Reader {
 public:
  Reader(Source& source, const AviFrameSink& sink) : source_(source), sink_(sink) {}

  Result<AviInfo> Read() {
    uint8_t head[12];
    if (!source_.Read(0, 12, head) || std::memcmp(head, "RIFF", 4) != 0 ||
        std::memcmp(head + 8, "AVI ", 4) != 0) {
      return Status::Error("not an AVI file (it does not start with RIFF ... AVI)");
    }
    EFASE_RETURN_IF_ERROR(Chunks(0, source_.size(), 0, ""));
    if (video_stream_ < 0) return Status::Error("the AVI file has no video stream");
    if (!IsMjpeg(info_.codec)) {
      return Status::Error("the AVI file's video is '" + info_.codec +
                           "', not MJPEG (efase reads MJPEG video, what its camera recorder "
                           "writes)");
    }
    if (!(info_.fps > 0) && micros_per_frame_ > 0) info_.fps = 1e6 / micros_per_frame_;
    if (info_.width == 0) info_.width = main_width_;
    if (info_.height == 0) info_.height = main_height_;
    return info_;
  }

 private:
  // The chunks in [at, end) inside a list of type `list`.
  Status Chunks(uint64_t at, uint64_t end, int depth, const std::string& list) {
    if (depth > kMaxDepth)
      return Status::Error("the AVI file nests lists deeper than AVI files do");
    while (at + 8 <= end) {
      uint8_t head[12];
      if (!source_.Read(at, 8, head)) break;
      const uint64_t body = at + 8;
      uint64_t size = Get32(head + 4);
      const bool is_list = std::memcmp(head, "RIFF", 4) == 0 || std::memcmp(head, "LIST", 4) == 0;
      // A size of 0 on a list, or one past the end: a writer that stopped; read to the end.
      const bool truncated = !is_list && body + size > end;
      if ((is_list && size == 0) || body + size > end) size = end - body;
      if (truncated && (list == "movi" || list == "rec ")) {
        info_.cut_short = true;  // the last frame, cut: not a picture
        break;
      }
      if (is_list) {
        if (size < 4 || !source_.Read(body, 4, head + 8)) break;
        const std::string type(reinterpret_cast<const char*>(head + 8), 4);
        if (type == "AVI " || type == "AVIX" || type == "hdrl" || type == "movi" ||
            type == "rec " || type == "odml") {
          EFASE_RETURN_IF_ERROR(Chunks(body + 4, body + size, depth + 1, type));
        } else if (type == "strl") {
          ++streams_;
          EFASE_RETURN_IF_ERROR(Chunks(body + 4, body + size, depth + 1, type));
        }
      } else {
        EFASE_RETURN_IF_ERROR(Leaf(head, body, size, list));
      }
      at = body + size + (size & 1);
    }
    return Status::Ok();
  }

  Status Leaf(const uint8_t* id, uint64_t body, uint64_t size, const std::string& list) {
    if (list == "hdrl" && std::memcmp(id, "avih", 4) == 0 && size >= 40) {
      uint8_t b[40];
      if (!source_.Read(body, 40, b)) return Status::Ok();
      micros_per_frame_ = Get32(b);
      info_.declared_frames = Get32(b + 16);
      main_width_ = static_cast<int>(Get32(b + 32) & 0xFFFF);
      main_height_ = static_cast<int>(Get32(b + 36) & 0xFFFF);
    } else if (list == "strl" && std::memcmp(id, "strh", 4) == 0 && size >= 36) {
      uint8_t b[36];
      if (!source_.Read(body, 36, b)) return Status::Ok();
      if (video_stream_ < 0 && std::memcmp(b, "vids", 4) == 0) {
        video_stream_ = streams_ - 1;
        info_.codec = Printable(b + 4);
        const uint32_t scale = Get32(b + 20), rate = Get32(b + 24);
        if (scale > 0 && rate > 0) info_.fps = static_cast<double>(rate) / scale;
        if (Get32(b + 32) > 0) info_.declared_frames = Get32(b + 32);
      }
    } else if (list == "strl" && std::memcmp(id, "strf", 4) == 0 && size >= 20 &&
               video_stream_ == streams_ - 1) {
      uint8_t b[20];
      if (!source_.Read(body, 20, b)) return Status::Ok();
      info_.width = static_cast<int>(Get32(b + 4) & 0xFFFF);
      info_.height = static_cast<int>(std::abs(static_cast<int32_t>(Get32(b + 8))) & 0xFFFF);
      const std::string compression = Printable(b + 16);
      if (IsMjpeg(compression)) info_.codec = compression;
    } else if ((list == "movi" || list == "rec ") && IsVideoChunk(id)) {
      return Frame(body, size);
    }
    return Status::Ok();
  }

  bool IsVideoChunk(const uint8_t* id) const {
    if (video_stream_ < 0 || video_stream_ > 99) return false;
    return id[0] == '0' + video_stream_ / 10 && id[1] == '0' + video_stream_ % 10 &&
           (id[2] == 'd' || id[2] == 'D') && (id[3] == 'c' || id[3] == 'b');
  }

  Status Frame(uint64_t body, uint64_t size) {
    if (size == 0) return Status::Ok();  // a dropped frame: nothing to show
    if (size > kMaxFrameBytes) {
      return Status::Error("a video frame of " + std::to_string(size) +
                           " bytes: more than a frame can be (64 MiB)");
    }
    if (!IsMjpeg(info_.codec)) return Status::Ok();  // refused after the headers are read
    buffer_.resize(size);
    if (!source_.Read(body, size, buffer_.data())) return Status::Ok();
    ++info_.frames;
    return sink_(buffer_.data(), size);
  }

  Source& source_;
  const AviFrameSink& sink_;
  AviInfo info_;
  int streams_ = 0;
  int video_stream_ = -1;
  uint32_t micros_per_frame_ = 0;
  int main_width_ = 0, main_height_ = 0;
  std::vector<uint8_t> buffer_;  // the frame being handed over, reused
};

}  // namespace

Result<AviInfo> ReadAviFile(const std::string& path, const AviFrameSink& frame) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return Status::Error(path + ": cannot open the video file");
  uint64_t size = 0;
  if (std::fseek(f, 0, SEEK_END) == 0) {
    const long end = std::ftell(f);
    size = end > 0 ? static_cast<uint64_t>(end) : 0;
  }
  std::fseek(f, 0, SEEK_SET);
  FileSource source(f, size);
  Result<AviInfo> info = Reader(source, frame).Read();
  if (!info.ok()) return info.status().WithContext(path);
  return info;
}

Result<AviInfo> ReadAviBytes(const uint8_t* data, size_t size, const AviFrameSink& frame) {
  MemorySource source(data, size);
  return Reader(source, frame).Read();
}

}  // namespace efase::devices
