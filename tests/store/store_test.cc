#include "store/store.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "tests/support/store_fixtures.h"
#include "tests/support/test_support.h"

namespace efase::store {
namespace {

std::string DbPath(const std::string& name = "efase.db") {
  return (testing::CreateTestDir() / name).string();
}

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// Rows of every table that belongs to a take.
int64_t TakeRows(RawDb& raw, const std::string& id) {
  int64_t rows = 0;
  for (const char* table : {"take_markers",
                            "take_frames",
                            "take_poses",
                            "take_edits",
                            "take_attachments",
                            "take_log"}) {
    rows += raw.Int(std::string("SELECT count(*) FROM ") + table + " WHERE take_id = '" + id + "'");
  }
  return rows + raw.Int("SELECT count(*) FROM takes WHERE id = '" + id + "'");
}

class TakeStore : public OnEachEngine {};
EFASE_ON_EACH_ENGINE(TakeStore);

TEST_P(TakeStore, Nominal) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store);
  EXPECT_EQ(store->path(), path);
  EXPECT_EQ(Store::CurrentSchemaVersion(), 6);
  EXPECT_EQ(store->schema_version(), Store::CurrentSchemaVersion());
  ASSERT_TRUE(store->SetLayout(MakeLayout(5)).ok());
  const TakeRecord take = MakeCleanTake("s001_happy", 7, 5, 40);
  ASSERT_TRUE(store->InsertTake(take).ok());
  store.reset();

  store = store::OpenOrDie(path);
  ASSERT_TRUE(store);
  const Result<TakeRecord> loaded = store->LoadTake("s001_happy");
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  ExpectSameRecord(take, *loaded);
  EXPECT_EQ(loaded->frames(), 40);
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
}

TEST(Store, WalModeForeignKeysAndVersion) {
  const std::string path = DbPath();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store);
  RawDb raw(path);
  EXPECT_EQ(raw.Text("PRAGMA journal_mode"), "wal");
  EXPECT_EQ(raw.Int("PRAGMA user_version"), Store::CurrentSchemaVersion());
  EXPECT_EQ(raw.Int("PRAGMA application_id"), 0x45464153);
  // foreign_keys is per connection: the store's shows in what a delete leaves behind.
  ASSERT_TRUE(store->InsertTake(MakeRawTake("a", 3, 10)).ok());
  EXPECT_GT(TakeRows(raw, "a"), 1);
  ASSERT_TRUE(store->DeleteTake("a").ok());
  EXPECT_EQ(TakeRows(raw, "a"), 0);
}

TEST(Store, InMemory) {
  std::unique_ptr<Store> store = store::OpenOrDie(":memory:");
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->InsertTake(MakeRawTake("a", 3, 10)).ok());
  EXPECT_TRUE(*store->HasTake("a"));
}

TEST(Store, NonAsciiPath) {
  const std::string path = DbPath("base de données é.db");
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->InsertTake(MakeRawTake("a", 3, 10)).ok());
  EXPECT_TRUE(std::filesystem::exists(std::filesystem::u8path(path)));
}

TEST(Store, MigratesEmptyFile) {
  const std::string path = DbPath();
  std::ofstream(path).flush();
  ASSERT_EQ(std::filesystem::file_size(path), 0u);
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store);
  EXPECT_EQ(store->schema_version(), 6);
  RawDb raw(path);
  EXPECT_EQ(raw.Int("SELECT count(*) FROM sqlite_schema WHERE type = 'table' AND name = 'takes'"),
            1);
  EXPECT_EQ(raw.Int("PRAGMA user_version"), 6);
}

TEST(Store, RefusesNewerSchema) {
  const std::string path = DbPath();
  store::OpenOrDie(path).reset();
  RawDb(path).Exec("PRAGMA user_version = 8");
  const Result<std::unique_ptr<Store>> store = Store::Open(path);
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.message(),
            path +
                " has schema version 8, newer than this program's version 6; open it with a "
                "newer efase");
}

