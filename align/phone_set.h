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

// The Festival phone for a label from a file: itself when it is one; ARPAbet ("AH0", "ih1",
// "HH") without its stress digit and in lower case; "" / "sil" / "sp" / "spn" / "<sil>" / "h#"
// (any case) as "pau". An error names the label otherwise.
Result<std::string> MapPhone(std::string_view label);

}  // namespace efase::align
