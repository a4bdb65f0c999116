#include "sim/phones.h"

namespace efase::sim {
namespace {

// jaw (deg), lip_open, round, spread, closure, tuck, upper_raise.
FaceControls Shape(double jaw,
                   double open,
                   double round,
                   double spread,
                   double closure = 0,
                   double tuck = 0,
                   double raise = 0) {
  FaceControls c;
  c.jaw_deg = jaw;
  c.lip_open = open;
  c.round = round;
  c.spread = spread;
  c.closure = closure;
  c.tuck = tuck;
  c.upper_raise = raise;
  return c;
}

std::vector<PhoneTarget> MakeTargets() {
  std::vector<PhoneTarget> t = {
      {"pau", "silence", Shape(1, 0, 0, 0), 0.6},
      // Vowels: the jaw opens most for the low vowels, least for the high ones.
      {"aa", "open_vowel", Shape(18, 0.8, 0, 0), 1.2},
      {"ae", "open_vowel", Shape(15, 0.6, 0, 0.35), 1.2},
      {"ah", "open_vowel", Shape(12, 0.5, 0, 0.1), 1.0},
      {"ao", "rounded_vowel", Shape(15, 0.5, 0.55, 0), 1.1, 1, 1.6},
      {"aw", "open_vowel", Shape(15, 0.6, 0.4, 0), 1.1, 1, 1.3},
      {"ax", "mid_vowel", Shape(8, 0.3, 0, 0), 0.7},
      {"ay", "open_vowel", Shape(14, 0.6, 0, 0.25), 1.1},
      {"eh", "mid_vowel", Shape(10, 0.4, 0, 0.35), 1.0},
      {"er", "mid_vowel", Shape(8, 0.3, 0.35, 0), 1.0},
      {"ey", "spread_vowel", Shape(8, 0.35, 0, 0.55), 1.0},
      {"ih", "spread_vowel", Shape(6, 0.3, 0, 0.45), 0.9},
      {"iy", "spread_vowel", Shape(4, 0.25, 0, 0.85), 1.1},
      {"ow", "rounded_vowel", Shape(10, 0.4, 0.85, 0), 1.1, 1, 2.0},
      {"oy", "rounded_vowel", Shape(10, 0.4, 0.55, 0.1), 1.1, 1, 1.6},
      {"uh", "rounded_vowel", Shape(6, 0.3, 0.6, 0), 1.0, 1, 1.6},
      {"uw", "rounded_vowel", Shape(5, 0.25, 1.0, 0), 1.1, 1, 2.2},
      // Consonants.
      {"p", "bilabial", Shape(3, 0, 0, 0, 1), 1.0, 6.0},
      {"b", "bilabial", Shape(3, 0, 0, 0, 1), 1.0, 6.0},
      {"m", "bilabial", Shape(3, 0, 0, 0, 1), 1.0, 6.0},
      {"f", "labiodental", Shape(4, 0, 0, 0, 0, 1), 1.0, 1, 1, 6.0},
      {"v", "labiodental", Shape(4, 0, 0, 0, 0, 1), 1.0, 1, 1, 6.0},
      {"th", "dental", Shape(5, 0.2, 0, 0.1), 0.8},
      {"dh", "dental", Shape(5, 0.2, 0, 0.1), 0.6},
      {"t", "alveolar", Shape(5, 0.15, 0, 0.1), 0.6},
      {"d", "alveolar", Shape(5, 0.15, 0, 0.1), 0.6},
      {"n", "alveolar", Shape(5, 0.15, 0, 0.1), 0.5},
      {"l", "alveolar", Shape(6, 0.2, 0, 0.05), 0.5},
      {"s", "sibilant", Shape(3, 0.1, 0, 0.35), 0.9},
      {"z", "sibilant", Shape(3, 0.1, 0, 0.35), 0.8},
      {"sh", "postalveolar", Shape(5, 0.2, 0.6, 0), 1.0, 1, 1.5},
      {"zh", "postalveolar", Shape(5, 0.2, 0.6, 0), 1.0, 1, 1.5},
      {"ch", "postalveolar", Shape(5, 0.2, 0.6, 0), 1.0, 1, 1.5},
      {"jh", "postalveolar", Shape(5, 0.2, 0.6, 0), 1.0, 1, 1.5},
      {"k", "velar", Shape(7, 0.2, 0, 0), 0.4},
      {"g", "velar", Shape(7, 0.2, 0, 0), 0.4},
      {"ng", "velar", Shape(6, 0.15, 0, 0), 0.4},
      {"hh", "glottal", Shape(8, 0.3, 0, 0), 0.2},
      {"r", "approximant", Shape(5, 0.2, 0.4, 0, 0, 0, 0.3), 0.8, 1, 1.3},
      {"w", "rounded_glide", Shape(3, 0.1, 1.0, 0), 1.0, 1, 2.5},
      {"y", "spread_glide", Shape(4, 0.2, 0, 0.5), 0.7},
  };
  return t;
}

}  // namespace

const std::vector<PhoneTarget>& PhoneTargets() {
  static const std::vector<PhoneTarget> targets = MakeTargets();
  return targets;
}

const PhoneTarget* FindPhone(std::string_view phone) {
  for (const PhoneTarget& t : PhoneTargets()) {
    if (t.phone == phone) return &t;
  }
  return nullptr;
}

}  // namespace efase::sim
