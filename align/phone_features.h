#pragma once

// Phonetic features of Festival's US English phones (align/phone_set.h), the viseme classes the
// phones fall into (phones that look alike on the face: lips, jaw, visible teeth and tongue),
// and a similarity of two phones for grading a triphone-context mismatch in facial motion
// synthesis (how much a neighbouring phone shapes the face alike).
//
// Viseme classes, every phone of FestivalPhones() in exactly one:
//   silence       pau
//   bilabial      p b m em              lips closed
//   labiodental   f v                   lower lip under the upper teeth
//   dental        th dh                 tongue tip between the teeth
//   alveolar      t d n s z l dx nx en el
//                                       jaw nearly closed, teeth showing, tongue tip hidden
//   postalveolar  sh zh ch jh           lips protruded, teeth close
//   velar         k g ng hh hv          nothing of their own shows: the tongue works behind
//                                       the teeth (k g ng) or in the glottis (hh hv), so lips
//                                       and jaw follow the neighbouring vowels. hh/hv have no
//                                       place in the mouth at all; they join the velars, the
//                                       other class that borrows its shape from the context,
//                                       rather than getting a class of their own.
//   rhotic        r er axr              American r is bunched with slightly protruded, narrowed
//                                       lips: rounder than the central vowels, far less than
//                                       w/uw. er and axr are r made syllabic with the same
//                                       tongue and lips, so they look like r, not like ax.
//   rounded       w uw uh ow ao oy      lips rounded (w is uw's glide)
//   spread        iy ih ey eh y         lips spread, jaw high to mid (y is iy's glide)
//   open          aa ae ah aw ay        jaw open, lips neutral (diphthongs by their nucleus)
//   central       ax ix                 reduced vowels: jaw half open, lips relaxed
//
// All functions are pure and thread-safe; the tables are built once, on first use.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace efase::align {

// Where a consonant is made. kLabialVelar is w (lips rounded and tongue back at once).
enum class Place {
  kNone,  // vowels and silence
  kBilabial,
  kLabiodental,
  kDental,
  kAlveolar,
  kPostalveolar,  // r and sh zh ch jh
  kPalatal,
  kLabialVelar,
  kVelar,
  kGlottal,
};

// How a consonant is made. Approximants are split into liquids (l, el, r) and glides (w, y);
// kFlap is the alveolar tap dx (the nasal tap nx counts as kNasal).
enum class Manner {
  kNone,  // vowels and silence
  kStop,
  kFlap,
  kNasal,
  kFricative,
  kAffricate,
  kLiquid,
  kGlide,
};

// Tongue height and backness of a vowel; a diphthong has those of its nucleus (first target).
enum class Height { kNone, kHigh, kMid, kLow };
enum class Backness { kNone, kFront, kCentral, kBack };

// The features of one phone. Consonant fields are kNone for vowels and silence, vowel fields
// kNone for consonants and silence.
struct PhoneFeatures {
  bool is_vowel = false;    // a vowel (diphthongs and er/axr included)
  bool is_silence = false;  // pau
  // Consonants.
  Place place = Place::kNone;
  Manner manner = Manner::kNone;
  bool syllabic = false;  // em en el: a consonant forming a syllable of its own
  // Vowels.
  Height height = Height::kNone;
  Backness backness = Backness::kNone;
  bool diphthong = false;  // aw ay ey ow oy
  // Any phone.
  bool voiced = false;   // vocal folds vibrating: every vowel, voiced consonants; not pau
  bool rounded = false;  // lips rounded or protruded: rounded vowels, er axr, w r sh zh ch jh
  bool rhotic = false;   // r-coloured: r er axr
};

// The features of `phone` (a Festival phone, "pau" included); nullopt for any other label.
std::optional<PhoneFeatures> FeaturesOf(std::string_view phone);

// The enum values' names in lower_snake ("bilabial", "labial_velar", "stop", "high", ...); ""
// for kNone.
std::string_view PlaceName(Place place);
std::string_view MannerName(Manner manner);
std::string_view HeightName(Height height);
std::string_view BacknessName(Backness backness);

// The viseme class names of the table above, in that order.
const std::vector<std::string>& VisemeClasses();

// The viseme class of `phone` (one of VisemeClasses()); "" for a label that is not a Festival
// phone. The view refers to static storage.
std::string_view VisemeClass(std::string_view phone);

// The phones of `viseme`, in FestivalPhones() order; empty for an unknown class name. Together
// the classes partition FestivalPhones().
const std::vector<std::string>& VisemePhones(std::string_view viseme);

// How much `a` and `b` shape the face alike, in [0, 1]; symmetric; 1 exactly when a == b.
// - Same viseme class: 0.7 to 0.95, higher with more shared features (p–b above p–m).
// - Otherwise a feature score times 0.65, so every same-class pair ranks above every
//   cross-class pair. Consonants: place of articulation counts most (neighbouring places get
//   partial credit), then manner, then lip rounding, voicing least. Vowels: rounding counts
//   most, then height, then backness, then r-colouring; a diphthong against a monophthong
//   loses a tenth.
// - A vowel against a consonant of another class: at most 0.2 (0.195 for a liquid, glide or h
//   with the vowel's lip rounding, 0.0975 otherwise); w–uw, y–iy, r–er are same-class pairs.
// - "pau" against any other phone: 0 (no context is no articulation at all).
// - A label that is not a Festival phone: 0 against anything, itself included (nothing is
//   known about how it looks); map labels first (MapPhone in align/phone_set.h).
double PhoneSimilarity(std::string_view a, std::string_view b);

}  // namespace efase::align