TEST(Store, RefusesNonSqliteFile) {
  const std::string path = DbPath("notes.db");
  const std::string text = "take,frames\ns001_happy,400\n";
  std::ofstream(path) << text;
  const Result<std::unique_ptr<Store>> store = Store::Open(path);
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.message(), path + " is not an efase database: file is not a database");
  // Left as it was.
  std::ifstream in(path);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}), text);
  EXPECT_FALSE(std::filesystem::exists(path + "-wal"));
}

TEST(Store, RefusesOtherProgramsSqliteFile) {
  const std::string path = DbPath("other.sqlite");
  RawDb(path).Exec("CREATE TABLE photos (id INTEGER PRIMARY KEY, name TEXT)");
  Result<std::unique_ptr<Store>> store = Store::Open(path);
  ASSERT_FALSE(store.ok());
  EXPECT_TRUE(Contains(store.message(), path + " is not an efase database")) << store.message();

  RawDb(path).Exec("PRAGMA application_id = 1234");
  store = Store::Open(path);
  ASSERT_FALSE(store.ok());
  EXPECT_TRUE(Contains(store.message(), "application id 1234")) << store.message();
}

TEST(Store, RefusesUnopenablePath) {
  const std::string path = DbPath("no/such/folder/efase.db");
  const Result<std::unique_ptr<Store>> store = Store::Open(path);
  ASSERT_FALSE(store.ok());
  EXPECT_TRUE(Contains(store.message(), "cannot open database " + path)) << store.message();
  EXPECT_FALSE(Store::Open("").ok());
}

TEST_P(TakeStore, LoadPartsSkipsFrames) {
  std::unique_ptr<Store> store = store::OpenOrDie(NewDatabase());
  ASSERT_TRUE(store->SetLayout(MakeLayout(4)).ok());
  const TakeRecord take = MakeCleanTake("a", 6, 4, 30);
  ASSERT_TRUE(store->InsertTake(take).ok());
  LoadParts parts;
  parts.raw = parts.clean = parts.poses = parts.attachments = false;
  const Result<TakeRecord> loaded = store->LoadTake("a", parts);
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  EXPECT_TRUE(loaded->raw.empty());
  EXPECT_TRUE(loaded->clean.empty());
  EXPECT_TRUE(loaded->poses.empty());
  EXPECT_TRUE(loaded->attachments.empty());
  ExpectSameLayout(take.raw_layout, loaded->raw_layout);
  EXPECT_EQ(loaded->edits.size(), take.edits.size());
  EXPECT_EQ(loaded->log.size(), take.log.size());

  parts.clean = true;
  const Result<TakeRecord> clean_only = store->LoadTake("a", parts);
  ASSERT_TRUE(clean_only.ok());
  EXPECT_TRUE(SameBits(clean_only->clean, take.clean));
  EXPECT_TRUE(clean_only->raw.empty());
}

TEST_P(TakeStore, LongTakeSpansChunks) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store->SetLayout(MakeLayout(102)).ok());
  const TakeRecord take = MakeCleanTake("long", 102, 102, 3000);
  ASSERT_TRUE(store->InsertTake(take).ok());  // its speed: build/tests/bench/store_bench
  RawDb raw(path);
  EXPECT_EQ(raw.Column("SELECT frames FROM take_frames WHERE take_id = 'long' AND stage = 'raw' "
                       "ORDER BY chunk"),
            "1200,1200,600");
  EXPECT_EQ(raw.Int("SELECT count(*) FROM take_poses WHERE take_id = 'long'"), 3);
  EXPECT_EQ(raw.Int("SELECT max(length(data)) FROM take_frames"), 1200 * 102 * 3 * 4);
  const Result<TakeRecord> loaded = store->LoadTake("long");
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  ExpectSameRecord(take, *loaded);
}

