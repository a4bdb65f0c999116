#include "align/festival_labels.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <optional>

#include "base/text.h"

namespace efase::align {
namespace {

// The lines of `text`, without their "\r\n" or "\n" ends, after a UTF-8 byte-order mark.
std::vector<std::string_view> Lines(std::string_view text) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  std::vector<std::string_view> lines = SplitFields(text, '\n');
  for (std::string_view& line : lines) {
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  }
  return lines;
}

bool StartsWithNumber(std::string_view line) {
  const std::vector<std::string_view> fields = SplitWhitespace(line);
  return !fields.empty() && ParseDouble(fields[0]).has_value();
}

// Where the data begin: after the first line "#" when no label line comes before it (ESPS
// header: "signal ...", "separator ;", "nfields 1", ...), else at the first line.
struct Header {
  size_t first_data_line = 0;
  std::optional<char> separator;
};

Header ReadHeader(const std::vector<std::string_view>& lines) {
  Header header;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string_view line = Trim(lines[i]);
    if (line == "#") {
      header.first_data_line = i + 1;
      return header;
    }
    if (StartsWithNumber(line)) break;
    const std::vector<std::string_view> fields = SplitWhitespace(line);
    if (fields.size() == 2 && fields[0] == "separator" && fields[1].size() == 1) {
      header.separator = fields[1][0];
    }
  }
  return Header{};
}

std::string_view After(std::string_view line, std::string_view field) {
  return Trim(line.substr(static_cast<size_t>(field.data() + field.size() - line.data())));
}

// What one data line holds, or why it holds nothing.
struct LabelLine {
  double end = 0;
  std::string_view label;
  std::string problem;  // empty when the line is a label line
};

LabelLine ParseLine(std::string_view line, bool& three_column) {
  LabelLine out;
  const std::vector<std::string_view> fields = SplitWhitespace(line);
  const std::optional<double> end = ParseDouble(fields[0]);
  if (!end) {
    out.problem = "expected an end time in seconds, found '" + Printable(fields[0]) + "'";
    return out;
  }
  if (!std::isfinite(*end)) {
    out.problem = "end time '" + Printable(fields[0]) + "' is not a finite number";
    return out;
  }
  out.end = *end;
  const bool second_is_number = fields.size() >= 2 && ParseDouble(fields[1]).has_value();
  if (fields.size() >= 3 && second_is_number) {
    three_column = true;
    out.label = After(line, fields[1]);
  } else if (fields.size() >= 2 && !(three_column && second_is_number && fields.size() == 2)) {
    out.label = After(line, fields[0]);
  }
  if (out.label.empty()) out.problem = "missing label after end time " + std::string(fields[0]);
  return out;
}

}  // namespace

Result<std::vector<Interval>> ParseFestivalLabels(std::string_view text,
                                                  std::vector<Problem>& problems,
                                                  bool words) {
  const std::vector<std::string_view> lines = Lines(text);
  const Header header = ReadHeader(lines);
  std::vector<Interval> intervals;
  bool three_column = false;
  double previous_end = 0;
  for (size_t i = header.first_data_line; i < lines.size(); ++i) {
    const std::string_view line = Trim(lines[i]);
    const int line_number = static_cast<int>(i + 1);
    if (line.empty() || line.front() == '#') continue;
    LabelLine parsed = ParseLine(line, three_column);
    if (!parsed.problem.empty()) {
      problems.push_back({line_number, parsed.problem});
      continue;
    }
    if (header.separator) {
      parsed.label = Trim(parsed.label.substr(0, parsed.label.find(*header.separator)));
    }
    if (words && parsed.end == 0 && !intervals.empty()) {
      Interval& previous = intervals.back();
      previous.label += (parsed.label.front() == '\'' ? "" : " ") + std::string(parsed.label);
      continue;
    }
    if (parsed.end < previous_end) {
      char buffer[96];
      std::snprintf(buffer,
                    sizeof(buffer),
                    "end time %.6g s is before the previous end time %.6g s; times must increase",
                    parsed.end,
                    previous_end);
      problems.push_back({line_number, buffer});
      continue;
    }
    intervals.push_back({std::string(parsed.label), previous_end, parsed.end, line_number});
    previous_end = parsed.end;
  }
  if (intervals.empty()) {
    return Status::Error(
        "not a Festival label file: no 'end_time [color] label' line (a time in seconds, then a "
        "label)");
  }
  return intervals;
}

std::string WriteFestivalLabels(const std::vector<Interval>& intervals,
                                std::string_view gap_label) {
  const auto time = [](double t) {
    char buffer[32];
    const auto result = std::to_chars(buffer, buffer + sizeof(buffer), t);
    return std::string(buffer, result.ptr);
  };
  std::string out = "#\n";
  double previous_end = 0;
  for (const Interval& it : intervals) {
    if (it.start > previous_end) out += time(it.start) + " 100 " + std::string(gap_label) + "\n";
    std::string label = it.label.empty() ? std::string(gap_label) : it.label;
    for (char& c : label) {
      if (c == ' ' || c == '\t' || c == '\r' || c == '\n') c = '_';
    }
    out += time(it.end) + " 100 " + label + "\n";
    previous_end = it.end;
  }
  return out;
}

}  // namespace efase::align
