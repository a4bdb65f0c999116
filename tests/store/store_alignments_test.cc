#include <barrier>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "store/store.h"
#include "store/store_schema.h"
#include "tests/support/store_fixtures.h"
#include "tests/support/test_support.h"

namespace efase::store {
namespace {

constexpr const char* kTake = "s001_happy";

std::string DbPath() { return (testing::CreateTestDir() / "efase.db").string(); }

// A store at `path` with the raw take kTake in it.
std::unique_ptr<Store> OpenWithTake(const std::string& path) {
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  if (store) {
    EXPECT_TRUE(store->InsertTake(MakeRawTake(kTake, 3, 10)).ok());
  }
  return store;
}

std::string Json(const std::string& phoneme) {
  return R"({"phonemes": [{"label": ")" + phoneme + R"(", "start_ms": 0, "end_ms": 80}]})";
}

std::optional<TakeSummary> Summary(Store& store, const std::string& id) {
  const Result<std::vector<TakeSummary>> list = store.ListTakes();
  EXPECT_TRUE(list.ok()) << list.message();
  if (!list.ok()) return std::nullopt;
  for (const TakeSummary& t : *list) {
    if (t.meta.id == id) return t;
  }
  return std::nullopt;
}

class AlignmentStore : public OnEachEngine {};
EFASE_ON_EACH_ENGINE(AlignmentStore);

TEST_P(AlignmentStore, Nominal) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = OpenWithTake(path);
  ASSERT_TRUE(store);
  EXPECT_EQ(Store::CurrentSchemaVersion(), 6);
  const Result<std::optional<AlignmentRevision>> none = store->LoadAlignment(kTake);
  ASSERT_TRUE(none.ok()) << none.message();
  EXPECT_FALSE(none->has_value());
  EXPECT_EQ(Summary(*store, kTake)->alignment_revision, 0);

  const Result<int64_t> first = store->SaveAlignment(kTake, 0, "ana", "from the stage", Json("a"));
  ASSERT_TRUE(first.ok()) << first.message();
  EXPECT_EQ(*first, 1);
  const Result<int64_t> second = store->SaveAlignment(kTake, 1, "bo", "moved /a/ by 20 ms", "{}");
  ASSERT_TRUE(second.ok()) << second.message();
  EXPECT_EQ(*second, 2);
  store.reset();

  store = store::OpenOrDie(path);
  ASSERT_TRUE(store);
  const Result<std::vector<AlignmentRevision>> history = store->AlignmentHistory(kTake);
  ASSERT_TRUE(history.ok()) << history.message();
  ASSERT_EQ(history->size(), 2u);
  const AlignmentRevision& r1 = (*history)[0];
  EXPECT_EQ(r1.revision, 1);
  EXPECT_FALSE(r1.parent.has_value());
  EXPECT_EQ(r1.author, "ana");
  EXPECT_EQ(r1.description, "from the stage");
  EXPECT_EQ(r1.alignment, Json("a"));
  EXPECT_EQ(r1.created.size(), 20u) << r1.created;
  const AlignmentRevision& r2 = (*history)[1];
  EXPECT_EQ(r2.revision, 2);
  EXPECT_EQ(r2.parent, 1);
  EXPECT_EQ(r2.author, "bo");
  EXPECT_EQ(r2.description, "moved /a/ by 20 ms");
  EXPECT_EQ(r2.alignment, "{}");

  const Result<std::optional<AlignmentRevision>> latest = store->LoadAlignment(kTake);
  ASSERT_TRUE(latest.ok()) << latest.message();
  ASSERT_TRUE(latest->has_value());
  EXPECT_EQ((*latest)->revision, 2);
  EXPECT_EQ((*latest)->alignment, "{}");
  const Result<std::optional<AlignmentRevision>> old = store->LoadAlignment(kTake, 1);
  ASSERT_TRUE(old.ok()) << old.message();
  ASSERT_TRUE(old->has_value());
  EXPECT_EQ((*old)->alignment, Json("a"));
  EXPECT_EQ((*old)->created, r1.created);
  EXPECT_EQ(Summary(*store, kTake)->alignment_revision, 2);
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
}

TEST_P(AlignmentStore, ConflictBetweenTwoStores) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> ana = OpenWithTake(path);
  std::unique_ptr<Store> bo = store::OpenOrDie(path);
  ASSERT_TRUE(ana && bo);
  ASSERT_EQ(*ana->SaveAlignment(kTake, 0, "stage", "from the stage", Json("x")), 1);
  // Both editors load revision 1 and correct it.
  const int64_t base = (*bo->LoadAlignment(kTake))->revision;
  ASSERT_EQ(base, 1);
  const std::string ana_text = Json("ana");
  const std::string bo_text = Json("bo");
  ASSERT_EQ(*ana->SaveAlignment(kTake, base, "ana", "fixed /a/", ana_text), 2);

