#include "base/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>

#include <ft2build.h>
#include FT_FREETYPE_H

#include "base/png.h"

namespace efase {
namespace {

constexpr int kTitlePx = 16;    // the title's font size, pixels
constexpr int kTextPx = 12;     // ticks, axis labels and legends
constexpr int kLeft = 80;       // the band label (rotated) and the value ticks
constexpr int kRightPad = 18;   // room for the last time tick's label
constexpr int kAxisStrip = 42;  // time ticks and the time axis' label under the last band
constexpr int kLegendRow = 16;  // one legend entry
constexpr int kSwatch = 18;     // a legend line's length
constexpr int kMinPlotWidth = 100;
constexpr int kMinBandHeight = 40;
const PlotColor kInk{30, 30, 30};
const PlotColor kFrame{120, 120, 120};
const PlotColor kMark{200, 200, 200};

// Unicode code points of UTF-8 `text`; a malformed byte becomes U+FFFD.
std::vector<char32_t> DecodeUtf8(const std::string& text) {
  std::vector<char32_t> out;
  for (size_t i = 0; i < text.size();) {
    const auto b = static_cast<unsigned char>(text[i]);
    const int n = b < 0x80 ? 0 : (b >> 5) == 6 ? 1 : (b >> 4) == 14 ? 2 : (b >> 3) == 30 ? 3 : -1;
    char32_t c = n == 0 ? b : n == 1 ? (b & 0x1f) : n == 2 ? (b & 0x0f) : (b & 0x07);
    bool ok = n >= 0 && i + static_cast<size_t>(n) < text.size() + (n == 0 ? 1 : 0);
    for (int k = 1; ok && k <= n; ++k) {
      const auto f = static_cast<unsigned char>(text[i + static_cast<size_t>(k)]);
      ok = (f >> 6) == 2;
      c = (c << 6) | (f & 0x3f);
    }
    out.push_back(ok ? c : 0xfffd);
    i += ok ? static_cast<size_t>(n) + 1 : 1;
  }
  return out;
}

// A line of text as 8-bit coverage, rows top to bottom.
struct Mask {
  int width = 0, height = 0;
  std::vector<uint8_t> alpha;  // height × width
};

// One FreeType library and face: each WritePlot opens its own, so that calls on several
// threads share nothing.
class Font {
 public:
  // Null, with `error` saying why, when the file does not load.
  static std::unique_ptr<Font> Open(const std::string& path, std::string& error) {
    std::unique_ptr<Font> font(new Font);
    if (FT_Init_FreeType(&font->library_) != 0) {
      error = "FreeType did not start";
      return nullptr;
    }
    const FT_Error e = FT_New_Face(font->library_, path.c_str(), 0, &font->face_);
    if (e != 0) {
      font->face_ = nullptr;
      std::error_code ec;
      error = path + (std::filesystem::exists(path, ec)
                          ? ": FreeType cannot read the font (error " + std::to_string(e) + ")"
                          : ": no such font file");
      return nullptr;
    }
    return font;
  }
  ~Font() {
    if (face_ != nullptr) FT_Done_Face(face_);
    if (library_ != nullptr) FT_Done_FreeType(library_);
  }
  Font(const Font&) = delete;
  Font& operator=(const Font&) = delete;

  Mask Render(const std::string& text, int px) const;

