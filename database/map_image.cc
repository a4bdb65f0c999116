#include "database/map_image.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace efase::database {
namespace {

constexpr int kMaxSide = 8192;
constexpr int64_t kMaxPixels = int64_t{1} << 24;
constexpr double kMaxSigmaPx = 64;
// The kernel is cut at this many standard deviations (exp(−4.5) ≈ 1 % of the peak).
constexpr double kCutSigmas = 3;
// The brightness scale is the density at this percentile of the lit pixels, which then shows
// at 1 − exp(−1) ≈ 63 % (linear light, ≈ 82 % in sRGB): only the densest cores come close to
// full colour and a lone point's peak still shows; a percentile, not the maximum, so that one
// dense spot does not black out the rest.
constexpr double kPercentile = 0.95;
// Pixels below this density (a share of one kernel's peak) count as background for the
// percentile.
constexpr float kLitDensity = 0.02F;
// OpenCV draws in fixed point with this many fractional bits (sub-pixel polylines).
constexpr int kShift = 4;

const std::array<const char*, kEmotionCount> kEmotionNames = {"neutral", "happy", "angry", "sad"};
constexpr Rgb8 kBackground{14, 16, 24};
constexpr Rgb8 kUnknownColour{255, 255, 255};
constexpr Rgb8 kLegendText{230, 232, 236};
constexpr Rgb8 kTrajectoryColour{235, 235, 240};
constexpr Rgb8 kHighlightColour{80, 255, 140};
constexpr Rgb8 kCasingColour{0, 0, 0};
constexpr double kTrajectoryAlpha = 0.45;

cv::Scalar Bgr(Rgb8 c) { return cv::Scalar(c.b, c.g, c.r); }

float SrgbToLinear(double v) {
  v /= 255.0;
  return static_cast<float>(v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4));
}

// Linear light (0…1) to 8-bit sRGB through a table: the shading loop runs per pixel.
class LinearToSrgb {
 public:
  LinearToSrgb() {
    for (int i = 0; i < kSize; ++i) {
      const double v = static_cast<double>(i) / (kSize - 1);
      const double s = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
      table_[i] = static_cast<uint8_t>(std::lround(std::clamp(s, 0.0, 1.0) * 255));
    }
  }
  uint8_t operator()(float v) const {
    const int i = static_cast<int>(std::clamp(v, 0.0F, 1.0F) * (kSize - 1) + 0.5F);
    return table_[i];
  }

 private:
  static constexpr int kSize = 4096;
  std::array<uint8_t, kSize> table_{};
};

Status CheckInputs(const MapPoints& points, const MapView& view, const MapImageOptions& options) {
  const auto n = static_cast<size_t>(points.coordinates.rows());
  if (points.emotion.size() != n || points.node.size() != n) {
    std::ostringstream out;
    out << "map points: " << n << " coordinates but " << points.emotion.size() << " emotions and "
        << points.node.size() << " nodes; every frame needs one of each";
    return Status::Error(out.str());
  }
  EFASE_RETURN_IF_ERROR(options.Check().WithContext("map image options"));
  if (view.width <= 0 || view.height <= 0 || view.width > kMaxSide || view.height > kMaxSide ||
      int64_t{view.width} * view.height > kMaxPixels) {
    std::ostringstream out;
    out << "map view: a picture of " << view.width << " × " << view.height << " pixels; each side "
        << "must be in 1…" << kMaxSide << " and the total at most " << kMaxPixels << " pixels";
    return Status::Error(out.str());
  }
  const bool finite = std::isfinite(view.x0) && std::isfinite(view.x1) && std::isfinite(view.y0) &&
                      std::isfinite(view.y1);
  if (!finite || !(view.x1 > view.x0) || !(view.y1 > view.y0)) {
    std::ostringstream out;
    out << "map view: the rectangle [" << view.x0 << ", " << view.x1 << "] × [" << view.y0 << ", "
        << view.y1 << "] is empty or not finite; expected x0 < x1 and y0 < y1";
    return Status::Error(out.str());
  }
  return Status::Ok();
}

// Per pixel: the kernel density and the density-weighted sums of the emotion colours (linear
// light), 4 floats a pixel.
struct Accumulator {
  int width = 0, height = 0;
  std::vector<float> sums;  // height × width × {density, r, g, b}
};

