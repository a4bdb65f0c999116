// Time-series pictures: the file is read back by libpng (through OpenCV's imgcodecs) and its
// pixels are checked where the layout puts the title, the axes, the ticks and the legends.

#include "base/plot.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase {
namespace {

#define EFASE_ASSERT_OK(expr)                       \
  do {                                              \
    const Status status_ = (expr);                  \
    ASSERT_TRUE(status_.ok()) << status_.message(); \
  } while (false)

const PlotColor kRed{200, 30, 30}, kBlue{30, 60, 200}, kShade{250, 230, 190};

bool Is(const cv::Mat& m, int x, int y, PlotColor c) {
  const cv::Vec3b p = m.at<cv::Vec3b>(y, x);  // BGR
  return p[2] == c.r && p[1] == c.g && p[0] == c.b;
}

bool Dark(const cv::Mat& m, int x, int y) {
  const cv::Vec3b p = m.at<cv::Vec3b>(y, x);
  return p[0] < 110 && p[1] < 110 && p[2] < 110;
}

// Pixels in the rectangle [x0, x1) × [y0, y1) for which `f` holds.
template <typename F>
int Count(int x0, int y0, int x1, int y1, F f) {
  int n = 0;
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) n += f(x, y) ? 1 : 0;
  }
  return n;
}

// Two bands over `frames` samples at `rate` Hz, a titled, named, shaded plot.
Plot TwoBands(int frames, double rate) {
  Plot p;
  p.title = "take s001_happy: LLO_C y, captured vs synthesized";
  p.sample_rate = rate;
  PlotBand lip{{}, {}, 2.0, "LLO_C y", "mm"}, chin{{}, {}, 2.0, "rotation", "°"};
  PlotTrace captured{{}, kRed, "captured LLO_C y"}, synth{{}, kBlue, "synthesized (dp)"};
  for (int f = 0; f < frames; ++f) {
    captured.values.push_back(10 * std::sin(f * 0.05));
    synth.values.push_back(9 * std::sin(f * 0.05 + 0.3));
  }
  lip.traces = {captured, synth};
  chin.traces = {{captured.values, kRed, "pitch"}};
  p.bands = {lip, chin};
  p.spans.push_back({10, 40, kShade, "pause"});
  return p;
}

// The first row under the bands whose columns left..right are all the frame's gray: the time
// axis. Gives its row and first and last column.
struct Axis {
  int y = -1, left = -1, right = -1;
};
Axis FindTimeAxis(const cv::Mat& m) {
  const PlotColor frame{120, 120, 120};
  for (int y = m.rows - 1; y >= 0; --y) {
    int first = -1, last = -1, run = 0;
    for (int x = 0; x < m.cols; ++x) {
      if (Is(m, x, y, frame)) {
        if (first < 0) first = x;
        last = x, ++run;
      }
    }
    if (run > m.cols / 2 && run == last - first + 1) return {y, first, last};
  }
  return {};
}

// The columns of the tick marks hanging under the time axis.
std::vector<int> Ticks(const cv::Mat& m, const Axis& a) {
  std::vector<int> x;
  for (int c = a.left; c <= a.right; ++c) {
    if (Is(m, c, a.y + 2, {120, 120, 120})) x.push_back(c);
  }
  return x;
}

TEST(Plot, Nominal) {
  EFASE_ASSERT_OK(CheckPlotFont());
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "p.png").string();
  const Plot plot = TwoBands(300, 100);
  EFASE_ASSERT_OK(WritePlot(path, plot));
  const cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(m.empty());
  EXPECT_EQ(m.cols, 1000);
  const Axis axis = FindTimeAxis(m);
  ASSERT_GT(axis.y, 2 * plot.band_height);
  const int top = axis.y - 2 * plot.band_height;
  // The title: dark text above the first band, from the left margin.
  EXPECT_GT(Count(axis.left, 0, m.cols, top, [&](int x, int y) { return Dark(m, x, y); }), 100);
  // The legend of each band: a swatch of each trace's colour right of the curves, with dark
  // text after it.
  for (int band = 0; band < 2; ++band) {
    const int y0 = top + band * plot.band_height, y1 = y0 + plot.band_height;
    for (const PlotTrace& t : plot.bands[static_cast<size_t>(band)].traces) {
      EXPECT_GE(
          Count(axis.right + 2, y0, m.cols, y1, [&](int x, int y) { return Is(m, x, y, t.color); }),
          30)
          << t.name;
    }
    EXPECT_GT(Count(axis.right + 30, y0, m.cols, y1, [&](int x, int y) { return Dark(m, x, y); }),
              50);
    // The band's label (turned) and its value ticks, left of the curves.
    EXPECT_GT(Count(0, y0, 20, y1, [&](int x, int y) { return Dark(m, x, y); }), 30);
    EXPECT_GT(Count(20, y0, axis.left - 4, y1, [&](int x, int y) { return Dark(m, x, y); }), 30);
  }
  // The time ticks' labels and the axis' label under the axis.
  EXPECT_GT(Count(axis.left,
                  axis.y + 5,
                  axis.right,
                  axis.y + 40,
                  [&](int x, int y) { return Dark(m, x, y); }),
            100);
  // The span legend under the time axis, a swatch of the shading's colour.
  EXPECT_GE(
      Count(0, axis.y + 40, m.cols, m.rows, [&](int x, int y) { return Is(m, x, y, kShade); }),
      100);
}

