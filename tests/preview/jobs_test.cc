// Background jobs: one at a time in submission order, and a job that will see every change made
// before it is asked for is shared instead of queued twice.

#include "preview/jobs.h"

#include <atomic>
#include <chrono>
#include <future>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace efase::preview {
namespace {

TEST(Jobs, SubmitUnlessQueuedSharesAJobNotStarted) {
  EventHub hub;
  Jobs jobs(hub);
  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  std::atomic<bool> started{false};
  std::atomic<int> runs{0};
  // A running job: a job asked for now must not be it (it may have read the database already).
  const int64_t running = jobs.Submit("rebuild", "first", [&](JobContext&) -> Result<std::string> {
    started = true;
    released.wait();
    ++runs;
    return std::string("first");
  });
  while (!started) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  auto count = [&](JobContext&) -> Result<std::string> {
    ++runs;
    return std::string("again");
  };
  const int64_t queued = jobs.SubmitUnlessQueued("rebuild", "second", count);
  EXPECT_NE(queued, running);
  // Two more asks while that one waits share it; another kind gets its own.
  EXPECT_EQ(jobs.SubmitUnlessQueued("rebuild", "third", count), queued);
  EXPECT_EQ(jobs.SubmitUnlessQueued("rebuild", "fourth", count), queued);
  const int64_t other = jobs.SubmitUnlessQueued("ingest", "take", count);
  EXPECT_NE(other, queued);
  release.set_value();
  ASSERT_TRUE(jobs.WaitIdle(10));
  EXPECT_EQ(runs, 3);
  // Once it ran, the next ask queues a new one.
  EXPECT_GT(jobs.SubmitUnlessQueued("rebuild", "fifth", count), other);
  ASSERT_TRUE(jobs.WaitIdle(10));
  const nlohmann::json list = jobs.List();
  ASSERT_EQ(list.size(), 4u);
  for (const auto& j : list) EXPECT_EQ(j["state"], "done") << j.dump();
}

}  // namespace
}  // namespace efase::preview
