#include "tests/synth/session_database.h"

#include <cstdlib>
#include <memory>
#include <mutex>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "pipeline/importer.h"
#include "tests/support/model_fixture.h"

namespace efase::synth::testing {
namespace {

namespace fs = std::filesystem;

// The folders made, removed at exit.
struct Folders {
  std::mutex mu;
  std::vector<fs::path> made;
  ~Folders() {
    for (const fs::path& p : made) {
      std::error_code ignored;
      fs::remove_all(p, ignored);
    }
  }
};

Folders& Made() {
  static Folders folders;
  return folders;
}

}  // namespace

fs::path IngestedSession(sim::SessionOptions options, const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("efase_" + name + "_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  {
    const std::lock_guard lock(Made().mu);
    Made().made.push_back(dir);
  }
  options.out_dir = (dir / "session").string();
  Result<sim::SessionSummary> summary = sim::GenerateSession(options);
  EXPECT_TRUE(summary.ok()) << summary.message();
  auto store = store::OpenOrDie((dir / "db.sqlite").string());
  auto items = pipeline::ItemsFromSession((dir / "session" / "session.json").string());
  EXPECT_TRUE(items.ok()) << items.message();
  if (!items.ok()) return dir;
  auto report = pipeline::ImportTakes(*store, items.value(), {});
  EXPECT_TRUE(report.ok()) << report.message();
  pipeline::RebuildOrDie(*store);
  return dir;
}

}  // namespace efase::synth::testing
