#include "align/emotion_modifiers.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

#include "base/text.h"

namespace efase::align {

const std::vector<std::string>& EmotionNames() {
  static const std::vector<std::string> names = {"neutral", "happy", "angry", "sad"};
  return names;
}

std::vector<Interval> ParseEmotionModifiers(std::string_view text, std::vector<Problem>& problems) {
  std::vector<Interval> out;
  double previous = 0;
  int line_number = 0;
  size_t at = 0;
  while (at <= text.size()) {
    const size_t nl = std::min(text.find('\n', at), text.size());
    const std::string_view line = Trim(text.substr(at, nl - at));
    ++line_number;
    at = nl + 1;
    if (line.empty() || line[0] == ';' || line[0] == '#') {
      if (nl == text.size()) break;
      continue;
    }
    const std::vector<std::string_view> fields = SplitWhitespace(line);
    if (fields.size() != 2) {
      problems.push_back(
          {line_number,
           "expected \"end_time emotion\", found " + std::to_string(fields.size()) + " fields"});
    } else {
      const std::optional<double> end = ParseDouble(fields[0]);
      std::string emotion(fields[1]);
      for (char& c : emotion) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      const auto& names = EmotionNames();
      if (!end || !std::isfinite(*end)) {
        problems.push_back({line_number, "\"" + std::string(fields[0]) + "\" is not a time"});
      } else if (*end <= previous) {
        char buf[96];
        std::snprintf(buf, sizeof buf, "time %.4f s does not come after %.4f s", *end, previous);
        problems.push_back({line_number, buf});
      } else if (std::find(names.begin(), names.end(), emotion) == names.end()) {
        problems.push_back(
            {line_number,
             "unknown emotion \"" + std::string(fields[1]) + "\" (neutral, happy, angry or sad)"});
      } else {
        out.push_back({emotion, previous, *end, line_number});
        previous = *end;
      }
    }
    if (nl == text.size()) break;
  }
  if (out.empty() && problems.empty()) problems.push_back({0, "no emotion interval in the file"});
  return out;
}

std::string WriteEmotionModifiers(const std::vector<Interval>& intervals) {
  std::string out;
  char buf[64];
  for (const Interval& i : intervals) {
    std::snprintf(buf, sizeof buf, "%.4f %s\n", i.end, i.label.c_str());
    out += buf;
  }
  return out;
}

}  // namespace efase::align
