#pragma once

// Pictures and video files for the reference camera, behind a small interface: JPEG in and out
// (libjpeg-turbo), and a take's video as an MJPEG AVI file (devices/avi.h), written frame by
// frame and read back frame by frame as JPEGs (what a browser shows).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "base/status.h"

namespace efase::devices {

// BGR pixels (width × height × 3 bytes, row after row) as a JPEG of `quality` (1-100).
Result<std::vector<uint8_t>> EncodeJpeg(const uint8_t* bgr, int width, int height, int quality);

// A JPEG's pixels as BGR into `bgr`; `width` and `height` are set. Errors: not a JPEG.
Status DecodeJpeg(const std::vector<uint8_t>& jpeg,
                  std::vector<uint8_t>& bgr,
                  int& width,
                  int& height);

// A JPEG's size from its header alone. Errors: not a JPEG.
Status JpegSize(const std::vector<uint8_t>& jpeg, int& width, int& height);

// Whether a JPEG carries its Huffman tables. Many cameras' MJPEG frames leave them out (the
// standard ones are meant); decoders cope, browsers do not show such a picture.
bool JpegHasHuffmanTables(const uint8_t* jpeg, size_t size);
// Takes a JPEG's Huffman tables out (what such a camera sends); a decoder uses the standard ones.
void StripHuffmanTables(std::vector<uint8_t>& jpeg);

// Writes an MJPEG AVI file a frame at a time.
class VideoFileWriter {
 public:
  // Errors: the file cannot be created, a size or rate out of range.
  static Result<std::unique_ptr<VideoFileWriter>> Create(const std::string& path,
                                                         int width,
                                                         int height,
                                                         double fps);
  virtual ~VideoFileWriter() = default;
  // A BGR frame of the writer's size (other sizes are scaled to it).
  virtual Status Add(const uint8_t* bgr, int width, int height) = 0;
  // A camera's JPEG frame of `width` × `height`: stored as it is when it has the writer's size
  // and its Huffman tables, else decoded and added as pictures are. Errors: as Add, or not a JPEG.
  virtual Status AddJpeg(const std::vector<uint8_t>& jpeg, int width, int height) = 0;
  // Finishes the file (its index); further Adds fail.
  virtual Status Close() = 0;
  virtual int64_t frames() const = 0;
  // The file can hold no more frames (AVI's size limit); it keeps every frame before.
  virtual bool full() const = 0;
};

// The frames of an MJPEG AVI file, each as a JPEG a browser shows (the file's own, or made again
// at `quality` when it has no Huffman tables), and the file's nominal rate.
struct VideoFrames {
  double fps = 0;
  int width = 0;
  int height = 0;
  std::vector<std::vector<uint8_t>> jpegs;
};
Result<VideoFrames> ReadVideoFrames(const std::string& path, int quality = 85);

}  // namespace efase::devices
