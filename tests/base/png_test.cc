// PNG pictures: the file is decoded here chunk by chunk (signature, CRCs, IHDR, the zlib
// stream of filtered rows) and must give back every pixel that was drawn.

#include "base/png.h"

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>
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

// A decoder for what WritePng writes: 8-bit RGB, no interlace, filter type None on every row.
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
  for (int y = 0; y < d.height; ++y) {
    EXPECT_EQ(raw[y * stride], 0) << "filter of row " << y;
    d.rgb.insert(d.rgb.end(), raw.begin() + y * stride + 1, raw.begin() + (y + 1) * stride);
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

TEST(Png, AnUnwritablePathIsAnError) {
  const auto dir = testing::CreateTestDir();
  const Status s = WritePng((dir / "no" / "such" / "dir.png").string(), Image(4, 4));
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("dir.png")) << s.message();
}

}  // namespace
}  // namespace efase
