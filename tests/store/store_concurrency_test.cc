// Several processes on one database at once, as a studio has them: two stages ingesting the same
// takes (in opposite orders), a linguist saving alignment revisions and rebuilds running
// meanwhile, and one stage killed in the middle of a take (on PostgreSQL, held inside its
// transaction by a lock on the frames table until the kill). Afterwards every take and revision is
// there exactly once and whole, and the model equals a full rebuild of the same data.

#include <algorithm>
#include <chrono>
#include <iostream>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/importer.h"
#include "pipeline/rebuild.h"
#include "store/store.h"
#include "tests/support/engines.h"
#include "tests/support/model_fixture.h"
#include "tests/support/store_fixtures.h"
#include "tests/support/writer_process.h"

namespace efase::store {
namespace {

class Concurrency : public OnEachEngine {};
EFASE_ON_EACH_ENGINE(Concurrency);

std::string Join(const std::vector<std::string>& ids) {
  std::string s;
  for (const std::string& id : ids) s += (s.empty() ? "" : ",") + id;
  return s;
}

bool StartsWith(const std::string& line, const std::string& word) {
  return line.rfind(word + " ", 0) == 0;
}

// On PostgreSQL: stops the server session of process `pid` inside a write transaction that has
// written rows, and keeps it there: when the session holds the store's write lock but has not
// written frames yet, `blocker` locks the frames table (the session's frames insert then
// waits). True once the session waits so; false when that did not happen within 10 s.
bool HoldInsideATransaction(RawDb& raw, RawDb& blocker, pid_t pid) {
  const std::string session =
      "SELECT pid FROM pg_stat_activity WHERE application_name LIKE "
      "'efase process " +
      std::to_string(pid) + " %'";
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (std::chrono::steady_clock::now() < end) {
    const int64_t backend = raw.Int(session);
    const bool writing =
        backend > 0 &&
        raw.Int("SELECT count(*) FROM pg_locks WHERE locktype = 'advisory' AND granted AND pid = " +
                std::to_string(backend)) > 0;
    if (writing) {
      if (blocker.TryExec("BEGIN; LOCK TABLE take_frames IN ACCESS EXCLUSIVE MODE NOWAIT")) {
        for (int i = 0; i < 1000; ++i) {
          if (raw.Int(
                  "SELECT count(*) FROM pg_stat_activity WHERE pid = " + std::to_string(backend) +
                  " AND wait_event_type = 'Lock' AND backend_xid IS NOT NULL") > 0) {
            return true;
          }
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
      }
      blocker.TryExec("ROLLBACK");  // its frames were in already: the next take
    }
    std::this_thread::sleep_for(std::chrono::microseconds(300));
  }
  return false;
}

TEST_P(Concurrency, TwoStagesALinguistAndRebuildsAtOnceLoseNothing) {
  constexpr int kRevisions = 30;
  const std::string session = (pipeline::ModelSession() / "session.json").string();
  std::vector<std::string> ids;
  const std::vector<pipeline::ImportItem> items = pipeline::ItemsFromSession(session).value();
  for (const pipeline::ImportItem& item : items) ids.push_back(item.tags.id);
  ASSERT_EQ(ids.size(), 24u);
  // The database starts with six takes and their model; the stages bring the other eighteen.
  const std::vector<std::string> later(ids.begin() + 6, ids.end());
  const std::vector<std::string> backwards(later.rbegin(), later.rend());
  const std::string db = IngestedDatabase(later);
  const std::string& revised = ids[0];
  int64_t first_revision = 0;
  {
    auto store = store::OpenOrDie(db);
    ASSERT_TRUE(store);
    pipeline::RebuildOrDie(*store);
    first_revision = store->LoadAlignment(revised).value()->revision;
  }

  std::vector<std::string> a_lines, b_lines, linguist_lines, rebuild_lines;
  bool killed_writing = false;
  {
    Writer a({db, "ingest", session, Join(later)});
    Writer b({db, "ingest", session, Join(backwards)});
    Writer linguist({db, "revise", revised, std::to_string(kRevisions)});
    Writer rebuilds({db, "rebuild", "3"});
    // Stage a is killed in its fourth take (or fifth, on PostgreSQL, when the fourth's frames
    // were in before the lock).
    for (int started = 0; started < 4;) {
      const std::optional<std::string> line = a.ReadLine();
      ASSERT_TRUE(line) << "stage a stopped after " << a_lines.size() << " lines";
      a_lines.push_back(*line);
      started += StartsWith(*line, "ingesting");
    }
    if (OnPostgres()) {
      // The frames table held by another session: stage a stops inside its take's transaction
      // (with the take's row and markers written) until it is killed.
      RawDb blocker(db), raw(db);
      killed_writing = HoldInsideATransaction(raw, blocker, a.pid());
      for (const std::string& line : a.Kill()) a_lines.push_back(line);
      blocker.TryExec("ROLLBACK");
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(30));
      for (const std::string& line : a.Kill()) a_lines.push_back(line);
    }
    EXPECT_EQ(b.Finish(&b_lines), 0) << "stage b failed; see its message above";
    EXPECT_EQ(linguist.Finish(&linguist_lines), 0) << "the linguist failed";
    EXPECT_EQ(rebuilds.Finish(&rebuild_lines), 0) << "the rebuilds failed";
  }
  if (OnPostgres()) {
    EXPECT_TRUE(killed_writing) << "stage a never wrote inside a transaction";
  }

  // Who ingested what: each take once; b, which went on to the end, saw every take.
  std::map<std::string, int> ingested;
  std::set<std::string> a_started, b_seen;
  for (const std::string& line : a_lines) {
    if (StartsWith(line, "ingested")) ++ingested[line.substr(9)];
    if (StartsWith(line, "ingesting")) a_started.insert(line.substr(10));
  }
  for (const std::string& line : b_lines) {
    if (StartsWith(line, "ingested")) ++ingested[line.substr(9)];
    if (StartsWith(line, "ingested") || StartsWith(line, "skipped"))
      b_seen.insert(line.substr(line.find(' ') + 1));
    if (StartsWith(line, "skipped")) {
      EXPECT_TRUE(a_started.count(line.substr(8))) << line << ": a never started it";
    }
  }
  EXPECT_EQ(b_seen.size(), later.size());
  const auto count = [](const std::vector<std::string>& lines, const std::string& word) {
    return std::count_if(
        lines.begin(), lines.end(), [&](const std::string& l) { return StartsWith(l, word); });
  };
  std::cout << "stage a: " << count(a_lines, "ingested") << " takes, then killed"
            << (killed_writing ? " inside a transaction" : "")
            << "; stage b: " << count(b_lines, "ingested") << " ingested, "
            << count(b_lines, "skipped") << " skipped; rebuilds: "
            << std::count(rebuild_lines.begin(), rebuild_lines.end(), "rebuilt") << " of "
            << rebuild_lines.size() << " ran to the end\n";
  for (const auto& [id, times] : ingested) EXPECT_EQ(times, 1) << id << " ingested twice";
  if (killed_writing) {
    // The take stage a was killed in went with its transaction: stage b ingested it.
    std::string in_flight;
    for (const std::string& line : a_lines) {
      if (StartsWith(line, "ingesting")) in_flight = line.substr(10);
      if (StartsWith(line, "ingested") && line.substr(9) == in_flight) in_flight.clear();
    }
    ASSERT_FALSE(in_flight.empty()) << "stage a finished the take it was killed in";
    EXPECT_NE(std::find(b_lines.begin(), b_lines.end(), "ingested " + in_flight), b_lines.end())
        << in_flight << " was not left to stage b";
  }

  auto store = store::OpenOrDie(db);
  ASSERT_TRUE(store);
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
  std::vector<std::string> stored;
  const std::vector<TakeSummary> list = store->ListTakes().value();
  for (const TakeSummary& t : list) stored.push_back(t.meta.id);
  std::sort(stored.begin(), stored.end());
  std::vector<std::string> all = ids;
  std::sort(all.begin(), all.end());
  EXPECT_EQ(stored, all);

  // Every take whole: what one process ingesting the same takes into the same start stores.
  auto alone = store::OpenOrDie(pipeline::IngestedCopy(NewFolder(), later));
  ASSERT_TRUE(alone);
  {
    std::vector<pipeline::ImportItem> rest(items.begin() + 6, items.end());
    const Result<pipeline::ImportReport> report = pipeline::ImportTakes(*alone, rest, {});
    ASSERT_TRUE(report.ok()) << report.message();
    ASSERT_EQ(report->ingested, static_cast<int>(rest.size()));
  }
  for (const std::string& id : ids) {
    const TakeRecord want = alone->LoadTake(id).value();
    const TakeRecord got = store->LoadTake(id).value();
    EXPECT_TRUE(SameBits(want.raw, got.raw)) << id;
    EXPECT_TRUE(SameBits(want.clean, got.clean)) << id;
    EXPECT_TRUE(SameBits(want.poses, got.poses)) << id;
    EXPECT_EQ(got.attachments.size(), want.attachments.size()) << id;
    const auto history = store->AlignmentHistory(id).value();
    if (id != revised) {
      ASSERT_EQ(history.size(), 1u) << id << ": the stage's alignment, once";
      EXPECT_EQ(history[0].alignment, alone->LoadAlignment(id).value()->alignment);
    }
  }
  // The linguist's revisions: each once, in order, on top of the stage's.
  const auto history = store->AlignmentHistory(revised).value();
  ASSERT_EQ(history.size(), static_cast<size_t>(first_revision + kRevisions));
  for (size_t i = 0; i < history.size(); ++i) {
    EXPECT_EQ(history[i].revision, static_cast<int64_t>(i + 1));
    if (history[i].revision > first_revision) {
      EXPECT_EQ(history[i].description, "revision " + std::to_string(i + 1));
    }
  }
  int saved = 0;
  for (const std::string& line : linguist_lines) saved += StartsWith(line, "saved");
  EXPECT_EQ(saved, kRevisions);
  ASSERT_EQ(rebuild_lines.size(), 3u);
  for (const std::string& line : rebuild_lines) {
    EXPECT_TRUE(line == "rebuilt" || line == "refused") << line;
  }

  // The model, brought up to date, equals a full rebuild of a copy.
  pipeline::RebuildOrDie(*store);
  ExpectFullRebuildAgrees(store, db);
}

}  // namespace
}  // namespace efase::store
