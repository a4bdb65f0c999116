#include "devices/take.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <unordered_map>
#include <unordered_set>

#include "base/text.h"

namespace efase::devices {

std::string_view EmotionName(Emotion emotion) {
  switch (emotion) {
    case Emotion::kNeutral:
      return "neutral";
    case Emotion::kHappy:
      return "happy";
    case Emotion::kAngry:
      return "angry";
    case Emotion::kSad:
      return "sad";
  }
  return "neutral";
}

namespace {

bool IdentifierCharacter(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
}

}  // namespace

Status CheckIdentifier(std::string_view kind, std::string_view id) {
  const bool ok = !id.empty() && id.size() <= kMaxIdentifierLength && id[0] != '.' &&
                  std::all_of(id.begin(), id.end(), IdentifierCharacter);
  if (ok) return Status::Ok();
  return Status::Error(std::string(kind) + " \"" + Printable(id) + "\": use 1 to " +
                       std::to_string(kMaxIdentifierLength) +
                       " letters, digits, '.', '_' or '-', not starting with '.'");
}

std::string IdentifierFrom(std::string_view name) {
  std::string id(name.substr(0, kMaxIdentifierLength));
  for (char& c : id) {
    if (!IdentifierCharacter(c)) c = '_';
  }
  if (!id.empty() && id[0] == '.') id[0] = '_';
  return id;
}

Result<Emotion> ParseEmotion(std::string_view name) {
  for (Emotion e : {Emotion::kNeutral, Emotion::kHappy, Emotion::kAngry, Emotion::kSad}) {
    if (name == EmotionName(e)) return e;
  }
  return Status::Error("unknown emotion '" + std::string(name) +
                       "' (expected neutral, happy, angry or sad)");
}

std::string_view MarkerRoleName(MarkerRole role) {
  switch (role) {
    case MarkerRole::kUnknown:
      return "unknown";
    case MarkerRole::kFace:
      return "face";
    case MarkerRole::kRigid:
      return "rigid";
    case MarkerRole::kUnreliable:
      return "unreliable";
  }
  return "unknown";
}

std::optional<int> MarkerLayout::Find(std::string_view name) const {
  for (int i = 0; i < size(); ++i) {
    if (names[i] == name) return i;
  }
  return std::nullopt;
}

MarkerRole MarkerLayout::role(int index) const {
  return roles.empty() ? MarkerRole::kUnknown : roles.at(index);
}

std::optional<double> MillimetresPerUnit(std::string_view units) {
  if (units == "mm") return 1.0;
  if (units == "cm") return 10.0;
  if (units == "m") return 1000.0;
  if (units == "in") return 25.4;
  return std::nullopt;
}

Status ConvertToMillimetres(Take& take) {
  const std::optional<double> scale = MillimetresPerUnit(take.units);
  if (!scale) return Status::Error("unknown length unit '" + take.units + "'");
  if (*scale != 1.0) {
    const auto s = static_cast<float>(*scale);
    for (float& v : take.xyz) v *= s;
  }
  take.units = "mm";
  return Status::Ok();
}

Status CheckShape(const Take& take) {
  const int m = take.markers();
  if (m == 0 && !take.xyz.empty()) return Status::Error("samples without markers");
  if (m > 0 && take.xyz.size() % (3 * static_cast<size_t>(m)) != 0) {
    return Status::Error("sample count " + std::to_string(take.xyz.size()) +
                         " is not a multiple of 3 x " + std::to_string(m) + " markers");
  }
  if (!take.layout.roles.empty() && static_cast<int>(take.layout.roles.size()) != m) {
    return Status::Error("roles for " + std::to_string(take.layout.roles.size()) + " of " +
                         std::to_string(m) + " markers");
  }
  const AnalogData& a = take.analog;
  if (!a.units.empty() && a.units.size() != a.labels.size()) {
    return Status::Error("analog units for " + std::to_string(a.units.size()) + " of " +
                         std::to_string(a.labels.size()) + " channels");
  }
  if (a.channels() == 0 && !a.samples.empty())
    return Status::Error("analog samples without channels");
  if (a.channels() > 0) {
    if (a.samples_per_frame < 1) return Status::Error("analog samples_per_frame < 1");
    if (a.samples.size() % a.labels.size() != 0 ||
        a.num_samples() != take.frames() * a.samples_per_frame) {
      return Status::Error("analog has " + std::to_string(a.num_samples()) +
                           " samples per channel, expected " +
                           std::to_string(take.frames() * a.samples_per_frame));
    }
  }
  return Status::Ok();
}

}  // namespace efase::devices

namespace efase::devices {

std::vector<std::string> MakeNamesUnique(std::vector<std::string>& names) {
  std::unordered_set<std::string> taken(names.begin(), names.end());
  std::unordered_set<std::string> seen;
  std::unordered_map<std::string, int> next_suffix;  // per repeated name, the next one to try
  std::unordered_map<std::string, size_t> line_of;   // per repeated name, its line in `notes`
  std::vector<std::string> notes;
  for (size_t i = 0; i < names.size(); ++i) {
    if (names[i].empty() || seen.insert(names[i]).second) continue;
    const std::string name = names[i];
    int& k = next_suffix.try_emplace(name, 2).first->second;
    std::string unique;
    do {
      unique = name + "_" + std::to_string(k++);
    } while (taken.count(unique));
    taken.insert(unique);
    seen.insert(unique);
    names[i] = unique;
    const auto [line, added] = line_of.try_emplace(name, notes.size());
    if (added) {
      notes.push_back("marker name '" + name + "' repeats; ");
    } else {
      notes[line->second] += ", ";
    }
    notes[line->second] += "marker " + std::to_string(i + 1) + " is '" + unique + "'";
  }
  return notes;
}

Status Validate(const Take& take) {
  EFASE_RETURN_IF_ERROR(CheckShape(take));
  std::unordered_set<std::string> seen;
  for (const std::string& name : take.layout.names) {
    if (name.empty()) return Status::Error("a marker has an empty name");
    if (!seen.insert(name).second) return Status::Error("marker name '" + name + "' repeats");
  }
  return Status::Ok();
}

}  // namespace efase::devices
