#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace efase {

// Parses a whole field as a decimal number, independent of the process locale (a comma-decimal
// locale does not change what "1.5" means). Accepts a leading '+', E-notation, and "nan"/"inf" in
// any case. A magnitude beyond the type's range gives ±infinity, one below it ±0 (as strtod).
// Returns nullopt when the field is empty or has anything else in it.
std::optional<double> ParseDouble(std::string_view field);

// The same, correctly rounded straight to float: "7.038531e-26" is the float 0x15AE43FD, which
// parsing to double and then narrowing would miss (double rounding). Beyond float's range:
// ±infinity.
std::optional<float> ParseFloat(std::string_view field);

// Parses a whole field as a base-10 integer (leading '+' or '-' allowed); nullopt otherwise.
std::optional<long long> ParseInt(std::string_view field);

// The text with ASCII letters in lower case (other bytes as they are).
std::string Lower(std::string_view text);

// The field without leading and trailing spaces, tabs, CR and LF.
std::string_view Trim(std::string_view text);

// Splits at every `separator`, keeping empty fields ("a\t\tb" gives "a", "", "b").
std::vector<std::string_view> SplitFields(std::string_view line, char separator);

// The parts with `separator` between them ("a, b, c" from {a, b, c} and ", ").
template <typename Strings>
std::string Join(const Strings& parts, std::string_view separator) {
  std::string out;
  for (const auto& part : parts) {
    if (!out.empty()) out += separator;
    out += part;
  }
  return out;
}

// Splits at runs of spaces and tabs, dropping empty fields.
std::vector<std::string_view> SplitWhitespace(std::string_view line);

// True when every byte is printable ASCII (0x20..0x7E).
bool IsPrintableAscii(std::string_view text);

// True when `text` is well-formed UTF-8: no stray continuation bytes, no overlong forms, no
// surrogates, nothing above U+10FFFF.
bool ValidUtf8(std::string_view text);

// The characters of UTF-8 `text` (its bytes that do not continue a character).
size_t Utf8Length(std::string_view text);

// A printable rendering of `text` for error messages: non-printable bytes become \xNN, and
// the result is cut to at most `max_chars` characters.
std::string Printable(std::string_view text, size_t max_chars = 40);

// RFC 4648 base64 (padding optional) decoded and appended to `out`; false on any other
// character or a broken end.
bool DecodeBase64(std::string_view text, std::vector<uint8_t>* out);

// `bytes` as RFC 4648 base64, with padding.
std::string EncodeBase64(std::string_view bytes);

}  // namespace efase
