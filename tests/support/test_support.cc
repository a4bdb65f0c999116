#include "tests/support/test_support.h"

#include <cstdlib>
#include <fstream>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

namespace efase::testing {

std::filesystem::path SharedDataDir() {
  // The environment wins; the build's configured folder is the fallback (test discovery runs
  // the binaries without the test environment).
  const char* dir = std::getenv("EFASE_SHARED_DATA");
  std::filesystem::path path = dir ? dir : EFASE_SHARED_DATA_DEFAULT;
  EXPECT_TRUE(std::filesystem::is_directory(path)) << path << " is not a directory";
  return path;
}

std::optional<std::filesystem::path> SharedDataDirIfPresent() {
  const char* dir = std::getenv("EFASE_SHARED_DATA");
  std::filesystem::path path = dir ? dir : EFASE_SHARED_DATA_DEFAULT;
  if (!std::filesystem::is_directory(path)) return std::nullopt;
  return path;
}

nlohmann::json LoadExpected(const std::string& folder) {
  const std::filesystem::path path = SharedDataDir() / folder / "EXPECTED.json";
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << "cannot open " << path;
  return nlohmann::json::parse(in);
}

std::filesystem::path ProcessTempDir(const std::string& name) {
  // Removes the process's shared folders when it ends (a static's destructor runs at exit).
  struct Folders {
    std::vector<std::filesystem::path> paths;
    ~Folders() {
      std::error_code ignored;
      for (const auto& p : paths) std::filesystem::remove_all(p, ignored);
    }
  };
  static Folders folders;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("efase_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  folders.paths.push_back(dir);
  return dir;
}

void RemoveWhenAllPassed(const std::filesystem::path& dir) {
  struct Folders {
    pid_t owner = ::getpid();
    std::vector<std::filesystem::path> paths;
    ~Folders() {
      const ::testing::UnitTest* unit = ::testing::UnitTest::GetInstance();
      if (::getpid() != owner || unit == nullptr || unit->Failed()) return;
      std::error_code ignored;
      for (const auto& p : paths) std::filesystem::remove_all(p, ignored);
    }
  };
  static Folders folders;
  folders.paths.push_back(dir);
}

std::filesystem::path CreateTestDir() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "efase";
  for (char& c : name) {
    if (c == '/') c = '_';
  }
  static std::string last_name;
  static std::filesystem::path last_dir;
  if (name == last_name) return last_dir;
  std::filesystem::path dir = std::filesystem::temp_directory_path() /
                              ("efase_test_" + std::to_string(::getpid()) + "_" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  RemoveWhenAllPassed(dir);
  last_name = name;
  last_dir = dir;
  return dir;
}

}  // namespace efase::testing
