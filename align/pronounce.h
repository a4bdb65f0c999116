#pragma once

// Pronunciations from Festival's front end (Debian's festival, voice kal_diphone's lexicon,
// letter-to-sound rules and post-lexical rules): text normalisation ("42" → "forty two"), the
// words' phones in Festival's US English set, and where Festival would put a phrase break.
// The same front end that speaks texts elsewhere in efase (align/speech.h), so that the phones
// of an automatic alignment are the phones the rest of the system knows.

#include <string>
#include <vector>

#include "base/status.h"

namespace efase::align {

// One word as written in the text (a Festival token: "Jeff's", "42", "e.g"; punctuation off).
struct PronouncedWord {
  std::string text;
  std::vector<std::string> phones;  // Festival phone set, never "pau", never empty
  bool phrase_break = false;        // Festival predicts a pause after it
};

struct Pronunciation {
  std::vector<PronouncedWord> words;  // in order; at least one
};

// Pronounces every text with one Festival process (about a second to start; then a few
// milliseconds a text). Errors, naming the text (by index when there are several): an empty or
// blank text, a word Festival cannot say (no letters it knows, as in "中文"), festival missing
// or failing.
Result<std::vector<Pronunciation>> PronounceAll(const std::vector<std::string>& texts);

// Every text with one Festival process, each text's result on its own: a text Festival cannot
// say (or an empty one) fails alone. The outer error is festival missing or failing.
Result<std::vector<Result<Pronunciation>>> PronounceEach(const std::vector<std::string>& texts);

// One text; errors as PronounceAll.
Result<Pronunciation> Pronounce(const std::string& text);

}  // namespace efase::align
