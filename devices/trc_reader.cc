#include <algorithm>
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

// Markers that a row leaves off cost no bytes of the file but 12 bytes of memory each; so that
// a small file cannot describe a huge take, such values are limited per byte of the file read.
// Real files stay far below: a row "1234\t12.34\n" that leaves off all of 200 markers implies
// 55 values a byte, and rows that carry values or blank fields imply far fewer.
constexpr int64_t kMaxLeftOffValuesPerByte = 256;

constexpr std::string_view kUtf8Bom = "\xEF\xBB\xBF";
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// The lines of a stream, numbered from 1, without their "\n" or "\r\n".
class LineReader {
 public:
  explicit LineReader(std::istream& in) : in_(in) {}

  // Reads the next line; false at the end of the stream (or on a read error: see bad()).
  bool Next() {
    if (!std::getline(in_, line_)) return false;
    ++number_;
    terminated_ = !in_.eof();
    bytes_ += static_cast<int64_t>(line_.size()) + (terminated_ ? 1 : 0);
    if (!line_.empty() && line_.back() == '\r') line_.pop_back();
    if (commas_) std::replace(line_.begin(), line_.end(), ',', '\t');
    return true;
  }
  // From the next line on, commas separate fields as tabs do (a comma-separated TRC file).
  void CommasSeparate() { commas_ = true; }
  std::string_view line() const { return line_; }
  int64_t number() const { return number_; }       // of the current line; 0 before the first
  int64_t bytes() const { return bytes_; }         // read so far
  bool terminated() const { return terminated_; }  // the current line ended with a newline
  bool bad() const { return in_.bad(); }

 private:
  std::istream& in_;
  std::string line_;
  int64_t number_ = 0;
  int64_t bytes_ = 0;
  bool terminated_ = false;
  bool commas_ = false;
};

Status LineError(const std::string& name, int64_t line, const std::string& what) {
  return Status::Error(name + ":" + std::to_string(line) + ": " + what);
}

// Reads header line `reader.number() + 1`, which should be `expected`, and checks its bytes.
Status NextHeaderLine(LineReader& reader,
                      const std::string& name,
                      const std::string& expected,
                      bool ascii) {
  if (!reader.Next()) {
    if (reader.bad()) return LineError(name, reader.number() + 1, "read error");
    if (reader.number() == 0) return LineError(name, 1, "empty file; expected " + expected);
    return LineError(name,
                     reader.number() + 1,
                     "file ends after line " + std::to_string(reader.number()) + "; expected " +
                         expected + "; truncated file?");
  }
  if (auto problem = HeaderTextProblem(reader.line(), ascii)) {
    return LineError(name, reader.number(), *problem);
  }
  return Status::Ok();
}

// The fields of a line: split at every tab when it has one (a blank field is a missing value),
// else at runs of spaces (files written with spaces cannot have blank fields).
std::vector<std::string_view> SplitLine(std::string_view line) {
  return line.find('\t') != std::string_view::npos ? SplitFields(line, '\t')
                                                   : SplitWhitespace(line);
}

// What the five header lines say.
struct TrcHeader {
  double rate_hz = 0;
  std::string units;
  long long num_frames = 0;
  long long num_markers = 0;
  std::vector<std::string> names;
  std::vector<std::string> warnings;  // what was tolerated, for Take::warnings
};

// Line 1: "PathFileType  4  (X/Y/Z)  <file name>". Only the first word is required: the rest
// varies between writers (markers_walk.trc has a path with spaces where the file name goes).
// A first line "PathFileType,4,..." is a file saved as comma-separated values (a spreadsheet):
// it is read with commas as the separator.
Status ReadFirstLine(LineReader& reader, const std::string& name, TrcHeader& header) {
  const std::string expected = "a TRC header line starting with 'PathFileType'";
  if (!reader.Next()) {
    if (reader.bad()) return LineError(name, 1, "read error");
    return LineError(name, 1, "empty file; expected " + expected);
  }
  std::string_view line = reader.line();
  if (line.starts_with(kUtf8Bom)) line.remove_prefix(kUtf8Bom.size());
  if (line.starts_with("PathFileType,")) {
    reader.CommasSeparate();
    header.warnings.push_back(
        "the file is comma-separated (TRC separates fields by tabs); read with commas as the "
        "separator");
    line = line.substr(0, line.find(','));
  }
  const std::vector<std::string_view> words = SplitWhitespace(line);
  if (words.empty() || words[0] != "PathFileType") {
    return LineError(
        name, 1, "expected " + expected + ", found " + Quoted(line) + "; not a TRC file?");
  }
  if (line.find('\r') != std::string_view::npos) {
    return LineError(name, 1, "lines end in a lone CR (classic Mac OS); expected LF or CRLF");
  }
  if (auto problem = HeaderTextProblem(line, /*ascii=*/false)) {
    return LineError(name, 1, *problem);
  }
  return Status::Ok();
}