TEST_P(TakeStore, RejectsDuplicateId) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  const TakeRecord first = MakeRawTake("s001_happy", 4, 20, 1);
  ASSERT_TRUE(store->InsertTake(first).ok());
  RawDb raw(path);
  const int64_t rows = TakeRows(raw, "s001_happy");
  TakeRecord second = MakeRawTake("s001_happy", 5, 30, 2);
  second.content_hash = "other";
  const Status status = store->InsertTake(second);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.message(), "take \"s001_happy\" is already in the database");
  EXPECT_EQ(TakeRows(raw, "s001_happy"), rows);
  ExpectSameRecord(first, *store->LoadTake("s001_happy"));
  EXPECT_EQ(store->ListTakes()->size(), 1u);
}

TEST_P(TakeStore, RejectsDuplicateHash) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  TakeRecord first = MakeRawTake("s001_happy", 4, 20);
  first.content_hash = "abc123";
  ASSERT_TRUE(store->InsertTake(first).ok());
  TakeRecord second = MakeRawTake("s001_happy_again", 4, 20);
  second.content_hash = "abc123";
  const Status status = store->InsertTake(second);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.message(), "content already in the database as take \"s001_happy\"");
  RawDb raw(path);
  EXPECT_EQ(TakeRows(raw, "s001_happy_again"), 0);
  EXPECT_EQ(*store->FindByHash("abc123"), "s001_happy");

  // Takes without a hash do not collide.
  TakeRecord a = MakeRawTake("a", 2, 5);
  TakeRecord b = MakeRawTake("b", 2, 5);
  a.content_hash.clear();
  b.content_hash.clear();
  EXPECT_TRUE(store->InsertTake(a).ok());
  EXPECT_TRUE(store->InsertTake(b).ok());
  EXPECT_FALSE(store->FindByHash("")->has_value());
  EXPECT_EQ(store->LoadTake("b")->content_hash, "");
}

TEST_P(TakeStore, RejectsCleanTakeWithoutLayout) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  const Status status = store->InsertTake(MakeCleanTake("a", 4, 4, 10));
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.message(),
            "take \"a\" is clean but the database has no marker layout yet; set the layout first");
  EXPECT_FALSE(*store->HasTake("a"));
}

TEST_P(TakeStore, RejectsBadTakes) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store->SetLayout(MakeLayout(4)).ok());
  struct Case {
    const char* name;
    void (*spoil)(TakeRecord&);
    const char* message;
  };
  const Case cases[] = {
      {"empty id", [](TakeRecord& t) { t.meta.id.clear(); }, "a take needs an id"},
      {"no rate",
       [](TakeRecord& t) { t.meta.rate_hz = 0; },
       "take \"x\": the frame rate must be a positive number of Hz, found 0"},
      {"ragged raw",
       [](TakeRecord& t) { t.raw.push_back(1); },
       "take \"x\": raw frames hold 361 values, not a multiple of 3 x 6 markers"},
      {"duplicate marker",
       [](TakeRecord& t) { t.raw_layout.names[3] = "R1"; },
       "take \"x\": marker name \"R1\" appears twice (markers 1 and 3)"},
      {"unnamed marker",
       [](TakeRecord& t) { t.raw_layout.names[2].clear(); },
       "take \"x\": marker 2 has no name"},
      {"roles",
       [](TakeRecord& t) { t.raw_layout.roles.pop_back(); },
       "take \"x\": 5 roles for 6 markers"},
      {"clean size",
       [](TakeRecord& t) { t.clean.pop_back(); },
       "take \"x\": clean frames hold 239 values, expected 20 frames x 4 database markers x 3 = "
       "240"},
      {"poses",
       [](TakeRecord& t) { t.poses.pop_back(); },
       "take \"x\": 19 head poses for 20 frames"},
      {"edit marker",
       [](TakeRecord& t) { t.edits[0].marker = 6; },
       "take \"x\": edit 0 (spline_fill) names marker 6, the take has 6 markers"},
      {"edit frames",
       [](TakeRecord& t) { t.edits[1].last = 20; },
       "take \"x\": edit 1 (swap_repaired) covers frames 1 to 20, outside the take's 0 to 19"},
      {"raw with clean",
       [](TakeRecord& t) { t.state = TakeState::kRaw; },
       "take \"x\" is raw but has clean frames or head poses"},
      {"attachments",
       [](TakeRecord& t) {
         t.attachments.push_back({AttachmentKind::kAudio, "again.wav", {}});
       },
       "take \"x\": two attachments of kind \"audio\""},
  };
  RawDb raw(path);
  for (const Case& c : cases) {
    TakeRecord take = MakeCleanTake("x", 6, 4, 20);
    c.spoil(take);
    const Status status = store->InsertTake(take);
    ASSERT_FALSE(status.ok()) << c.name;
    EXPECT_EQ(status.message(), c.message) << c.name;
    EXPECT_EQ(TakeRows(raw, "x"), 0) << c.name;
  }
  EXPECT_TRUE(store->ListTakes()->empty());
}

