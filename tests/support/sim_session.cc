#include "tests/support/sim_session.h"

#include <string>
#include <system_error>

#include <gtest/gtest.h>
#include <unistd.h>

#include "sim/session.h"

namespace efase::testing {

std::filesystem::path CachedSession(int sentences, uint64_t seed) {
  namespace fs = std::filesystem;
  const fs::path root = fs::path(EFASE_TEST_CACHE_DIR);
  const fs::path dir = root / ("session_" + std::to_string(sentences) + "_" + std::to_string(seed));
  if (fs::exists(dir / "session.json")) return dir;
  const fs::path scratch = root / ("session_tmp_" + std::to_string(::getpid()) + "_" +
                                   std::to_string(sentences) + "_" + std::to_string(seed));
  std::error_code ec;
  fs::remove_all(scratch, ec);
  fs::create_directories(scratch, ec);
  sim::SessionOptions o;
  o.out_dir = scratch.string();
  o.sentences = sentences;
  o.seed = seed;
  o.stage_alignment = true;  // the tests' motion nodes do not depend on the aligner
  const Result<sim::SessionSummary> summary = sim::GenerateSession(o);
  EXPECT_TRUE(summary.ok()) << summary.message();
  // Another process may have finished first; its copy is as good as this one.
  fs::rename(scratch, dir, ec);
  if (ec) fs::remove_all(scratch, ec);
  EXPECT_TRUE(fs::exists(dir / "session.json")) << dir;
  return dir;
}

}  // namespace efase::testing
