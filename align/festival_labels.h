#pragma once

// Festival (ESPS/xwaves) label files, as Festival's utt.save.segs and utt.save.words write them:
// optional header lines up to a line "#", then one line per interval, `end_time color label`
// (color an ignored number) or `end_time label` (the two-column form), end times in seconds;
// each interval starts where the previous one ends, the first at 0. Blank lines, lines starting
// with "#" after the header, and CRLF line ends are accepted; a header "separator ;" line makes
// the label end at that character.

#include <string>
#include <string_view>
#include <vector>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::align {

// Parses the intervals of a label file, labels as written (not mapped), each with its line.
// Problems inside the file (a time that is not a number, an end time before the previous one, a
// line without a label) are appended to `problems` with their line and the line is skipped.
// An error when no line of the text is a label line at all.
//
// `words`: the text is a words file (utt.save.words). Festival writes 0 as the end time of a word
// without segments of its own, such as the "'s" of "Jeff's", whose sound ends the previous word;
// such a word is joined onto the previous one ("Jeff's"; other labels after a space) instead of
// being reported as a decreasing time.
Result<std::vector<Interval>> ParseFestivalLabels(std::string_view text,
                                                  std::vector<Problem>& problems,
                                                  bool words = false);

// The "#" header form with color 100, times in seconds with as many digits as they need to read
// back exactly. A gap before an interval becomes an interval labelled `gap_label`, and an empty
// label is written as `gap_label`; whitespace inside a label becomes '_'.
std::string WriteFestivalLabels(const std::vector<Interval>& intervals,
                                std::string_view gap_label = "pau");

}  // namespace efase::align
