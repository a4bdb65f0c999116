// PNG pictures: the file is decoded here chunk by chunk (signature, CRCs, IHDR, the zlib
// stream of filtered rows) and by libpng (through OpenCV's imgcodecs, which the tests alone
// link), and must give back every pixel that was drawn.

#include "base/png.h"

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <zlib.h>

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase {
namespace {

uint32_t Get32(const std::string& b, size_t at) {
  return (uint32_t{static_cast<uint8_t>(b[at])} << 24) |
         (uint32_t{static_cast<uint8_t>(b[at + 1])} << 16) |
         (uint32_t{static_cast<uint8_t>(b[at + 2])} << 8) |
         uint32_t{static_cast<uint8_t>(b[at + 3])};
}

struct Decoded {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
};

int PaethOf(int a, int b, int c) {
  const int p = a + b - c;
  const int pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return pa <= pb && pa <= pc ? a : (pb <= pc ? b : c);
}

// A decoder for what WritePng writes: 8-bit RGB, no interlace, the five filter types.
Decoded Decode(const std::string& file) {
  Decoded d;
  EXPECT_EQ(file.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  std::string idat;
  size_t at = 8;
  bool ended = false;
  while (at + 12 <= file.size()) {
    const uint32_t n = Get32(file, at);
    const std::string type = file.substr(at + 4, 4);
    const std::string data = file.substr(at + 8, n);
    const uint32_t crc = Get32(file, at + 8 + n);
    EXPECT_EQ(crc, crc32(0, reinterpret_cast<const Bytef*>(file.data() + at + 4), n + 4)) << type;
    if (type == "IHDR") {
      d.width = static_cast<int>(Get32(data, 0));
      d.height = static_cast<int>(Get32(data, 4));
      EXPECT_EQ(data.substr(8), std::string("\x08\x02\x00\x00\x00", 5));
    } else if (type == "IDAT") {
      idat += data;
    } else if (type == "IEND") {
      ended = true;
    }
    at += 12 + n;
  }
  EXPECT_TRUE(ended);
  EXPECT_EQ(at, file.size());
  const size_t stride = static_cast<size_t>(d.width) * 3 + 1;
  std::vector<uint8_t> raw(stride * d.height);
  uLongf size = raw.size();
  EXPECT_EQ(uncompress(raw.data(), &size, reinterpret_cast<const Bytef*>(idat.data()), idat.size()),
            Z_OK);
  EXPECT_EQ(size, raw.size());
  const size_t n = stride - 1;
  d.rgb.assign(n * d.height, 0);
  for (int y = 0; y < d.height; ++y) {
    const int filter = raw[y * stride];
    EXPECT_LE(filter, 4) << "filter of row " << y;
    for (size_t i = 0; i < n; ++i) {
      const int a = i >= 3 ? d.rgb[y * n + i - 3] : 0;
      const int b = y > 0 ? d.rgb[(y - 1) * n + i] : 0;
      const int c = y > 0 && i >= 3 ? d.rgb[(y - 1) * n + i - 3] : 0;
      const int predicted = filter == 1   ? a
                            : filter == 2 ? b
                            : filter == 3 ? (a + b) / 2
                            : filter == 4 ? PaethOf(a, b, c)
                                          : 0;
      d.rgb[y * n + i] = static_cast<uint8_t>(raw[y * stride + 1 + i] + predicted);
    }
  }
  return d;
}

TEST(Png, DecodesToEveryPixelDrawn) {
  const auto dir = testing::CreateTestDir();
  Image image(301, 77);
  image.Line(0, 0, 300, 76, 200, 40, 40);
  image.Line(0, 76, 300, 0, 10, 120, 250);
  for (int x = 0; x < 301; x += 7) image.Set(x, 38, 1, 2, 3);
  image.Set(-1, 5, 9, 9, 9);   // outside: ignored
  image.Set(301, 5, 9, 9, 9);  // outside: ignored
  const auto path = (dir / "lines.png").string();
  ASSERT_TRUE(WritePng(path, image).ok());
  std::ifstream in(path, std::ios::binary);
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const Decoded d = Decode(file);
  EXPECT_EQ(d.width, 301);
  EXPECT_EQ(d.height, 77);
  EXPECT_EQ(d.rgb, image.rgb);
  // Compressed: far smaller than the raw rows.
  EXPECT_LT(file.size(), image.rgb.size() / 10);
}

// A picture with smooth gradients (which the filters are for), noise and hard edges.
Image Mixed(int width, int height) {
  Image image(width, height);
  uint32_t seed = 7;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      seed = seed * 1664525u + 1013904223u;
      const uint8_t noise = static_cast<uint8_t>(seed >> 24);
      image.Set(x,
                y,
                static_cast<uint8_t>(x * 255 / width),
                static_cast<uint8_t>(y * 3),
                x < width / 3 ? noise : static_cast<uint8_t>((x + y) % 2 ? 250 : 5));
    }
  }
  return image;
}

TEST(Png, LibpngReadsEveryPixel) {
  for (const int level : {0, 1, 6, 9}) {
    const Image image = Mixed(123, 45);
    const Result<std::vector<uint8_t>> png = EncodePng(image, level);
    ASSERT_TRUE(png.ok()) << png.message();
    const std::string bytes(png->begin(), png->end());
    EXPECT_EQ(Decode(bytes).rgb, image.rgb);
    const cv::Mat bgr = cv::imdecode(*png, cv::IMREAD_COLOR);
    ASSERT_FALSE(bgr.empty()) << "level " << level;
    ASSERT_EQ(bgr.cols, 123);
    ASSERT_EQ(bgr.rows, 45);
    for (int y = 0; y < 45; ++y) {
      for (int x = 0; x < 123; ++x) {
        const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
        const uint8_t* q = &image.rgb[(y * 123 + x) * 3];
        ASSERT_TRUE(p[2] == q[0] && p[1] == q[1] && p[0] == q[2])
            << "pixel " << x << ", " << y << " at level " << level;
      }
    }
  }
}

TEST(Png, FiltersMakeGradientsSmall) {
  Image gradient(256, 256);
  for (int y = 0; y < 256; ++y) {
    for (int x = 0; x < 256; ++x) {
      gradient.Set(x,
                   y,
                   static_cast<uint8_t>(x),
                   static_cast<uint8_t>(y),
                   static_cast<uint8_t>((x + y) / 2));
    }
  }
  const Result<std::vector<uint8_t>> png = EncodePng(gradient, 1);
  ASSERT_TRUE(png.ok());
  // 196,608 bytes of pixels; unfiltered, deflate keeps most of them.
  EXPECT_LT(png->size(), 4000u) << png->size();
}

TEST(Png, AnEmptyPictureIsAnError) {
  Image empty(0, 0);
  const Result<std::vector<uint8_t>> png = EncodePng(empty);
  ASSERT_FALSE(png.ok());
  EXPECT_THAT(png.message(), HasSubstr("0 x 0 pixels"));
}

TEST(Png, AnUnwritablePathIsAnError) {
  const auto dir = testing::CreateTestDir();
  const Status s = WritePng((dir / "no" / "such" / "dir.png").string(), Image(4, 4));
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("dir.png")) << s.message();
}

}  // namespace
}  // namespace efase
