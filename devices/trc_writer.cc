#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <vector>

#include "base/text.h"
#include "devices/trc.h"
#include "devices/trc_format.h"

namespace efase::devices {
namespace {

using trc::ErrnoText;
using trc::HeaderKeys;
using trc::HeaderTextProblem;
using trc::kHeaderKeys;
using trc::kMaxMarkers;
using trc::Quoted;

// Appends the shortest text that parses back to exactly `value` (std::to_chars' guarantee).
template <typename T>
void AppendNumber(std::string& out, T value) {
  char buffer[64];
  const std::to_chars_result result = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, result.ptr);
}

template <typename T>
std::string NumberText(T value) {
  std::string text;
  AppendNumber(text, value);
  return text;
}

// Why `text` cannot be written as a TRC name or unit so that ReadTrc reads it back the same,
// or nullopt.
std::optional<std::string> UnwritableText(std::string_view text) {
  if (text.empty()) return "is empty";
  if (Trim(text) != text) return "has spaces at an end (ReadTrc trims them)";
  if (text.find_first_of("\t\r\n") != std::string_view::npos) return "has a tab or line break";
  return HeaderTextProblem(text, /*ascii=*/true);
}

Status CheckNamesAndUnits(const Take& take) {
  if (take.markers() == 0) return Status::Error("a TRC file needs at least one marker");
  if (take.markers() > kMaxMarkers) {
    return Status::Error(std::to_string(take.markers()) + " markers; at most " +
                         std::to_string(kMaxMarkers) + " fit");
  }
  for (int m = 0; m < take.markers(); ++m) {
    if (auto problem = UnwritableText(take.layout.names[m])) {
      return Status::Error("marker " + std::to_string(m + 1) + " name " +
                           Quoted(take.layout.names[m]) + " " + *problem);
    }
  }
  if (auto problem = UnwritableText(take.units)) {
    return Status::Error("units " + Quoted(take.units) + " " + *problem);
  }
  if (take.units.find(' ') != std::string::npos) {
    return Status::Error("units " + Quoted(take.units) + " has a space");
  }
  return Status::Ok();
}

// Everything WriteTrc requires of a take, checked before a byte is written.
Status CheckWritable(const Take& take) {
  EFASE_RETURN_IF_ERROR(CheckShape(take));
  EFASE_RETURN_IF_ERROR(CheckNamesAndUnits(take));
  const double rate = take.meta.rate_hz;
  if (!std::isfinite(rate) || rate <= 0) {
    return Status::Error("rate_hz must be positive and finite, found " + NumberText(rate));
  }
  const int64_t frames = take.frames();
  if (frames > 0 && take.first_frame > std::numeric_limits<int64_t>::max() - (frames - 1)) {
    return Status::Error("first_frame " + std::to_string(take.first_frame) +
                         " leaves no room for " + std::to_string(frames) + " frame numbers");
  }
  for (size_t i = 0; i < take.xyz.size(); ++i) {
    if (std::isinf(take.xyz[i])) {
      const size_t per_frame = 3 * static_cast<size_t>(take.markers());
      return Status::Error("frame " + std::to_string(i / per_frame) + " marker " +
                           Quoted(take.layout.names[(i % per_frame) / 3]) +
                           " has an infinite coordinate");
    }
  }
  return Status::Ok();
}

// Lines 1 to 6 in OpenSim's layout, as its exampleFormat.trc has it: each name heads three
// columns and the last is followed by two tabs, so that line 4 has as many fields as a row.
std::string HeaderText(const Take& take,
                       const std::vector<std::string>& names,
                       const std::string& file_name) {
  std::string text = "PathFileType\t4\t(X/Y/Z)\t" + file_name + "\n" + HeaderKeys('\t') + "\n";
  const std::string rate = NumberText(take.meta.rate_hz);
  const std::string frames = std::to_string(take.frames());
  text += rate + '\t' + rate + '\t' + frames + '\t' + std::to_string(take.markers()) + '\t' +
          take.units + '\t' + rate + '\t' + std::to_string(take.first_frame) + '\t' + frames + '\n';
  text += "Frame#\tTime";
  for (const std::string& label : names) {
    text += '\t';
    text += label;
    text += "\t\t";
  }
  text += "\n\t";
  for (int m = 1; m <= take.markers(); ++m) {
    for (const char* axis : {"\tX", "\tY", "\tZ"}) {
      text += axis;
      text += std::to_string(m);
    }
  }
  text += "\n\n";
  return text;
}

// Appends row `f`: Frame#, Time = (Frame# - 1) / rate, then x, y, z per marker (three empty
// fields for a missing sample).
void AppendRow(std::string& out, const Take& take, int64_t f) {
  const int64_t frame = take.first_frame + f;
  AppendNumber(out, frame);
  out += '\t';
  AppendNumber(
      out,
      (static_cast<double>(take.first_frame) + static_cast<double>(f) - 1.0) / take.meta.rate_hz);
  const float* xyz = take.frame(f);
  for (int m = 0; m < take.markers(); ++m, xyz += 3) {
    if (std::isnan(xyz[0]) || std::isnan(xyz[1]) || std::isnan(xyz[2])) {
      out += "\t\t\t";
      continue;
    }
    for (int c = 0; c < 3; ++c) {
      out += '\t';
      AppendNumber(out, xyz[c]);
    }
  }
  out += '\n';
}

// The system's description of errno, as std::strerror gives it but safe across threads.

// Writes a take that passed CheckWritable().
// Repeated names are made unique (MakeNamesUnique); what became of them goes to `notes`.
Status WriteChecked(std::ostream& out,
                    const Take& take,
                    const std::string& file_name,
                    std::vector<std::string>* notes) {
  constexpr size_t kFlushBytes = 1 << 16;
  std::vector<std::string> names = take.layout.names;
  std::vector<std::string> renamed = MakeNamesUnique(names);
  if (notes) notes->insert(notes->end(), renamed.begin(), renamed.end());
  std::string buffer = HeaderText(take, names, file_name);
  const int64_t frames = take.frames();
  for (int64_t f = 0; f < frames; ++f) {
    AppendRow(buffer, take, f);
    if (buffer.size() >= kFlushBytes) {
      out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      buffer.clear();
    }
  }
  out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  out.flush();
  return out ? Status::Ok() : Status::Error("write failed");
}

}  // namespace

Status WriteTrc(std::ostream& out,
                const Take& take,
                const std::string& name,
                std::vector<std::string>* notes) {
  if (name.find_first_of("\r\n") != std::string::npos) {
    return Status::Error(Printable(name) + ": file name has a line break");
  }
  EFASE_RETURN_IF_ERROR(CheckWritable(take).WithContext(name));
  return WriteChecked(out, take, name, notes).WithContext(name);
}

Status WriteTrcFile(const std::string& path, const Take& take, std::vector<std::string>* notes) {
  const std::string file_name = std::filesystem::path(path).filename().string();
  if (file_name.find_first_of("\r\n") != std::string::npos) {
    return Status::Error(Printable(path) + ": file name has a line break");
  }
  EFASE_RETURN_IF_ERROR(CheckWritable(take).WithContext(path));
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return Status::Error(path + ": cannot create: " + ErrnoText());
  EFASE_RETURN_IF_ERROR(WriteChecked(out, take, file_name, notes).WithContext(path));
  out.close();
  if (!out) return Status::Error(path + ": write failed on close");
  return Status::Ok();
}

}  // namespace efase::devices
