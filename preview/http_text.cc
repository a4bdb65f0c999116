// The stage server's reading of request text: targets and byte ranges (http.h).

#include <algorithm>
#include <optional>

#include "base/text.h"
#include "preview/http.h"

namespace efase::preview::http {
namespace {

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// A decimal count of at most 18 digits (so it fits), or nothing.
std::optional<size_t> Count(std::string_view s) {
  if (s.empty() || s.size() > 18 ||
      !std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    return std::nullopt;
  }
  size_t n = 0;
  for (char c : s) n = n * 10 + static_cast<size_t>(c - '0');
  return n;
}

}  // namespace

bool PercentDecode(std::string_view s, bool plus_is_space, std::string& out) {
  out.clear();
  out.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%') {
      if (i + 2 >= s.size()) return false;
      const int hi = HexValue(s[i + 1]);
      const int lo = HexValue(s[i + 2]);
      if (hi < 0 || lo < 0) return false;
      out += static_cast<char>(hi * 16 + lo);
      i += 2;
    } else if (plus_is_space && s[i] == '+') {
      out += ' ';
    } else {
      out += s[i];
    }
  }
  return true;
}

std::string DecodeTarget(std::string_view target,
                         std::string& path,
                         std::multimap<std::string, std::string>& params) {
  if (target.empty() || target[0] != '/') return "the request target must be a path";
  const size_t q = target.find('?');
  if (!PercentDecode(target.substr(0, q), false, path) || !ValidUtf8(path)) {
    return "the path is not percent-encoded UTF-8";
  }
  if (q == std::string_view::npos) return "";
  std::string_view query = target.substr(q + 1);
  while (!query.empty()) {
    const size_t amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
    if (pair.empty()) continue;
    const size_t eq = pair.find('=');
    std::string name, value;
    if (!PercentDecode(pair.substr(0, eq), true, name) ||
        (eq != std::string_view::npos && !PercentDecode(pair.substr(eq + 1), true, value)) ||
        !ValidUtf8(name) || !ValidUtf8(value)) {
      return "the query is not percent-encoded UTF-8";
    }
    params.emplace(std::move(name), std::move(value));
  }
  return "";
}

ByteRange ParseByteRange(std::string_view header, size_t size) {
  ByteRange whole;
  if (size == 0 || header.substr(0, 6) != "bytes=") return whole;
  const std::string_view spec = header.substr(6);
  if (spec.find(',') != std::string_view::npos) return whole;  // one range at a time
  const size_t dash = spec.find('-');
  if (dash == std::string_view::npos) return whole;
  const std::string_view a = Trim(spec.substr(0, dash));
  const std::string_view b = Trim(spec.substr(dash + 1));
  ByteRange r;
  r.kind = ByteRange::kPart;
  if (a.empty()) {  // the last b bytes
    const std::optional<size_t> n = Count(b);
    if (!n) return whole;
    if (*n == 0) return {ByteRange::kUnsatisfiable, 0, 0};
    r.first = size - std::min(*n, size);
    r.last = size - 1;
    return r;
  }
  const std::optional<size_t> first = Count(a);
  const std::optional<size_t> last = b.empty() ? std::optional<size_t>(size - 1) : Count(b);
  if (!first || !last) return whole;
  if (*first >= size) return {ByteRange::kUnsatisfiable, 0, 0};
  if (*last < *first) return whole;  // not a range at all: ignored
  r.first = *first;
  r.last = std::min(*last, size - 1);
  return r;
}

}  // namespace efase::preview::http
