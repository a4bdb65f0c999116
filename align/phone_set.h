#pragma once

// Festival's US English phone set (radio/mrpa-style names as Festival's kal_diphone writes them)
// and the mapping onto it from ARPAbet with stress digits (Montreal Forced Aligner, CMUdict),
// in upper or lower case, and from common silence labels.

#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace efase::align {

// Every phone of the set, "pau" included, in a fixed order.
const std::vector<std::string>& FestivalPhones();
bool IsFestivalPhone(std::string_view phone);

// A performance without words (a smile, a sigh, a yawn, listening) takes the place of phones in
// an alignment as one interval labelled "ns_" and its kind: "ns_smile". Its kind is 1 to 24
// lower-case letters, digits or underscores. Such an interval makes a motion node like a phone's
// (beyond the paper, whose database has phones only).
bool IsNonSpeechLabel(std::string_view label);
inline constexpr std::string_view kNonSpeechPrefix = "ns_";
// A label that makes motion nodes or pauses: a Festival phone ("pau" included) or a non-speech
// label.
bool IsPhoneLabel(std::string_view label);

// The Festival phone for a label from a file: itself when it is one; ARPAbet ("AH0", "ih1",
// "HH") without its stress digit and in lower case; "" / "sil" / "sp" / "spn" / "<sil>" / "h#"
// (any case) as "pau"; a non-speech label in lower case. An error names the label otherwise.
Result<std::string> MapPhone(std::string_view label);

}  // namespace efase::align
