// The store on PostgreSQL (the test run's private server): the schema made on first use and
// recognized after, refusals (a newer schema, another program's tables), and the whole ingest
// and rebuild of a simulated session giving what they give on SQLite.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <future>
#include <iostream>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "pipeline/importer.h"
#include "pipeline/rebuild.h"
#include "pipeline/reports.h"
#include "store/postgres_connection.h"
#include "store/store.h"
#include "store/store_schema.h"
#include "tests/support/matchers.h"
#include "tests/support/model_fixture.h"
#include "tests/support/postgres.h"
#include "tests/support/store_fixtures.h"

namespace efase::store {
namespace {

TEST(PostgresStore, MakesTheSchemaAndKnowsItAgain) {
  const std::string url = testing::FreshPostgresDatabase();
  EXPECT_TRUE(Store::IsServer(url));
  EXPECT_FALSE(Store::IsServer("stage.sqlite"));
  {
    auto store = store::OpenOrDie(url);
    ASSERT_TRUE(store);
    EXPECT_EQ(store->schema_version(), Store::CurrentSchemaVersion());
    EXPECT_EQ(store->path(), url);
    EXPECT_TRUE(store->ListTakes().value().empty());
    EXPECT_EQ(*store->IntegrityCheck(), "ok");
  }
  auto again = store::OpenOrDie(url);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->schema_version(), Store::CurrentSchemaVersion());
  {
    // What the integrity check finds on a server: a column dropped by hand, a table gone, a
    // constraint added without checking its rows.
    auto hand = internal::PostgresConnection::Open(url).value();
    ASSERT_TRUE(hand->Exec("ALTER TABLE take_log DROP COLUMN message").ok());
    ASSERT_TRUE(hand->Exec("DROP TABLE watch_folders").ok());
    ASSERT_TRUE(hand->Exec("ALTER TABLE takes ADD CONSTRAINT rate_positive CHECK (rate_hz > 0) "
                           "NOT VALID")
                    .ok());
    const std::string report = again->IntegrityCheck().value();
    EXPECT_THAT(report, HasSubstr("table take_log has no column message")) << report;
    EXPECT_THAT(report, HasSubstr("table watch_folders is missing")) << report;
    EXPECT_THAT(report, HasSubstr("constraint rate_positive of takes was never checked")) << report;
  }
  // A newer schema is refused, and so is a database of another program.
  auto raw = internal::PostgresConnection::Open(url).value();
  ASSERT_TRUE(raw->Exec("UPDATE efase_schema SET version = 99").ok());
  auto newer = Store::Open(url);
  ASSERT_FALSE(newer.ok());
  EXPECT_THAT(newer.message(), HasSubstr("schema version 99, newer than this program's"))
      << newer.message();
  const std::string other = testing::FreshPostgresDatabase();
  ASSERT_TRUE(internal::PostgresConnection::Open(other)
                  .value()
                  ->Exec("CREATE TABLE invoices (n INT)")
                  .ok());
  auto foreign = Store::Open(other);
  ASSERT_FALSE(foreign.ok());
  EXPECT_THAT(foreign.message(), HasSubstr("is not an efase database")) << foreign.message();
}

// A database of schema version 5 (before the change log) on the server, with a row, opened by
// this program: migrated to the current version, the row kept, blobs stored uncompressed.
TEST(PostgresStore, MigratesAVersion5Database) {
  const std::string url = testing::FreshPostgresDatabase();
  {
    auto db = internal::PostgresConnection::Open(url).value();
    ASSERT_EQ(*internal::MigrateSchema(*db, 5), 5);
    ASSERT_TRUE(db->Exec("INSERT INTO settings (key, value) VALUES ('stage', 'B')").ok());
    ASSERT_TRUE(db->Exec("ALTER TABLE take_frames ALTER COLUMN data SET STORAGE MAIN").ok());
  }
  RawDb raw(url);
  EXPECT_EQ(raw.Int("SELECT count(*) FROM information_schema.tables WHERE table_name = 'changes'"),
            0);
  auto store = store::OpenOrDie(url);
  ASSERT_TRUE(store);
  EXPECT_EQ(store->schema_version(), Store::CurrentSchemaVersion());
  EXPECT_EQ(**store->GetSetting("stage"), "B");
  EXPECT_EQ(*store->LastChange(), 0);
  EXPECT_EQ(raw.Text("SELECT attstorage FROM pg_attribute WHERE attrelid = 'take_frames'::regclass "
                     "AND attname = 'data'"),
            "e");
}

TEST(PostgresStore, UnreachableServerIsOneClearLine) {
  auto store = Store::Open("postgresql://ana:secret@/efase?host=/nonexistent&connect_timeout=2");
  ASSERT_FALSE(store.ok());
  EXPECT_THAT(store.message(), HasSubstr("cannot connect to postgresql://ana@/efase"))
      << store.message();
  EXPECT_EQ(store.message().find('\n'), std::string::npos);
}

// `url` (of the test server) as the role that must give its password, with `password`.
std::string AsPasswordRole(const std::string& url, const std::string& password) {
  const size_t user = url.find("user=efase");
  EXPECT_NE(user, std::string::npos) << url;
  std::string out = url;
  out.replace(user, std::string("user=efase").size(), "user=efase_password&password=" + password);
  return out;
}

// Tables of the public schema: what a refused open must not have left.
int64_t Tables(const std::string& url) {
  return RawDb(url).Int(
      "SELECT count(*) FROM information_schema.tables WHERE table_schema = 'public'");
}

// scripts/pg-test-server's role efase_password authenticates with scram-sha-256.
TEST(PostgresStore, WrongCredentialsAreOneClearLineAndWriteNothing) {
  const std::string url = testing::FreshPostgresDatabase();
  const std::string wrong = AsPasswordRole(url, "not-the-password");
  Result<std::unique_ptr<Store>> refused = Store::Open(wrong);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(refused.message(),
              HasSubstr("password authentication failed for user \"efase_password\""))
      << refused.message();
  EXPECT_EQ(refused.message().find("not-the-password"), std::string::npos) << refused.message();
  EXPECT_EQ(refused.message().find('\n'), std::string::npos);
  // The password in the URL's user part is left out of messages too.
  const std::string dir = url.substr(url.find("host=") + 5, url.find('&') - url.find("host=") - 5);
  const std::string database =
      url.substr(url.find(":///") + 4, url.find('?') - url.find(":///") - 4);
  refused =
      Store::Open("postgresql://efase_password:not-the-password@/" + database + "?host=" + dir);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(refused.message(), HasSubstr("postgresql://efase_password@/" + database))
      << refused.message();
  EXPECT_EQ(refused.message().find("not-the-password"), std::string::npos) << refused.message();
  EXPECT_EQ(Tables(url), 0);
  // The right password, but a role that may not create tables: refused, nothing half made.
  const std::string right = AsPasswordRole(url, "efase-test-password");
  refused = Store::Open(right);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(refused.message(), HasSubstr("permission denied")) << refused.message();
  EXPECT_EQ(Tables(url), 0);
  // Allowed to, it makes the schema and works.
  RawDb(url).Exec("GRANT CREATE, USAGE ON SCHEMA public TO efase_password");
  auto store = store::OpenOrDie(right);
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->InsertTake(MakeRawTake("a", 3, 10)).ok());
  EXPECT_TRUE(*store::OpenOrDie(url)->HasTake("a"));
}

