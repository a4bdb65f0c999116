#include "devices/trc_format.h"

#include "base/text.h"

namespace efase::devices::trc {

std::string Quoted(std::string_view text) { return "'" + Printable(text) + "'"; }

std::optional<std::string> HeaderTextProblem(std::string_view text, bool ascii) {
  for (size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if ((c < 0x20 && c != '\t') || c == 0x7F) {
      return "control byte " + Printable(text.substr(i, 1)) + " at column " +
             std::to_string(i + 1) + "; not a text TRC file?";
    }
    if (ascii && c >= 0x80) {
      return "byte " + Printable(text.substr(i, 1)) + " at column " + std::to_string(i + 1) +
             " is not ASCII; marker names and units must be ASCII, as C3D labels are";
    }
  }
  return std::nullopt;
}

}  // namespace efase::devices::trc
