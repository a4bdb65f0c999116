#pragma once

// Emotion-modifier files (the paper's Table 1, right): lines `end_time emotion`, each interval
// starting where the previous one ended (the first at 0), with the corpus' four emotions.

#include <string>
#include <string_view>
#include <vector>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::align {

// The four emotions of the corpus, as files name them: "neutral", "happy", "angry", "sad".
const std::vector<std::string>& EmotionNames();

// Parses an emotion-modifier file: blank lines and lines starting with ';' or '#' are skipped;
// each other line is a time (seconds) and an emotion (any case; stored in lower case). Problems,
// with their line numbers: a line without exactly two fields, a time that is not a number or not
// increasing, an emotion other than the four, no interval at all.
std::vector<Interval> ParseEmotionModifiers(std::string_view text, std::vector<Problem>& problems);

// The same format back: "end_time emotion" lines, times with 4 decimals.
std::string WriteEmotionModifiers(const std::vector<Interval>& intervals);

}  // namespace efase::align