 private:
  Font() = default;
  FT_Library library_ = nullptr;
  FT_Face face_ = nullptr;
};

Mask Font::Render(const std::string& text, int px) const {
  Mask m;
  if (FT_Set_Pixel_Sizes(face_, 0, static_cast<FT_UInt>(px)) != 0) return m;
  const int ascender = static_cast<int>(face_->size->metrics.ascender >> 6);
  m.height = std::max(0, ascender - static_cast<int>(face_->size->metrics.descender >> 6));
  struct Glyph {
    int x = 0, y = 0, w = 0, h = 0;
    std::vector<uint8_t> bits;
  };
  std::vector<Glyph> glyphs;
  FT_Pos pen = 0;
  FT_UInt previous = 0;
  for (char32_t c : DecodeUtf8(text)) {
    const FT_UInt index = FT_Get_Char_Index(face_, c);
    if (previous != 0 && FT_HAS_KERNING(face_)) {
      FT_Vector k;
      if (FT_Get_Kerning(face_, previous, index, FT_KERNING_DEFAULT, &k) == 0) pen += k.x;
    }
    previous = index;
    // Outlines only, rendered as 8-bit coverage: a font's embedded bitmaps may be 1-bit or
    // colour, which this mask does not read.
    if (FT_Load_Glyph(face_, index, FT_LOAD_RENDER | FT_LOAD_NO_BITMAP | FT_LOAD_TARGET_NORMAL) !=
        0) {
      continue;
    }
    const FT_GlyphSlot slot = face_->glyph;
    const FT_Bitmap& b = slot->bitmap;
    if (b.pixel_mode != FT_PIXEL_MODE_GRAY) {
      pen += slot->advance.x;
      continue;
    }
    Glyph g{static_cast<int>(pen >> 6) + slot->bitmap_left,
            ascender - slot->bitmap_top,
            static_cast<int>(b.width),
            static_cast<int>(b.rows),
            {}};
    for (int y = 0; y < g.h; ++y) {
      // Rows run downwards whatever the sign of the pitch (upwards-flowing bitmaps start at the
      // last row).
      const ptrdiff_t pitch = std::abs(b.pitch);
      const unsigned char* row = b.buffer + (b.pitch >= 0 ? y : g.h - 1 - y) * pitch;
      g.bits.insert(g.bits.end(), row, row + g.w);
    }
    m.width = std::max(m.width, g.x + g.w);
    glyphs.push_back(std::move(g));
    pen += slot->advance.x;
  }
  m.width = std::max(m.width, static_cast<int>(pen >> 6));
  m.alpha.assign(static_cast<size_t>(m.width) * m.height, 0);
  for (const Glyph& g : glyphs) {
    for (int y = 0; y < g.h; ++y) {
      for (int x = 0; x < g.w; ++x) {
        const int mx = g.x + x, my = g.y + y;
        if (mx < 0 || my < 0 || mx >= m.width || my >= m.height) continue;
        uint8_t& a = m.alpha[static_cast<size_t>(my) * m.width + mx];
        a = std::max(a, g.bits[static_cast<size_t>(y) * g.w + x]);
      }
    }
  }
  return m;
}

// The picture being drawn, with its font (null: no text).
struct Canvas {
  Image img;
  const Font* font = nullptr;

