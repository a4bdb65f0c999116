// libFuzzer target for the camera's AVI reader and the JPEG marker walk: any bytes must give
// the frames in order (as many as the reader counts, none over its limit) or a one-line error;
// a frame's Huffman-table check must stay inside the frame.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/avi.h"
#include "devices/video_codec.h"

namespace {

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "avi_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  int64_t frames = 0;
  const efase::Result<efase::devices::AviInfo> info =
      efase::devices::ReadAviBytes(data, size, [&](const uint8_t* frame, size_t bytes) {
        Require(bytes > 0 && bytes <= (size_t{64} << 20), "a frame's size is within the limit");
        Require(bytes <= size, "a frame is no larger than the file");
        (void)efase::devices::JpegHasHuffmanTables(frame, bytes);
        // The first frames decode or fail cleanly (libjpeg-turbo's own checks).
        if (frames < 2) {
          const std::vector<uint8_t> jpeg(frame, frame + bytes);
          std::vector<uint8_t> bgr;
          int w = 0, h = 0;
          if (efase::devices::JpegSize(jpeg, w, h).ok() && static_cast<int64_t>(w) * h <= 1 << 20) {
            (void)efase::devices::DecodeJpeg(jpeg, bgr, w, h);
          }
        }
        ++frames;
        return efase::Status::Ok();
      });
  if (!info.ok()) {
    Require(info.message().find('\n') == std::string::npos, "an error is one line");
    return 0;
  }
  Require(info->frames == frames, "the frames counted are the frames given");
  Require(info->width >= 0 && info->height >= 0, "sizes are not negative");
  return 0;
}
