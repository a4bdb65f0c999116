#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "sim/face.h"

namespace efase::sim {

// A phone of Festival's US English set (as its kal_diphone voice writes them) with the
// articulation the simulated face aims for and how strongly it holds it against its
// neighbours (Cohen-Massaro dominance).
struct PhoneTarget {
  std::string_view phone;
  std::string_view viseme;  // class of phones that look alike: "bilabial", "rounded_vowel", ...
  FaceControls target;      // articulation fields only (jaw_deg .. upper_raise)
  double dominance = 1.0;   // strength of this phone's hold on the shape
  double closure_dominance = 1.0;  // on the closure control (bilabials hold it hard)
  double round_dominance = 1.0;    // on rounding (rounded vowels and /w/)
  double tuck_dominance = 1.0;     // on the lower-lip tuck (/f v/)
};

// The phone set, silence ("pau") first.
const std::vector<PhoneTarget>& PhoneTargets();

// The target of `phone`, or nullptr when it is not in the set.
const PhoneTarget* FindPhone(std::string_view phone);

}  // namespace efase::sim