TEST_P(TakeStore, LayoutIsSetOnce) {
  std::unique_ptr<Store> store = store::OpenOrDie(NewDatabase());
  EXPECT_FALSE(store->Layout()->has_value());
  const devices::MarkerLayout layout = MakeLayout(4);
  ASSERT_TRUE(store->SetLayout(layout).ok());
  ExpectSameLayout(layout, **store->Layout());
  EXPECT_TRUE(store->SetLayout(layout).ok());

  devices::MarkerLayout renamed = layout;
  renamed.names[2] = "X";
  EXPECT_EQ(store->SetLayout(renamed).message(),
            "the database layout differs at marker 2: \"M2\" (unreliable) in the database, \"X\" "
            "(unreliable) given");
  devices::MarkerLayout role = layout;
  role.roles[1] = devices::MarkerRole::kFace;
  EXPECT_EQ(store->SetLayout(role).message(),
            "the database layout differs at marker 1: \"M1\" (rigid) in the database, \"M1\" "
            "(face) given");
  EXPECT_EQ(store->SetLayout(MakeLayout(5)).message(),
            "the database layout has 4 markers, the given one 5: marker 4 \"M4\" (face) is extra");
  EXPECT_EQ(store->SetLayout(MakeLayout(3)).message(),
            "the database layout has 4 markers, the given one 3: marker 3 \"M3\" (unknown) is "
            "missing");
  EXPECT_FALSE(store->SetLayout({}).ok());
  ExpectSameLayout(layout, **store->Layout());

  // A layout without roles round-trips as one without roles.
  std::unique_ptr<Store> other = store::OpenOrDie(NewDatabase("other.db"));
  devices::MarkerLayout plain;
  plain.names = {"a", "b"};
  ASSERT_TRUE(other->SetLayout(plain).ok());
  ExpectSameLayout(plain, **other->Layout());
}

TEST_P(TakeStore, CleanTakeWithDifferentLayoutIsRefused) {
  std::unique_ptr<Store> store = store::OpenOrDie(NewDatabase());
  ASSERT_TRUE(store->SetLayout(MakeLayout(4)).ok());
  const Status status = store->InsertTake(MakeCleanTake("a", 6, 5, 10));
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.message(),
            "take \"a\": clean frames hold 150 values, expected 10 frames x 4 database markers x 3 "
            "= 120");
}

