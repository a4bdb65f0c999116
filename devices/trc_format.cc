#include "devices/trc_format.h"

#include "base/text.h"

namespace efase::devices::trc {
namespace {

// The length of the valid UTF-8 sequence starting at text[i], or 0 when there is none
// (RFC 3629 section 4: no overlong forms, no surrogates, nothing above U+10FFFF).
size_t Utf8SequenceLength(std::string_view text, size_t i) {
  const auto lead = static_cast<unsigned char>(text[i]);
  if (lead < 0x80) return 1;
  size_t length = 0;
  unsigned char low = 0x80;
  unsigned char high = 0xBF;
  if (lead >= 0xC2 && lead <= 0xDF) {
    length = 2;
  } else if (lead >= 0xE0 && lead <= 0xEF) {
    length = 3;
    if (lead == 0xE0) low = 0xA0;
    if (lead == 0xED) high = 0x9F;
  } else if (lead >= 0xF0 && lead <= 0xF4) {
    length = 4;
    if (lead == 0xF0) low = 0x90;
    if (lead == 0xF4) high = 0x8F;
  } else {
    return 0;
  }
  if (i + length > text.size()) return 0;
  for (size_t k = 1; k < length; ++k) {
    const auto byte = static_cast<unsigned char>(text[i + k]);
    if (byte < (k == 1 ? low : 0x80) || byte > (k == 1 ? high : 0xBF)) return 0;
  }
  return length;
}

}  // namespace

std::string Quoted(std::string_view text) { return "'" + Printable(text) + "'"; }

// What makes `text` unfit for a header: a control byte other than tab (a NUL usually means a
// binary or UTF-16 file), or, with `utf8`, a byte that is not valid UTF-8. Nullopt when fit.
std::optional<std::string> HeaderTextProblem(std::string_view text, bool utf8) {
  for (size_t i = 0; i < text.size();) {
    const auto c = static_cast<unsigned char>(text[i]);
    if ((c < 0x20 && c != '\t') || c == 0x7F) {
      return "control byte " + Printable(text.substr(i, 1)) + " at column " +
             std::to_string(i + 1) + "; not a text TRC file?";
    }
    const size_t length = utf8 ? Utf8SequenceLength(text, i) : 1;
    if (length == 0) {
      return "byte " + Printable(text.substr(i, 1)) + " at column " + std::to_string(i + 1) +
             " is not valid UTF-8; marker names and units must be UTF-8";
    }
    i += length;
  }
  return std::nullopt;
}

}  // namespace efase::devices::trc
