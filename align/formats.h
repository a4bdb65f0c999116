#pragma once

// Alignment files: Festival labels, HTK/HTS labels, Praat TextGrids (long and short text format,
// UTF-8 and UTF-16, MFA's words/phones tiers) and JSON; detection by content; reading into an
// Alignment in Festival's phone set, and writing.

#include <string>
#include <string_view>
#include <vector>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::align {

enum class AlignFormat { kFestival, kHtk, kTextGrid, kJson };
// "festival", "htk", "textgrid", "json".
std::string_view AlignFormatName(AlignFormat format);
Result<AlignFormat> ParseAlignFormat(std::string_view name);

// The format of `bytes` by content (a TextGrid's "File type = \"ooTextFile\"" in UTF-8 or
// UTF-16, a JSON object, three integer columns of 100 ns units, `end_time [color] phone` lines,
// Festival's "#" header), falling back to `name`'s extension (.TextGrid, .json, .lab). An error
// when none fits.
Result<AlignFormat> DetectAlignFormat(std::string_view bytes, std::string_view name);

struct ReadOptions {
  // TextGrid: the interval tier holding the phones; empty: "phones" (any case), else the only
  // or the last interval tier. The words tier: "words" (any case) when present.
  std::string tier;
};

// What a read gives: the alignment (labels mapped onto the Festival set), the format, and the
// problems found (with line numbers). A file with problems is not a valid alignment.
struct ReadResult {
  AlignFormat format = AlignFormat::kFestival;
  Alignment alignment;
  std::vector<Problem> problems;
};

// Reads an alignment from `bytes` (`name` for messages and detection). Errors (Status) are for
// input that is not an alignment file at all; problems inside a recognizable file (an unknown
// phone, overlapping intervals, xmax < xmin, a malformed line) come back as `problems`, each with
// its line, after validation (alignment.h).
Result<ReadResult> ReadAlignment(std::string_view bytes,
                                 const std::string& name,
                                 const ReadOptions& options = {});
// The same from a file; larger than 64 MiB is refused before reading.
Result<ReadResult> ReadAlignmentFile(const std::string& path, const ReadOptions& options = {});

// Writes `alignment` in `format` (TextGrid: long text format,
// UTF-8, tiers "phones" and, when there are words, "words").
std::string WriteAlignment(const Alignment& alignment, AlignFormat format);
Status WriteAlignmentFile(const std::string& path, const Alignment& alignment, AlignFormat format);

}  // namespace efase::align
