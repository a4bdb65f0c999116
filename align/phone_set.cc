#include "align/phone_set.h"

#include <algorithm>
#include <cctype>

#include "base/text.h"

namespace efase::align {
namespace {

bool IsSilenceLabel(const std::string& lower) {
  static const char* const kSilence[] = {"", "sil", "sp", "spn", "<sil>", "h#"};
  return std::any_of(
      std::begin(kSilence), std::end(kSilence), [&](const char* s) { return lower == s; });
}

}  // namespace

const std::vector<std::string>& FestivalPhones() {
  // Festival's radio phone set (festival/lib/radio_phones.scm), which kal_diphone uses, without
  // its non-phone entries "h#" and "brth"; "ix" is added for ARPAbet/TIMIT sources.
  static const std::vector<std::string> phones = {
      "pau", "aa", "ae", "ah", "ao", "aw", "ax", "axr", "ay", "b",  "ch", "d",  "dh",
      "dx",  "eh", "el", "em", "en", "er", "ey", "f",   "g",  "hh", "hv", "ih", "ix",
      "iy",  "jh", "k",  "l",  "m",  "n",  "nx", "ng",  "ow", "oy", "p",  "r",  "s",
      "sh",  "t",  "th", "uh", "uw", "v",  "w",  "y",   "z",  "zh"};
  return phones;
}

bool IsFestivalPhone(std::string_view phone) {
  const std::vector<std::string>& phones = FestivalPhones();
  return std::find(phones.begin(), phones.end(), phone) != phones.end();
}

bool IsNonSpeechLabel(std::string_view label) {
  if (label.size() <= kNonSpeechPrefix.size() || label.size() > kNonSpeechPrefix.size() + 24 ||
      label.substr(0, kNonSpeechPrefix.size()) != kNonSpeechPrefix) {
    return false;
  }
  return std::all_of(label.begin() + kNonSpeechPrefix.size(), label.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
  });
}

bool IsPhoneLabel(std::string_view label) {
  return IsFestivalPhone(label) || IsNonSpeechLabel(label);
}

Result<std::string> MapPhone(std::string_view label) {
  std::string lower = Lower(Trim(label));
  if (IsSilenceLabel(lower)) return std::string("pau");
  if (IsPhoneLabel(lower)) return lower;
  // ARPAbet as CMUdict and the Montreal Forced Aligner write it: a vowel carries its stress,
  // 0 (none), 1 (primary) or 2 (secondary), as a trailing digit.
  if (lower.size() > 1 && lower.back() >= '0' && lower.back() <= '2') {
    lower.pop_back();
    if (lower != "pau" && IsFestivalPhone(lower)) return lower;
  }
  return Status::Error("unknown phone label '" + Printable(label) +
                       "': not in Festival's US English phone set, ARPAbet, a silence label or a "
                       "non-speech label (ns_smile, say)");
}

}  // namespace efase::align
