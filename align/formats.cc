#include "align/formats.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "align/festival_labels.h"
#include "align/htk_labels.h"
#include "align/json_alignment.h"
#include "align/phone_set.h"
#include "align/textgrid.h"
#include "base/text.h"

namespace efase::align {
namespace {

constexpr std::uintmax_t kMaxFileBytes = 64u << 20;

bool EndsWith(std::string_view text, std::string_view suffix) {
  return text.size() >= suffix.size() && text.substr(text.size() - suffix.size()) == suffix;
}

std::string_view WithoutBom(std::string_view bytes) {
  if (bytes.substr(0, 3) == "\xEF\xBB\xBF") bytes.remove_prefix(3);
  return bytes;
}

// The offset of the first byte no text file of ours holds (a control character other than tab,
// CR, LF, form feed), or npos.
size_t FindBinaryByte(std::string_view text) {
  for (size_t i = 0; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 && c != '\t' && c != '\n' && c != '\r' && c != '\f') return i;
    if (c == 0x7F) return i;
  }
  return std::string_view::npos;
}

// The label-file format the first lines look like, if any: HTK when every data line is two
// integers and a label, Festival on a header line "#" or when most lines are a number and a label.
std::optional<AlignFormat> SniffLabels(std::string_view text) {
  int htk = 0, festival = 0, other = 0;
  const std::vector<std::string_view> lines = SplitFields(text, '\n');
  for (size_t i = 0; i < lines.size() && htk + festival + other < 50; ++i) {
    const std::string_view line = Trim(lines[i]);
    if (line == "#") return AlignFormat::kFestival;
    if (line == "#!MLF!#") return AlignFormat::kHtk;
    if (line.empty() || line.front() == '#') continue;
    const std::vector<std::string_view> fields = SplitWhitespace(line);
    if (fields.size() >= 3 && ParseInt(fields[0]) && ParseInt(fields[1])) {
      ++htk;
    } else if (fields.size() >= 2 && ParseDouble(fields[0])) {
      ++festival;
    } else {
      ++other;
    }
  }
  if (htk > 0 && festival == 0 && htk >= other) return AlignFormat::kHtk;
  if (festival + htk > 0 && festival + htk >= other) return AlignFormat::kFestival;
  return std::nullopt;
}

std::optional<AlignFormat> FormatOfExtension(std::string_view name) {
  const std::string lower = Lower(name);
  if (EndsWith(lower, ".textgrid")) return AlignFormat::kTextGrid;
  if (EndsWith(lower, ".json")) return AlignFormat::kJson;
  if (EndsWith(lower, ".lab")) return AlignFormat::kFestival;
  return std::nullopt;
}

bool IsWordsFile(std::string_view name) {
  const std::string lower = Lower(name);
  return EndsWith(lower, ".words.lab") || EndsWith(lower, ".words");
}

// Labels onto the Festival set where MapPhone knows them; the others stay as written, for
// Validate to report with their lines.
void MapLabels(std::vector<Interval>& intervals) {
  for (Interval& it : intervals) {
    Result<std::string> phone = MapPhone(it.label);
    if (phone.ok()) it.label = std::move(phone.value());
  }
}

bool IsTierNamed(const TextGridTier& tier, std::string_view wanted) {
  const std::string name = Lower(Trim(tier.name));
  // MFA names a speaker's tiers "<speaker> - words" and "<speaker> - phones".
  return name == wanted || EndsWith(name, " - " + std::string(wanted));
}

std::string TierNames(const TextGrid& grid) {
  std::string names;
  for (const TextGridTier& tier : grid.tiers) {
    names += (names.empty() ? "'" : ", '") + Printable(tier.name) + "'";
  }
  return names.empty() ? "none" : names;
}

Result<const TextGridTier*> PhoneTier(const TextGrid& grid, const std::string& wanted) {
  const TextGridTier* found = nullptr;
  if (!wanted.empty()) {
    for (const TextGridTier& tier : grid.tiers) {
      if (tier.name == wanted && found == nullptr) found = &tier;
    }
    for (const TextGridTier& tier : grid.tiers) {
      if (Lower(tier.name) == Lower(wanted) && found == nullptr) found = &tier;
    }
    if (found == nullptr) {
      return Status::Error("no tier '" + Printable(wanted) + "' (tiers: " + TierNames(grid) + ")");
    }
    if (found->points) {
      return Status::Error("tier '" + Printable(wanted) +
                           "' is a point tier; phones need an interval tier");
    }
    return found;
  }
  for (const TextGridTier& tier : grid.tiers) {
    if (!tier.points && IsTierNamed(tier, "phones") && found == nullptr) found = &tier;
  }
  if (found == nullptr) {
    for (auto it = grid.tiers.rbegin(); it != grid.tiers.rend() && found == nullptr; ++it) {
      if (!it->points) found = &*it;
    }
  }
  if (found == nullptr) {
    return Status::Error("no interval tier for the phones (tiers: " + TierNames(grid) + ")");
  }
  return found;
}

Status ReadTextGrid(std::string_view bytes,
                    const ReadOptions& options,
                    Alignment& alignment,
                    std::vector<Problem>& problems) {
  Result<TextGrid> grid = ParseTextGrid(bytes, problems);
  if (!grid.ok()) return grid.status();
  Result<const TextGridTier*> phones = PhoneTier(*grid, options.tier);
  if (!phones.ok()) return phones.status();
  alignment.phones = (*phones)->items;
  MapLabels(alignment.phones);
  for (const TextGridTier& tier : grid->tiers) {
    if (&tier != *phones && !tier.points && IsTierNamed(tier, "words")) {
      alignment.words = tier.items;
      break;
    }
  }
  return Status::Ok();
}

Status ReadByFormat(std::string_view bytes,
                    const std::string& name,
                    const ReadOptions& options,
                    ReadResult& result) {
  std::vector<Problem>& problems = result.problems;
  Alignment& alignment = result.alignment;
  switch (result.format) {
    case AlignFormat::kFestival: {
      const bool words = IsWordsFile(name);
      Result<std::vector<Interval>> intervals = ParseFestivalLabels(bytes, problems, words);
      if (!intervals.ok()) return intervals.status();
      if (words) {
        alignment.words = std::move(intervals.value());
      } else {
        alignment.phones = std::move(intervals.value());
        MapLabels(alignment.phones);
      }
      return Status::Ok();
    }
    case AlignFormat::kHtk: {
      Result<std::vector<Interval>> intervals = ParseHtkLabels(bytes, problems);
      if (!intervals.ok()) return intervals.status();
      alignment.phones = std::move(intervals.value());
      MapLabels(alignment.phones);
      return Status::Ok();
    }
    case AlignFormat::kJson: {
      Result<Alignment> parsed = ParseJsonAlignment(bytes, problems);
      if (!parsed.ok()) return parsed.status();
      alignment = std::move(parsed.value());
      MapLabels(alignment.phones);
      return Status::Ok();
    }
    case AlignFormat::kTextGrid:
      return ReadTextGrid(bytes, options, alignment, problems);
  }
  return Status::Error("unknown alignment format");
}

// A tier covering [0, xmax] as Praat requires: gaps and the tail filled with `filler`.
TextGridTier CoveringTier(const std::string& name,
                          const std::vector<Interval>& intervals,
                          const std::string& filler,
                          double xmax) {
  TextGridTier tier;
  tier.name = name;
  double previous_end = 0;
  for (const Interval& it : intervals) {
    if (it.start > previous_end) tier.items.push_back({filler, previous_end, it.start, 0});
    tier.items.push_back({it.label, it.start, it.end, 0});
    previous_end = std::max(previous_end, it.end);
  }
  if (xmax > previous_end) tier.items.push_back({filler, previous_end, xmax, 0});
  return tier;
}

std::string WriteTextGridAlignment(const Alignment& alignment) {
  TextGrid grid;
  grid.xmin = 0;
  grid.xmax = 0;
  if (!alignment.phones.empty()) grid.xmax = alignment.phones.back().end;
  if (!alignment.words.empty()) grid.xmax = std::max(grid.xmax, alignment.words.back().end);
  grid.tiers.push_back(CoveringTier("phones", alignment.phones, "pau", grid.xmax));
  if (!alignment.words.empty()) {
    grid.tiers.push_back(CoveringTier("words", alignment.words, "", grid.xmax));
  }
  return WriteTextGrid(grid);
}

}  // namespace

