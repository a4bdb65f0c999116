#pragma once

// Pictures of a phoneme-Isomap: a Gaussian-kernel point rendering (each embedded frame adds a
// Gaussian to the pixels around it; colour from the frames' emotions, brightness from their
// density), with motion-node trajectories drawn over it as polylines. Written as PNG. OpenCV is
// private to map_image.cc.

#include <cstdint>
#include <string>
#include <vector>

#include "base/png.h"
#include "base/status.h"
#include "database/isomap.h"

namespace efase::database {

// The paper's four emotions, in this order everywhere a map speaks of them.
inline constexpr int kEmotionCount = 4;
// "neutral", "happy", "angry", "sad"; -1 for anything else.
int EmotionIndex(const std::string& emotion);
// The colour of each emotion on maps, 8-bit sRGB: neutral light gray, happy yellow-orange,
// angry red, sad blue.
struct Rgb8 {
  uint8_t r = 0, g = 0, b = 0;
};
Rgb8 EmotionColour(int emotion);

// Where a map's coordinates land in its picture: the rectangle [x0, x1] × [y0, y1] of map
// coordinates fills width × height pixels; map y grows upwards, pixel rows downwards. Pixel
// (column c, row r) has its centre at map ((c + 0.5) / width · (x1 − x0) + x0,
// y1 − (r + 0.5) / height · (y1 − y0)).
//
// The conversions are continuous: pixel column c covers [c, c + 1), so PixelX(x0) = 0,
// PixelX(x1) = width and MapX(c + 0.5) is the centre of column c (rows likewise, from y1 down).
// They are exact inverses of each other.
struct MapView {
  double x0 = 0, y0 = 0, x1 = 1, y1 = 1;
  int width = 512, height = 512;
  double PixelX(double x) const;  // map → pixel column (continuous)
  double PixelY(double y) const;
  double MapX(double column) const;  // pixel → map
  double MapY(double row) const;
};

// The view that shows every point with `margin` (share of the larger extent) around them, with
// equal scale on both axes (the picture is not stretched), width × height pixels. A single
// point or an empty set gets a unit square around it (around the origin for an empty set), and
// so do points that all coincide; the square (or the points' box with its margin) is centred and
// widened along one axis to the picture's aspect ratio. Non-finite rows are ignored.
MapView FitView(const Embedding& coordinates,
                int width = 512,
                int height = 512,
                double margin = 0.06);

struct MapImageOptions {
  double sigma_px = 2.5;       // the Gaussian's standard deviation in pixels; in (0, 64]
  bool trajectories = true;    // draw every node's trajectory (thin, translucent)
  std::vector<int> highlight;  // nodes (indices into MapPoints::node values) drawn bold
  bool legend = true;          // the emotion colours in a corner
  Status Check() const;
};

// What is drawn: one entry per embedded frame, in the map's point order.
struct MapPoints {
  Embedding coordinates;     // n × 2
  std::vector<int> emotion;  // n, EmotionIndex values (−1, or any other value, drawn white)
  // n: which node the frame belongs to (any integer id); frames of one node appear in their
  // time order, and consecutive points of the same node are joined by its trajectory.
  std::vector<int64_t> node;
};

// Renders the map as an RGB PNG (bytes of the file). Each point adds a Gaussian of sigma_px
// (cut at 3 sigma) to the pixels around it; a pixel's colour is the density-weighted mean colour
// of its points' emotions, its brightness grows with the density (1 − exp(−density / scale),
// the scale from the 95th percentile of the picture's densities) over a dark background.
// Trajectories join each node's consecutive points (broken at a non-finite point, which is not
// drawn); highlighted nodes are bold and opaque, with a dot at their first point.
// Errors: sizes that do not match, options that fail Check(), a view of zero or negative size
// (or non-finite, or larger than 8192 pixels a side or 16,777,216 pixels in all).
// Thread-safe (no shared state).
Result<std::vector<uint8_t>> RenderMapPng(const MapPoints& points,
                                          const MapView& view,
                                          const MapImageOptions& options = {});

// The same picture as raw pixels (what RenderMapPng encodes), for tests and for callers that
// compose pictures. Same errors.
Result<Image> RenderMap(const MapPoints& points,
                        const MapView& view,
                        const MapImageOptions& options = {});

}  // namespace efase::database
