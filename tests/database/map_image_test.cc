#include "database/map_image.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

namespace efase::database {
namespace {

struct Rgb {
  int r, g, b;
  int sum() const { return r + g + b; }
};

Rgb At(const Image& image, int column, int row) {
  const size_t i = (static_cast<size_t>(row) * image.width + column) * 3;
  return {image.rgb[i], image.rgb[i + 1], image.rgb[i + 2]};
}

// The pixel that shows map point (x, y).
Rgb AtMap(const Image& image, const MapView& view, double x, double y) {
  return At(image, static_cast<int>(view.PixelX(x)), static_cast<int>(view.PixelY(y)));
}

uint32_t Big32(const std::vector<uint8_t>& b, size_t at) {
  return uint32_t{b[at]} << 24 | uint32_t{b[at + 1]} << 16 | uint32_t{b[at + 2]} << 8 | b[at + 3];
}

// `count` points of one emotion and node, spread by `spread` around (x, y).
void AddCluster(MapPoints* points,
                double x,
                double y,
                int count,
                int emotion,
                double spread,
                int64_t node = 0,
                uint64_t seed = 1) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, spread);
  const Eigen::Index n = points->coordinates.rows();
  points->coordinates.conservativeResize(n + count, 2);
  for (int i = 0; i < count; ++i) {
    points->coordinates.row(n + i) << x + noise(rng), y + noise(rng);
    points->emotion.push_back(emotion);
    points->node.push_back(node);
  }
}

MapView UnitView(int width = 200, int height = 200) {
  MapView view;
  view.width = width;
  view.height = height;
  return view;
}

MapImageOptions PlainOptions() {
  MapImageOptions options;
  options.trajectories = false;
  options.legend = false;
  return options;
}

TEST(EmotionIndex, Nominal) {
  EXPECT_EQ(EmotionIndex("neutral"), 0);
  EXPECT_EQ(EmotionIndex("happy"), 1);
  EXPECT_EQ(EmotionIndex("angry"), 2);
  EXPECT_EQ(EmotionIndex("sad"), 3);
  EXPECT_EQ(EmotionIndex("surprised"), -1);
  EXPECT_EQ(EmotionIndex(""), -1);
}

TEST(EmotionColour, Nominal) {
  const Rgb8 neutral = EmotionColour(0), happy = EmotionColour(1);
  const Rgb8 angry = EmotionColour(2), sad = EmotionColour(3);
  EXPECT_LT(std::abs(neutral.r - neutral.b), 30);  // gray
  EXPECT_GT(neutral.g, 150);                       // light
  EXPECT_GT(happy.r, 200);                         // yellow-orange
  EXPECT_GT(happy.g, 150);
  EXPECT_LT(happy.b, 100);
  EXPECT_GT(angry.r, 2 * angry.g);  // red
  EXPECT_GT(angry.r, 2 * angry.b);
  EXPECT_GT(sad.b, 2 * sad.r);  // blue
  std::set<std::tuple<int, int, int>> distinct;
  for (int e = 0; e < kEmotionCount; ++e) {
    distinct.emplace(EmotionColour(e).r, EmotionColour(e).g, EmotionColour(e).b);
  }
  EXPECT_EQ(distinct.size(), 4u);
  for (const int other : {-1, 4, 100}) {
    EXPECT_EQ(EmotionColour(other).r, 255);
    EXPECT_EQ(EmotionColour(other).g, 255);
    EXPECT_EQ(EmotionColour(other).b, 255);
  }
}

TEST(MapView, RoundTrips) {
  MapView view;
  view.x0 = -2, view.x1 = 3, view.y0 = 10, view.y1 = 12;
  view.width = 320, view.height = 128;
  // The pixel centres the header documents.
  EXPECT_DOUBLE_EQ(view.MapX(0.5), 0.5 / 320 * 5 - 2);
  EXPECT_DOUBLE_EQ(view.MapY(0.5), 12 - 0.5 / 128 * 2);
  EXPECT_DOUBLE_EQ(view.PixelX(-2), 0);
  EXPECT_DOUBLE_EQ(view.PixelX(3), 320);
  EXPECT_DOUBLE_EQ(view.PixelY(12), 0);  // the top row shows the largest y
  EXPECT_DOUBLE_EQ(view.PixelY(10), 128);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-10, 10);
  for (int k = 0; k < 100; ++k) {
    const double x = u(rng), y = u(rng);
    EXPECT_NEAR(view.MapX(view.PixelX(x)), x, 1e-12);
    EXPECT_NEAR(view.MapY(view.PixelY(y)), y, 1e-12);
    EXPECT_NEAR(view.PixelX(view.MapX(x)), x, 1e-9);
    EXPECT_NEAR(view.PixelY(view.MapY(y)), y, 1e-9);
  }
}