TEST_P(TakeStore, UpdateClean) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store->SetLayout(MakeLayout(4)).ok());
  const TakeRecord raw_take = MakeRawTake("a", 6, 20);
  ASSERT_TRUE(store->InsertTake(raw_take).ok());

  const TakeRecord cleaned = MakeCleanTake("a", 6, 4, 20, 5);
  ASSERT_TRUE(
      store
          ->UpdateClean(
              "a", cleaned.clean, cleaned.poses, cleaned.edits, {{"", "clean", "first clean"}})
          .ok());
  Result<TakeRecord> loaded = store->LoadTake("a");
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  EXPECT_EQ(loaded->state, TakeState::kClean);
  EXPECT_TRUE(SameBits(loaded->raw, raw_take.raw));
  EXPECT_TRUE(SameBits(loaded->clean, cleaned.clean));
  EXPECT_TRUE(SameBits(loaded->poses, cleaned.poses));
  EXPECT_EQ(loaded->edits.size(), cleaned.edits.size());
  ASSERT_EQ(loaded->log.size(), 3u);
  EXPECT_EQ(loaded->log[2].message, "first clean");

  // A re-clean replaces frames, poses and edits.
  const TakeRecord again = MakeCleanTake("a", 6, 4, 20, 9);
  const std::vector<SampleEdit> one_edit = {{EditKind::kNeighbourFill, 3, -1, 4, 9}};
  ASSERT_TRUE(store->UpdateClean("a", again.clean, again.poses, one_edit, {}).ok());
  loaded = store->LoadTake("a");
  EXPECT_TRUE(SameBits(loaded->clean, again.clean));
  ASSERT_EQ(loaded->edits.size(), 1u);
  EXPECT_EQ(loaded->edits[0].kind, EditKind::kNeighbourFill);
  EXPECT_EQ(store->ListTakes()->at(0).edited_samples, 6);

  // Wrong sizes leave it as it was.
  FloatBuffer short_clean = again.clean;
  short_clean.resize(short_clean.size() - 3);
  Status status = store->UpdateClean("a", short_clean, again.poses, {}, {});
  EXPECT_EQ(status.message(),
            "take \"a\": clean frames hold 237 values, expected 20 frames x 4 database markers x 3 "
            "= 240");
  status =
      store->UpdateClean("a", again.clean, again.poses, {{EditKind::kExcluded, 6, -1, 0, 0}}, {});
  EXPECT_EQ(status.message(),
            "take \"a\": edit 0 (excluded) names marker 6, the take has 6 markers");
  loaded = store->LoadTake("a");
  EXPECT_TRUE(SameBits(loaded->clean, again.clean));
  EXPECT_EQ(loaded->edits.size(), 1u);
  EXPECT_EQ(store->UpdateClean("b", again.clean, again.poses, {}, {}).message(),
            "no take \"b\" in the database");
}

TEST_P(TakeStore, DeleteTakeCascades) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store->SetLayout(MakeLayout(4)).ok());
  ASSERT_TRUE(store->InsertTake(MakeCleanTake("a", 6, 4, 2500)).ok());
  ASSERT_TRUE(store->InsertTake(MakeCleanTake("b", 6, 4, 30, 2)).ok());
  RawDb raw(path);
  const int64_t rows_b = TakeRows(raw, "b");
  ASSERT_TRUE(store->DeleteTake("a").ok());
  EXPECT_EQ(TakeRows(raw, "a"), 0);
  EXPECT_EQ(TakeRows(raw, "b"), rows_b);
  EXPECT_FALSE(*store->HasTake("a"));
  EXPECT_FALSE(store->FindByHash("hash-a")->has_value());
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
  EXPECT_EQ(store->DeleteTake("a").message(), "no take \"a\" in the database");
  // The hash and the id are free again.
  EXPECT_TRUE(store->InsertTake(MakeCleanTake("a", 6, 4, 10)).ok());
}

