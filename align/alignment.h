#pragma once

// A take's phoneme alignment: phone intervals on the take's audio clock (seconds), an optional
// word tier, in Festival's US English phone set (silence is "pau"), and its validation.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace efase::align {

// One labelled interval, start < end, seconds.
struct Interval {
  std::string label;
  double start = 0;
  double end = 0;
  int line = 0;  // line of the source file it came from; 0 when not from a file
  // The automatic aligner's confidence in this phone, 0..1 (align/auto_align.h); none for
  // intervals a person or another tool placed. Only the JSON format carries it.
  std::optional<double> confidence = std::nullopt;
  // Where the automatic aligner's search put this phone's start, before anything moved it (next
  // to a pause, onto the loudness; learned boundary corrections): what corrections are learned
  // against (align/boundary_corrections.h). Every phone the aligner places has one; none for
  // intervals a person or another tool placed. Only the JSON format carries it.
  std::optional<double> frames_start = std::nullopt;
};

struct Alignment {
  std::vector<Interval> phones;  // Festival phone set, "pau" for silence, in time order
  std::vector<Interval> words;   // optional; "" for silence, in time order
};

// A problem found in a file or an alignment: the file's line (0 when it has none) and what.
struct Problem {
  int line = 0;
  std::string message;
};

// "line 12: <message>" (or the message alone when line is 0), one per problem, for errors.
std::string FormatProblems(const std::string& name, const std::vector<Problem>& problems);

struct ValidateOptions {
  // The take's duration, seconds; < 0: unknown (not checked).
  double duration_s = -1;
  // How far the last interval may end past the take's duration: one frame at 120 Hz.
  double tolerance_s = 1.0 / 120.0;
};

// The shortest interval an alignment may have, seconds: 10 µs, under one audio sample at 48 kHz.
// Boundaries that differ by at most 1 µs (label files round times; HTK counts 100 ns) are one
// boundary, and so are an end and a start less than the shortest interval apart.
inline constexpr double kMinIntervalSeconds = 1e-5;

// Checks an alignment: phones known (Festival set), intervals of kMinIntervalSeconds or more,
// increasing and contiguous (a gap between phones becomes a "pau" interval, which `fixed` gets;
// an overlap is a problem), within the take's duration, at least one phone that is not silence.
// Words: in order, not overlapping. Returns the problems (empty when valid); `fixed` (when not
// null) receives the alignment with boundaries that differ by rounding joined and gaps between
// phones filled by silence, which every format writes and reads back as it is.
std::vector<Problem> Validate(const Alignment& alignment,
                              const ValidateOptions& options = {},
                              Alignment* fixed = nullptr);

}  // namespace efase::align
