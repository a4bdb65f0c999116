#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace efase::testing {

// The shared folder of real files written by other tools (../shared/data), from the
// EFASE_SHARED_DATA environment variable, or else the folder the build was configured with.
// Fails the test when it is not a directory.
std::filesystem::path SharedDataDir();

// The shared folder as SharedDataDir() finds it, or nullopt when it is not there (a clone of
// the repository on its own): tests that need it skip, saying why.
std::optional<std::filesystem::path> SharedDataDirIfPresent();

// The first line of a test that reads ../shared/data: without it (a clone of the repository on
// its own), the test is skipped and says why.
#define EFASE_SKIP_WITHOUT_SHARED_DATA()                                                   \
  do {                                                                                     \
    if (!::efase::testing::SharedDataDirIfPresent()) {                                     \
      GTEST_SKIP() << "../shared/data is not here (a clone of the repository on its own)"; \
    }                                                                                      \
  } while (false)

// Parses `<SharedDataDir()>/<folder>/EXPECTED.json`.
nlohmann::json LoadExpected(const std::string& folder);

// A fresh directory `name` for what several tests of this process share (a voice's sample, a
// generated session), under the system temporary directory; removed when the process ends.
std::filesystem::path ProcessTempDir(const std::string& name);

// A fresh, empty directory for the running test alone, named after it, under the system
// temporary directory. Each call of one test returns the same directory.
std::filesystem::path CreateTestDir();

// Removes `dir` (and all in it) when the test program ends, if every test it ran passed; a
// failed run keeps it, to be looked at. Only the process that asked removes it (not a child
// forked from it).
void RemoveWhenAllPassed(const std::filesystem::path& dir);

}  // namespace efase::testing