// Adds one Gaussian centred at pixel coordinates (px, py), cut at kCutSigmas.
void Splat(double px, double py, double sigma, const std::array<float, 3>& colour, Accumulator* a) {
  const double reach = kCutSigmas * sigma;
  // Pixel c's centre is at c + 0.5.
  const int c0 = std::max(0, static_cast<int>(std::ceil(px - reach - 0.5)));
  const int c1 = std::min(a->width - 1, static_cast<int>(std::floor(px + reach - 0.5)));
  const int r0 = std::max(0, static_cast<int>(std::ceil(py - reach - 0.5)));
  const int r1 = std::min(a->height - 1, static_cast<int>(std::floor(py + reach - 0.5)));
  if (c0 > c1 || r0 > r1) return;
  const double inv = -0.5 / (sigma * sigma);
  const double reach2 = reach * reach;
  // The Gaussian along each axis by recurrence, g(d + 1) = g(d) · exp(inv · (2d + 1)) with that
  // factor growing by exp(2 inv) each pixel: three exponentials an axis instead of one a pixel.
  thread_local std::vector<float> wx, wy;
  thread_local std::vector<double> dx2;
  const auto weights = [&](int lo, int hi, double centre, std::vector<float>& out) {
    out.resize(hi - lo + 1);
    const double d = lo + 0.5 - centre;
    double g = std::exp(inv * d * d);
    double step = std::exp(inv * (2 * d + 1));
    const double growth = std::exp(2 * inv);
    for (int i = 0; i <= hi - lo; ++i, g *= step, step *= growth) out[i] = static_cast<float>(g);
  };
  weights(c0, c1, px, wx);
  weights(r0, r1, py, wy);
  const auto square = [](double v) { return v * v; };
  dx2.resize(c1 - c0 + 1);
  for (int c = c0; c <= c1; ++c) dx2[c - c0] = square(c + 0.5 - px);
  for (int r = r0; r <= r1; ++r) {
    const double dy2 = square(r + 0.5 - py);
    float* row = &a->sums[(static_cast<size_t>(r) * a->width) * 4];
    for (int c = c0; c <= c1; ++c) {
      if (dy2 + dx2[c - c0] > reach2) continue;  // a round kernel, not a box
      const float w = wx[c - c0] * wy[r - r0];
      float* p = row + static_cast<size_t>(c) * 4;
      p[0] += w;
      p[1] += w * colour[0];
      p[2] += w * colour[1];
      p[3] += w * colour[2];
    }
  }
}

Accumulator Accumulate(const MapPoints& points, const MapView& view, double sigma) {
  Accumulator a;
  a.width = view.width;
  a.height = view.height;
  a.sums.assign(static_cast<size_t>(a.width) * a.height * 4, 0.0F);
  std::array<std::array<float, 3>, kEmotionCount + 1> colours{};
  for (int e = -1; e < kEmotionCount; ++e) {
    const Rgb8 c = EmotionColour(e);
    colours[e + 1] = {SrgbToLinear(c.r), SrgbToLinear(c.g), SrgbToLinear(c.b)};
  }
  for (Eigen::Index i = 0; i < points.coordinates.rows(); ++i) {
    const double px = view.PixelX(points.coordinates(i, 0));
    const double py = view.PixelY(points.coordinates(i, 1));
    if (!std::isfinite(px) || !std::isfinite(py)) continue;
    const int e = points.emotion[i];
    Splat(px, py, sigma, colours[e >= 0 && e < kEmotionCount ? e + 1 : 0], &a);
  }
  return a;
}

// The density that shows at 1 − exp(−1) brightness.
double DensityScale(const Accumulator& a) {
  std::vector<float> lit;
  for (size_t i = 0; i < a.sums.size(); i += 4) {
    if (a.sums[i] > kLitDensity) lit.push_back(a.sums[i]);
  }
  if (lit.empty()) return 1;
  const auto k = static_cast<size_t>(kPercentile * static_cast<double>(lit.size() - 1));
  std::nth_element(lit.begin(), lit.begin() + static_cast<std::ptrdiff_t>(k), lit.end());
  return std::max(1e-6, static_cast<double>(lit[k]));
}

// Colour and brightness of every pixel, blended over the background in linear light.
cv::Mat Shade(const Accumulator& a) {
  static const LinearToSrgb kToSrgb;
  const auto inv_scale = static_cast<float>(1 / DensityScale(a));
  const std::array<float, 3> bg = {
      SrgbToLinear(kBackground.r), SrgbToLinear(kBackground.g), SrgbToLinear(kBackground.b)};
  cv::Mat bgr(a.height, a.width, CV_8UC3);
  for (int r = 0; r < a.height; ++r) {
    auto* out = bgr.ptr<uint8_t>(r);
    const float* in = &a.sums[static_cast<size_t>(r) * a.width * 4];
    for (int c = 0; c < a.width; ++c, in += 4, out += 3) {
      const float d = in[0];
      const float lit = d > 0 ? 1 - std::exp(-d * inv_scale) : 0.0F;
      const float mix = d > 0 ? lit / d : 0.0F;  // lit × the mean colour = lit / d × the sums
      out[2] = kToSrgb(bg[0] * (1 - lit) + in[1] * mix);
      out[1] = kToSrgb(bg[1] * (1 - lit) + in[2] * mix);
      out[0] = kToSrgb(bg[2] * (1 - lit) + in[3] * mix);
    }
  }
  return bgr;
}