// The value of header name `key` from lines 2 and 3, or nullopt when line 2 lacks it.
std::optional<std::string_view> HeaderValue(const std::vector<std::string_view>& keys,
                                            const std::vector<std::string_view>& values,
                                            std::string_view key) {
  for (size_t i = 0; i < keys.size(); ++i) {
    if (keys[i] == key) return values[i];
  }
  return std::nullopt;
}

// Parses the values this reader uses from lines 2 (names) and 3 (values); other names are kept
// only as far as their count must match.
Status ParseHeaderValues(const std::vector<std::string_view>& keys,
                         const std::vector<std::string_view>& values,
                         const std::string& name,
                         TrcHeader& header) {
  for (std::string_view key : {"DataRate", "NumFrames", "NumMarkers", "Units"}) {
    if (!HeaderValue(keys, values, key)) {
      return LineError(
          name, 2, "header names lack '" + std::string(key) + "'; expected " + HeaderKeys(' '));
    }
  }
  const std::string_view rate = *HeaderValue(keys, values, "DataRate");
  const std::optional<double> rate_hz = ParseDouble(rate);
  if (!rate_hz || !std::isfinite(*rate_hz) || *rate_hz <= 0) {
    return LineError(
        name, 3, "DataRate must be a positive number of frames per second, found " + Quoted(rate));
  }
  const std::string_view frames = *HeaderValue(keys, values, "NumFrames");
  const std::optional<long long> num_frames = ParseInt(frames);
  if (!num_frames || *num_frames < 0) {
    return LineError(name, 3, "NumFrames must be a whole number >= 0, found " + Quoted(frames));
  }
  const std::string_view markers = *HeaderValue(keys, values, "NumMarkers");
  const std::optional<long long> num_markers = ParseInt(markers);
  if (!num_markers || *num_markers < 1 || *num_markers > kMaxMarkers) {
    return LineError(name,
                     3,
                     "NumMarkers must be a whole number from 1 to " + std::to_string(kMaxMarkers) +
                         ", found " + Quoted(markers));
  }
  header.rate_hz = *rate_hz;
  header.num_frames = *num_frames;
  header.num_markers = *num_markers;
  header.units = std::string(*HeaderValue(keys, values, "Units"));
  return Status::Ok();
}

// Lines 2 and 3. Both are split at runs of spaces and tabs: writers pad the values with spaces
// and double tabs (markers_walk.trc, subject01_walk1.trc) or leave trailing tabs (Knee.trc).
Status ReadHeaderValues(LineReader& reader, const std::string& name, TrcHeader& header) {
  EFASE_RETURN_IF_ERROR(
      NextHeaderLine(reader, name, "the header names line (" + HeaderKeys(' ') + ")", false));
  const std::string keys_line(reader.line());
  const std::vector<std::string_view> keys = SplitWhitespace(keys_line);
  EFASE_RETURN_IF_ERROR(NextHeaderLine(reader, name, "the header values line", true));
  const std::vector<std::string_view> values = SplitWhitespace(reader.line());
  if (values.size() != keys.size()) {
    return LineError(name,
                     3,
                     "expected " + std::to_string(keys.size()) +
                         " header values (one per name on line 2), found " +
                         std::to_string(values.size()));
  }
  return ParseHeaderValues(keys, values, name, header);
}

// Checks that marker names are unique; Validate() and every consumer rely on it.
Status CheckUniqueNames(const std::vector<std::string>& names, const std::string& name) {
  std::unordered_map<std::string_view, size_t> first_index;
  for (size_t i = 0; i < names.size(); ++i) {
    const auto [it, inserted] = first_index.emplace(names[i], i);
    if (!inserted) {
      return LineError(name,
                       4,
                       "marker name " + Quoted(names[i]) + " appears twice (markers " +
                           std::to_string(it->second + 1) + " and " + std::to_string(i + 1) +
                           "); names must be unique");
    }
  }
  return Status::Ok();
}