std::string_view AlignFormatName(AlignFormat format) {
  switch (format) {
    case AlignFormat::kFestival:
      return "festival";
    case AlignFormat::kHtk:
      return "htk";
    case AlignFormat::kTextGrid:
      return "textgrid";
    case AlignFormat::kJson:
      return "json";
  }
  return "unknown";
}

Result<AlignFormat> ParseAlignFormat(std::string_view name) {
  const std::string lower = Lower(Trim(name));
  for (AlignFormat format :
       {AlignFormat::kFestival, AlignFormat::kHtk, AlignFormat::kTextGrid, AlignFormat::kJson}) {
    if (lower == AlignFormatName(format)) return format;
  }
  return Status::Error("unknown alignment format '" + Printable(name) +
                       "': expected festival, htk, textgrid or json");
}

Result<AlignFormat> DetectAlignFormat(std::string_view bytes, std::string_view name) {
  const std::string where = name.empty() ? std::string() : std::string(name) + ": ";
  if (LooksLikeTextGrid(bytes)) return AlignFormat::kTextGrid;
  const std::string_view text = WithoutBom(bytes);
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string_view::npos && text[first] == '{') return AlignFormat::kJson;
  const size_t binary = FindBinaryByte(text);
  if (binary != std::string_view::npos) {
    char byte[8];
    std::snprintf(byte, sizeof(byte), "0x%02X", static_cast<unsigned char>(text[binary]));
    return Status::Error(where + "not an alignment file: binary byte " + byte + " at offset " +
                         std::to_string(binary + (bytes.size() - text.size())) +
                         " (expected a TextGrid, JSON, HTK or Festival labels)");
  }
  if (std::optional<AlignFormat> sniffed = SniffLabels(text)) return *sniffed;
  if (std::optional<AlignFormat> by_name = FormatOfExtension(name)) return *by_name;
  const std::string_view first_line =
      first == std::string_view::npos ? std::string_view() : Trim(text.substr(first, 60));
  return Status::Error(
      where +
      "cannot tell the alignment format: not a TextGrid, JSON, HTK ('start end label' in "
      "100 ns) or Festival labels ('end_time [color] label'); starts with '" +
      Printable(first_line.substr(0, first_line.find('\n'))) + "'");
}