TEST_P(TakeStore, ListTakes) {
  std::unique_ptr<Store> store = store::OpenOrDie(NewDatabase());
  ASSERT_TRUE(store->SetLayout(MakeLayout(4)).ok());
  EXPECT_TRUE(store->ListTakes()->empty());
  TakeRecord b = MakeCleanTake("b", 6, 4, 30);
  TakeRecord a = MakeRawTake("a", 5, 12, 3);
  a.meta.emotion.reset();
  ASSERT_TRUE(store->InsertTake(b).ok());
  ASSERT_TRUE(store->InsertTake(a).ok());
  const Result<std::vector<TakeSummary>> list = store->ListTakes();
  ASSERT_TRUE(list.ok()) << list.message();
  ASSERT_EQ(list->size(), 2u);
  // Created in the same second (most likely): by id; else b first. Either way sorted.
  const bool same_second = (*list)[0].created == (*list)[1].created;
  const TakeSummary& sa = (*list)[same_second ? 0 : 1];
  const TakeSummary& sb = (*list)[same_second ? 1 : 0];
  EXPECT_EQ(sa.meta.id, "a");
  ExpectSameMeta(a.meta, sa.meta);
  EXPECT_EQ(sa.content_hash, "hash-a");
  EXPECT_EQ(sa.state, TakeState::kRaw);
  EXPECT_EQ(sa.frames, 12);
  EXPECT_EQ(sa.raw_markers, 5);
  // spline fill of frames 0..2 and swap of 1..3.
  EXPECT_EQ(sa.edited_samples, 3 + 3);
  EXPECT_EQ(sa.attachments, std::vector<AttachmentKind>{AttachmentKind::kAlignment});
  EXPECT_EQ(sa.created.size(), 20u);
  EXPECT_EQ(sa.created.back(), 'Z');

  EXPECT_EQ(sb.meta.id, "b");
  EXPECT_EQ(sb.state, TakeState::kClean);
  EXPECT_EQ(sb.frames, 30);
  EXPECT_EQ(sb.raw_markers, 6);
  // Excluded and pose-interpolated edits do not count.
  EXPECT_EQ(sb.edited_samples, 3 + 3);
  EXPECT_EQ(sb.attachments,
            (std::vector<AttachmentKind>{AttachmentKind::kAlignment, AttachmentKind::kAudio}));
}

TEST_P(TakeStore, Logs) {
  std::unique_ptr<Store> store = store::OpenOrDie(NewDatabase());
  ASSERT_TRUE(store->InsertTake(MakeRawTake("a", 3, 10)).ok());
  ASSERT_TRUE(store->AppendLog("a", {"2027-01-01T00:00:00Z", "head_motion", "rms 0.3 mm"}).ok());
  ASSERT_TRUE(store->AppendLog("a", {"", "clean", "3 gaps filled"}).ok());
  const Result<std::vector<LogEntry>> log = store->TakeLog("a");
  ASSERT_TRUE(log.ok()) << log.message();
  ASSERT_EQ(log->size(), 4u);
  EXPECT_EQ((*log)[0].step, "import");
  EXPECT_EQ((*log)[2].time, "2027-01-01T00:00:00Z");
  EXPECT_EQ((*log)[2].message, "rms 0.3 mm");
  EXPECT_EQ((*log)[3].step, "clean");
  EXPECT_EQ((*log)[3].time.size(), 20u);
  EXPECT_EQ(store->AppendLog("b", {"", "x", "y"}).message(), "no take \"b\" in the database");
  EXPECT_EQ(store->TakeLog("b").message(), "no take \"b\" in the database");
  EXPECT_EQ(store->LoadTake("b").message(), "no take \"b\" in the database");
}

TEST_P(TakeStore, Settings) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  EXPECT_FALSE(store->GetSetting("reference_shape")->has_value());
  ASSERT_TRUE(store->PutSetting("reference_shape", R"({"markers": 3})").ok());
  EXPECT_EQ(**store->GetSetting("reference_shape"), R"({"markers": 3})");
  ASSERT_TRUE(store->PutSetting("reference_shape", "").ok());
  EXPECT_EQ(**store->GetSetting("reference_shape"), "");
  EXPECT_FALSE(store->PutSetting("", "x").ok());
  store.reset();
  EXPECT_EQ(**store::OpenOrDie(path)->GetSetting("reference_shape"), "");
}

