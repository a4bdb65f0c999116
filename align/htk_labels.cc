#include "align/htk_labels.h"

#include <cmath>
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
  std::string out;
  for (const Interval& it : intervals) {
    std::string label = it.label.empty() ? std::string("pau") : it.label;
    for (char& c : label) {
      if (c == ' ' || c == '\t' || c == '\r' || c == '\n') c = '_';
    }
    out += std::to_string(std::llround(it.start * kHtkUnitsPerSecond)) + " " +
           std::to_string(std::llround(it.end * kHtkUnitsPerSecond)) + " " + label + "\n";
  }
  return out;
}

}  // namespace efase::align
