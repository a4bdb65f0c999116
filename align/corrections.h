#pragma once

// Hand corrections of a phoneme alignment: pure functions that take an alignment and return a
// corrected copy. The input is never modified. Indices are 0-based into `phones`; times are
// seconds on the take's audio clock. Each function refuses (an error naming the operation, the
// index and the times involved) an edit that makes no sense or whose result would not pass
// Validate (alignment.h) with default options. Phone labels go through MapPhone, so ARPAbet
// ("AH0") and silence labels ("sil") are accepted. The word tier is left as it is, except that
// MoveBoundary also moves a word boundary lying at the moved time (within 1e-9 s).
// Thread-safety: all functions are pure and may be called concurrently.

#include <optional>
#include <string_view>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::align {

// Word boundaries within this many seconds of a moved phone boundary move with it.
inline constexpr double kWordBoundaryMatchS = 1e-9;

// Moves the boundary between phones[index - 1] and phones[index] (index in 1..n-1) to
// `new_time_s`. Errors: index out of range; a new time at or past the start of phones[index - 1]
// or the end of phones[index] (each phone keeps a positive duration; the message names the
// neighbour); a word that would lose its duration.
Result<Alignment> MoveBoundary(const Alignment& alignment, size_t index, double new_time_s);

// Replaces the label of phones[index] by MapPhone(phone). Errors: index out of range, an unknown
// label (named), a result with only silence.
Result<Alignment> Relabel(const Alignment& alignment, size_t index, std::string_view phone);

// Splits phones[index] at `time_s`, strictly inside it, into [start, time_s) labelled
// `left_phone` and [time_s, end) labelled `right_phone`. Errors: index out of range, a time not
// strictly inside the phone, an unknown label, a result with only silence.
Result<Alignment> Split(const Alignment& alignment,
                        size_t index,
                        double time_s,
                        std::string_view left_phone,
                        std::string_view right_phone);

// Merges phones[index] and phones[index + 1] (index in 0..n-2) into one interval labelled
// `phone` when given, phones[index]'s label otherwise. Errors: index out of range, an unknown
// label, a result with only silence.
Result<Alignment> Merge(const Alignment& alignment,
                        size_t index,
                        std::optional<std::string_view> phone = std::nullopt);

// Inserts a boundary at `time_s`, strictly inside some phone: the left part keeps its label, the
// right part gets `phone`. Errors: a time on an existing boundary or outside every phone, an
// unknown label.
Result<Alignment> Insert(const Alignment& alignment, double time_s, std::string_view phone);

// Removes phones[index]; its time goes to the previous phone, or to the next one when index is
// 0. Errors: index out of range, the only phone, a result with no phone other than silence.
Result<Alignment> Delete(const Alignment& alignment, size_t index);

}  // namespace efase::align
