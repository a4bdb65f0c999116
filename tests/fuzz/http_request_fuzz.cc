// libFuzzer target: the stage server's reading of request text (preview/http_text.cc). The
// input is a request target, a newline, a Range header, a newline and a body size (the last two
// bytes, little-endian). A decoded target is an absolute UTF-8 path with UTF-8 parameters; a
// range is inside the body.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "base/text.h"
#include "preview/http.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efase::preview::http;
  if (size < 2) return 0;
  const size_t body = data[size - 2] | (static_cast<size_t>(data[size - 1]) << 8);
  const std::string_view text(reinterpret_cast<const char*>(data), size - 2);
  const size_t newline = text.find('\n');
  const std::string_view target = text.substr(0, newline);
  const std::string_view range =
      newline == std::string_view::npos ? std::string_view() : text.substr(newline + 1);

  std::string path;
  std::multimap<std::string, std::string> params;
  if (DecodeTarget(target, path, params).empty()) {
    if (path.empty() || path[0] != '/' || !efase::ValidUtf8(path)) std::abort();
    for (const auto& [name, value] : params) {
      if (!efase::ValidUtf8(name) || !efase::ValidUtf8(value)) std::abort();
    }
  }
  const ByteRange r = ParseByteRange(range, body);
  if (r.kind == ByteRange::kPart && !(r.first <= r.last && r.last < body)) std::abort();
  if (body == 0 && r.kind != ByteRange::kWhole) std::abort();
  return 0;
}
