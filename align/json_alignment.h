#pragma once

// Alignments as JSON, the shape `efase align check --json` prints:
//   {"phones": [{"phone": "ay", "start": 0.22, "end": 0.3819, "confidence": 0.93}, ...],
//    "words":  [{"word": "I", "start": 0.22, "end": 0.3819}, ...]}
// times in seconds; "words" is optional, and so are an interval's "confidence" (0..1, the
// automatic aligner's) and "frames_start" (seconds: where the aligner's search put the phone's
// start, Interval::frames_start); other members (such as "format" and "problems") are ignored.

#include <string>
#include <string_view>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::align {

// Parses the object, labels as written (not mapped). Text that is not JSON, or not an object
// with a "phones" array, is an error; an element that is not {phone|word: string, start: number,
// end: number} is appended to `problems` (named by its array index: JSON carries no useful line
// for it) and skipped.
Result<Alignment> ParseJsonAlignment(std::string_view text, std::vector<Problem>& problems);

// The object above, indented by 2, times with the digits that read back exactly, "words" only
// when there are any.
std::string WriteJsonAlignment(const Alignment& alignment);

}  // namespace efase::align
