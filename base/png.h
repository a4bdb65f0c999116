#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"

namespace efase {

// An RGB picture, 8 bits a channel, rows top to bottom.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  // height × width × 3

  Image(int w, int h, uint8_t gray = 255)
      : width(w), height(h), rgb(static_cast<size_t>(w) * h * 3, gray) {}
  // Sets one pixel; outside the picture does nothing.
  void Set(int x, int y, uint8_t r, uint8_t g, uint8_t b);
  // A 1-pixel line from (x0, y0) to (x1, y1).
  void Line(double x0, double y0, double x1, double y1, uint8_t r, uint8_t g, uint8_t b);
};

// `image` as a PNG file's bytes: 8-bit RGB, each row filtered the way that suits it, deflated by
// zlib at `level` (0-9; 1 is fast and nearly as small on smooth pictures). Errors: an empty or
// inconsistent picture, zlib failing.
Result<std::vector<uint8_t>> EncodePng(const Image& image, int level = 6);

// Writes `image` as a PNG file (EncodePng at level 6).
Status WritePng(const std::string& path, const Image& image);

}  // namespace efase
