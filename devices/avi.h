#pragma once

// The reference camera's video container: an AVI file (RIFF, AVI 1.0 with an idx1 index) of one
// MJPEG video stream, each frame a JPEG picture. Written here a frame at a time and read back a
// frame at a time; other programs' MJPEG AVI files (OpenDML ones with AVIX parts too) read the
// same way. A file whose writer stopped before closing it (sizes still 0, no index) is read as
// far as it goes.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "base/status.h"

namespace efase::devices {

// What AVI 1.0 readers can count on: sizes under 2 GiB.
inline constexpr uint64_t kAviMaxBytes = (uint64_t{1} << 31) - 1;

class AviWriter {
 public:
  // A new file (replacing one at `path`) for frames of `width` × `height` at `fps`; it grows to
  // at most `max_bytes`. Errors: the file cannot be created.
  static Result<std::unique_ptr<AviWriter>> Create(const std::string& path,
                                                   int width,
                                                   int height,
                                                   double fps,
                                                   uint64_t max_bytes = kAviMaxBytes);
  ~AviWriter();  // closes the file when Close was not called
  AviWriter(const AviWriter&) = delete;
  AviWriter& operator=(const AviWriter&) = delete;

  // One frame's JPEG. Errors: writing fails, the file is closed, or the frame would take the file
  // past its limit (full() is then true and the file holds every frame before it).
  Status Add(const uint8_t* jpeg, size_t size);
  // Writes the index and the sizes. Further Adds fail.
  Status Close();
  int64_t frames() const;
  bool full() const;

 private:
  struct State;
  explicit AviWriter(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

struct AviInfo {
  double fps = 0;  // from the stream's rate and scale, else the main header's frame time
  int width = 0;
  int height = 0;
  std::string codec;            // the stream's compression, e.g. "MJPG"
  int64_t declared_frames = 0;  // what the headers say; the frames read may be fewer
  int64_t frames = 0;           // frames given to the caller
  bool cut_short = false;       // the file ends inside a chunk (a writer that stopped)
};

// Reads the MJPEG video stream of an AVI file's bytes, handing each frame (its bytes, valid only
// during the call) to `frame`; a frame's error stops the reading and is returned. Errors: not an
// AVI file, no video stream, a video that is not MJPEG, a frame larger than 64 MiB, nesting
// deeper than AVI files have.
using AviFrameSink = std::function<Status(const uint8_t* data, size_t size)>;
Result<AviInfo> ReadAviFile(const std::string& path, const AviFrameSink& frame);
Result<AviInfo> ReadAviBytes(const uint8_t* data, size_t size, const AviFrameSink& frame);

}  // namespace efase::devices
