#include "devices/motion_file.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "devices/c3d_reader.h"
#include "devices/trc.h"

namespace efase::devices {
namespace {

std::string LowerExtension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return {};
  std::string ext = path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) {
    return static_cast<char>(std::tolower(c));
  });
  return ext;
}

void AppendFloat(std::string& line, float v) {
  char buf[32];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  line.append(buf, ptr);
}

}  // namespace

std::string_view MotionFormatName(MotionFormat format) {
  switch (format) {
    case MotionFormat::kC3d:
      return "c3d";
    case MotionFormat::kTrc:
      return "trc";
    case MotionFormat::kCsv:
      return "csv";
  }
  return "c3d";
}

Result<MotionFormat> FormatFromExtension(const std::string& path) {
  const std::string ext = LowerExtension(path);
  if (ext.empty()) {
    return Status::Error(path + ": no file extension (expected .c3d, .trc or .csv)");
  }
  if (ext == "c3d") return MotionFormat::kC3d;
  if (ext == "trc") return MotionFormat::kTrc;
  if (ext == "csv") return MotionFormat::kCsv;
  return Status::Error(path + ": unknown file type '." + ext + "' (expected .c3d, .trc or .csv)");
}

Result<MotionFormat> DetectMotionFormat(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return Status::Error(path + ": is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in.is_open()) return Status::Error(path + ": cannot open file");
  char head[16] = {};
  in.read(head, sizeof head);
  const auto n = static_cast<size_t>(in.gcount());
  if (std::string_view(head, n).starts_with("PathFileType")) return MotionFormat::kTrc;
  if (n >= 2 && static_cast<unsigned char>(head[1]) == 0x50 && LowerExtension(path) != "trc") {
    return MotionFormat::kC3d;
  }
  return FormatFromExtension(path);
}

Result<Take> ReadMotionFile(const std::string& path) {
  Result<MotionFormat> format = DetectMotionFormat(path);
  if (!format.ok()) return format.status();
  switch (*format) {
    case MotionFormat::kC3d:
      return ReadC3dFile(path);
    case MotionFormat::kTrc:
      return ReadTrcFile(path);
    case MotionFormat::kCsv:
      break;
  }
  return Status::Error(path + ": CSV is an export format; read C3D or TRC files");
}

Status WriteMotionFile(const std::string& path,
                       const Take& take,
                       const C3dWriteOptions& c3d,
                       std::vector<std::string>* notes) {
  Result<MotionFormat> format = FormatFromExtension(path);
  if (!format.ok()) return format.status();
  switch (*format) {
    case MotionFormat::kC3d:
      return WriteC3dFile(path, take, c3d);
    case MotionFormat::kTrc:
      return WriteTrcFile(path, take, notes);
    case MotionFormat::kCsv:
      break;
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out.is_open()) return Status::Error(path + ": cannot create file");
  EFASE_RETURN_IF_ERROR(WriteCsv(out, take, path));
  out.close();
  if (!out) return Status::Error(path + ": write failed (disk full?)");
  return Status::Ok();
}

Status WriteCsv(std::ostream& out, const Take& take, const std::string& name) {
  EFASE_RETURN_IF_ERROR(CheckShape(take).WithContext(name));
  std::string line = "frame,time_s";
  for (const std::string& marker : take.layout.names) {
    for (const char* axis : {"_x", "_y", "_z"}) {
      // A name with a comma or quote is quoted, as RFC 4180 says.
      std::string field = marker + axis;
      if (field.find_first_of(",\"\r\n") != std::string::npos) {
        std::string quoted = "\"";
        for (char c : field) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
        field = quoted + "\"";
      }
      line += "," + field;
    }
  }
  line += '\n';
  out << line;
  const double rate = take.meta.rate_hz > 0 ? take.meta.rate_hz : 1.0;
  for (int64_t f = 0; f < take.frames(); ++f) {
    line = std::to_string(take.first_frame + f) + ",";
    char buf[32];
    auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, static_cast<double>(f) / rate);
    line.append(buf, ptr);
    const float* v = take.frame(f);
    for (int k = 0; k < 3 * take.markers(); ++k) {
      line += ',';
      if (!std::isnan(v[k])) AppendFloat(line, v[k]);
    }
    line += '\n';
    out << line;
  }
  if (!out) return Status::Error(name + ": write failed");
  return Status::Ok();
}

}  // namespace efase::devices
