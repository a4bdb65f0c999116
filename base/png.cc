#include "base/png.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include <zlib.h>

namespace efase {
namespace {

void Put32(std::vector<uint8_t>& out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<uint8_t>(v >> s));
}

// A PNG chunk: length, type, data, CRC of type and data (PNG spec section 5.3).
void Chunk(std::vector<uint8_t>& out, const char* type, const std::vector<uint8_t>& data) {
  Put32(out, static_cast<uint32_t>(data.size()));
  const size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data.begin(), data.end());
  Put32(out, static_cast<uint32_t>(crc32(0, &out[start], static_cast<uInt>(out.size() - start))));
}

// The zlib stream (RFC 1950) of `raw`, or an empty vector when zlib fails.
std::vector<uint8_t> Deflate(const std::vector<uint8_t>& raw, int level) {
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::vector<uint8_t> z(size);
  if (compress2(z.data(), &size, raw.data(), static_cast<uLong>(raw.size()), level) != Z_OK) {
    return {};
  }
  z.resize(size);
  return z;
}

// The Paeth predictor (PNG spec section 9.4): of left, above and upper left, the one closest
// to left + above - upper left.
uint8_t Paeth(int a, int b, int c) {
  const int p = a + b - c;
  const int pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  if (pa <= pb && pa <= pc) return static_cast<uint8_t>(a);
  return static_cast<uint8_t>(pb <= pc ? b : c);
}

// Row `y` filtered with PNG filter `type` (0 None, 1 Sub, 2 Up, 3 Average, 4 Paeth) into `out`.
void FilterRow(const uint8_t* row, const uint8_t* above, size_t n, int type, uint8_t* out) {
  constexpr size_t kPixel = 3;
  for (size_t i = 0; i < n; ++i) {
    const int a = i >= kPixel ? row[i - kPixel] : 0;
    const int b = above ? above[i] : 0;
    const int c = above && i >= kPixel ? above[i - kPixel] : 0;
    int predicted = 0;
    switch (type) {
      case 1:
        predicted = a;
        break;
      case 2:
        predicted = b;
        break;
      case 3:
        predicted = (a + b) / 2;
        break;
      case 4:
        predicted = Paeth(a, b, c);
        break;
      default:
        break;
    }
    out[i] = static_cast<uint8_t>(row[i] - predicted);
  }
}

// The filtered rows of `image`, each led by its filter type: per row the filter whose output
// has the smallest sum of magnitudes (as signed bytes), the choice the PNG spec suggests
// (section 12.8); it makes smooth gradients compress several times smaller than no filter.
std::vector<uint8_t> FilteredRows(const Image& image) {
  const size_t n = static_cast<size_t>(image.width) * 3;
  std::vector<uint8_t> raw(static_cast<size_t>(image.height) * (n + 1));
  std::vector<uint8_t> trial(n);
  for (int y = 0; y < image.height; ++y) {
    const uint8_t* row = image.rgb.data() + y * n;
    const uint8_t* above = y > 0 ? row - n : nullptr;
    uint8_t* out = raw.data() + y * (n + 1);
    long best = -1;
    for (int type = 0; type <= 4; ++type) {
      FilterRow(row, above, n, type, trial.data());
      long sum = 0;
      for (const uint8_t v : trial) sum += std::abs(static_cast<int8_t>(v));
      if (best < 0 || sum < best) {
        best = sum;
        out[0] = static_cast<uint8_t>(type);
        std::copy(trial.begin(), trial.end(), out + 1);
      }
    }
  }
  return raw;
}

}  // namespace

void Image::Set(int x, int y, uint8_t r, uint8_t g, uint8_t b) {
  if (x < 0 || y < 0 || x >= width || y >= height) return;
  uint8_t* p = &rgb[(static_cast<size_t>(y) * width + x) * 3];
  p[0] = r;
  p[1] = g;
  p[2] = b;
}

void Image::Line(double x0, double y0, double x1, double y1, uint8_t r, uint8_t g, uint8_t b) {
  const int steps = static_cast<int>(std::max(std::abs(x1 - x0), std::abs(y1 - y0))) + 1;
  for (int i = 0; i <= steps; ++i) {
    const double t = static_cast<double>(i) / steps;
    Set(static_cast<int>(std::lround(x0 + t * (x1 - x0))),
        static_cast<int>(std::lround(y0 + t * (y1 - y0))),
        r,
        g,
        b);
  }
}

Result<std::vector<uint8_t>> EncodePng(const Image& image, int level) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != static_cast<size_t>(image.width) * image.height * 3) {
    return Status::Error("cannot encode a picture of " + std::to_string(image.width) + " x " +
                         std::to_string(image.height) + " pixels as PNG");
  }
  std::vector<uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  std::vector<uint8_t> header;
  Put32(header, static_cast<uint32_t>(image.width));
  Put32(header, static_cast<uint32_t>(image.height));
  header.insert(header.end(),
                {8, 2, 0, 0, 0});  // 8-bit RGB, deflate, adaptive filters, no interlace
  Chunk(png, "IHDR", header);
  const std::vector<uint8_t> deflated = Deflate(FilteredRows(image), std::clamp(level, 0, 9));
  if (deflated.empty()) return Status::Error("cannot compress the picture");
  Chunk(png, "IDAT", deflated);
  Chunk(png, "IEND", {});
  return png;
}

Status WritePng(const std::string& path, const Image& image) {
  Result<std::vector<uint8_t>> png = EncodePng(image);
  if (!png.ok()) return png.status().WithContext(path);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(png->data()), static_cast<long>(png->size()));
  out.close();
  if (!out) return Status::Error(path + ": cannot write the picture");
  return Status::Ok();
}

}  // namespace efase