TEST(Plot, TicksFallOnRoundSeconds) {
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "p.png").string();
  // 250 frames at 50 Hz: 4.98 s, so that the last tick (4.5 s) is not at the axis' end.
  EFASE_ASSERT_OK(WritePlot(path, TwoBands(250, 50)));
  const cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  const Axis axis = FindTimeAxis(m);
  ASSERT_GE(axis.y, 0);
  const std::vector<int> ticks = Ticks(m, axis);
  ASSERT_EQ(ticks.size(), 10u);  // 0, 0.5, ..., 4.5 s
  const double seconds_per_pixel = 4.98 / (axis.right - axis.left);
  for (size_t k = 0; k < ticks.size(); ++k) {
    EXPECT_NEAR((ticks[k] - axis.left) * seconds_per_pixel, 0.5 * static_cast<double>(k), 0.01)
        << k;
  }
}

TEST(Plot, FramesWithoutARate) {
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "p.png").string();
  EFASE_ASSERT_OK(WritePlot(path, TwoBands(5, 0)));  // frames 0..4: one tick a frame, no fractions
  const cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  const Axis axis = FindTimeAxis(m);
  EXPECT_EQ(Ticks(m, axis).size(), 5u);
}

TEST(Plot, WithoutTheFontItIsWrittenWithoutText) {
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "p.png").string();
  Plot plot = TwoBands(300, 100);
  plot.font_path = (dir / "no-such-font.ttf").string();
  ExpectError(CheckPlotFont(plot.font_path),
              {"no-such-font.ttf: no such font file", "fonts-dejavu-core"});
  EFASE_ASSERT_OK(WritePlot(path, plot));
  const cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(m.empty());
  const Axis axis = FindTimeAxis(m);
  ASSERT_GE(axis.y, 0);
  const int top = axis.y - 2 * plot.band_height;
  EXPECT_EQ(Count(0, 0, m.cols, top, [&](int x, int y) { return Dark(m, x, y); }), 0);
  EXPECT_GE(
      Count(axis.right + 2, top, m.cols, axis.y, [&](int x, int y) { return Is(m, x, y, kBlue); }),
      30);
  EXPECT_EQ(Ticks(m, axis).size(), 6u);  // 0..2.5 s in half seconds
}

TEST(Plot, AFileThatIsNotAFontIsReported) {
  const auto dir = testing::CreateTestDir();
  const std::string fake = (dir / "font.ttf").string();
  std::ofstream(fake) << "not a font";
  ExpectError(CheckPlotFont(fake), "font.ttf: FreeType cannot read the font");
}

TEST(Plot, TextOutsideAsciiAndMalformedUtf8AreDrawn) {
  const auto dir = testing::CreateTestDir();
  Plot plot = TwoBands(100, 100);
  plot.title = "Ünïcødé ° — \xff\xfe truncated \xe2\x82";
  plot.bands[0].traces[0].name = "\xc3";
  const Status s = WritePlot((dir / "p.png").string(), plot);
  EXPECT_TRUE(s.ok()) << s.message();
}

TEST(Plot, NoBandsIsAnError) {
  const auto dir = testing::CreateTestDir();
  ExpectError(WritePlot((dir / "p.png").string(), Plot{}), "p.png: a plot without bands");
}

TEST(Plot, OneSampleIsAnError) {
  const auto dir = testing::CreateTestDir();
  ExpectError(WritePlot((dir / "p.png").string(), TwoBands(1, 100)), "at least two samples");
}

TEST(Plot, TooNarrowIsAnError) {
  const auto dir = testing::CreateTestDir();
  Plot plot = TwoBands(100, 100);
  plot.width = 150;
  ExpectError(WritePlot((dir / "p.png").string(), plot),
              {"width 150", "leaves no room for its curves"});
  plot.width = 1000;
  plot.band_height = 10;
  ExpectError(WritePlot((dir / "p.png").string(), plot), "band height 10");
}

TEST(Plot, AnUnwritablePathIsAnError) {
  const auto dir = testing::CreateTestDir();
  EXPECT_FALSE(WritePlot((dir / "missing" / "p.png").string(), TwoBands(100, 100)).ok());
}

}  // namespace
}  // namespace efase