TEST(FitView, ContainsEveryPointAtEqualScale) {
  Embedding p(4, 2);
  p << -1, 0, 3, 0.5, 2, -0.5, 0, 1;
  for (const auto& [width, height] :
       {std::pair(512, 512), std::pair(600, 200), std::pair(100, 400)}) {
    const MapView view = FitView(p, width, height, 0.1);
    EXPECT_EQ(view.width, width);
    EXPECT_EQ(view.height, height);
    EXPECT_NEAR((view.x1 - view.x0) / width, (view.y1 - view.y0) / height, 1e-12);
    // The margin: 10 % of the larger extent (4) on every side at least.
    for (int i = 0; i < 4; ++i) {
      EXPECT_GE(view.PixelX(p(i, 0)), 0);
      EXPECT_LE(view.PixelX(p(i, 0)), width);
      EXPECT_GE(p(i, 0) - view.x0, 0.4 - 1e-12);
      EXPECT_GE(view.x1 - p(i, 0), 0.4 - 1e-12);
      EXPECT_GE(p(i, 1) - view.y0, 0.4 - 1e-12);
      EXPECT_GE(view.y1 - p(i, 1), 0.4 - 1e-12);
    }
    // Tight along one axis: the box with its margin fills the picture's width or height.
    const bool tight_x = std::abs((view.x1 - view.x0) - 4.8) < 1e-9;
    const bool tight_y = std::abs((view.y1 - view.y0) - 2.3) < 1e-9;
    EXPECT_TRUE(tight_x || tight_y) << width << " × " << height;
  }
}

TEST(FitView, DegenerateSetsGetAUnitSquare) {
  Embedding one(1, 2);
  one << 5, -3;
  MapView view = FitView(one, 512, 512);
  EXPECT_DOUBLE_EQ(view.x0, 4.5);
  EXPECT_DOUBLE_EQ(view.x1, 5.5);
  EXPECT_DOUBLE_EQ(view.y0, -3.5);
  EXPECT_DOUBLE_EQ(view.y1, -2.5);
  view = FitView(Embedding(0, 2), 200, 100);
  EXPECT_DOUBLE_EQ(view.x1 - view.x0, 2);  // the unit square, widened to 2:1
  EXPECT_DOUBLE_EQ(view.y1 - view.y0, 1);
  EXPECT_DOUBLE_EQ(view.x0 + view.x1, 0);
  EXPECT_DOUBLE_EQ(view.y0 + view.y1, 0);
}

TEST(MapImage, Nominal) {
  MapPoints points;
  AddCluster(&points, 0.3, 0.3, 50, 1, 0.05, 1);
  AddCluster(&points, 0.7, 0.6, 50, 3, 0.05, 2);
  const Result<std::vector<uint8_t>> png = RenderMapPng(points, UnitView(300, 200));
  ASSERT_TRUE(png.ok()) << png.message();
  const std::vector<uint8_t>& b = *png;
  ASSERT_GT(b.size(), 33u);
  const uint8_t signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  EXPECT_EQ(std::memcmp(b.data(), signature, 8), 0);
  EXPECT_EQ(Big32(b, 8), 13u);  // IHDR length
  EXPECT_EQ(std::memcmp(&b[12], "IHDR", 4), 0);
  EXPECT_EQ(Big32(b, 16), 300u);  // width
  EXPECT_EQ(Big32(b, 20), 200u);  // height
  EXPECT_EQ(b[24], 8);            // bit depth
  EXPECT_EQ(b[25], 2);            // colour type: RGB
  EXPECT_EQ(std::memcmp(&b[b.size() - 8], "IEND", 4), 0);

  const Result<Image> image = RenderMap(points, UnitView(300, 200));
  ASSERT_TRUE(image.ok()) << image.message();
  EXPECT_EQ(image->width, 300);
  EXPECT_EQ(image->height, 200);
  EXPECT_EQ(image->rgb.size(), 300u * 200 * 3);
}

TEST(MapImage, HappyPointsAreYellowOnDark) {
  MapPoints points;
  AddCluster(&points, 0.5, 0.5, 40, EmotionIndex("happy"), 0.02);
  const MapView view = UnitView();
  const Result<Image> image = RenderMap(points, view, PlainOptions());
  ASSERT_TRUE(image.ok()) << image.message();
  const Rgb centre = AtMap(*image, view, 0.5, 0.5);
  EXPECT_GT(centre.r, 180);
  EXPECT_GT(centre.g, 130);
  EXPECT_LT(centre.b, centre.g / 2);
  EXPECT_GT(centre.r, centre.b + 100);
  for (const auto& [x, y] : {std::pair(0.05, 0.05), std::pair(0.95, 0.1), std::pair(0.1, 0.9)}) {
    const Rgb far = AtMap(*image, view, x, y);
    EXPECT_LT(far.sum(), 90) << x << " " << y;  // dark background
  }
}

