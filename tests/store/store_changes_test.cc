// The change log: every write of a take, a revision, the model and a node leaves its change, in
// its own transaction (a refused write leaves none), and a waiter on another connection hears of
// another process's write within a second.

#include <atomic>
#include <chrono>
#include <future>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "pipeline/rebuild.h"
#include "store/store.h"
#include "tests/support/engines.h"
#include "tests/support/model_fixture.h"
#include "tests/support/store_fixtures.h"
#include "tests/support/writer_process.h"

namespace efase::store {
namespace {

using nlohmann::json;

class StoreChanges : public OnEachEngine {};
EFASE_ON_EACH_ENGINE(StoreChanges);

std::vector<StoreChange> After(Store& store, int64_t after) {
  Result<std::vector<StoreChange>> changes = store.ChangesSince(after);
  EXPECT_TRUE(changes.ok()) << changes.message();
  return changes.ok() ? *changes : std::vector<StoreChange>{};
}

TEST_P(StoreChanges, EveryWriteLeavesItsChange) {
  auto store = store::OpenOrDie(NewDatabase());
  ASSERT_TRUE(store);
  EXPECT_EQ(*store->LastChange(), 0);
  ASSERT_TRUE(store->SetLayout(MakeLayout(4)).ok());
  ASSERT_TRUE(store->InsertTake(MakeRawTake("a", 6, 20)).ok());
  ASSERT_TRUE(store->SaveAlignment("a", 0, "ana", "first pass", "{}").ok());
  const TakeRecord clean = MakeCleanTake("a", 6, 4, 20, 3);
  ASSERT_TRUE(store->UpdateClean("a", clean.clean, clean.poses, {}, {}).ok());
  // Refused writes leave nothing.
  EXPECT_FALSE(store->InsertTake(MakeRawTake("a", 6, 20)).ok());
  EXPECT_FALSE(store->SaveAlignment("a", 0, "ben", "stale", "{}").ok());
  ASSERT_TRUE(store->DeleteTake("a").ok());
  EXPECT_FALSE(store->DeleteTake("a").ok());

  const std::vector<StoreChange> changes = After(*store, 0);
  ASSERT_EQ(changes.size(), 4u);
  const ChangeKind kinds[] = {
      ChangeKind::kTake, ChangeKind::kAlignment, ChangeKind::kTake, ChangeKind::kTakeDeleted};
  for (size_t i = 0; i < changes.size(); ++i) {
    EXPECT_EQ(changes[i].kind, kinds[i]) << i;
    EXPECT_EQ(changes[i].subject, "a") << i;
    EXPECT_EQ(changes[i].origin, Store::Origin());
    EXPECT_EQ(changes[i].time.size(), 20u);
    if (i > 0) {
      EXPECT_GT(changes[i].id, changes[i - 1].id);
    }
  }
  EXPECT_EQ(json::parse(changes[0].detail), json({{"state", "raw"}, {"frames", 20}}));
  EXPECT_EQ(json::parse(changes[1].detail),
            json({{"revision", 1}, {"author", "ana"}, {"description", "first pass"}}));
  EXPECT_EQ(json::parse(changes[2].detail)["cleaned_again"], true);
  EXPECT_EQ(*store->LastChange(), changes.back().id);
  EXPECT_EQ(After(*store, changes[1].id).size(), 2u);
  EXPECT_TRUE(After(*store, changes.back().id).empty());
  EXPECT_EQ(store->ChangesSince(0, 1)->size(), 1u);
}

TEST_P(StoreChanges, RebuildsAndNodeEditsLeaveTheirs) {
  auto store = store::OpenOrDie(IngestedDatabase());
  ASSERT_TRUE(store);
  const int64_t before = *store->LastChange();
  // Each ingested take and its stage alignment.
  const std::vector<StoreChange> ingested = After(*store, 0);
  EXPECT_EQ(ingested.size(), 2 * store->ListTakes()->size());
  const pipeline::RebuildReport report = pipeline::RebuildOrDie(*store);
  std::vector<StoreChange> changes = After(*store, before);
  ASSERT_EQ(changes.size(), 1u);
  EXPECT_EQ(changes[0].kind, ChangeKind::kModel);
  EXPECT_EQ(json::parse(changes[0].detail)["nodes"], report.nodes);
  const database::MotionNode node = store->ListNodes("ay").value().at(0);
  ASSERT_TRUE(store->SetNodeDeleted(node.id, true, "ana", "a blink").ok());
  changes = After(*store, changes[0].id);
  ASSERT_EQ(changes.size(), 1u);
  EXPECT_EQ(changes[0].kind, ChangeKind::kNodes);
  EXPECT_EQ(changes[0].subject, "ay");
  EXPECT_EQ(json::parse(changes[0].detail), json({{"kind", "delete"}, {"node", node.id}}));
}

// Another process inserts takes; a store waiting on its own connection wakes within a second of
// each insert (PostgreSQL: notified; SQLite: it looks every 100 ms).
TEST_P(StoreChanges, AWaiterHearsOfAnotherProcessWithinASecond) {
  using Clock = std::chrono::steady_clock;
  const std::string db = NewDatabase();
  auto store = store::OpenOrDie(db);
  ASSERT_TRUE(store);
  // Nothing happens: the wait ends at its timeout.
  const auto quiet = Clock::now();
  EXPECT_FALSE(*store->WaitForChange(0, 0.3));
  EXPECT_GE(std::chrono::duration<double>(Clock::now() - quiet).count(), 0.29);

  // Each round: the waiter waits first, then another process inserts one take.
  int64_t last = 0;
  for (int n = 0; n < 3; ++n) {
    std::atomic<bool> waiting{false};
    auto woke = std::async(std::launch::async, [&] {
      waiting = true;
      const Result<bool> changed = store->WaitForChange(last, 20);
      EXPECT_TRUE(changed.ok()) << changed.message();
      EXPECT_TRUE(changed.ok() && *changed) << "no change heard";
      return Clock::now();
    });
    while (!waiting) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    std::this_thread::sleep_for(std::chrono::milliseconds(150));  // it is inside the wait
    EXPECT_EQ(woke.wait_for(std::chrono::seconds(0)), std::future_status::timeout)
        << "the waiter woke before anything changed";
    Writer writer({db, "takes", "w" + std::to_string(n), "50", "10", "1"});
    Clock::time_point inserted;
    while (true) {
      const std::optional<std::string> line = writer.ReadLine();
      ASSERT_TRUE(line) << "the writer stopped";
      if (line->rfind("inserted ", 0) == 0) {
        inserted = Clock::now();
        break;
      }
    }
    std::vector<std::string> rest;
    EXPECT_EQ(writer.Finish(&rest), 0);
    const double late_s = std::chrono::duration<double>(woke.get() - inserted).count();
    std::cout << "change " << n << " heard " << late_s * 1000 << " ms after the writer said so\n";
    EXPECT_LT(late_s, 1.0);
    const std::vector<StoreChange> changes = After(*store, last);
    ASSERT_EQ(changes.size(), 1u);
    EXPECT_EQ(changes[0].kind, ChangeKind::kTake);
    EXPECT_EQ(changes[0].subject, "w" + std::to_string(n) + "_0000");
    EXPECT_NE(changes[0].origin, Store::Origin());
    last = changes[0].id;
  }
}

}  // namespace
}  // namespace efase::store
