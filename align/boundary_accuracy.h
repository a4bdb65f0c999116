#pragma once

// How far an alignment's phone boundaries lie from a reference's (true times of a synthetic
// voice, a person's labels): the two phone sequences are matched by edit distance, phones
// compared as the acoustic model's phones (so "ax" and "ah" are one), and each boundary whose
// phones on both sides are matched in both sequences counts, once. A boundary next to silence
// ("pau" on one side) is counted apart from one between two phones.

#include <string>
#include <vector>

#include "align/alignment.h"

namespace efase::align {

// One boundary found in both: the model phones on its two sides and its two times.
struct MatchedBoundary {
  std::string left, right;
  double reference_s = 0, found_s = 0;
};

struct BoundaryErrors {
  std::vector<double> between_phones_ms;  // |found − reference| of each boundary, ms
  std::vector<double> next_to_silence_ms;
  std::vector<MatchedBoundary> matched;  // every boundary counted, in order
  int reference_boundaries = 0;          // boundaries of the reference (matched or not)
};

// Adds the boundaries of `found` against `reference` (both Festival or ARPAbet labels, in time
// order) to `errors`.
void CompareBoundaries(const std::vector<Interval>& reference,
                       const std::vector<Interval>& found,
                       BoundaryErrors& errors);

struct AccuracySummary {
  int boundaries = 0;
  double within_10 = 0, within_20 = 0, within_25 = 0, within_50 = 0;  // shares, 0..1
  double mean_ms = 0;
};

AccuracySummary Summarize(const std::vector<double>& errors_ms);

// "  1234 boundaries: 82.1 % ≤ 10 ms, 93.0 % ≤ 20 ms, 95.2 % ≤ 25 ms, 99.1 % ≤ 50 ms, mean 7.9 ms"
std::string FormatSummary(const AccuracySummary& summary);

}  // namespace efase::align
