#pragma once

// Running the real efase binary as a child process, as scripts do.

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace efase::testing {

struct CommandRun {
  int exit_code = -1;
  std::string out;
  std::string err;
};

// A shell word for `s`.
std::string Quote(const std::string& s);
// A file's bytes.
std::string Slurp(const std::filesystem::path& path);
// Runs `efase args...` with stdin from /dev/null; stdout and stderr captured.
CommandRun Efase(const std::vector<std::string>& args);
// Runs `efase args...`, expects exit 0 and returns its stdout as JSON (null, and a test failure,
// otherwise).
nlohmann::json RunJson(const std::vector<std::string>& args);
// Exit 2, nothing on stdout, one line on stderr starting "efase: " that mentions `input`.
void ExpectOneErrorLine(const CommandRun& run, const std::string& input);

}  // namespace efase::testing