  const Result<int64_t> refused = bo->SaveAlignment(kTake, base, "bo", "fixed /b/", bo_text);
  ASSERT_FALSE(refused.ok());
  const AlignmentRevision winner = **bo->LoadAlignment(kTake);
  EXPECT_EQ(refused.message(),
            "take \"s001_happy\": the alignment was saved as revision 2 by \"ana\" at " +
                winner.created +
                " after revision 1 this save started from; reload it or save again on top of it");
  EXPECT_EQ(winner.revision, 2);
  EXPECT_EQ(winner.alignment, ana_text);
  EXPECT_EQ(bo->AlignmentHistory(kTake)->size(), 2u) << "the refused save wrote a revision";

  // The loser still has its text and saves it on top of the winner's.
  const Result<int64_t> on_top =
      bo->SaveAlignment(kTake, winner.revision, "bo", "fixed /b/", bo_text);
  ASSERT_TRUE(on_top.ok()) << on_top.message();
  EXPECT_EQ(*on_top, 3);
  const std::vector<AlignmentRevision> history = *ana->AlignmentHistory(kTake);
  ASSERT_EQ(history.size(), 3u);
  EXPECT_EQ(history[1].alignment, ana_text);
  EXPECT_EQ(history[2].alignment, bo_text);
  EXPECT_EQ(history[2].parent, 2);
}

TEST_P(AlignmentStore, ConflictFromNoneAndFromTheFuture) {
  std::unique_ptr<Store> store = OpenWithTake(NewDatabase());
  ASSERT_TRUE(store);
  const Result<int64_t> beyond = store->SaveAlignment(kTake, 1, "ana", "first", "{}");
  ASSERT_FALSE(beyond.ok());
  EXPECT_EQ(beyond.message(),
            "take \"s001_happy\": this save started from alignment revision 1, but it has no "
            "alignment revision yet; reload it or save again on top of it");
  ASSERT_EQ(*store->SaveAlignment(kTake, 0, "ana", "first", "{}"), 1);
  const std::string created = (*store->LoadAlignment(kTake))->created;
  const Result<int64_t> from_none = store->SaveAlignment(kTake, 0, "bo", "also first", "[]");
  ASSERT_FALSE(from_none.ok());
  EXPECT_EQ(from_none.message(),
            "take \"s001_happy\": the alignment was saved as revision 1 by \"ana\" at " + created +
                " while this save started from no revision; reload it or save again on top of it");
  const Result<int64_t> future = store->SaveAlignment(kTake, 5, "bo", "later", "[]");
  ASSERT_FALSE(future.ok());
  EXPECT_EQ(future.message(),
            "take \"s001_happy\": this save started from alignment revision 5, but its latest is "
            "revision 1; reload it or save again on top of it");
  EXPECT_EQ(store->AlignmentHistory(kTake)->size(), 1u);
}

// Two clients (a Store each, as two processes would have) save from the same base at the same
// moment, round after round: BEGIN IMMEDIATE lets exactly one of them through each time.
TEST_P(AlignmentStore, ConcurrentSavesFromOneBaseOneWins) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> first = OpenWithTake(path);
  std::unique_ptr<Store> second = store::OpenOrDie(path);
  ASSERT_TRUE(first && second);
  constexpr int kRounds = 25;
  std::barrier sync(2);
  std::vector<int> wins(2, 0);
  std::vector<std::string> unexpected(2);
  const auto client = [&](Store& store, int who) {
    for (int round = 0; round < kRounds; ++round) {
      // Every round starts from the revision both see after the previous round.
      sync.arrive_and_wait();
      const int64_t base = round;
      sync.arrive_and_wait();
      const Result<int64_t> saved = store.SaveAlignment(
          kTake, base, "client" + std::to_string(who), "round", Json(std::to_string(who)));
      if (saved.ok()) {
        ++wins[who];
      } else if (saved.message().find("the alignment was saved as revision") == std::string::npos) {
        unexpected[who] = saved.message();
      }
    }
  };
  std::thread a(client, std::ref(*first), 0);
  std::thread b(client, std::ref(*second), 1);
  a.join();
  b.join();
  EXPECT_EQ(unexpected[0], "");
  EXPECT_EQ(unexpected[1], "");
  EXPECT_EQ(wins[0] + wins[1], kRounds);
  const std::vector<AlignmentRevision> history = *first->AlignmentHistory(kTake);
  ASSERT_EQ(history.size(), static_cast<size_t>(kRounds));
  for (int r = 0; r < kRounds; ++r) {
    EXPECT_EQ(history[r].revision, r + 1);
    if (r > 0) {
      EXPECT_EQ(history[r].parent, r);
    }
  }
}

