#include "align/htk_labels.h"

#include <cmath>
#include <limits>
#include <optional>

#include "base/text.h"

namespace efase::align {
namespace {

bool IsMlfFraming(std::string_view line) {
  return line == "#!MLF!#" || line == "." || line.front() == '"';
}

}  // namespace

Result<std::vector<Interval>> ParseHtkLabels(std::string_view text,
                                             std::vector<Problem>& problems) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  const std::vector<std::string_view> lines = SplitFields(text, '\n');
  std::vector<Interval> intervals;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = Trim(lines[i]);
    const int line_number = static_cast<int>(i + 1);
    if (line.empty() || IsMlfFraming(line)) continue;
    const std::vector<std::string_view> fields = SplitWhitespace(line);
    const std::optional<long long> start = ParseInt(fields[0]);
    const std::optional<long long> end = fields.size() >= 2 ? ParseInt(fields[1]) : std::nullopt;
    if (!start || !end) {
      problems.push_back({line_number,
                          "expected 'start end label' with integer times in 100 ns units, found '" +
                              Printable(line) + "'"});
      continue;
    }
    if (fields.size() < 3) {
      problems.push_back({line_number, "missing label after the times"});
      continue;
    }
    intervals.push_back({std::string(fields[2]),
                         static_cast<double>(*start) / kHtkUnitsPerSecond,
                         static_cast<double>(*end) / kHtkUnitsPerSecond,
                         line_number});
  }
  if (intervals.empty()) {
    return Status::Error(
        "not an HTK label file: no 'start end label' line (integer times in 100 ns units)");
  }
  return intervals;
}

std::string WriteHtkLabels(const std::vector<Interval>& intervals) {
  // Times in whole 100 ns units, each boundary rounded to the nearest. Rounding can take a unit
  // from an interval: one that lasted the shortest interval or more keeps it, its end moved on
  // by that unit (and a contiguous next interval starts there), so what is written validates.
  const auto units = [](double t) { return std::llround(t * kHtkUnitsPerSecond); };
  const int64_t shortest = std::llround(kMinIntervalSeconds * kHtkUnitsPerSecond);
  std::string out;
  int64_t previous_end = std::numeric_limits<int64_t>::min();
  double previous_end_s = 0;
  for (const Interval& it : intervals) {
    std::string label = it.label.empty() ? std::string("pau") : it.label;
    for (char& c : label) {
      if (c == ' ' || c == '\t' || c == '\r' || c == '\n') c = '_';
    }
    int64_t start = units(it.start);
    if (it.start == previous_end_s && previous_end != std::numeric_limits<int64_t>::min()) {
      start = previous_end;
    }
    int64_t end = units(it.end);
    const bool long_enough = it.end - it.start >= kMinIntervalSeconds * (1 - 1e-9);
    if (long_enough && end - start < shortest) end = start + shortest;
    out += std::to_string(start) + " " + std::to_string(end) + " " + label + "\n";
    previous_end = end;
    previous_end_s = it.end;
  }
  return out;
}

}  // namespace efase::align
