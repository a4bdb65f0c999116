#pragma once

// Simple time-series pictures (PNG): bands stacked top to bottom, each holding traces drawn to
// one shared vertical scale, with shaded spans and vertical marks across the whole picture.

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"

namespace efase {

struct PlotColor {
  uint8_t r = 0, g = 0, b = 0;
};

struct PlotTrace {
  std::vector<double> values;  // one per sample; NaN leaves a hole in the line
  PlotColor color;
};

// A shaded interval of samples, first..last inclusive.
struct PlotSpan {
  double first = 0, last = 0;
  PlotColor color;
};

struct PlotBand {
  std::vector<PlotTrace> traces;  // scaled together to fill the band
  std::vector<PlotSpan> spans;    // shaded in this band only
  double min_range = 0;           // the vertical scale covers at least this much
};

struct Plot {
  int width = 1000;
  int band_height = 160;
  double samples = 0;  // the x axis: 0..samples-1; 0: the longest trace
  std::vector<PlotBand> bands;
  std::vector<PlotSpan> spans;  // shaded across every band
  std::vector<double> marks;    // gray vertical lines at these sample positions
};

// Draws `plot` into a PNG file. Errors: no bands, fewer than two samples, the file.
Status WritePlot(const std::string& path, const Plot& plot);

}  // namespace efase