TEST_P(AlignmentStore, Restore) {
  std::unique_ptr<Store> store = OpenWithTake(NewDatabase());
  ASSERT_TRUE(store);
  ASSERT_EQ(*store->SaveAlignment(kTake, 0, "stage", "from the stage", Json("a")), 1);
  ASSERT_EQ(*store->SaveAlignment(kTake, 1, "ana", "fixed /a/", Json("b")), 2);
  ASSERT_EQ(*store->SaveAlignment(kTake, 2, "bo", "broke it", Json("c")), 3);

  const Result<int64_t> restored = store->RestoreAlignment(kTake, 1, 3, "ana");
  ASSERT_TRUE(restored.ok()) << restored.message();
  EXPECT_EQ(*restored, 4);
  const AlignmentRevision latest = **store->LoadAlignment(kTake);
  EXPECT_EQ(latest.revision, 4);
  EXPECT_EQ(latest.parent, 3);
  EXPECT_EQ(latest.author, "ana");
  EXPECT_EQ(latest.description, "restored revision 1: from the stage");
  EXPECT_EQ(latest.alignment, Json("a"));
  // The history keeps what was restored over.
  EXPECT_EQ((*store->LoadAlignment(kTake, 3))->alignment, Json("c"));

  const Result<int64_t> stale = store->RestoreAlignment(kTake, 2, 3, "bo");
  ASSERT_FALSE(stale.ok());
  EXPECT_EQ(stale.message(),
            "take \"s001_happy\": the alignment was saved as revision 4 by \"ana\" at " +
                latest.created +
                " after revision 3 this save started from; reload it or save again on top of it");
  const Result<int64_t> missing = store->RestoreAlignment(kTake, 9, 4, "bo");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.message(), "take \"s001_happy\" has no alignment revision 9 (its latest is 4)");
  const Result<int64_t> zero = store->RestoreAlignment(kTake, 0, 4, "bo");
  ASSERT_FALSE(zero.ok());
  EXPECT_EQ(zero.message(),
            "take \"s001_happy\": cannot restore alignment revision 0, revisions start at 1");
  EXPECT_EQ(store->AlignmentHistory(kTake)->size(), 4u);
}

TEST_P(AlignmentStore, SaveMarksNodesStale) {
  std::unique_ptr<Store> store = OpenWithTake(NewDatabase());
  ASSERT_TRUE(store);
  EXPECT_TRUE(Summary(*store, kTake)->nodes_stale) << "a new take has no nodes yet";
  ASSERT_TRUE(store->SetNodesStale(kTake, false).ok());
  EXPECT_FALSE(Summary(*store, kTake)->nodes_stale);
  ASSERT_TRUE(store->SaveAlignment(kTake, 0, "ana", "first", "{}").ok());
  EXPECT_TRUE(Summary(*store, kTake)->nodes_stale);
  ASSERT_TRUE(store->SetNodesStale(kTake, false).ok());
  ASSERT_TRUE(store->RestoreAlignment(kTake, 1, 1, "ana").ok());
  EXPECT_TRUE(Summary(*store, kTake)->nodes_stale);
  ASSERT_TRUE(store->SetNodesStale(kTake, false).ok());
  // A refused save leaves the flag alone.
  ASSERT_FALSE(store->SaveAlignment(kTake, 1, "bo", "late", "{}").ok());
  EXPECT_FALSE(Summary(*store, kTake)->nodes_stale);
  ASSERT_TRUE(store->SetNodesStale(kTake, true).ok());
  EXPECT_TRUE(Summary(*store, kTake)->nodes_stale);
}

TEST_P(AlignmentStore, RejectsBadSaves) {
  std::unique_ptr<Store> store = OpenWithTake(NewDatabase());
  ASSERT_TRUE(store);
  struct Case {
    std::string author, description, alignment;
    int64_t base;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"",
       "first",
       "{}",
       0,
       "take \"s001_happy\": the author of an alignment revision must not be empty"},
      {"ana",
       "",
       "{}",
       0,
       "take \"s001_happy\": the description of an alignment revision must not be empty"},
      {"ana",
       "first\nsecond line",
       "{}",
       0,
       "take \"s001_happy\": the description of an alignment revision must be one line, found a "
       "line break at byte 5"},
      {"ana\r",
       "first",
       "{}",
       0,
       "take \"s001_happy\": the author of an alignment revision must "
       "be one line, found a line break at byte 3"},
      {"ana", "first", "", 0, "take \"s001_happy\": empty alignment text"},
      {"ana",
       "first",
       "{}",
       -1,
       "take \"s001_happy\": an alignment save must start from "
       "revision 0 (none) or a revision number, found -1"},
  };
  for (const Case& c : cases) {
    const Result<int64_t> saved =
        store->SaveAlignment(kTake, c.base, c.author, c.description, c.alignment);
    ASSERT_FALSE(saved.ok()) << c.message;
    EXPECT_EQ(saved.message(), c.message);
  }
  EXPECT_TRUE(store->AlignmentHistory(kTake)->empty());
}

