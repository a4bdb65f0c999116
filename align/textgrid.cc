#include "align/textgrid.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <tuple>
#include <utility>
#include <vector>

#include "base/text.h"

namespace efase::align {

namespace {

// ---------------------------------------------------------------------------------------------
// Decoding to UTF-8.

void AppendUtf8(char32_t code, std::string& out) {
  if (code < 0x80) {
    out += static_cast<char>(code);
  } else if (code < 0x800) {
    out += static_cast<char>(0xC0 | (code >> 6));
    out += static_cast<char>(0x80 | (code & 0x3F));
  } else if (code < 0x10000) {
    out += static_cast<char>(0xE0 | (code >> 12));
    out += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (code & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (code >> 18));
    out += static_cast<char>(0x80 | ((code >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (code & 0x3F));
  }
}

// UTF-16 after its byte-order mark (which is at offsets 0 and 1). Byte offsets in messages are
// of the whole file.
Result<std::string> DecodeUtf16(std::string_view bytes, bool big_endian) {
  const char* name = big_endian ? "UTF-16 BE" : "UTF-16 LE";
  if (bytes.size() % 2 != 0) {
    return Status::Error(std::string(name) + ": odd byte count " + std::to_string(bytes.size()) +
                         ", the last unit is cut at byte offset " +
                         std::to_string(bytes.size() - 1) + "; truncated file?");
  }
  auto unit_at = [&](size_t offset) -> char16_t {
    const auto a = static_cast<unsigned char>(bytes[offset]);
    const auto b = static_cast<unsigned char>(bytes[offset + 1]);
    return static_cast<char16_t>(big_endian ? (a << 8) | b : (b << 8) | a);
  };
  std::string out;
  out.reserve(bytes.size() / 2);
  for (size_t offset = 2; offset < bytes.size(); offset += 2) {
    const char16_t unit = unit_at(offset);
    if (unit >= 0xDC00 && unit <= 0xDFFF) {
      return Status::Error(std::string(name) + ": unpaired low surrogate at byte offset " +
                           std::to_string(offset));
    }
    if (unit >= 0xD800 && unit <= 0xDBFF) {
      const char16_t low = offset + 2 < bytes.size() ? unit_at(offset + 2) : char16_t(0);
      if (low < 0xDC00 || low > 0xDFFF) {
        return Status::Error(std::string(name) + ": unpaired high surrogate at byte offset " +
                             std::to_string(offset));
      }
      AppendUtf8(0x10000 + ((char32_t(unit) - 0xD800) << 10) + (char32_t(low) - 0xDC00), out);
      offset += 2;
      continue;
    }
    AppendUtf8(unit, out);
  }
  return out;
}

bool IsValidUtf8(std::string_view text) {
  size_t i = 0;
  while (i < text.size()) {
    const auto c = static_cast<unsigned char>(text[i]);
    const size_t length = c < 0x80           ? 1
                          : (c >> 5) == 0x6  ? 2
                          : (c >> 4) == 0xE  ? 3
                          : (c >> 3) == 0x1E ? 4
                                             : 0;
    if (length == 0 || i + length > text.size()) return false;
    for (size_t k = 1; k < length; ++k) {
      if ((static_cast<unsigned char>(text[i + k]) & 0xC0) != 0x80) return false;
    }
    i += length;
  }
  return true;
}

// The text as UTF-8, without a byte-order mark.
Result<std::string> DecodeText(std::string_view bytes) {
  if (bytes.size() >= 2 && bytes[0] == '\xFE' && bytes[1] == '\xFF')
    return DecodeUtf16(bytes, true);
  if (bytes.size() >= 2 && bytes[0] == '\xFF' && bytes[1] == '\xFE') {
    return DecodeUtf16(bytes, false);
  }
  if (bytes.substr(0, 3) == "\xEF\xBB\xBF") bytes.remove_prefix(3);
  if (IsValidUtf8(bytes)) return std::string(bytes);
  // Vendor quirk, as Praat reads them: a file that is not valid UTF-8 is ISO 8859-1 (older
  // Praat versions and some tools wrote labels in Latin-1).
  std::string out;
  out.reserve(bytes.size() + bytes.size() / 8);
  for (const char c : bytes) AppendUtf8(static_cast<unsigned char>(c), out);
  return out;
}

// ---------------------------------------------------------------------------------------------
// Tokens: Praat's text files are read as a sequence of "free" values (numbers, "strings" and
// <flags>); everything else ("xmin =", "item [2]:", "intervals: size =") is decoration, skipped,
// which reads the long and the short format alike. '!' starts a comment to the end of the line.

enum class TokenKind { kNumber, kString, kFlag, kEnd };

struct Token {
  TokenKind kind = TokenKind::kEnd;
  std::string text;  // a string's content (quotes undone), a number's or flag's spelling
  int line = 0;
};

const char* KindName(TokenKind kind) {
  switch (kind) {
    case TokenKind::kNumber:
      return "a number";
    case TokenKind::kString:
      return "a \"string\"";
    case TokenKind::kFlag:
      return "a <flag>";
    case TokenKind::kEnd:
      return "the end of the file";
  }
  return "?";
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f'; }

bool StartsNumber(char c) { return (c >= '0' && c <= '9') || c == '-' || c == '+' || c == '.'; }

class Tokenizer {
 public:
  explicit Tokenizer(std::string_view text) : text_(text) {}

  // The next value without consuming it.
  const Token& Peek(std::vector<Problem>& problems) {
    if (!peeked_) {
      next_ = Scan(problems);
      peeked_ = true;
    }
    return next_;
  }
  Token Next(std::vector<Problem>& problems) {
    Peek(problems);
    peeked_ = false;
    return std::move(next_);
  }
  int line() const { return line_; }

 private:
  Token Scan(std::vector<Problem>& problems) {
    while (pos_ < text_.size()) {
      const char c = text_[pos_];
      if (IsSpace(c)) {
        Advance();
      } else if (c == '!') {
        while (pos_ < text_.size() && text_[pos_] != '\n') Advance();
      } else if (c == '"') {
        return ScanString(problems);
      } else if (c == '<') {
        return ScanWord(TokenKind::kFlag);
      } else if (StartsNumber(c)) {
        return ScanWord(TokenKind::kNumber);
      } else {
        while (pos_ < text_.size() && !IsSpace(text_[pos_])) Advance();
      }
    }
    return Token{TokenKind::kEnd, "", line_};
  }

  Token ScanWord(TokenKind kind) {
    Token token{kind, "", line_};
    const size_t start = pos_;
    while (pos_ < text_.size() && !IsSpace(text_[pos_])) Advance();
    token.text = std::string(text_.substr(start, pos_ - start));
    return token;
  }

  // A string may span lines; "" inside it is one quote.
  Token ScanString(std::vector<Problem>& problems) {
    Token token{TokenKind::kString, "", line_};
    Advance();  // the opening quote
    while (pos_ < text_.size()) {
      const char c = text_[pos_];
      Advance();
      if (c != '"') {
        token.text += c;
      } else if (pos_ < text_.size() && text_[pos_] == '"') {
        token.text += '"';
        Advance();
      } else {
        return token;
      }
    }
    problems.push_back({token.line, "string never closed (no matching '\"'); truncated file?"});
    return Token{TokenKind::kEnd, "", line_};
  }

  void Advance() {
    if (text_[pos_] == '\n') ++line_;
    ++pos_;
  }

  std::string_view text_;
  size_t pos_ = 0;
  int line_ = 1;
  Token next_;
  bool peeked_ = false;
};

// ---------------------------------------------------------------------------------------------
// Parsing.

// Reads the values of one TextGrid; a value of the wrong kind ends the reading (the rest cannot
// be placed), recorded as a problem.
class Parser {
 public:
  Parser(std::string_view text, std::vector<Problem>& problems)
      : tokens_(text), problems_(problems) {}

  bool failed() const { return failed_; }

  // True when the next value is of `kind` (and nothing failed).
  bool NextIs(TokenKind kind) { return !failed_ && tokens_.Peek(problems_).kind == kind; }

  std::optional<Token> Expect(TokenKind kind, const std::string& what) {
    if (failed_) return std::nullopt;
    Token token = tokens_.Next(problems_);
    if (token.kind == kind) return token;
    failed_ = true;
    std::string found = KindName(token.kind);
    if (token.kind != TokenKind::kEnd) found += " '" + Printable(token.text) + "'";
    problems_.push_back({token.line,
                         "expected " + std::string(KindName(kind)) + " for " + what + ", found " +
                             found + (token.kind == TokenKind::kEnd ? "; truncated file?" : "")});
    return std::nullopt;
  }

  // A number; NaN (with a problem) when malformed, nullopt when absent.
  std::optional<double> Number(const std::string& what, int* line = nullptr) {
    const std::optional<Token> token = Expect(TokenKind::kNumber, what);
    if (!token) return std::nullopt;
    if (line != nullptr) *line = token->line;
    if (const std::optional<double> value = ParseDouble(token->text)) return *value;
    problems_.push_back(
        {token->line, "malformed number '" + Printable(token->text) + "' for " + what});
    return std::nan("");
  }

  std::optional<std::string> String(const std::string& what) {
    std::optional<Token> token = Expect(TokenKind::kString, what);
    if (!token) return std::nullopt;
    return std::move(token->text);
  }

  // A count: a whole number >= 0; nullopt (with a problem) otherwise.
  std::optional<long long> Count(const std::string& what) {
    int line = 0;
    const std::optional<double> value = Number(what, &line);
    if (!value) return std::nullopt;
    if (!(*value >= 0) || *value != std::floor(*value) || *value > 1e15) {
      if (!std::isnan(*value)) {
        problems_.push_back({line, what + " is not a count: " + std::to_string(*value)});
      }
      return std::nullopt;
    }
    return static_cast<long long>(*value);
  }

  void Add(int line, std::string message) { problems_.push_back({line, std::move(message)}); }
  Token Peek() { return tokens_.Peek(problems_); }

 private:
  Tokenizer tokens_;
  std::vector<Problem>& problems_;
  bool failed_ = false;
};

// How far a time may be outside its range, seconds: the files hold decimal renderings.
constexpr double kTimeSlack = 1e-9;

// Checks xmax >= xmin; false when not (a problem) or when either is NaN (reported already).
bool CheckRange(Parser& parser, double xmin, double xmax, int line, const std::string& what) {
  if (xmax >= xmin) return true;
  if (std::isnan(xmin) || std::isnan(xmax)) return false;  // already reported as malformed
  parser.Add(line, what + ": xmax " + std::to_string(xmax) + " < xmin " + std::to_string(xmin));
  return false;
}

std::string TierName(size_t index, const std::string& name) {
  return "tier " + std::to_string(index + 1) + " ('" + name + "')";
}

// The intervals of an interval tier: (xmin, xmax, "text") triples while a number follows.
void ReadIntervals(Parser& parser,
                   TextGridTier& tier,
                   double tier_min,
                   double tier_max,
                   const std::string& where) {
  double previous_end = -INFINITY;
  while (parser.NextIs(TokenKind::kNumber)) {
    const std::string what = where + " interval " + std::to_string(tier.items.size() + 1);
    Interval interval;
    int end_line = 0;
    const std::optional<double> start = parser.Number(what + " xmin", &interval.line);
    const std::optional<double> end = parser.Number(what + " xmax", &end_line);
    std::optional<std::string> label = parser.String(what + " text");
    if (!start || !end || !label) return;
    interval.start = *start;
    interval.end = *end;
    interval.label = std::move(*label);
    CheckRange(parser, interval.start, interval.end, end_line, what);
    if (interval.start < previous_end - kTimeSlack) {
      parser.Add(interval.line,
                 what + " starts at " + std::to_string(interval.start) +
                     ", before the previous one ends (" + std::to_string(previous_end) +
                     "): out of order or overlapping");
    }
    if (interval.start < tier_min - kTimeSlack || interval.end > tier_max + kTimeSlack) {
      parser.Add(interval.line,
                 what + " [" + std::to_string(interval.start) + ", " +
                     std::to_string(interval.end) + "] is outside its tier [" +
                     std::to_string(tier_min) + ", " + std::to_string(tier_max) + "]");
    }
    previous_end = std::max(previous_end, interval.end);
    tier.items.push_back(std::move(interval));
  }
}

// The points of a text tier: (time, "mark") pairs while a number follows.
void ReadPoints(Parser& parser,
                TextGridTier& tier,
                double tier_min,
                double tier_max,
                const std::string& where) {
  double previous = -INFINITY;
  while (parser.NextIs(TokenKind::kNumber)) {
    const std::string what = where + " point " + std::to_string(tier.items.size() + 1);
    Interval point;
    const std::optional<double> time = parser.Number(what + " time", &point.line);
    std::optional<std::string> mark = parser.String(what + " mark");
    if (!time || !mark) return;
    point.start = point.end = *time;
    point.label = std::move(*mark);
    if (point.start < previous - kTimeSlack) {
      parser.Add(point.line,
                 what + " at " + std::to_string(point.start) +
                     " comes before the previous point (" + std::to_string(previous) +
                     "): out of order");
    }
    if (point.start < tier_min - kTimeSlack || point.start > tier_max + kTimeSlack) {
      parser.Add(point.line,
                 what + " at " + std::to_string(point.start) + " is outside its tier [" +
                     std::to_string(tier_min) + ", " + std::to_string(tier_max) + "]");
    }
    previous = std::max(previous, point.start);
    tier.items.push_back(std::move(point));
  }
}

// One tier, from its class string on; false when the reading cannot go on.
bool ReadTier(Parser& parser, const TextGrid& grid, TextGridTier& tier, size_t index) {
  const int class_line = parser.Peek().line;
  const std::optional<std::string> tier_class = parser.String("tier class");
  std::optional<std::string> name = parser.String("tier name");
  if (!tier_class || !name) return false;
  tier.name = std::move(*name);
  const std::string where = TierName(index, tier.name);
  if (*tier_class != "IntervalTier" && *tier_class != "TextTier") {
    parser.Add(class_line,
               where + ": unknown class '" + Printable(*tier_class) +
                   "', expected \"IntervalTier\" or \"TextTier\"");
    return false;
  }
  tier.points = *tier_class == "TextTier";
  int xmax_line = 0;
  const std::optional<double> xmin = parser.Number(where + " xmin");
  const std::optional<double> xmax = parser.Number(where + " xmax", &xmax_line);
  if (!xmin || !xmax) return false;
  CheckRange(parser, *xmin, *xmax, xmax_line, where);
  if (*xmin < grid.xmin - kTimeSlack || *xmax > grid.xmax + kTimeSlack) {
    parser.Add(xmax_line,
               where + " [" + std::to_string(*xmin) + ", " + std::to_string(*xmax) +
                   "] is outside the grid's range [" + std::to_string(grid.xmin) + ", " +
                   std::to_string(grid.xmax) + "]");
  }
  const int count_line = parser.Peek().line;
  const char* items = tier.points ? "points" : "intervals";
  const std::optional<long long> count = parser.Count(where + " " + items + " size");
  if (!count) return false;
  if (tier.points) {
    ReadPoints(parser, tier, *xmin, *xmax, where);
  } else {
    ReadIntervals(parser, tier, *xmin, *xmax, where);
  }
  if (static_cast<long long>(tier.items.size()) != *count && !parser.failed()) {
    parser.Add(count_line,
               where + ": " + items + ": size = " + std::to_string(*count) + " but " +
                   std::to_string(tier.items.size()) + " follow");
  }
  return !parser.failed();
}

// The header's two strings, "ooTextFile" and "TextGrid"; an error when they are not there.
Status CheckHeader(Parser& parser, std::string_view text) {
  auto not_grid = [&](const std::string& why) {
    return Status::Error("not a TextGrid: " + why + ", found '" + Printable(Trim(text)) + "'");
  };
  if (!parser.NextIs(TokenKind::kString)) return not_grid("expected 'File type = \"ooTextFile\"'");
  const std::string file_type = *parser.String("file type");
  if (file_type == "ooBinaryFile") {
    return Status::Error("not a TextGrid in text format: a binary Praat file; save it as text");
  }
  if (file_type != "ooTextFile" && file_type != "ooTextFile short") {
    return not_grid("expected 'File type = \"ooTextFile\"'");
  }
  if (!parser.NextIs(TokenKind::kString)) return not_grid("expected 'Object class = \"TextGrid\"'");
  const std::string object_class = *parser.String("object class");
  if (object_class != "TextGrid") {
    return Status::Error("not a TextGrid: the file holds a Praat '" + Printable(object_class) +
                         "'");
  }
  return Status::Ok();
}

}  // namespace

bool LooksLikeTextGrid(std::string_view bytes) {
  std::string_view prefix = bytes.substr(0, 1024);
  const bool utf16 = prefix.size() >= 2 &&
                     (prefix.substr(0, 2) == "\xFE\xFF" || prefix.substr(0, 2) == "\xFF\xFE");
  if (utf16 && prefix.size() < bytes.size()) {
    // Whole units only, and not half a surrogate pair.
    prefix = prefix.substr(0, prefix.size() - prefix.size() % 2);
    const size_t last = prefix.size() - 2;
    const bool big_endian = prefix[0] == '\xFE';
    const auto high = static_cast<unsigned char>(prefix[big_endian ? last : last + 1]);
    if (high >= 0xD8 && high <= 0xDB) prefix.remove_suffix(2);
  }
  const Result<std::string> text = DecodeText(prefix);
  if (!text.ok()) return false;
  std::vector<Problem> ignored;
  Parser parser(*text, ignored);
  return CheckHeader(parser, *text).ok();
}

Result<TextGrid> ParseTextGrid(std::string_view bytes, std::vector<Problem>& problems) {
  Result<std::string> decoded = DecodeText(bytes);
  if (!decoded.ok()) return decoded.status();
  const std::string& text = *decoded;
  Parser parser(text, problems);
  EFASE_RETURN_IF_ERROR(CheckHeader(parser, text));
  TextGrid grid;
  int xmax_line = 0;
  const std::optional<double> xmin = parser.Number("grid xmin");
  const std::optional<double> xmax = parser.Number("grid xmax", &xmax_line);
  if (!xmin || !xmax) return grid;
  grid.xmin = *xmin;
  grid.xmax = *xmax;
  CheckRange(parser, grid.xmin, grid.xmax, xmax_line, "grid");
  const std::optional<Token> exists = parser.Expect(TokenKind::kFlag, "'tiers? <exists>'");
  if (!exists || exists->text == "<absent>") return grid;
  const int count_line = parser.Peek().line;
  const std::optional<long long> count = parser.Count("tier count (size)");
  if (!count) return grid;
  // Tiers are read while a class string follows, so a wrong (or huge) count is found out
  // instead of trusted.
  while (parser.NextIs(TokenKind::kString)) {
    grid.tiers.emplace_back();
    if (!ReadTier(parser, grid, grid.tiers.back(), grid.tiers.size() - 1)) break;
  }
  if (!parser.failed()) {
    if (static_cast<long long>(grid.tiers.size()) != *count) {
      parser.Add(count_line,
                 "size = " + std::to_string(*count) + " tiers but " +
                     std::to_string(grid.tiers.size()) + " follow");
    }
    const Token rest = parser.Peek();
    if (rest.kind != TokenKind::kEnd) {
      parser.Add(rest.line,
                 "unexpected " + std::string(KindName(rest.kind)) + " '" + Printable(rest.text) +
                     "' after the last tier");
    }
  }
  return grid;
}

// ---------------------------------------------------------------------------------------------
// Writing.

namespace {

// The shortest decimal that reads back as the same double; Praat's "--undefined--" for NaN
// and infinities.
std::string FormatNumber(double value) {
  if (!std::isfinite(value)) return "--undefined--";
  char buffer[64];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  EFASE_CHECK(ec == std::errc()) << "to_chars of " << value;
  return std::string(buffer, end);
}

std::string Quote(std::string_view text) {
  std::string out = "\"";
  for (const char c : text) {
    out += c;
    if (c == '"') out += '"';
  }
  out += '"';
  return out;
}

// The range of `tier`'s items widened by [xmin, xmax].
std::pair<double, double> Span(const TextGridTier& tier, double xmin, double xmax) {
  for (const Interval& item : tier.items) {
    xmin = std::min(xmin, item.start);
    xmax = std::max(xmax, tier.points ? item.start : item.end);
  }
  return {xmin, xmax};
}

// A tier's range is the grid's (Praat keeps them equal), so every item is within both.
void WriteTier(const TextGridTier& tier, size_t index, double xmin, double xmax, std::string& out) {
  out += "    item [" + std::to_string(index + 1) + "]:\n";
  out += "        class = " + Quote(tier.points ? "TextTier" : "IntervalTier") + " \n";
  out += "        name = " + Quote(tier.name) + " \n";
  out += "        xmin = " + FormatNumber(xmin) + " \n";
  out += "        xmax = " + FormatNumber(xmax) + " \n";
  const std::string items = tier.points ? "points" : "intervals";
  out += "        " + items + ": size = " + std::to_string(tier.items.size()) + " \n";
  for (size_t k = 0; k < tier.items.size(); ++k) {
    const Interval& item = tier.items[k];
    out += "        " + items + " [" + std::to_string(k + 1) + "]:\n";
    if (tier.points) {
      out += "            number = " + FormatNumber(item.start) + " \n";
      out += "            mark = " + Quote(item.label) + " \n";
    } else {
      out += "            xmin = " + FormatNumber(item.start) + " \n";
      out += "            xmax = " + FormatNumber(item.end) + " \n";
      out += "            text = " + Quote(item.label) + " \n";
    }
  }
}

}  // namespace

std::string WriteTextGrid(const TextGrid& grid) {
  // Praat's own long text layout, trailing spaces included.
  double xmin = grid.xmin, xmax = grid.xmax;
  for (const TextGridTier& tier : grid.tiers) std::tie(xmin, xmax) = Span(tier, xmin, xmax);
  std::string out = "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n";
  out += "xmin = " + FormatNumber(xmin) + " \n";
  out += "xmax = " + FormatNumber(xmax) + " \n";
  out += "tiers? <exists> \n";
  out += "size = " + std::to_string(grid.tiers.size()) + " \n";
  out += "item []: \n";
  for (size_t i = 0; i < grid.tiers.size(); ++i) WriteTier(grid.tiers[i], i, xmin, xmax, out);
  return out;
}

}  // namespace efase::align