TEST(MapImage, ColourFollowsTheEmotion) {
  MapPoints points;
  AddCluster(&points, 0.25, 0.5, 30, EmotionIndex("angry"), 0.02, 0, 1);
  AddCluster(&points, 0.75, 0.5, 30, EmotionIndex("sad"), 0.02, 1, 2);
  AddCluster(&points, 0.5, 0.2, 30, -1, 0.02, 2, 3);
  const MapView view = UnitView();
  const Result<Image> image = RenderMap(points, view, PlainOptions());
  ASSERT_TRUE(image.ok()) << image.message();
  const Rgb angry = AtMap(*image, view, 0.25, 0.5);
  EXPECT_GT(angry.r, 2 * angry.g);
  EXPECT_GT(angry.r, 2 * angry.b);
  const Rgb sad = AtMap(*image, view, 0.75, 0.5);
  EXPECT_GT(sad.b, 2 * sad.r);
  const Rgb unknown = AtMap(*image, view, 0.5, 0.2);
  EXPECT_GT(std::min({unknown.r, unknown.g, unknown.b}), 150);  // white
}

TEST(MapImage, DenserRegionsAreBrighter) {
  MapPoints points;
  AddCluster(&points, 0.25, 0.5, 1, 0, 0.0, 0, 1);
  AddCluster(&points, 0.5, 0.5, 5, 0, 0.004, 1, 2);
  AddCluster(&points, 0.75, 0.5, 40, 0, 0.004, 2, 3);
  const MapView view = UnitView();
  const Result<Image> image = RenderMap(points, view, PlainOptions());
  ASSERT_TRUE(image.ok()) << image.message();
  const Rgb lone = AtMap(*image, view, 0.25, 0.5);
  const Rgb some = AtMap(*image, view, 0.5, 0.5);
  const Rgb many = AtMap(*image, view, 0.75, 0.5);
  const Rgb background = AtMap(*image, view, 0.5, 0.9);
  EXPECT_GT(lone.sum(), background.sum() + 20);  // a lone frame still shows
  EXPECT_GT(some.sum(), lone.sum() + 20);
  EXPECT_GT(many.sum(), some.sum() + 20);
  EXPECT_LT(many.sum(), 3 * 255);  // not blown out to white
}

TEST(MapImage, TrajectoriesAreDrawn) {
  MapPoints points;
  points.coordinates.resize(4, 2);
  points.coordinates << 0.2, 0.2, 0.8, 0.2, 0.2, 0.8, 0.8, 0.8;
  points.emotion = {0, 0, 0, 0};
  points.node = {7, 7, 9, 9};  // two nodes of two frames each
  const MapView view = UnitView();
  MapImageOptions options = PlainOptions();
  const Result<Image> plain = RenderMap(points, view, options);
  options.trajectories = true;
  const Result<Image> thin = RenderMap(points, view, options);
  options.highlight = {9};
  const Result<Image> bold = RenderMap(points, view, options);
  ASSERT_TRUE(plain.ok() && thin.ok() && bold.ok());
  // Halfway along each node's segment, far from the points' kernels.
  const Rgb plain_7 = AtMap(*plain, view, 0.5, 0.2), thin_7 = AtMap(*thin, view, 0.5, 0.2);
  EXPECT_LT(plain_7.sum(), 90);
  EXPECT_GT(thin_7.sum(), plain_7.sum() + 60);                  // translucent light line
  EXPECT_LT(thin_7.sum(), 3 * 235);                             // but not opaque
  EXPECT_EQ(AtMap(*bold, view, 0.5, 0.2).sum(), thin_7.sum());  // node 7 unchanged
  const Rgb bold_9 = AtMap(*bold, view, 0.5, 0.8);
  EXPECT_GT(bold_9.g, 200);  // the highlight colour, opaque
  EXPECT_GT(bold_9.g, bold_9.r + 80);
  // Nothing between the nodes.
  EXPECT_EQ(AtMap(*bold, view, 0.5, 0.5).sum(), AtMap(*plain, view, 0.5, 0.5).sum());
}

TEST(MapImage, LegendIsDrawnInACorner) {
  MapPoints points;
  AddCluster(&points, 0.7, 0.3, 20, 1, 0.02);
  const MapView view = UnitView(400, 400);
  MapImageOptions options = PlainOptions();
  const Result<Image> without = RenderMap(points, view, options);
  options.legend = true;
  const Result<Image> with = RenderMap(points, view, options);
  ASSERT_TRUE(without.ok() && with.ok());
  int changed_corner = 0, changed_elsewhere = 0;
  for (int r = 0; r < 400; ++r) {
    for (int c = 0; c < 400; ++c) {
      const bool differs = At(*with, c, r).sum() != At(*without, c, r).sum();
      (c < 150 && r < 150 ? changed_corner : changed_elsewhere) += differs;
    }
  }
  EXPECT_GT(changed_corner, 200);
  EXPECT_EQ(changed_elsewhere, 0);
}