// The server ends the store's session while it writes a take (an administrator, a restart, a
// network cut): the insert fails with a clear message, nothing of it is in the database, and
// the same Store connects again for the next call; ended between two calls, the next one
// connects again and goes through.
TEST(PostgresStore, ALostConnectionLosesOnlyItsTransaction) {
  const std::string url = testing::FreshPostgresDatabase();
  auto store = store::OpenOrDie(url);
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->SetLayout(MakeLayout(4)).ok());
  const int64_t changes = *store->LastChange();
  RawDb blocker(url), admin(url);
  // The insert writes its take's row and markers, then waits for the frames table.
  blocker.Exec("BEGIN; LOCK TABLE take_frames IN ACCESS EXCLUSIVE MODE");
  const TakeRecord take = MakeCleanTake("x", 6, 4, 50);
  auto insert = std::async(std::launch::async, [&] { return store->InsertTake(take); });
  const std::string waiting =
      "SELECT pid FROM pg_stat_activity WHERE wait_event_type = 'Lock' AND backend_xid IS NOT "
      "NULL AND application_name LIKE 'efase process " +
      std::to_string(::getpid()) + " %'";
  int64_t backend = -1;
  for (int i = 0; i < 200 && backend < 0; ++i) {
    backend = admin.Int(waiting);
    if (backend < 0) std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  ASSERT_GT(backend, 0) << "the insert never waited inside its transaction";
  EXPECT_EQ(
      admin.Int("SELECT CAST(pg_terminate_backend(" + std::to_string(backend) + ") AS INTEGER)"),
      1);
  const Status lost = insert.get();
  blocker.Exec("ROLLBACK");
  ASSERT_FALSE(lost.ok());
  std::cout << "the insert said: " << lost.message() << "\n";
  EXPECT_THAT(lost.message(), HasSubstr("inserting take \"x\"")) << lost.message();
  EXPECT_EQ(lost.message().find('\n'), std::string::npos) << lost.message();
  for (const char* table : {"takes", "take_markers", "take_frames", "take_log"}) {
    const std::string key = std::string(table) == "takes" ? "id" : "take_id";
    EXPECT_EQ(admin.Int(std::string("SELECT count(*) FROM ") + table + " WHERE " + key + " = 'x'"),
              0)
        << table;
  }
  EXPECT_EQ(*store->LastChange(), changes);  // the next call connects again
  ASSERT_TRUE(store->InsertTake(take).ok());
  ExpectSameRecord(take, store->LoadTake("x").value());
  // Lost while idle (a server restart between two takes): the next write connects again and
  // goes through.
  EXPECT_GE(admin.Int("SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity WHERE "
                      "datname = current_database() AND pid <> pg_backend_pid()"),
            1);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const Status again = store->InsertTake(MakeCleanTake("y", 6, 4, 50, 2));
  ASSERT_TRUE(again.ok()) << again.message();
  EXPECT_EQ(store->ListTakes()->size(), 2u);
}

