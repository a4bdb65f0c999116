#include "base/plot.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "base/png.h"

namespace efase {

Status WritePlot(const std::string& path, const Plot& plot) {
  if (plot.bands.empty()) return Status::Error(path + ": a plot without bands");
  double samples = plot.samples;
  for (const PlotBand& b : plot.bands) {
    for (const PlotTrace& t : b.traces)
      samples = std::max(samples, static_cast<double>(t.values.size()));
  }
  if (samples < 2) return Status::Error(path + ": a plot needs at least two samples");
  const int height = plot.band_height * static_cast<int>(plot.bands.size());
  Image img(plot.width, height);
  auto x_of = [&](double i) { return i / (samples - 1) * (plot.width - 1); };
  auto shade = [&](const PlotSpan& s, int y0, int y1) {
    const int x0 = static_cast<int>(std::floor(x_of(s.first - 0.5)));
    const int x1 = std::max(x0 + 1, static_cast<int>(std::ceil(x_of(s.last + 0.5))));
    for (int x = std::max(0, x0); x < std::min(plot.width, x1); ++x) {
      for (int y = y0; y < y1; ++y) img.Set(x, y, s.color.r, s.color.g, s.color.b);
    }
  };
  for (const PlotSpan& s : plot.spans) shade(s, 0, height);
  for (size_t k = 0; k < plot.bands.size(); ++k) {
    const int top = static_cast<int>(k) * plot.band_height;
    for (const PlotSpan& s : plot.bands[k].spans) shade(s, top, top + plot.band_height);
  }
  for (double m : plot.marks) img.Line(x_of(m), 0, x_of(m), height - 1, 200, 200, 200);
  for (size_t k = 0; k < plot.bands.size(); ++k) {
    const PlotBand& band = plot.bands[k];
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const PlotTrace& t : band.traces) {
      for (double v : t.values) {
        if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
      }
    }
    if (!(hi >= lo)) continue;
    if (hi - lo < band.min_range) {
      const double mid = 0.5 * (hi + lo);
      lo = mid - 0.5 * band.min_range;
      hi = mid + 0.5 * band.min_range;
    }
    const double span = std::max(hi - lo, 1e-6);
    const double top = static_cast<double>(k) * plot.band_height;
    auto y_of = [&](double v) {
      return top + plot.band_height * 0.9 - (v - lo) / span * plot.band_height * 0.8;
    };
    if (k > 0) img.Line(0, top, plot.width - 1, top, 120, 120, 120);
    for (const PlotTrace& t : band.traces) {
      for (size_t i = 1; i < t.values.size(); ++i) {
        if (!std::isfinite(t.values[i - 1]) || !std::isfinite(t.values[i])) continue;
        img.Line(x_of(static_cast<double>(i - 1)),
                 y_of(t.values[i - 1]),
                 x_of(static_cast<double>(i)),
                 y_of(t.values[i]),
                 t.color.r,
                 t.color.g,
                 t.color.b);
      }
    }
  }
  return WritePng(path, img);
}

}  // namespace efase
