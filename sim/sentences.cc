#include "sim/sentences.h"

#include <algorithm>
#include <random>

namespace efase::sim {
namespace {

// The word bank. Rare phones are carried by: zh (measured, vision, usual, treasure), oy (boy,
// toy, voice, noise), uh (good, book, wolf), th (thick, thing, thought), ng (king, young,
// thing), jh (judge, jar), ch (church, cheese, chose), aw (house, mouse), y (young, usual).
const std::vector<std::string> kNouns = {
    "boy",    "girl",   "house",    "dog",    "book",  "church", "judge", "fish", "ship",  "water",
    "zoo",    "vision", "treasure", "cheese", "voice", "noise",  "thing", "bird", "lake",  "garden",
    "father", "mother", "king",     "wolf",   "shoe",  "moon",   "jar",   "toy",  "mouse", "yacht"};
const std::vector<std::string> kAdjectives = {"happy",
                                              "young",
                                              "good",
                                              "big",
                                              "green",
                                              "blue",
                                              "thick",
                                              "smooth",
                                              "brave",
                                              "cheap",
                                              "usual",
                                              "pleasant",
                                              "old",
                                              "red",
                                              "quiet",
                                              "warm"};
const std::vector<std::string> kVerbs = {"saw",
                                         "found",
                                         "pushed",
                                         "measured",
                                         "judged",
                                         "watched",
                                         "brought",
                                         "heard",
                                         "thought of",
                                         "moved",
                                         "painted",
                                         "chose",
                                         "visited",
                                         "touched",
                                         "loved",
                                         "fed"};
const std::vector<std::string> kTemplates = {
    "The {a} {n} {v} the {n}.",
    "A {n} {v} the {a} {n} by the {n}.",
    "The {n} and the {n} {v} a {a} {n}.",
    "My {a} {n} {v} your {n} again.",
    "Why was the {n} so {a} when we {v} it?",
};

// Draws each list in a shuffled cycle, so every word comes up once per cycle.
class Cycle {
 public:
  Cycle(const std::vector<std::string>& words, std::mt19937_64& rng) : words_(words), rng_(rng) {
    Refill();
  }
  const std::string& Next() {
    if (pos_ == order_.size()) Refill();
    return words_[order_[pos_++]];
  }

 private:
  void Refill() {
    order_.resize(words_.size());
    for (size_t i = 0; i < order_.size(); ++i) order_[i] = i;
    std::shuffle(order_.begin(), order_.end(), rng_);
    pos_ = 0;
  }
  const std::vector<std::string>& words_;
  std::mt19937_64& rng_;
  std::vector<size_t> order_;
  size_t pos_ = 0;
};

}  // namespace

std::vector<std::string> MakeSentences(int count, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Cycle nouns(kNouns, rng), adjectives(kAdjectives, rng), verbs(kVerbs, rng);
  std::vector<std::string> out;
  for (int i = 0; i < count; ++i) {
    std::string s = kTemplates[static_cast<size_t>(i) % kTemplates.size()];
    for (size_t at; (at = s.find('{')) != std::string::npos;) {
      const char slot = s[at + 1];
      const std::string& word = slot == 'n'   ? nouns.Next()
                                : slot == 'a' ? adjectives.Next()
                                              : verbs.Next();
      s.replace(at, 3, word);
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace efase::sim