// Line 4: "Frame#  Time  <name>  <name> ...". The names are the non-blank fields after Time,
// trimmed: writers put them every third column (OpenSim), every second column starting one
// late (std_walking5_markers.trc), with spaces around or inside them (Knee.trc).
Status ReadMarkerNames(LineReader& reader, const std::string& name, TrcHeader& header) {
  EFASE_RETURN_IF_ERROR(
      NextHeaderLine(reader, name, "the marker names line (Frame# Time <names>)", true));
  const std::vector<std::string_view> fields = SplitLine(reader.line());
  if (fields.size() < 2 || Trim(fields[0]) != "Frame#" || Trim(fields[1]) != "Time") {
    return LineError(name,
                     4,
                     "expected 'Frame#' and 'Time' to start the marker names line, found " +
                         Quoted(reader.line()));
  }
  for (size_t i = 2; i < fields.size(); ++i) {
    const std::string_view label = Trim(fields[i]);
    if (!label.empty()) header.names.emplace_back(label);
  }
  if (static_cast<long long>(header.names.size()) != header.num_markers) {
    return LineError(name,
                     4,
                     "expected " + std::to_string(header.num_markers) +
                         " marker names (NumMarkers on line 3), found " +
                         std::to_string(header.names.size()) +
                         "; NumMarkers or the names line is wrong");
  }
  return CheckUniqueNames(header.names, name);
}

// Line 5: "X1 Y1 Z1 X2 ..." (after two blank fields). Only the count is checked: writers number
// the labels differently (opensim-core issue 2345 shows X5 Y5 Z5 first), but three per marker.
Status ReadCoordinateLabels(LineReader& reader, const std::string& name, TrcHeader& header) {
  EFASE_RETURN_IF_ERROR(
      NextHeaderLine(reader, name, "the coordinate labels line (X1 Y1 Z1 ...)", false));
  const size_t found = SplitWhitespace(reader.line()).size();
  const size_t expected = 3 * header.names.size();
  if (found == 0) {  // the labels say nothing the names and the rows do not
    header.warnings.push_back("line 5 has no coordinate labels (X1 Y1 Z1 ...); read without them");
    return Status::Ok();
  }
  if (found != expected) {
    return LineError(name,
                     5,
                     "expected " + std::to_string(expected) + " coordinate labels (" +
                         std::to_string(header.names.size()) +
                         " markers x 3: X1 Y1 Z1 ...), found " + std::to_string(found));
  }
  return Status::Ok();
}

Result<TrcHeader> ReadHeader(LineReader& reader, const std::string& name) {
  TrcHeader header;
  EFASE_RETURN_IF_ERROR(ReadFirstLine(reader, name, header));
  EFASE_RETURN_IF_ERROR(ReadHeaderValues(reader, name, header));
  EFASE_RETURN_IF_ERROR(ReadMarkerNames(reader, name, header));
  EFASE_RETURN_IF_ERROR(ReadCoordinateLabels(reader, name, header));
  return header;
}

// MSVC's C runtime printed NaN as "1.#QNAN", "-1.#IND" or "1.#SNAN", padded with zeros by the
// precision ("1.#QNAN0", "-1.#IND00"); old Windows writers left such fields in TRC files.
bool IsMsvcNan(std::string_view field) {
  if (!field.empty() && (field.front() == '-' || field.front() == '+')) field.remove_prefix(1);
  if (!field.starts_with("1.#")) return false;
  field.remove_prefix(3);
  for (std::string_view kind : {"QNAN", "SNAN", "IND"}) {
    if (field.starts_with(kind)) {
      field.remove_prefix(kind.size());
      return field.find_first_not_of('0') == std::string_view::npos;
    }
  }
  return false;
}

// Parses one coordinate into `value` (NaN for NaN in any spelling). Returns why the field is
// not a coordinate, or nullptr when it is one.
const char* ParseCoordinate(std::string_view field, float& value) {
  const std::optional<float> parsed = ParseFloat(field);
  if (!parsed) {
    if (!IsMsvcNan(field)) return "is not a number";
    value = kNaN;
    return nullptr;
  }
  if (std::isnan(*parsed)) {
    value = kNaN;
    return nullptr;
  }
  if (std::isinf(*parsed)) {
    // ParseFloat gives infinity both for "inf" and for a magnitude beyond float's range.
    const bool spelled = field.find_first_of("iI") != std::string_view::npos;
    return spelled ? "is infinite; a coordinate must be finite, or NaN when missing"
                   : "is out of range for a 32-bit float";
  }
  value = *parsed;
  return nullptr;
}

