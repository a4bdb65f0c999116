#include "align/festival_process.h"

#include <atomic>
#include <cctype>
#include <cstdio>
#include <string_view>

#include <unistd.h>

#include "base/text.h"

namespace efase::align::internal {

bool IsBlank(const std::string& text) {
  for (char c : text) {
    if (!std::isspace(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

std::string SchemeString(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    out += static_cast<unsigned char>(c) < 0x20 ? ' ' : c;
  }
  return out + "\"";
}

std::string ShellQuote(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string LastLine(const std::string& output) {
  std::string_view text = Trim(output);
  while (!text.empty()) {
    const size_t newline = text.find_last_of('\n');
    const std::string_view line =
        Trim(newline == std::string_view::npos ? text : text.substr(newline + 1));
    if (line.rfind("closing a file left open", 0) != 0) return std::string(line);
    text = newline == std::string_view::npos ? std::string_view() : Trim(text.substr(0, newline));
  }
  return "";
}

Result<int> RunFestival(const std::string& script_path, std::string& output) {
  const std::string command = "festival -b " + ShellQuote(script_path) + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return Status::Error("cannot start festival");
  char buf[4096];
  while (fgets(buf, sizeof buf, pipe) != nullptr) output += buf;
  return pclose(pipe);
}

std::string UniqueSuffix() {
  static std::atomic<unsigned long> counter{0};
  return std::to_string(getpid()) + "-" + std::to_string(counter.fetch_add(1));
}

}  // namespace efase::align::internal
