#include "tests/app/cli_support.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <sys/wait.h>

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::testing {

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string Slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

CommandRun Efase(const std::vector<std::string>& args) {
  const std::filesystem::path err_path = CreateTestDir() / "stderr.txt";
  std::string command = Quote(EFASE_BINARY);
  for (const std::string& a : args) command += " " + Quote(a);
  command += " 2>" + Quote(err_path.string()) + " </dev/null";
  CommandRun run;
  FILE* pipe = popen(command.c_str(), "r");
  EXPECT_NE(pipe, nullptr);
  char buf[65536];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, pipe)) > 0) run.out.append(buf, n);
  const int status = pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.err = Slurp(err_path);
  return run;
}

void ExpectOneErrorLine(const CommandRun& run, const std::string& input) {
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_TRUE(run.out.empty()) << run.out;
  EXPECT_EQ(run.err.rfind("efase: ", 0), 0u) << run.err;
  EXPECT_THAT(run.err, HasSubstr(input)) << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
}

nlohmann::json RunJson(const std::vector<std::string>& args) {
  const CommandRun run = Efase(args);
  EXPECT_EQ(run.exit_code, 0) << run.err;
  return run.exit_code == 0 ? nlohmann::json::parse(run.out) : nlohmann::json();
}

}  // namespace efase::testing