// Reads the data rows into a take whose layout, units and rate are already set.
class RowReader {
 public:
  RowReader(const std::string& name, Take& take) : name_(name), take_(take) {}

  // Parses the current, non-blank line of `reader` and appends its frame to the take.
  Status ReadRow(const LineReader& reader);
  int64_t rows() const { return rows_; }

 private:
  Status ParseFrameAndTime(const std::vector<std::string_view>& fields, int64_t line);
  Status CheckRowLength(const std::vector<std::string_view>& fields, const LineReader& reader);
  Status ParseSample(const std::vector<std::string_view>& fields,
                     int marker,
                     int64_t line,
                     float* xyz) const;
  std::string ExpectedValues() const {
    const int m = take_.markers();
    return "expected " + std::to_string(3 * m) + " values (" + std::to_string(m) + " markers x 3)";
  }

  const std::string& name_;
  Take& take_;
  int64_t rows_ = 0;
  int64_t next_frame_ = 0;       // the Frame# the next row must have
  int64_t left_off_values_ = 0;  // values of markers that rows left off
};

Status RowReader::ReadRow(const LineReader& reader) {
  const std::vector<std::string_view> fields = SplitLine(reader.line());
  EFASE_RETURN_IF_ERROR(ParseFrameAndTime(fields, reader.number()));
  EFASE_RETURN_IF_ERROR(CheckRowLength(fields, reader));
  const int markers = take_.markers();
  const size_t start = take_.xyz.size();
  take_.xyz.resize(start + 3 * static_cast<size_t>(markers));
  for (int m = 0; m < markers; ++m) {
    EFASE_RETURN_IF_ERROR(
        ParseSample(fields, m, reader.number(), &take_.xyz[start + 3 * static_cast<size_t>(m)]));
  }
  ++rows_;
  return Status::Ok();
}

// Column 1 is the frame number, consecutive from the first row's; column 2 the time in seconds,
// checked to be a number and otherwise not used (Take keeps first_frame and the rate instead).
Status RowReader::ParseFrameAndTime(const std::vector<std::string_view>& fields, int64_t line) {
  if (fields.size() < 2) {
    return LineError(name_,
                     line,
                     "expected Frame#, Time and the values of a row, found " +
                         Quoted(fields.empty() ? "" : fields[0]));
  }
  const std::string_view frame_field = Trim(fields[0]);
  const std::optional<long long> frame = ParseInt(frame_field);
  if (!frame) {
    return LineError(name_, line, "Frame# " + Quoted(frame_field) + " is not a whole number");
  }
  if (rows_ == 0) {
    take_.first_frame = *frame;
  } else if (*frame != next_frame_) {
    return LineError(name_,
                     line,
                     "expected Frame# " + std::to_string(next_frame_) +
                         " (one after the previous row's), found " + std::to_string(*frame) +
                         "; frames missing or out of order?");
  }
  if (*frame == std::numeric_limits<int64_t>::max()) {
    next_frame_ = *frame;  // no row can follow; the next one fails the check above
  } else {
    next_frame_ = *frame + 1;
  }
  const std::string_view time = Trim(fields[1]);
  if (!ParseDouble(time)) {
    return LineError(name_, line, "Time " + Quoted(time) + " is not a number");
  }
  return Status::Ok();
}

// A row may have trailing blank fields beyond its markers (Knee.trc and most OpenSim files end
// rows with a tab), and may stop early after a whole marker: the markers it leaves off read as
// missing. It may not hold more values than markers, stop inside a marker, or stop early as the
// unterminated last line of the file (which is what a cut file looks like).
Status RowReader::CheckRowLength(const std::vector<std::string_view>& fields,
                                 const LineReader& reader) {
  const size_t expected = 3 * static_cast<size_t>(take_.markers());
  const size_t count = fields.size() - 2;
  size_t present = count;
  while (present > 0 && Trim(fields[present + 1]).empty()) --present;
  const std::string found = ", found " + std::to_string(present);
  if (present > expected) {
    return LineError(name_,
                     reader.number(),
                     ExpectedValues() + found + "; more values than markers, or NumMarkers wrong?");
  }
  if (count >= expected) return Status::Ok();
  if (!reader.terminated()) {
    return LineError(name_,
                     reader.number(),
                     ExpectedValues() + found + " and the file ends mid-row; truncated file?");
  }
  if (present % 3 != 0) {
    return LineError(name_, reader.number(), ExpectedValues() + found + "; truncated row?");
  }
  left_off_values_ += static_cast<int64_t>(expected - count);
  if (left_off_values_ > kMaxLeftOffValuesPerByte * reader.bytes()) {
    return LineError(name_,
                     reader.number(),
                     "rows leave off " + std::to_string(left_off_values_) + " values in " +
                         std::to_string(reader.bytes()) + " bytes; not a plausible TRC file");
  }
  return Status::Ok();
}