TEST_P(AlignmentStore, RejectsUnknownTakeAndRevision) {
  std::unique_ptr<Store> store = OpenWithTake(NewDatabase());
  ASSERT_TRUE(store);
  const std::string no_take = "no take \"nope\" in the database";
  EXPECT_EQ(store->SaveAlignment("nope", 0, "ana", "first", "{}").message(), no_take);
  EXPECT_EQ(store->AlignmentHistory("nope").message(), no_take);
  EXPECT_EQ(store->LoadAlignment("nope").message(), no_take);
  EXPECT_EQ(store->RestoreAlignment("nope", 1, 0, "ana").message(), no_take);
  EXPECT_EQ(store->SetNodesStale("nope", false).message(), no_take);

  EXPECT_EQ(store->LoadAlignment(kTake, 1).message(),
            "take \"s001_happy\" has no alignment revision 1 (it has none)");
  ASSERT_TRUE(store->SaveAlignment(kTake, 0, "ana", "first", "{}").ok());
  EXPECT_EQ(store->LoadAlignment(kTake, 2).message(),
            "take \"s001_happy\" has no alignment revision 2 (its latest is 1)");
  EXPECT_EQ(store->LoadAlignment(kTake, -1).message(),
            "take \"s001_happy\": alignment revision -1: expected 0 (the latest) or a revision "
            "number");
}

TEST_P(AlignmentStore, DeleteTakeDeletesItsRevisions) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = OpenWithTake(path);
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->SaveAlignment(kTake, 0, "ana", "first", "{}").ok());
  ASSERT_TRUE(store->SaveAlignment(kTake, 1, "ana", "second", "{}").ok());
  RawDb raw(path);
  EXPECT_EQ(raw.Int("SELECT count(*) FROM alignment_revisions"), 2);
  ASSERT_TRUE(store->DeleteTake(kTake).ok());
  EXPECT_EQ(raw.Int("SELECT count(*) FROM alignment_revisions"), 0);
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
}

// A file as version 1 wrote it, with takes in it, migrates on open: every take stale, no
// revisions, everything else as it was.
TEST(AlignmentStoreFile, MigratesVersion1File) {
  const std::string path = DbPath();
  {
    RawDb raw(path);
    raw.Exec("BEGIN");
    raw.Exec(internal::MigrationSql(0));
    raw.Exec("PRAGMA application_id = " + std::to_string(internal::ApplicationId()));
    raw.Exec("PRAGMA user_version = 1");
    raw.Exec("COMMIT");
    for (const char* id : {"old_a", "old_b"}) {
      raw.Exec(
          std::string("INSERT INTO takes (id, sentence_id, text, emotion, actor, session, rate_hz, "
                      "start_time, source_path, content_hash, state, first_frame, frames, "
                      "raw_markers, created) VALUES ('") +
          id +
          "', 's001', 'text', NULL, 'ana', '2026-12-13', 120.0, '2026-12-13T10:15:00Z', "
          "'/capture/x.c3d', NULL, 'raw', 0, 0, 0, '2026-12-13T10:16:00Z')");
    }
    ASSERT_EQ(raw.Int("PRAGMA user_version"), 1);
    ASSERT_EQ(raw.Int("SELECT count(*) FROM sqlite_schema WHERE name = 'alignment_revisions'"), 0);
  }
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store);
  EXPECT_EQ(store->schema_version(), Store::CurrentSchemaVersion());
  EXPECT_EQ(RawDb(path).Int("PRAGMA user_version"), Store::CurrentSchemaVersion());
  const Result<std::vector<TakeSummary>> list = store->ListTakes();
  ASSERT_TRUE(list.ok()) << list.message();
  ASSERT_EQ(list->size(), 2u);
  for (const TakeSummary& t : *list) {
    EXPECT_TRUE(t.nodes_stale) << t.meta.id;
    EXPECT_EQ(t.alignment_revision, 0) << t.meta.id;
    EXPECT_EQ(t.meta.actor, "ana");
    EXPECT_TRUE(store->AlignmentHistory(t.meta.id)->empty());
  }
  const Result<TakeRecord> take = store->LoadTake("old_a");
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->meta.source_path, "/capture/x.c3d");
  ASSERT_TRUE(store->SaveAlignment("old_a", 0, "ana", "first", "{}").ok());
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
}

}  // namespace
}  // namespace efase::store