  void Fill(int x0, int y0, int x1, int y1, PlotColor c) {
    for (int y = std::max(0, y0); y < std::min(img.height, y1); ++y) {
      for (int x = std::max(0, x0); x < std::min(img.width, x1); ++x) img.Set(x, y, c.r, c.g, c.b);
    }
  }
  void Line(double x0, double y0, double x1, double y1, PlotColor c) {
    img.Line(x0, y0, x1, y1, c.r, c.g, c.b);
  }
  void Blend(int x, int y, PlotColor c, uint8_t a) {
    if (a == 0 || x < 0 || y < 0 || x >= img.width || y >= img.height) return;
    uint8_t* p = img.rgb.data() + (static_cast<size_t>(y) * img.width + x) * 3;
    const uint8_t to[3] = {c.r, c.g, c.b};
    for (int k = 0; k < 3; ++k) p[k] = static_cast<uint8_t>(p[k] + (to[k] - p[k]) * a / 255);
  }
  int TextWidth(const std::string& s, int px) const {
    return font == nullptr || s.empty() ? 0 : font->Render(s, px).width;
  }
  // `s` placed so that the point (x, y) sits at fraction (ax, ay) of its box, measured from the
  // box's left and top; `up`: turned a quarter left, read bottom to top.
  void Text(const std::string& s,
            int px,
            double x,
            double y,
            double ax,
            double ay,
            PlotColor c,
            bool up = false) {
    if (font == nullptr || s.empty()) return;
    const Mask m = font->Render(s, px);
    const int w = up ? m.height : m.width, h = up ? m.width : m.height;
    const int x0 = static_cast<int>(std::lround(x - ax * w));
    const int y0 = static_cast<int>(std::lround(y - ay * h));
    for (int j = 0; j < m.height; ++j) {
      for (int i = 0; i < m.width; ++i) {
        const uint8_t a = m.alpha[static_cast<size_t>(j) * m.width + i];
        if (up) {
          Blend(x0 + j, y0 + m.width - 1 - i, c, a);
        } else {
          Blend(x0 + i, y0 + j, c, a);
        }
      }
    }
  }
};

// The round step (1, 2 or 5 × 10ⁿ) at least `raw`.
double NiceStep(double raw) {
  if (!(raw > 0)) return 1;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double m = raw / p;
  return (m <= 1 + 1e-9 ? 1 : m <= 2 + 1e-9 ? 2 : m <= 5 + 1e-9 ? 5 : 10) * p;
}

// `v` with as many decimals as `step` needs.
std::string TickText(double v, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  if (std::abs(v) < step * 1e-6) v = 0;
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, v);
  return buffer;
}

// Where everything goes, pixels.
struct Layout {
  double samples = 0;
  int left = kLeft, right = 0;  // the curves' columns
  int top = 0, bottom = 0;      // the first band's top, the last band's bottom
  int legend_x = 0;             // the bands' legends
  std::vector<std::pair<std::string, PlotColor>> span_names;  // the span legend, in order
  std::vector<std::pair<int, int>> span_at;                   // each name's x, row
  int span_rows = 0;
  size_t marks_entry = std::numeric_limits<size_t>::max();  // the marks' entry, if any
  double XOf(double i) const { return left + i / (samples - 1) * (right - left); }
  int BandTop(const Plot& p, size_t k) const { return top + static_cast<int>(k) * p.band_height; }
};

// The span legend's entries (the named spans, once each, and the marks) flowed into rows.
void PlaceSpanNames(const Plot& plot, const Canvas& canvas, Layout& at) {
  auto add = [&](const PlotSpan& s) {
    if (s.name.empty()) return;
    for (const auto& [name, color] : at.span_names) {
      if (name == s.name) return;
    }
    at.span_names.push_back({s.name, s.color});
  };
  for (const PlotSpan& s : plot.spans) add(s);
  if (!plot.marks.empty() && !plot.marks_name.empty()) {
    at.marks_entry = at.span_names.size();
    at.span_names.push_back({plot.marks_name, kMark});
  }
  for (const PlotBand& b : plot.bands) {
    for (const PlotSpan& s : b.spans) add(s);
  }
  int x = at.left;
  for (const auto& [name, color] : at.span_names) {
    const int w = 20 + canvas.TextWidth(name, kTextPx) + 16;
    if (x > at.left && x + w > plot.width) x = at.left, ++at.span_rows;
    if (at.span_rows == 0) at.span_rows = 1;
    at.span_at.push_back({x, at.span_rows - 1});
    x += w;
  }
}

Result<Layout> Arrange(const std::string& path, const Plot& plot, const Canvas& canvas) {
  Layout at;
  at.samples = plot.samples;
  int legend = 0;
  for (const PlotBand& b : plot.bands) {
    for (const PlotTrace& t : b.traces) {
      at.samples = std::max(at.samples, static_cast<double>(t.values.size()));
      if (!t.name.empty())
        legend = std::max(legend, kSwatch + 12 + canvas.TextWidth(t.name, kTextPx));
    }
  }
  if (at.samples < 2) return Status::Error(path + ": a plot needs at least two samples");
  legend = std::min(legend, plot.width / 3);
  at.right = plot.width - kRightPad - legend;
  at.legend_x = at.right + 12;
  if (at.right - at.left < kMinPlotWidth || plot.band_height < kMinBandHeight) {
    return Status::Error(path + ": a plot of width " + std::to_string(plot.width) +
                         " and band height " + std::to_string(plot.band_height) +
                         " leaves no room for its curves (at least " +
                         std::to_string(kMinPlotWidth) + " × " + std::to_string(kMinBandHeight) +
                         " pixels beside the axes and legend)");
  }
  at.top = plot.title.empty() ? 12 : 32;
  at.bottom = at.top + plot.band_height * static_cast<int>(plot.bands.size());
  PlaceSpanNames(plot, canvas, at);
  return at;
}

void Shade(Canvas& canvas, const Layout& at, const PlotSpan& s, int y0, int y1) {
  const int x0 = static_cast<int>(std::floor(at.XOf(s.first - 0.5)));
  const int x1 = std::max(x0 + 1, static_cast<int>(std::ceil(at.XOf(s.last + 0.5))));
  canvas.Fill(std::max(x0, at.left), y0, std::min(x1, at.right + 1), y1, s.color);
}

// A band's curves, its frame, its value ticks and its label.
void DrawBand(Canvas& canvas, const Plot& plot, const Layout& at, size_t k) {
  const PlotBand& band = plot.bands[k];
  const int top = at.BandTop(plot, k), bottom = top + plot.band_height;
  canvas.Line(at.left, top, at.right, top, kFrame);
  canvas.Line(at.left, top, at.left, bottom, kFrame);
  canvas.Line(at.right, top, at.right, bottom, kFrame);
  const std::string label = band.unit.empty() ? band.label : band.label + " (" + band.unit + ")";
  canvas.Text(label, kTextPx, 4, 0.5 * (top + bottom), 0, 0.5, kInk, true);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const PlotTrace& t : band.traces) {
    for (double v : t.values) {
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
    }
  }
  if (!(hi >= lo)) return;
  if (hi - lo < band.min_range) {
    const double mid = 0.5 * (hi + lo);
    lo = mid - 0.5 * band.min_range;
    hi = mid + 0.5 * band.min_range;
  }
  const double span = std::max(hi - lo, 1e-6);
  auto y_of = [&](double v) {
    return top + plot.band_height * 0.9 - (v - lo) / span * plot.band_height * 0.8;
  };
  const double step = NiceStep(span / 4);
  // Counted, not stepped: a step too small to change a large value would never end the loop.
  const double first = std::ceil((lo - 0.1 * span) / step) * step;
  for (int i = 0; i < 64 && first + i * step <= hi + 0.1 * span; ++i) {
    const double v = first + i * step;
    const double y = y_of(v);
    if (y < top + 7 || y > bottom - 7) continue;
    canvas.Line(at.left - 4, y, at.left, y, kFrame);
    canvas.Text(TickText(v, step), kTextPx, at.left - 6, y, 1, 0.5, kInk);
  }
  for (const PlotTrace& t : band.traces) {
    for (size_t i = 1; i < t.values.size(); ++i) {
      if (!std::isfinite(t.values[i - 1]) || !std::isfinite(t.values[i])) continue;
      canvas.Line(at.XOf(static_cast<double>(i - 1)),
                  y_of(t.values[i - 1]),
                  at.XOf(static_cast<double>(i)),
                  y_of(t.values[i]),
                  t.color);
    }
  }
}