// OpenCV's fixed-point pixel coordinates: its integer positions are pixel centres. Far-away
// points are clamped (OpenCV clips the lines; the clamp only bends segments far off the picture).
cv::Point ToCv(const MapView& view, double x, double y) {
  const double scale = 1 << kShift;
  const double limit = 1e6;
  const double px = std::clamp(view.PixelX(x) - 0.5, -limit, limit);
  const double py = std::clamp(view.PixelY(y) - 0.5, -limit, limit);
  return {static_cast<int>(std::lround(px * scale)), static_cast<int>(std::lround(py * scale))};
}

// Each node's polylines (its points in map order, broken at non-finite points), nodes in id
// order.
std::map<int64_t, std::vector<std::vector<cv::Point>>> NodePolylines(const MapPoints& points,
                                                                     const MapView& view) {
  std::map<int64_t, std::vector<std::vector<cv::Point>>> lines;
  std::map<int64_t, bool> broken;
  for (Eigen::Index i = 0; i < points.coordinates.rows(); ++i) {
    auto& node_lines = lines[points.node[i]];
    const double x = points.coordinates(i, 0), y = points.coordinates(i, 1);
    if (!std::isfinite(x) || !std::isfinite(y)) {
      broken[points.node[i]] = true;
      continue;
    }
    if (node_lines.empty() || broken[points.node[i]]) node_lines.emplace_back();
    broken[points.node[i]] = false;
    node_lines.back().push_back(ToCv(view, x, y));
  }
  return lines;
}

void DrawTrajectories(const MapPoints& points,
                      const MapView& view,
                      const MapImageOptions& options,
                      cv::Mat* bgr) {
  const auto lines = NodePolylines(points, view);
  const auto highlighted = [&](int64_t node) {
    return std::find(options.highlight.begin(), options.highlight.end(), node) !=
           options.highlight.end();
  };
  if (options.trajectories) {
    cv::Mat overlay = bgr->clone();
    for (const auto& [node, node_lines] : lines) {
      if (highlighted(node)) continue;
      cv::polylines(overlay, node_lines, false, Bgr(kTrajectoryColour), 1, cv::LINE_AA, kShift);
    }
    cv::addWeighted(overlay, kTrajectoryAlpha, *bgr, 1 - kTrajectoryAlpha, 0, *bgr);
  }
  const int bold =
      std::max(2, static_cast<int>(std::lround(std::min(view.width, view.height) / 256.0)));
  for (const auto& [node, node_lines] : lines) {
    if (!highlighted(node) || node_lines.empty()) continue;
    cv::polylines(*bgr, node_lines, false, Bgr(kCasingColour), bold + 2, cv::LINE_AA, kShift);
    cv::polylines(*bgr, node_lines, false, Bgr(kHighlightColour), bold, cv::LINE_AA, kShift);
    const cv::Point start = node_lines.front().front();
    cv::circle(
        *bgr, start, (bold + 3) << kShift, Bgr(kCasingColour), cv::FILLED, cv::LINE_AA, kShift);
    cv::circle(
        *bgr, start, (bold + 2) << kShift, Bgr(kHighlightColour), cv::FILLED, cv::LINE_AA, kShift);
  }
}

// The four emotion colours with their names, top left, on a translucent dark box.
void DrawLegend(cv::Mat* bgr) {
  const double font_scale = std::clamp(std::min(bgr->cols, bgr->rows) / 1280.0, 0.35, 1.2);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  int baseline = 0;
  const cv::Size text = cv::getTextSize("neutral", font, font_scale, 1, &baseline);
  const int line = text.height + baseline + 4;
  const int dot = std::max(3, text.height / 2);
  const int pad = 6;
  const cv::Rect box(pad, pad, 2 * pad + 3 * dot + text.width, 2 * pad + kEmotionCount * line - 4);
  const cv::Rect clipped = box & cv::Rect(0, 0, bgr->cols, bgr->rows);
  if (clipped.area() > 0) {
    cv::Mat region = (*bgr)(clipped);
    cv::Mat dark(region.size(), region.type(), Bgr(kBackground));
    cv::addWeighted(dark, 0.7, region, 0.3, 0, region);
  }
  for (int e = 0; e < kEmotionCount; ++e) {
    const int y = box.y + pad + e * line + text.height;
    const cv::Point centre(box.x + pad + dot, y - text.height / 2);
    cv::circle(*bgr, centre, dot, Bgr(EmotionColour(e)), cv::FILLED, cv::LINE_AA);
    cv::putText(*bgr,
                kEmotionNames[e],
                cv::Point(box.x + pad + 3 * dot, y),
                font,
                font_scale,
                Bgr(kLegendText),
                1,
                cv::LINE_AA);
  }
}

