#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace efase::sim {

// `count` sentences for a capture corpus, built from templates over a small word bank chosen so
// that every phone of Festival's US English set occurs (from about 16 sentences on) and common
// triphones recur ("the", plural endings, past tenses). Deterministic for a seed.
std::vector<std::string> MakeSentences(int count, uint64_t seed);

}  // namespace efase::sim
