#pragma once

// Praat TextGrid files: the long ("ooTextFile" with named fields) and the short text format, in
// UTF-8 (with or without a byte-order mark) or UTF-16 (little or big endian, with its mark, as
// Praat writes a file whose labels are not ASCII); interval and point (text) tiers; labels with
// doubled quotes ("" inside a string is one ").

#include <string>
#include <string_view>
#include <vector>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::align {

struct TextGridTier {
  std::string name;
  bool points = false;          // a TextTier: each item is a point, start == end == its time
  std::vector<Interval> items;  // label (UTF-8), start, end, line of the item in the file
};

struct TextGrid {
  double xmin = 0, xmax = 0;
  std::vector<TextGridTier> tiers;
};

// Whether `bytes` start like a TextGrid (in any of the encodings above).
bool LooksLikeTextGrid(std::string_view bytes);

// Parses a TextGrid. Not a TextGrid at all (or undecodable text) is an error; problems inside
// one (xmax < xmin, a count that does not match its items, an interval outside its tier,
// intervals out of order, a malformed number or string) are appended to `problems` with the
// file's line number, and what could be read is returned.
Result<TextGrid> ParseTextGrid(std::string_view bytes, std::vector<Problem>& problems);

// The long text format, UTF-8, "\n" line ends; Praat reads it back.
std::string WriteTextGrid(const TextGrid& grid);

}  // namespace efase::align