// The session ingested and rebuilt on both engines: the same takes, nodes, model and maps.
TEST(PostgresStore, IngestAndRebuildGiveWhatSqliteGives) {
  const auto dir = pipeline::TestDir();
  auto lite = store::OpenOrDie((dir / "stage.sqlite").string());
  auto pg = store::OpenOrDie(testing::FreshPostgresDatabase());
  ASSERT_TRUE(lite && pg);
  const auto items =
      pipeline::ItemsFromSession((pipeline::ModelSession() / "session.json").string()).value();
  for (Store* s : {lite.get(), pg.get()}) {
    const Result<pipeline::ImportReport> report = pipeline::ImportTakes(*s, items, {});
    ASSERT_TRUE(report.ok()) << report.message();
    pipeline::RebuildOrDie(*s);
  }
  nlohmann::json a = pipeline::StatsJson(*lite).value(), b = pipeline::StatsJson(*pg).value();
  for (nlohmann::json* j : {&a, &b}) {
    j->erase("last_rebuild");  // timings differ
    j->erase("path");
  }
  EXPECT_EQ(a.dump(), b.dump());
  // Listed by creation time: the two ingests ran seconds apart, so compare by id.
  auto ta = lite->ListTakes().value(), tb = pg->ListTakes().value();
  const auto by_id = [](const TakeSummary& x, const TakeSummary& y) {
    return x.meta.id < y.meta.id;
  };
  std::sort(ta.begin(), ta.end(), by_id);
  std::sort(tb.begin(), tb.end(), by_id);
  ASSERT_EQ(ta.size(), tb.size());
  for (size_t i = 0; i < ta.size(); ++i) {
    EXPECT_EQ(ta[i].meta.id, tb[i].meta.id);
    EXPECT_EQ(ta[i].content_hash, tb[i].content_hash);
    EXPECT_EQ(ta[i].attachments, tb[i].attachments);
    const TakeRecord ra = lite->LoadTake(ta[i].meta.id).value();
    const TakeRecord rb = pg->LoadTake(tb[i].meta.id).value();
    ASSERT_EQ(ra.clean.size(), rb.clean.size());
    EXPECT_EQ(0, std::memcmp(ra.clean.data(), rb.clean.data(), ra.clean.size() * sizeof(float)))
        << ta[i].meta.id;
  }
  EXPECT_EQ(lite->ListNodes("").value().size(), pg->ListNodes("").value().size());
  // Ingesting again finds everything there on both.
  const Result<pipeline::ImportReport> again = pipeline::ImportTakes(*pg, items, {});
  ASSERT_TRUE(again.ok()) << again.message();
  EXPECT_EQ(again->ingested, 0);
}