TEST(MapImage, EmptyMapIsBackground) {
  const Result<Image> image = RenderMap(MapPoints{}, UnitView(64, 32), PlainOptions());
  ASSERT_TRUE(image.ok()) << image.message();
  EXPECT_LT(At(*image, 10, 10).sum(), 90);
  EXPECT_EQ(At(*image, 10, 10).sum(), At(*image, 60, 30).sum());
}

TEST(MapImage, NonFinitePointsAreNotDrawn) {
  // Node 0: three points, its middle one not finite; node 5: one point at infinity.
  MapPoints points;
  AddCluster(&points, 0.5, 0.5, 3, 1, 0.1);
  AddCluster(&points, 0.5, 0.5, 1, 1, 0.1, 5);
  const Embedding finite = points.coordinates;
  points.coordinates(1, 0) = std::nan("");
  points.coordinates(3, 1) = std::numeric_limits<double>::infinity();
  // The same picture without those two points, node 0 broken where its middle point was (its
  // first and last points each a node of their own: no line joins them).
  MapPoints without;
  without.coordinates.resize(2, 2);
  without.coordinates.row(0) = finite.row(0);
  without.coordinates.row(1) = finite.row(2);
  without.emotion = {1, 1};
  without.node = {0, 9};
  for (const bool trajectories : {false, true}) {
    MapImageOptions options;
    options.trajectories = trajectories;
    const Result<Image> with_them = RenderMap(points, UnitView(), options);
    const Result<Image> expected = RenderMap(without, UnitView(), options);
    ASSERT_TRUE(with_them.ok() && expected.ok()) << with_them.message() << expected.message();
    EXPECT_TRUE(with_them->rgb == expected->rgb) << "trajectories " << trajectories;
  }
  // Highlighting node 5, which has no finite point, draws nothing.
  MapImageOptions plain, highlighted;
  highlighted.highlight = {5};
  const Result<Image> a = RenderMap(points, UnitView(), plain);
  const Result<Image> b = RenderMap(points, UnitView(), highlighted);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_TRUE(a->rgb == b->rgb);
  // Drawn at all: the finite points are there (the picture is not the empty background).
  const Result<Image> empty = RenderMap(MapPoints{}, UnitView(), plain);
  ASSERT_TRUE(empty.ok()) << empty.message();
  EXPECT_FALSE(a->rgb == empty->rgb);
}

TEST(MapImage, RejectsMismatchedSizes) {
  MapPoints points;
  AddCluster(&points, 0.5, 0.5, 3, 1, 0.1);
  points.node.pop_back();
  const Result<std::vector<uint8_t>> png = RenderMapPng(points, UnitView());
  ASSERT_FALSE(png.ok());
  EXPECT_EQ(png.message(),
            "map points: 3 coordinates but 3 emotions and 2 nodes; every frame needs one of each");
}

TEST(MapImage, RejectsBadOptions) {
  for (const double sigma : {0.0, -1.0, 65.0, std::nan("")}) {
    MapImageOptions options;
    options.sigma_px = sigma;
    EXPECT_FALSE(options.Check().ok());
    const Result<std::vector<uint8_t>> png = RenderMapPng(MapPoints{}, UnitView(), options);
    ASSERT_FALSE(png.ok());
    EXPECT_NE(png.message().find("map image options: sigma_px must be in (0, 64]"),
              std::string::npos)
        << png.message();
  }
  EXPECT_TRUE(MapImageOptions{}.Check().ok());
}

TEST(MapImage, RejectsBadViews) {
  for (const auto& [width, height] :
       {std::pair(0, 10), std::pair(10, -1), std::pair(9000, 10), std::pair(5000, 5000)}) {
    const Result<Image> image = RenderMap(MapPoints{}, UnitView(width, height));
    ASSERT_FALSE(image.ok());
    EXPECT_EQ(image.message().rfind("map view: a picture of ", 0), 0u) << image.message();
  }
  MapView flat = UnitView();
  flat.y1 = flat.y0;
  const Result<std::vector<uint8_t>> png = RenderMapPng(MapPoints{}, flat);
  ASSERT_FALSE(png.ok());
  EXPECT_EQ(png.message(),
            "map view: the rectangle [0, 1] × [0, 0] is empty or not finite; expected x0 < x1 "
            "and y0 < y1");
  MapView nan = UnitView();
  nan.x1 = std::nan("");
  EXPECT_FALSE(RenderMapPng(MapPoints{}, nan).ok());
}

}  // namespace
}  // namespace efase::database
