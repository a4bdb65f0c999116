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
  for (size_t i = 0; i < tier.size(); ++i) {
    const Interval& it = tier[i];
    const std::string name = Name(kind, i, it);
    if (std::string_view(kind) == "phone" && !IsFestivalPhone(it.label)) {
      Add(problems, it, name + ": unknown phone (not in Festival's US English phone set)");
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
    if (it.end <= it.start) {
      Add(problems,
          it,
          name + ": duration must be positive, found start " + Seconds(it.start) + ", end " +
              Seconds(it.end));
    }
    if (i == 0 && it.start < -kContiguityEps) {
      Add(problems, it, name + ": starts before 0 (" + Seconds(it.start) + ")");
    }
    if (i > 0 && std::isfinite(tier[i - 1].end) && it.start < tier[i - 1].end - kContiguityEps) {
      Add(problems,
          it,
          name + ": starts at " + Seconds(it.start) + ", before " + Name(kind, i - 1, tier[i - 1]) +
              " ends (" + Seconds(tier[i - 1].end) + "); intervals overlap or are out of order");
    }
    if (options.duration_s >= 0 && it.end > options.duration_s + options.tolerance_s) {
      Add(problems,
          it,
          name + ": ends at " + Seconds(it.end) + ", after the take's end (" +
              Seconds(options.duration_s) + ")");
    }
  }
}

// The phones with every gap (also one before the first phone) filled by a "pau" interval.
std::vector<Interval> FillGaps(const std::vector<Interval>& phones) {
  std::vector<Interval> out;
  out.reserve(phones.size());
  double previous_end = 0;
  for (const Interval& it : phones) {
    if (it.start > previous_end + kContiguityEps) {
      out.push_back({"pau", previous_end, it.start, it.line});
    }
    out.push_back(it);
    // A boundary that differs from the previous end by rounding only is the same boundary.
    if (out.size() > 1 && std::abs(it.start - previous_end) <= kContiguityEps &&
        it.end > previous_end) {
      out.back().start = previous_end;
    }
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
    if (it.label != "pau" && IsFestivalPhone(it.label)) any_speech = true;
  }
  if (alignment.phones.empty()) {
    problems.push_back({0, "no phones"});
  } else if (!any_speech) {
    problems.push_back({0, "only silence: no phone other than 'pau'"});
  }
  CheckTier("word", alignment.words, options, problems);
  if (fixed != nullptr) {
    Alignment result;
    result.phones = FillGaps(alignment.phones);
    result.words = alignment.words;
    *fixed = std::move(result);
  }
  return problems;
}

}  // namespace efase::align