// What the other users of a shared database do, on PostgreSQL: linguists' revisions (a conflict
// refused), recordings, node edits, the watch ledger, face models.
TEST(PostgresStore, RevisionsRecordingsEditsLedgerAndFaces) {
  const std::string url = testing::FreshPostgresDatabase();
  auto pg = store::OpenOrDie(url);
  auto other = store::OpenOrDie(url);
  ASSERT_TRUE(pg && other);
  pipeline::IngestOne(*pg, "s001_happy");
  pipeline::RebuildOrDie(*pg);
  // Two linguists start from the same revision: the second save is refused.
  const int64_t base = pg->ListTakes().value()[0].alignment_revision;
  const std::string text = pg->LoadAlignment("s001_happy", base).value()->alignment;
  ASSERT_TRUE(pg->SaveAlignment("s001_happy", base, "ana", "moved a boundary", text).ok());
  const Result<int64_t> late = other->SaveAlignment("s001_happy", base, "ben", "late", text);
  ASSERT_FALSE(late.ok());
  EXPECT_THAT(late.message(), HasSubstr("ana")) << late.message();
  EXPECT_EQ(other->AlignmentHistory("s001_happy").value().size(), 2u);

  // A recording with a gap, read back.
  devices::TakeMetadata meta;
  meta.id = "live_001";
  meta.rate_hz = 120;
  devices::MarkerLayout layout;
  layout.names = {"A", "B"};
  const int64_t rec = pg->BeginRecording(meta, layout).value();
  const std::vector<float> frames(2 * 2 * 3, 1.5f);
  ASSERT_TRUE(pg->AppendRecordingFrames(rec, frames.data(), 2).ok());
  ASSERT_TRUE(pg->AppendRecordingGap(rec, {2, 3, "link lost"}).ok());
  ASSERT_TRUE(pg->AppendRecordingFrames(rec, frames.data(), 2).ok());
  ASSERT_TRUE(pg->SetRecordingState(rec, RecordingState::kStopped).ok());
  std::vector<RecordingGap> gaps;
  const devices::Take back = other->LoadRecording(rec, &gaps).value();
  EXPECT_EQ(back.frames(), 7);
  ASSERT_EQ(gaps.size(), 1u);
  EXPECT_EQ(gaps[0].reason, "link lost");

  // A node deleted and restored: the edits numbered by the server.
  const int64_t node = pg->ListNodes("").value()[0].id;
  const NodeEdit deleted = pg->SetNodeDeleted(node, true, "ana", "jumps").value();
  const NodeEdit restored = other->SetNodeDeleted(node, false, "ben", "fine").value();
  EXPECT_GT(restored.id, deleted.id);
  EXPECT_EQ(pg->NodeEdits().value().size(), 2u);

  // The watch ledger and face models.
  ASSERT_TRUE(pg->RecordWatchedFile(
                    {"/stage/a.c3d", "/stage", 10, 20, WatchOutcome::kFailed, "", "cut", ""})
                  .ok());
  ASSERT_TRUE(pg->RecordWatchedFile(
                    {"/stage/a.c3d", "/stage", 11, 21, WatchOutcome::kIngested, "a", "", ""})
                  .ok());
  const auto files = other->ListWatchedFiles("/stage").value();
  ASSERT_EQ(files.size(), 1u);
  EXPECT_EQ(files[0].outcome, WatchOutcome::kIngested);
  FaceModelRecord face;
  face.name = "sim";
  face.source = "face.glb";
  face.glb = {1, 2, 3};
  face.correspondence = "{}";
  face.neutral = {1, 2, 3};
  face.vertices = 3;
  ASSERT_TRUE(pg->PutFaceModel(face).ok());
  face.vertices = 4;
  ASSERT_TRUE(pg->PutFaceModel(face).ok());
  const auto faces = other->ListFaceModels().value();
  ASSERT_EQ(faces.size(), 1u);
  EXPECT_EQ(faces[0].vertices, 4);
  EXPECT_FALSE(faces[0].fit_rms_mm.has_value());
  // A take deleted: its clean frames retired for the model, its rows gone.
  ASSERT_TRUE(pg->DeleteTake("s001_happy").ok());
  EXPECT_TRUE(other->ListTakes().value().empty());
  EXPECT_GT(pg->LoadRetired("s001_happy").value().frames, 0);
}

