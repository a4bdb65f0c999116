#include "sim/plot.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "base/plot.h"
#include "sim/face.h"
#include "sim/phones.h"

namespace efase::sim {
namespace {

constexpr int kWidth = 1000, kBandHeight = 160, kBands = 3;
const char* const kBandName[kBands] = {"lip opening", "chin drop", "mouth width"};
const char* const kTraceName[kBands] = {
    "inner lips: upper y − lower y", "CHIN_C: −y", "LC_L x − LC_R x"};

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

}  // namespace

Status PlotMouth(const std::string& path,
                 const std::string& take_id,
                 const FloatBuffer& clean,
                 const std::vector<Segment>& segments,
                 double rate_hz) {
  const auto traces = Traces(clean);
  const size_t frames = traces[0].size();
  if (frames < 2) return Status::Error(path + ": a take of " + std::to_string(frames) + " frames");
  Plot plot;
  plot.band_height = kBandHeight;
  plot.width = kWidth;
  plot.sample_rate = rate_hz;
  plot.title = "simulated take " + take_id + ": the mouth over time (head frame)";
  plot.marks_name = "phone starts";
  for (const Segment& s : segments) {
    const PhoneTarget* target = FindPhone(s.phone);
    const double first = s.start_s * rate_hz, last = s.end_s * rate_hz - 1;
    if (target != nullptr && target->viseme == "bilabial") {
      plot.spans.push_back({first, last, {205, 225, 250}, "bilabial"});
    }
    if (target != nullptr && target->round_dominance > 1.4) {
      plot.spans.push_back({first, last, {250, 240, 200}, "rounded"});
    }
    plot.marks.push_back(first);
  }
  const std::array<PlotColor, kBands> colors = {{{200, 30, 30}, {30, 150, 30}, {30, 60, 200}}};
  for (int k = 0; k < kBands; ++k) {
    const auto i = static_cast<size_t>(k);
    plot.bands.push_back({{{traces[i], colors[i], kTraceName[i]}}, {}, 0, kBandName[i], "mm"});
  }
  return WritePlot(path, plot);
}

}  // namespace efase::sim
