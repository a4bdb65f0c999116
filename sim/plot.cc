#include "sim/plot.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "base/png.h"
#include "sim/face.h"
#include "sim/phones.h"

namespace efase::sim {
namespace {

constexpr int kWidth = 1000, kHeight = 480, kBands = 3;

// Per frame: inner-lip opening, chin drop, mouth width (mm).
std::array<std::vector<double>, kBands> Traces(const FloatBuffer& clean) {
  const FaceModel& face = DefaultFace();
  const size_t m = face.markers.size();
  const int ul = face.upper_inner_lip, ll = face.lower_inner_lip;
  const int chin = face.Index("CHIN_C"), left = face.Index("LC_L"), right = face.Index("LC_R");
  std::array<std::vector<double>, kBands> t;
  for (size_t f = 0; f * m * 3 < clean.size(); ++f) {
    const float* p = clean.data() + f * m * 3;
    t[0].push_back(p[3 * ul + 1] - p[3 * ll + 1]);
    t[1].push_back(-p[3 * chin + 1]);
    t[2].push_back(p[3 * left] - p[3 * right]);
  }
  return t;
}

void Shade(Image& img, double x0, double x1, uint8_t r, uint8_t g, uint8_t b) {
  for (int x = static_cast<int>(x0); x < static_cast<int>(x1); ++x) {
    for (int y = 0; y < kHeight; ++y) img.Set(x, y, r, g, b);
  }
}

}  // namespace

Status PlotMouth(const std::string& path,
                 const FloatBuffer& clean,
                 const std::vector<Segment>& segments,
                 double rate_hz) {
  const auto traces = Traces(clean);
  const size_t frames = traces[0].size();
  if (frames < 2) return Status::Error(path + ": a take of " + std::to_string(frames) + " frames");
  Image img(kWidth, kHeight);
  const double seconds = static_cast<double>(frames) / rate_hz;
  auto x_of = [&](double t) { return t / seconds * (kWidth - 1); };
  for (const Segment& s : segments) {
    const PhoneTarget* target = FindPhone(s.phone);
    if (target != nullptr && target->viseme == "bilabial")
      Shade(img, x_of(s.start_s), x_of(s.end_s), 205, 225, 250);
    if (target != nullptr && target->round_dominance > 1.4)
      Shade(img, x_of(s.start_s), x_of(s.end_s), 250, 240, 200);
    img.Line(x_of(s.start_s), 0, x_of(s.start_s), kHeight - 1, 200, 200, 200);
  }
  const std::array<std::array<uint8_t, 3>, kBands> colors = {
      {{200, 30, 30}, {30, 150, 30}, {30, 60, 200}}};
  const double band = static_cast<double>(kHeight) / kBands;
  for (int k = 0; k < kBands; ++k) {
    const auto range = std::minmax_element(traces[k].begin(), traces[k].end());
    const double lo = *range.first;
    const double span = std::max(*range.second - lo, 1e-6);
    auto y_of = [&](double v) { return band * (k + 0.9) - (v - lo) / span * band * 0.8; };
    for (size_t f = 1; f < frames; ++f) {
      img.Line(x_of((f - 1) / rate_hz),
               y_of(traces[k][f - 1]),
               x_of(f / rate_hz),
               y_of(traces[k][f]),
               colors[k][0],
               colors[k][1],
               colors[k][2]);
    }
  }
  return WritePng(path, img);
}

}  // namespace efase::sim