Result<ReadResult> ReadAlignment(std::string_view bytes,
                                 const std::string& name,
                                 const ReadOptions& options) {
  Result<AlignFormat> format = DetectAlignFormat(bytes, name);
  if (!format.ok()) return format.status();
  ReadResult result;
  result.format = *format;
  const Status status = ReadByFormat(bytes, name, options, result);
  if (!status.ok()) return name.empty() ? status : status.WithContext(name);
  Alignment fixed;
  std::vector<Problem> problems = Validate(result.alignment, {}, &fixed);
  result.alignment = std::move(fixed);
  result.problems.insert(result.problems.end(), problems.begin(), problems.end());
  return result;
}

Result<ReadResult> ReadAlignmentFile(const std::string& path, const ReadOptions& options) {
  std::error_code error;
  const std::uintmax_t size = std::filesystem::file_size(path, error);
  if (error) return Status::Error(path + ": cannot read: " + error.message());
  if (size > kMaxFileBytes) {
    std::ostringstream message;
    message << path << ": " << size << " bytes (" << (size >> 20)
            << " MiB) is larger than the 64 MiB an alignment file may have";
    return Status::Error(message.str());
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot open: " + std::strerror(errno));
  std::string bytes(static_cast<size_t>(size), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size) {
    return Status::Error(path + ": read " + std::to_string(in.gcount()) + " of " +
                         std::to_string(size) + " bytes");
  }
  return ReadAlignment(bytes, path, options);
}

std::string WriteAlignment(const Alignment& alignment, AlignFormat format) {
  switch (format) {
    case AlignFormat::kFestival:
      return WriteFestivalLabels(alignment.phones);
    case AlignFormat::kHtk:
      return WriteHtkLabels(alignment.phones);
    case AlignFormat::kJson:
      return WriteJsonAlignment(alignment);
    case AlignFormat::kTextGrid:
      return WriteTextGridAlignment(alignment);
  }
  EFASE_CHECK(false) << "unknown AlignFormat " << static_cast<int>(format);
  return {};
}

Status WriteAlignmentFile(const std::string& path, const Alignment& alignment, AlignFormat format) {
  const std::string bytes = WriteAlignment(alignment, format);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return Status::Error(path + ": cannot write: " + std::strerror(errno));
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) return Status::Error(path + ": cannot write: " + std::strerror(errno));
  return Status::Ok();
}

}  // namespace efase::align