// The named traces of band `k`, a line of each one's colour before its name, as many as fit.
void DrawLegend(Canvas& canvas, const Plot& plot, const Layout& at, size_t k) {
  int y = at.BandTop(plot, k) + 6;
  for (const PlotTrace& t : plot.bands[k].traces) {
    if (t.name.empty()) continue;
    if (y + kLegendRow > at.BandTop(plot, k) + plot.band_height) break;
    const int mid = y + kLegendRow / 2;
    canvas.Fill(at.legend_x, mid - 1, at.legend_x + kSwatch, mid + 2, t.color);
    canvas.Text(t.name, kTextPx, at.legend_x + kSwatch + 6, mid, 0, 0.5, kInk);
    y += kLegendRow;
  }
}

// The time axis under the last band: ticks at round seconds (frames without a rate).
void DrawTimeAxis(Canvas& canvas, const Plot& plot, const Layout& at) {
  const double per_unit = plot.sample_rate > 0 ? plot.sample_rate : 1.0;
  const double length = (at.samples - 1) / per_unit;
  const int most = std::max(2, (at.right - at.left) / 70);
  double step = NiceStep(length / most);
  if (plot.sample_rate <= 0) step = std::max(step, 1.0);
  canvas.Line(at.left, at.bottom, at.right, at.bottom, kFrame);
  for (double t = 0; t <= length + step * 1e-9; t += step) {
    const double x = at.XOf(t * per_unit);
    canvas.Line(x, at.bottom, x, at.bottom + 4, kFrame);
    canvas.Text(TickText(t, step), kTextPx, x, at.bottom + 6, 0.5, 0, kInk);
  }
  canvas.Text(plot.sample_rate > 0 ? "time (s)" : "frame",
              kTextPx,
              0.5 * (at.left + at.right),
              at.bottom + 23,
              0.5,
              0,
              kInk);
  for (size_t i = 0; i < at.span_names.size(); ++i) {
    const int x = at.span_at[i].first;
    const int y = at.bottom + kAxisStrip + at.span_at[i].second * 20;
    if (i == at.marks_entry) {  // a mark, not a shade
      canvas.Fill(x + 6, y + 3, x + 8, y + 14, kMark);
    } else {
      canvas.Fill(x, y + 3, x + 14, y + 14, kFrame);
      canvas.Fill(x + 1, y + 4, x + 13, y + 13, at.span_names[i].second);
    }
    canvas.Text(at.span_names[i].first, kTextPx, x + 20, y + 8.5, 0, 0.5, kInk);
  }
}

}  // namespace

