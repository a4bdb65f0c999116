#include "align/phone_features.h"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <utility>

#include "align/phone_set.h"
#include "base/check.h"

namespace efase::align {
namespace {

struct PhoneRow {
  const char* phone;
  const char* viseme;
  PhoneFeatures features;
};

PhoneFeatures Consonant(
    Place place, Manner manner, bool voiced, bool rounded = false, bool syllabic = false) {
  PhoneFeatures f;
  f.place = place;
  f.manner = manner;
  f.voiced = voiced;
  f.rounded = rounded;
  f.syllabic = syllabic;
  return f;
}

PhoneFeatures Vowel(
    Height height, Backness backness, bool rounded, bool diphthong = false, bool rhotic = false) {
  PhoneFeatures f;
  f.is_vowel = true;
  f.height = height;
  f.backness = backness;
  f.rounded = rounded;
  f.diphthong = diphthong;
  f.rhotic = rhotic;
  f.voiced = true;
  return f;
}

PhoneFeatures RColoured(PhoneFeatures f) {
  f.rhotic = true;
  return f;
}

PhoneFeatures Silence() {
  PhoneFeatures f;
  f.is_silence = true;
  return f;
}

// Three heights cannot hold the open-mid vowels uniformly, so each is placed where General
// American speakers put it (after Ladefoged's chart of American English vowels): eh stays mid
// front; ah (the vowel of "cut") is mid back; ao is lowered to low back, and oy's nucleus with it.
// Diphthongs carry their nucleus. er and axr count as rounded: American r-colouring protrudes
// the lips, which is what the face shows.
const std::vector<PhoneRow>& Rows() {
  using B = Backness;
  using H = Height;
  using M = Manner;
  using P = Place;
  static const std::vector<PhoneRow> rows = {
      {"pau", "silence", Silence()},
      {"aa", "open", Vowel(H::kLow, B::kBack, false)},
      {"ae", "open", Vowel(H::kLow, B::kFront, false)},
      {"ah", "open", Vowel(H::kMid, B::kBack, false)},
      {"ao", "rounded", Vowel(H::kLow, B::kBack, true)},
      {"aw", "open", Vowel(H::kLow, B::kCentral, false, true)},
      {"ax", "central", Vowel(H::kMid, B::kCentral, false)},
      {"axr", "rhotic", Vowel(H::kMid, B::kCentral, true, false, true)},
      {"ay", "open", Vowel(H::kLow, B::kCentral, false, true)},
      {"b", "bilabial", Consonant(P::kBilabial, M::kStop, true)},
      {"ch", "postalveolar", Consonant(P::kPostalveolar, M::kAffricate, false, true)},
      {"d", "alveolar", Consonant(P::kAlveolar, M::kStop, true)},
      {"dh", "dental", Consonant(P::kDental, M::kFricative, true)},
      {"dx", "alveolar", Consonant(P::kAlveolar, M::kFlap, true)},
      {"eh", "spread", Vowel(H::kMid, B::kFront, false)},
      {"el", "alveolar", Consonant(P::kAlveolar, M::kLiquid, true, false, true)},
      {"em", "bilabial", Consonant(P::kBilabial, M::kNasal, true, false, true)},
      {"en", "alveolar", Consonant(P::kAlveolar, M::kNasal, true, false, true)},
      {"er", "rhotic", Vowel(H::kMid, B::kCentral, true, false, true)},
      {"ey", "spread", Vowel(H::kMid, B::kFront, false, true)},
      {"f", "labiodental", Consonant(P::kLabiodental, M::kFricative, false)},
      {"g", "velar", Consonant(P::kVelar, M::kStop, true)},
      {"hh", "velar", Consonant(P::kGlottal, M::kFricative, false)},
      {"hv", "velar", Consonant(P::kGlottal, M::kFricative, true)},
      {"ih", "spread", Vowel(H::kHigh, B::kFront, false)},
      {"ix", "central", Vowel(H::kHigh, B::kCentral, false)},
      {"iy", "spread", Vowel(H::kHigh, B::kFront, false)},
      {"jh", "postalveolar", Consonant(P::kPostalveolar, M::kAffricate, true, true)},
      {"k", "velar", Consonant(P::kVelar, M::kStop, false)},
      {"l", "alveolar", Consonant(P::kAlveolar, M::kLiquid, true)},
      {"m", "bilabial", Consonant(P::kBilabial, M::kNasal, true)},
      {"n", "alveolar", Consonant(P::kAlveolar, M::kNasal, true)},
      {"nx", "alveolar", Consonant(P::kAlveolar, M::kNasal, true)},
      {"ng", "velar", Consonant(P::kVelar, M::kNasal, true)},
      {"ow", "rounded", Vowel(H::kMid, B::kBack, true, true)},
      {"oy", "rounded", Vowel(H::kLow, B::kBack, true, true)},
      {"p", "bilabial", Consonant(P::kBilabial, M::kStop, false)},
      {"r", "rhotic", RColoured(Consonant(P::kPostalveolar, M::kLiquid, true, true))},
      {"s", "alveolar", Consonant(P::kAlveolar, M::kFricative, false)},
      {"sh", "postalveolar", Consonant(P::kPostalveolar, M::kFricative, false, true)},
      {"t", "alveolar", Consonant(P::kAlveolar, M::kStop, false)},
      {"th", "dental", Consonant(P::kDental, M::kFricative, false)},
      {"uh", "rounded", Vowel(H::kHigh, B::kBack, true)},
      {"uw", "rounded", Vowel(H::kHigh, B::kBack, true)},
      {"v", "labiodental", Consonant(P::kLabiodental, M::kFricative, true)},
      {"w", "rounded", Consonant(P::kLabialVelar, M::kGlide, true, true)},
      {"y", "spread", Consonant(P::kPalatal, M::kGlide, true)},
      {"z", "alveolar", Consonant(P::kAlveolar, M::kFricative, true)},
      {"zh", "postalveolar", Consonant(P::kPostalveolar, M::kFricative, true, true)},
  };
  return rows;
}

const PhoneRow* FindRow(std::string_view phone) {
  for (const PhoneRow& row : Rows()) {
    if (phone == row.phone) return &row;
  }
  return nullptr;
}

// Places ordered from the lips back to the glottis; neighbours look partly alike.
int PlaceIndex(Place place) {
  switch (place) {
    case Place::kBilabial:
      return 0;
    case Place::kLabiodental:
      return 1;
    case Place::kDental:
      return 2;
    case Place::kAlveolar:
      return 3;
    case Place::kPostalveolar:
      return 4;
    case Place::kPalatal:
      return 5;
    case Place::kVelar:
      return 6;
    case Place::kGlottal:
      return 7;
    case Place::kNone:
    case Place::kLabialVelar:
      break;
  }
  EFASE_CHECK(false) << "no place index for " << PlaceName(place);
  return -1;
}

double PlaceSimilarity(Place a, Place b) {
  if (a == b) return 1;
  // w is made at the lips and the velum at once: it resembles either, less than a pure one.
  if (a == Place::kLabialVelar || b == Place::kLabialVelar) {
    const Place other = a == Place::kLabialVelar ? b : a;
    return 0.8 * std::max(PlaceSimilarity(Place::kBilabial, other),
                          PlaceSimilarity(Place::kVelar, other));
  }
  const int distance = std::abs(PlaceIndex(a) - PlaceIndex(b));
  return std::max(0.0, 1 - 0.4 * distance);
}

double MannerSimilarity(Manner a, Manner b) {
  if (a == b) return 1;
  if (a > b) std::swap(a, b);  // the pairs below are listed in enum order
  struct Pair {
    Manner first, second;
    double similarity;
  };
  // Full closures look alike whether the air leaves by the nose or not; a tap is a brief stop;
  // an affricate is a stop released into a fricative; liquids and glides are both approximants.
  static constexpr Pair kPairs[] = {
      {Manner::kStop, Manner::kFlap, 0.7},
      {Manner::kStop, Manner::kNasal, 0.5},
      {Manner::kStop, Manner::kAffricate, 0.5},
      {Manner::kFlap, Manner::kNasal, 0.4},
      {Manner::kFlap, Manner::kLiquid, 0.4},
      {Manner::kFricative, Manner::kAffricate, 0.6},
      {Manner::kLiquid, Manner::kGlide, 0.5},
  };
  for (const Pair& p : kPairs) {
    if (p.first == a && p.second == b) return p.similarity;
  }
  return 0;
}

double HeightSimilarity(Height a, Height b) {
  if (a == b) return 1;
  return a == Height::kMid || b == Height::kMid ? 0.5 : 0;
}

double BacknessSimilarity(Backness a, Backness b) {
  if (a == b) return 1;
  return a == Backness::kCentral || b == Backness::kCentral ? 0.5 : 0;
}

// Weights: place > manner > lip rounding > voicing, summing to 1.
double ConsonantScore(const PhoneFeatures& a, const PhoneFeatures& b) {
  return 0.5 * PlaceSimilarity(a.place, b.place) + 0.25 * MannerSimilarity(a.manner, b.manner) +
         0.15 * (a.rounded == b.rounded) + 0.1 * (a.voiced == b.voiced);
}

// Weights: rounding > height > backness > r-colouring, summing to 1.
double VowelScore(const PhoneFeatures& a, const PhoneFeatures& b) {
  const double score =
      0.45 * (a.rounded == b.rounded) + 0.3 * HeightSimilarity(a.height, b.height) +
      0.15 * BacknessSimilarity(a.backness, b.backness) + 0.1 * (a.rhotic == b.rhotic);
  return a.diphthong == b.diphthong ? score : 0.9 * score;
}

// Approximants and h are the consonants whose face is closest to a vowel's, when the lips agree.
double MixedScore(const PhoneFeatures& vowel, const PhoneFeatures& consonant) {
  const bool vowel_like = consonant.manner == Manner::kLiquid ||
                          consonant.manner == Manner::kGlide || consonant.place == Place::kGlottal;
  return vowel_like && vowel.rounded == consonant.rounded ? 0.3 : 0.15;
}

// How alike two phones' features are, in [0, 1]; neither is silence.
double FeatureScore(const PhoneFeatures& a, const PhoneFeatures& b) {
  if (a.is_vowel && b.is_vowel) return VowelScore(a, b);
  if (!a.is_vowel && !b.is_vowel) return ConsonantScore(a, b);
  return a.is_vowel ? MixedScore(a, b) : MixedScore(b, a);
}

}  // namespace

std::optional<PhoneFeatures> FeaturesOf(std::string_view phone) {
  const PhoneRow* row = FindRow(phone);
  if (row == nullptr) return std::nullopt;
  return row->features;
}

std::string_view PlaceName(Place place) {
  switch (place) {
    case Place::kNone:
      return "";
    case Place::kBilabial:
      return "bilabial";
    case Place::kLabiodental:
      return "labiodental";
    case Place::kDental:
      return "dental";
    case Place::kAlveolar:
      return "alveolar";
    case Place::kPostalveolar:
      return "postalveolar";
    case Place::kPalatal:
      return "palatal";
    case Place::kLabialVelar:
      return "labial_velar";
    case Place::kVelar:
      return "velar";
    case Place::kGlottal:
      return "glottal";
  }
  return "";
}

std::string_view MannerName(Manner manner) {
  switch (manner) {
    case Manner::kNone:
      return "";
    case Manner::kStop:
      return "stop";
    case Manner::kFlap:
      return "flap";
    case Manner::kNasal:
      return "nasal";
    case Manner::kFricative:
      return "fricative";
    case Manner::kAffricate:
      return "affricate";
    case Manner::kLiquid:
      return "liquid";
    case Manner::kGlide:
      return "glide";
  }
  return "";
}

std::string_view HeightName(Height height) {
  switch (height) {
    case Height::kNone:
      return "";
    case Height::kHigh:
      return "high";
    case Height::kMid:
      return "mid";
    case Height::kLow:
      return "low";
  }
  return "";
}

std::string_view BacknessName(Backness backness) {
  switch (backness) {
    case Backness::kNone:
      return "";
    case Backness::kFront:
      return "front";
    case Backness::kCentral:
      return "central";
    case Backness::kBack:
      return "back";
  }
  return "";
}

const std::vector<std::string>& VisemeClasses() {
  static const std::vector<std::string> classes = {"silence",
                                                   "bilabial",
                                                   "labiodental",
                                                   "dental",
                                                   "alveolar",
                                                   "postalveolar",
                                                   "velar",
                                                   "rhotic",
                                                   "rounded",
                                                   "spread",
                                                   "open",
                                                   "central"};
  return classes;
}

std::string_view VisemeClass(std::string_view phone) {
  const PhoneRow* row = FindRow(phone);
  return row == nullptr ? std::string_view() : std::string_view(row->viseme);
}

const std::vector<std::string>& VisemePhones(std::string_view viseme) {
  static const std::map<std::string, std::vector<std::string>, std::less<>> phones = [] {
    std::map<std::string, std::vector<std::string>, std::less<>> out;
    for (const std::string& c : VisemeClasses()) out[c];
    for (const std::string& phone : FestivalPhones()) {
      const std::string_view c = VisemeClass(phone);
      EFASE_CHECK(out.count(c) == 1) << "phone '" << phone << "' has no viseme class";
      out.find(c)->second.push_back(phone);
    }
    return out;
  }();
  static const std::vector<std::string> kNone;
  const auto it = phones.find(viseme);
  return it == phones.end() ? kNone : it->second;
}

double PhoneSimilarity(std::string_view a, std::string_view b) {
  const PhoneRow* row_a = FindRow(a);
  const PhoneRow* row_b = FindRow(b);
  if (row_a == nullptr || row_b == nullptr) return 0;
  if (row_a == row_b) return 1;
  if (row_a->features.is_silence || row_b->features.is_silence) return 0;
  const double score = FeatureScore(row_a->features, row_b->features);
  // Same class: 0.7..0.95, never 1; other classes: at most 0.65, below every same-class pair.
  if (std::string_view(row_a->viseme) == row_b->viseme) return 0.7 + 0.25 * score;
  return 0.65 * score;
}

}  // namespace efase::align
