#pragma once

// Time-series pictures (PNG) for people to read: a title on top, bands stacked below it, each
// holding traces drawn to one shared vertical scale with a labelled vertical axis, a time axis
// in seconds under the last band, a legend naming each trace beside its band, shaded spans
// (named ones listed under the time axis) and vertical marks across the whole picture.
//
// Text is drawn with FreeType in DejaVu Sans (Debian's fonts-dejavu-core). When the font cannot
// be loaded, WritePlot still writes the picture, with the same layout, curves, axes, ticks and
// legend swatches but without any text: a picture is then better than a failed evaluation or
// import. CheckPlotFont() tells whether text will be drawn, so that a command can warn once.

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
  std::string name;  // in the legend beside the band, e.g. "captured LLO_C y"; empty: not listed
};

// A shaded interval of samples, first..last inclusive.
struct PlotSpan {
  double first = 0, last = 0;
  PlotColor color;
  std::string name;  // in the legend under the time axis (once per name); empty: not listed
};

struct PlotBand {
  std::vector<PlotTrace> traces;  // scaled together to fill the band
  std::vector<PlotSpan> spans;    // shaded in this band only
  double min_range = 0;           // the vertical scale covers at least this much, in `unit`
  std::string label;              // the vertical axis' label, e.g. "LLO_C y"
  std::string unit;               // the values' unit, e.g. "mm" or "°"; shown after the label
};

// The font WritePlot uses when Plot::font_path is empty: $EFASE_PLOT_FONT when set, else
// /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf.
std::string DefaultPlotFont();

struct Plot {
  int width = 1000;        // the whole picture, pixels (the legend and axes take a part of it)
  int band_height = 160;   // pixels per band
  double samples = 0;      // the x axis: 0..samples-1; 0: the longest trace
  double sample_rate = 0;  // samples per second: the time axis is labelled in seconds; 0: frames
  std::string title;       // e.g. "take s001_happy: lower lip and cheek, captured vs synthesized"
  std::vector<PlotBand> bands;
  std::vector<PlotSpan> spans;  // shaded across every band
  std::vector<double> marks;    // gray vertical lines at these sample positions
  std::string marks_name;       // the marks' entry in the span legend; empty: not listed
  std::string font_path;        // a TrueType font; empty: DefaultPlotFont()
};

// Ok when `font_path` (empty: DefaultPlotFont()) loads, so that WritePlot draws text; otherwise
// an error naming the file, what FreeType said, and the fix.
Status CheckPlotFont(const std::string& font_path = "");

// Draws `plot` into a PNG file of plot.width × (title + bands × band_height + time axis + span
// legend) pixels; without text when the font does not load (see the top of this file). Thread-
// safe: each call opens its own font. Errors: no bands, fewer than two samples, a width or band
// height too small for the axes, the file.
Status WritePlot(const std::string& path, const Plot& plot);

}  // namespace efase