// Marker `marker`'s three fields into xyz[0..2]: three numbers, or three blank fields (also
// fields the row left off) for a missing sample. Any NaN makes the whole sample missing.
Status RowReader::ParseSample(const std::vector<std::string_view>& fields,
                              int marker,
                              int64_t line,
                              float* xyz) const {
  std::string_view coordinate[3];
  int blank = 0;
  for (int c = 0; c < 3; ++c) {
    const size_t index = 2 + 3 * static_cast<size_t>(marker) + c;
    coordinate[c] = index < fields.size() ? Trim(fields[index]) : std::string_view();
    if (coordinate[c].empty()) ++blank;
  }
  const std::string& label = take_.layout.names[marker];
  if (blank == 3) {
    xyz[0] = xyz[1] = xyz[2] = kNaN;
    return Status::Ok();
  }
  if (blank > 0) {
    return LineError(name_,
                     line,
                     "marker " + Quoted(label) + " has " + std::to_string(3 - blank) +
                         " of 3 coordinates; a sample needs all three or none");
  }
  bool missing = false;
  for (int c = 0; c < 3; ++c) {
    if (const char* problem = ParseCoordinate(coordinate[c], xyz[c])) {
      return LineError(name_,
                       line,
                       "field " + std::to_string(3 + 3 * marker + c) + " (marker " + Quoted(label) +
                           " " + "XYZ"[c] + ") " + Quoted(coordinate[c]) + " " + problem);
    }
    missing = missing || std::isnan(xyz[c]);
  }
  if (missing) xyz[0] = xyz[1] = xyz[2] = kNaN;
  return Status::Ok();
}

Status ReadRows(LineReader& reader, const std::string& name, TrcHeader& header, Take& take) {
  RowReader rows(name, take);
  while (reader.Next()) {
    if (Trim(reader.line()).empty()) continue;  // OpenSim writes an empty line 6
    EFASE_RETURN_IF_ERROR(rows.ReadRow(reader));
  }
  if (reader.bad()) return LineError(name, reader.number() + 1, "read error");
  if (rows.rows() == 0) {
    take.first_frame = 1;
    if (header.num_frames > 0) {
      return LineError(name,
                       reader.number() + 1,
                       "NumFrames says " + std::to_string(header.num_frames) +
                           " but no data rows follow the header; "
                           "truncated file?");
    }
  } else if (rows.rows() != header.num_frames) {
    header.warnings.push_back("NumFrames says " + std::to_string(header.num_frames) +
                              " but the file has " + std::to_string(rows.rows()) +
                              " rows; read the " + std::to_string(rows.rows()) +
                              (rows.rows() < header.num_frames ? " there (a cut file?)" : ""));
  }
  return Status::Ok();
}

// ---- Writing ----

}  // namespace

Result<Take> ReadTrc(std::istream& in, const std::string& name) {
  LineReader reader(in);
  Result<TrcHeader> header = ReadHeader(reader, name);
  if (!header.ok()) return header.status();
  Take take;
  take.layout.names = std::move(header->names);
  take.units = header->units;
  take.meta.rate_hz = header->rate_hz;
  EFASE_RETURN_IF_ERROR(ReadRows(reader, name, *header, take));
  take.warnings = std::move(header->warnings);
  return take;
}

Result<Take> ReadTrcFile(const std::string& path) {
  std::error_code error;
  if (std::filesystem::is_directory(path, error)) {
    return Status::Error(path + ": is a directory, not a TRC file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot open: " + ErrnoText());
  Result<Take> take = ReadTrc(in, path);
  if (take.ok()) take->meta.source_path = path;
  return take;
}

}  // namespace efase::devices