TEST_P(TakeStore, CorruptRowsAreErrors) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store->InsertTake(MakeRawTake("a", 3, 2000)).ok());
  ASSERT_TRUE(store->InsertTake(MakeRawTake("b", 3, 10, 2)).ok());
  RawDb raw(path);
  raw.Exec("UPDATE take_frames SET data = " + BlobLiteral({0, 0}) +
           " WHERE take_id = 'a' AND chunk = 1");
  Result<TakeRecord> loaded = store->LoadTake("a");
  ASSERT_FALSE(loaded.ok());
  EXPECT_EQ(loaded.message(),
            path + ": take \"a\" raw frames, chunk 1 has 2 bytes, expected 28800 (800 frames)");
  raw.Exec("DELETE FROM take_frames WHERE take_id = 'a' AND chunk = 1");
  EXPECT_EQ(store->LoadTake("a").message(),
            path + ": take \"a\" raw frames: chunks hold 1200 frames, expected 2000");
  raw.Exec("UPDATE take_markers SET role = 'elbow' WHERE take_id = 'b' AND idx = 0");
  EXPECT_EQ(store->LoadTake("b").message(),
            path +
                ": take \"b\" markers: unknown marker role \"elbow\" (expected unknown, face, "
                "rigid or unreliable)");
  raw.Exec("UPDATE takes SET emotion = 'bored' WHERE id = 'b'");
  EXPECT_TRUE(Contains(store->ListTakes().message(), "unknown emotion 'bored'"));
}

TEST(Store, IntegrityCheckReportsOrphans) {
  const std::string path = DbPath();
  std::unique_ptr<Store> store = store::OpenOrDie(path);
  ASSERT_TRUE(store->InsertTake(MakeRawTake("a", 3, 10)).ok());
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
  // The raw connection does not enforce foreign keys (SQLite's default).
  RawDb(path).Exec("DELETE FROM takes WHERE id = 'a'");
  const Result<std::string> report = store->IntegrityCheck();
  ASSERT_TRUE(report.ok()) << report.message();
  EXPECT_TRUE(Contains(*report, "take_markers a row: no parent row in takes")) << *report;
  EXPECT_TRUE(Contains(*report, "take_frames row 1: no parent row in takes")) << *report;
}

TEST_P(TakeStore, TwoStoresOnOneFile) {
  const std::string path = NewDatabase();
  std::unique_ptr<Store> writer = store::OpenOrDie(path);
  std::unique_ptr<Store> reader = store::OpenOrDie(path);
  ASSERT_TRUE(writer->InsertTake(MakeRawTake("a", 3, 10)).ok());
  EXPECT_TRUE(*reader->HasTake("a"));
  EXPECT_EQ(reader->InsertTake(MakeRawTake("a", 3, 10)).message(),
            "take \"a\" is already in the database");
}

TEST_P(TakeStore, ConcurrentCallsAreSerialized) {
  std::unique_ptr<Store> store = store::OpenOrDie(NewDatabase());
  const Result<int64_t> recording =
      store->BeginRecording(MakeRawTake("r", 1, 0).meta, MakeLayout(10));
  ASSERT_TRUE(recording.ok()) << recording.message();
  std::thread appender([&] {
    const std::vector<float> frames(30 * 10 * 3, 1.0f);
    for (int i = 0; i < 50; ++i) {
      EXPECT_TRUE(store->AppendRecordingFrames(*recording, frames.data(), 30).ok());
    }
  });
  for (int i = 0; i < 20; ++i) {
    EXPECT_TRUE(store->InsertTake(MakeRawTake("t" + std::to_string(i), 10, 30, i)).ok());
    EXPECT_TRUE(store->ListRecordings().ok());
  }
  appender.join();
  EXPECT_EQ(store->ListRecordings()->at(0).frames, 50 * 30);
  EXPECT_EQ(store->ListTakes()->size(), 20u);
}

}  // namespace
}  // namespace efase::store
