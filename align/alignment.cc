#include "align/alignment.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "align/phone_set.h"
#include "base/text.h"

namespace efase::align {
namespace {

// Intervals whose boundaries differ by less than this are taken as contiguous: label files
// round times (Festival to 0.1 ms, HTK to 100 ns) and TextGrids store decimal text.
constexpr double kContiguityEps = 1e-6;

// The latest time an alignment may name: about 11.6 days, far beyond any take, and well inside
// what every format writes exactly (HTK counts 100 ns in 64-bit integers).
constexpr double kMaxTimeSeconds = 1e6;

// Two boundaries that differ by rounding only: the same boundary. Validation and FillGaps ask
// the same question, so an alignment that validates is contiguous exactly once fixed.
bool SameBoundary(double a, double b) { return std::abs(a - b) <= kContiguityEps; }

// Where an interval starts once fixed, after an interval (or the take's start) ending at
// `previous_end`: a start within rounding of that end, or after it by less than the shortest
// interval, is that end; any other start stays.
double FixedStart(double start, double previous_end) {
  const double gap = start - previous_end;
  if (SameBoundary(start, previous_end) || (gap > 0 && gap < kMinIntervalSeconds)) {
    return previous_end;
  }
  return start;
}

// Shorter than the shortest interval, with slack for the rounding of its two boundaries.
bool TooShort(double start, double end) { return end - start < kMinIntervalSeconds * (1 - 1e-9); }

std::string Seconds(double t) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.6g s", t);
  return buffer;
}

// "phone 3 'ay'" / "word 2 'hello'", 1-based, for messages that must say which interval.
std::string Name(const char* kind, size_t index, const Interval& interval) {
  return std::string(kind) + " " + std::to_string(index + 1) + " '" + Printable(interval.label) +
         "'";
}

void Add(std::vector<Problem>& problems, const Interval& interval, std::string message) {
  problems.push_back({interval.line, std::move(message)});
}

// Checks one tier: phones known (for the phone tier), times finite, positive durations, not
// before 0, in order without overlap, within the take.
void CheckTier(const char* kind,
               const std::vector<Interval>& tier,
               const ValidateOptions& options,
               std::vector<Problem>& problems) {
  double previous_end = 0;  // the latest end so far
  for (size_t i = 0; i < tier.size(); ++i) {
    const Interval& it = tier[i];
    const std::string name = Name(kind, i, it);
    if (std::string_view(kind) == "phone" && !IsPhoneLabel(it.label)) {
      Add(problems,
          it,
          name +
              ": unknown phone (not in Festival's US English phone set, nor a non-speech "
              "label such as ns_smile)");
    }
    if (!std::isfinite(it.start) || !std::isfinite(it.end)) {
      Add(problems, it, name + ": times must be finite numbers");
      continue;
    }
    if (std::fabs(it.start) > kMaxTimeSeconds || std::fabs(it.end) > kMaxTimeSeconds) {
      Add(problems,
          it,
          name + ": times must lie within " + Seconds(kMaxTimeSeconds) + ", found start " +
              Seconds(it.start) + ", end " + Seconds(it.end));
      continue;
    }
    // The duration the interval has once fixed (its start joined to the previous end).
    const double start = FixedStart(it.start, previous_end);
    if (it.end <= it.start) {
      Add(problems,
          it,
          name + ": duration must be positive, found start " + Seconds(it.start) + ", end " +
              Seconds(it.end));
    } else if (TooShort(start, it.end)) {
      Add(problems,
          it,
          name + ": lasts " + Seconds(it.end - start) + ", less than " +
              Seconds(kMinIntervalSeconds) + " (under one audio sample)");
    }
    if (i == 0 && it.start < -kContiguityEps) {
      Add(problems, it, name + ": starts before 0 (" + Seconds(it.start) + ")");
    }
    if (i > 0 && std::isfinite(tier[i - 1].end) && it.start < tier[i - 1].end &&
        !SameBoundary(it.start, tier[i - 1].end)) {
      Add(problems,
          it,
          name + ": starts at " + Seconds(it.start) + ", before " + Name(kind, i - 1, tier[i - 1]) +
              " ends (" + Seconds(tier[i - 1].end) + "); intervals overlap or are out of order");
    }
    if (std::isfinite(it.end)) previous_end = std::max(previous_end, it.end);
    if (options.duration_s >= 0 && it.end > options.duration_s + options.tolerance_s) {
      Add(problems,
          it,
          name + ": ends at " + Seconds(it.end) + ", after the take's end (" +
              Seconds(options.duration_s) + ")");
    }
  }
}

// The tier with every start that differs from the previous end by rounding only (or by a gap
// shorter than the shortest interval) joined to it; with `fill`, every other gap (also one
// before the first interval) filled by a "pau" interval.
std::vector<Interval> Contiguous(const std::vector<Interval>& tier, bool fill) {
  std::vector<Interval> out;
  out.reserve(tier.size());
  double previous_end = 0;
  for (const Interval& it : tier) {
    const double start = FixedStart(it.start, previous_end);
    if (fill && start > previous_end) out.push_back({"pau", previous_end, start, it.line});
    out.push_back(it);
    if (start == previous_end && it.end > previous_end) out.back().start = previous_end;
    if (std::isfinite(it.end)) previous_end = std::max(previous_end, it.end);
  }
  return out;
}

}  // namespace

std::string FormatProblems(const std::string& name, const std::vector<Problem>& problems) {
  std::string out;
  for (const Problem& p : problems) {
    if (!out.empty()) out += '\n';
    if (!name.empty()) out += name + ": ";
    if (p.line > 0) out += "line " + std::to_string(p.line) + ": ";
    out += p.message;
  }
  return out;
}

std::vector<Problem> Validate(const Alignment& alignment,
                              const ValidateOptions& options,
                              Alignment* fixed) {
  std::vector<Problem> problems;
  CheckTier("phone", alignment.phones, options, problems);
  bool any_speech = false;
  for (const Interval& it : alignment.phones) {
    if (it.label != "pau" && IsPhoneLabel(it.label)) {
      any_speech = true;
    }
  }
  if (alignment.phones.empty()) {
    problems.push_back({0, "no phones"});
  } else if (!any_speech) {
    problems.push_back({0, "only silence: no phone other than 'pau'"});
  }
  CheckTier("word", alignment.words, options, problems);
  if (fixed != nullptr) {
    Alignment result;
    result.phones = Contiguous(alignment.phones, /*fill=*/true);
    result.words = Contiguous(alignment.words, /*fill=*/false);
    *fixed = std::move(result);
  }
  return problems;
}

}  // namespace efase::align
