#pragma once

// HTK/HTS label files: one segment per line, `start end label`, times as integers in HTK's
// 100 ns units; further columns (HTS's scores, aux labels) are ignored. HTK master label files'
// "#!MLF!#" line, quoted file-name lines and "." terminators are skipped (one file's labels).

#include <string>
#include <string_view>
#include <vector>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::align {

// HTK time units per second (100 ns each).
constexpr double kHtkUnitsPerSecond = 1e7;

// Parses the segments, times in seconds, labels as written (not mapped), each with its line.
// A malformed line (times that are not integers, a missing label) is appended to `problems` and
// skipped; order and overlaps are left to Validate (alignment.h), which names the lines. An error
// when no line of the text is a segment line at all.
Result<std::vector<Interval>> ParseHtkLabels(std::string_view text, std::vector<Problem>& problems);

// `start end label` lines in 100 ns units (times rounded to the nearest unit), "\n" ends; an
// empty label is written as "pau" and whitespace inside a label becomes '_'.
std::string WriteHtkLabels(const std::vector<Interval>& intervals);

}  // namespace efase::align