std::string DefaultPlotFont() {
  const char* env = std::getenv("EFASE_PLOT_FONT");
  return env != nullptr && *env != '\0' ? env : "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
}

Status CheckPlotFont(const std::string& font_path) {
  std::string error;
  if (Font::Open(font_path.empty() ? DefaultPlotFont() : font_path, error) != nullptr)
    return Status::Ok();
  return Status::Error(error +
                       "; plots are written without text (install fonts-dejavu-core, or set "
                       "EFASE_PLOT_FONT to a TrueType font)");
}

Status WritePlot(const std::string& path, const Plot& plot) {
  if (plot.bands.empty()) return Status::Error(path + ": a plot without bands");
  std::string font_error;
  const std::unique_ptr<Font> font =
      Font::Open(plot.font_path.empty() ? DefaultPlotFont() : plot.font_path, font_error);
  Canvas canvas{Image(1, 1), font.get()};
  Result<Layout> arranged = Arrange(path, plot, canvas);
  if (!arranged.ok()) return arranged.status();
  const Layout& at = arranged.value();
  canvas.img = Image(plot.width, at.bottom + kAxisStrip + at.span_rows * 20 + 4);
  for (const PlotSpan& s : plot.spans) Shade(canvas, at, s, at.top, at.bottom);
  for (size_t k = 0; k < plot.bands.size(); ++k) {
    const int top = at.BandTop(plot, k);
    for (const PlotSpan& s : plot.bands[k].spans) Shade(canvas, at, s, top, top + plot.band_height);
  }
  for (double m : plot.marks) {
    if (m >= 0 && m <= at.samples - 1) canvas.Line(at.XOf(m), at.top, at.XOf(m), at.bottom, kMark);
  }
  for (size_t k = 0; k < plot.bands.size(); ++k) {
    DrawBand(canvas, plot, at, k);
    DrawLegend(canvas, plot, at, k);
  }
  DrawTimeAxis(canvas, plot, at);
  canvas.Text(plot.title, kTitlePx, at.left, 8, 0, 0, kInk);
  return WritePng(path, canvas.img);
}

}  // namespace efase