// A studio's SQLite database moved to the server and back: the same takes, frames, revisions,
// model, maps and edits, and the server numbers new rows after the copied ones.
TEST(PostgresStore, CopiesBetweenEnginesBothWays) {
  const auto dir = pipeline::TestDir();
  auto lite = store::OpenOrDie(pipeline::IngestedCopy(dir));
  pipeline::RebuildOrDie(*lite);
  const int64_t node = lite->ListNodes("").value()[0].id;
  ASSERT_TRUE(lite->SetNodeDeleted(node, true, "ana", "jumps").ok());
  const std::string take = lite->ListTakes().value()[0].meta.id;
  const int64_t base = lite->ListTakes().value()[0].alignment_revision;
  const std::string text = lite->LoadAlignment(take, base).value()->alignment;
  ASSERT_TRUE(lite->SaveAlignment(take, base, "ana", "fixed", text).ok());

  const std::string url = testing::FreshPostgresDatabase();
  auto pg = store::OpenOrDie(url);
  ASSERT_TRUE(pg);
  const Result<CopyReport> there = lite->CopyTo(*pg);
  ASSERT_TRUE(there.ok()) << there.message();
  EXPECT_GT(there->rows, 1000);
  auto back = store::OpenOrDie((dir / "back.sqlite").string());
  const Result<CopyReport> home = pg->CopyTo(*back);
  ASSERT_TRUE(home.ok()) << home.message();
  EXPECT_EQ(home->rows, there->rows);
  for (size_t i = 0; i < there->tables.size(); ++i) {
    EXPECT_EQ(there->tables[i].digest, home->tables[i].digest) << there->tables[i].name;
  }
  for (Store* s : {pg.get(), back.get()}) {
    nlohmann::json a = pipeline::StatsJson(*lite).value(), b = pipeline::StatsJson(*s).value();
    a.erase("path");
    b.erase("path");
    EXPECT_EQ(a, b);
    EXPECT_EQ(s->AlignmentHistory(take).value().size(), 2u);
    EXPECT_EQ(s->NodeEdits().value().size(), 1u);
    const auto ta = lite->ListTakes().value(), tb = s->ListTakes().value();
    ASSERT_EQ(ta.size(), tb.size());
    for (size_t i = 0; i < ta.size(); ++i) EXPECT_EQ(ta[i].attachments, tb[i].attachments);
  }
  // New rows after the copied ones on the server.
  const NodeEdit next = pg->SetNodeDeleted(node, false, "ben", "fine").value();
  EXPECT_GT(next.id, lite->NodeEdits().value()[0].id);
  // Into a database that has takes: refused, nothing written.
  const Result<CopyReport> again = lite->CopyTo(*pg);
  ASSERT_FALSE(again.ok());
  EXPECT_THAT(again.message(), HasSubstr("already has takes")) << again.message();
}

}  // namespace
}  // namespace efase::store