Result<cv::Mat> RenderBgr(const MapPoints& points,
                          const MapView& view,
                          const MapImageOptions& options) {
  EFASE_RETURN_IF_ERROR(CheckInputs(points, view, options));
  cv::Mat bgr = Shade(Accumulate(points, view, options.sigma_px));
  if (options.trajectories || !options.highlight.empty()) {
    DrawTrajectories(points, view, options, &bgr);
  }
  if (options.legend) DrawLegend(&bgr);
  return bgr;
}

}  // namespace

int EmotionIndex(const std::string& emotion) {
  for (int e = 0; e < kEmotionCount; ++e) {
    if (emotion == kEmotionNames[e]) return e;
  }
  return -1;
}

Rgb8 EmotionColour(int emotion) {
  // Distinct at a glance and pleasant on a dark background.
  static constexpr std::array<Rgb8, kEmotionCount> kColours = {{
      {200, 204, 212},  // neutral: light gray
      {255, 196, 40},   // happy: yellow-orange
      {235, 60, 55},    // angry: red
      {60, 135, 245},   // sad: blue
  }};
  return emotion >= 0 && emotion < kEmotionCount ? kColours[emotion] : kUnknownColour;
}

double MapView::PixelX(double x) const { return (x - x0) / (x1 - x0) * width; }
double MapView::PixelY(double y) const { return (y1 - y) / (y1 - y0) * height; }
double MapView::MapX(double column) const { return column / width * (x1 - x0) + x0; }
double MapView::MapY(double row) const { return y1 - row / height * (y1 - y0); }

MapView FitView(const Embedding& coordinates, int width, int height, double margin) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double lo_x = kInf, lo_y = kInf, hi_x = -kInf, hi_y = -kInf;
  for (Eigen::Index i = 0; i < coordinates.rows(); ++i) {
    const double x = coordinates(i, 0), y = coordinates(i, 1);
    if (!std::isfinite(x) || !std::isfinite(y)) continue;
    lo_x = std::min(lo_x, x);
    hi_x = std::max(hi_x, x);
    lo_y = std::min(lo_y, y);
    hi_y = std::max(hi_y, y);
  }
  double span_x = 1, span_y = 1, centre_x = 0, centre_y = 0;
  if (lo_x <= hi_x) {
    centre_x = 0.5 * (lo_x + hi_x);
    centre_y = 0.5 * (lo_y + hi_y);
    const double extent = std::max(hi_x - lo_x, hi_y - lo_y);
    if (extent > 0) {
      const double pad = 2 * std::max(0.0, margin) * extent;
      span_x = hi_x - lo_x + pad;
      span_y = hi_y - lo_y + pad;
    }
  }
  // Map units a pixel: the larger of the two needs, so both spans fit at equal scale.
  const double w = std::max(1, width), h = std::max(1, height);
  const double unit = std::max(span_x / w, span_y / h);
  MapView view;
  view.width = width;
  view.height = height;
  view.x0 = centre_x - 0.5 * unit * w;
  view.x1 = centre_x + 0.5 * unit * w;
  view.y0 = centre_y - 0.5 * unit * h;
  view.y1 = centre_y + 0.5 * unit * h;
  return view;
}

Status MapImageOptions::Check() const {
  if (!(sigma_px > 0) || !(sigma_px <= kMaxSigmaPx)) {
    std::ostringstream out;
    out << "sigma_px must be in (0, " << kMaxSigmaPx << "], found " << sigma_px;
    return Status::Error(out.str());
  }
  return Status::Ok();
}

Result<Image> RenderMap(const MapPoints& points,
                        const MapView& view,
                        const MapImageOptions& options) {
  Result<cv::Mat> bgr = RenderBgr(points, view, options);
  if (!bgr.ok()) return bgr.status();
  Image image(view.width, view.height, 0);
  cv::Mat rgb(view.height, view.width, CV_8UC3, image.rgb.data());
  cv::cvtColor(*bgr, rgb, cv::COLOR_BGR2RGB);
  return image;
}

Result<std::vector<uint8_t>> RenderMapPng(const MapPoints& points,
                                          const MapView& view,
                                          const MapImageOptions& options) {
  Result<Image> image = RenderMap(points, view, options);
  if (!image.ok()) return image.status();
  // Level 1: the map is mostly smooth gradients; higher levels cost time for a few percent.
  Result<std::vector<uint8_t>> png = EncodePng(*image, 1);
  if (!png.ok()) return png.status().WithContext("map image");
  return png;
}

}  // namespace efase::database
