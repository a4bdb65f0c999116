#pragma once

// What the TRC reader and writer share: the header's names and limits. Internal to devices/.

#include <cerrno>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>

namespace efase::devices::trc {

// The header names of line 2 in the order OpenSim and Motion Analysis write them.
inline constexpr std::string_view kHeaderKeys[] = {"DataRate",
                                                   "CameraRate",
                                                   "NumFrames",
                                                   "NumMarkers",
                                                   "Units",
                                                   "OrigDataRate",
                                                   "OrigDataStartFrame",
                                                   "OrigNumFrames"};

// More markers than C3D can count (POINT:USED is a 16-bit word) is taken as a corrupt header.
inline constexpr long long kMaxMarkers = 65535;

// kHeaderKeys joined by `separator`.
inline std::string HeaderKeys(char separator) {
  std::string text;
  for (std::string_view key : kHeaderKeys) {
    if (!text.empty()) text += separator;
    text += key;
  }
  return text;
}

// `text` between single quotes, non-printable bytes escaped, for messages.
std::string Quoted(std::string_view text);

// What makes `text` unfit for a header: a control byte other than tab (a NUL usually means a
// binary or UTF-16 file), or, with `ascii`, a byte above 0x7F: marker names and units are ASCII
// so that they carry over to C3D, whose labels are. Nullopt when fit.
std::optional<std::string> HeaderTextProblem(std::string_view text, bool ascii);

// The text of the last system error, for "cannot open" messages.
inline std::string ErrnoText() { return std::error_code(errno, std::generic_category()).message(); }

}  // namespace efase::devices::trc
