// The store's motion-model tables: retired frames, the commit's generation check, node ids and
// edits, drawn nodes, maps, and the migration from version 2.

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "store/store.h"
#include "store/store_schema.h"
#include "tests/support/store_fixtures.h"
#include "tests/support/test_support.h"

namespace efase::store {
namespace {

std::unique_ptr<Store> OpenCleanStore(const std::string& path, int markers) {
  auto store = Store::Open(path);
  EXPECT_TRUE(store.ok()) << store.message();
  EXPECT_TRUE((*store)->SetLayout(MakeLayout(markers)).ok());
  return std::move(*store);
}

// A commit that makes the model hold `take` (its frames summed, no nodes, no maps).
ModelCommit HoldTake(Store& store, const TakeSummary& take, int dims) {
  ModelCommit c;
  c.base_generation = store.LoadModel()->generation;
  c.pca.sums = database::EmptySums(dims);
  ModelTake t;
  t.take = take.meta.id;
  t.clean_revision = take.clean_revision;
  t.frames = take.frames;
  t.basis_version = 1;
  c.takes.push_back(t);
  c.coefficients.push_back(std::vector<float>(static_cast<size_t>(take.frames) * 2, 1.0f));
  return c;
}

class ModelStore : public OnEachEngine {};
EFASE_ON_EACH_ENGINE(ModelStore);

TEST_P(ModelStore, DeletedFramesTheModelHoldsAreRetired) {
  auto store = OpenCleanStore(NewDatabase(), 4);
  const TakeRecord a = MakeCleanTake("a", 6, 4, 30, 1);
  const TakeRecord b = MakeCleanTake("b", 6, 4, 20, 2);
  ASSERT_TRUE(store->InsertTake(a).ok());
  ASSERT_TRUE(store->InsertTake(b).ok());
  const auto takes = store->ListTakes().value();
  ASSERT_TRUE(store->CommitModel(HoldTake(*store, takes[0], 12)).ok());
  // b is not in the model: deleting it retires nothing.
  ASSERT_TRUE(store->DeleteTake("b").ok());
  EXPECT_TRUE(store->LoadModel()->retired.empty());
  // a is: its clean frames are kept, bit for bit, until a rebuild consumes them.
  ASSERT_TRUE(store->DeleteTake("a").ok());
  const ModelState state = store->LoadModel().value();
  EXPECT_EQ(state.retired, std::vector<std::string>{"a"});
  ASSERT_EQ(state.takes.size(), 1u);
  EXPECT_EQ(state.takes[0].clean_revision, -1);
  const RetiredFrames retired = store->LoadRetired("a").value();
  EXPECT_EQ(retired.frames, 30);
  EXPECT_TRUE(SameBits(retired.clean, a.clean));
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
}

TEST_P(ModelStore, CleaningAgainRetiresTheSummedFramesOnce) {
  auto store = OpenCleanStore(NewDatabase(), 4);
  const TakeRecord a = MakeCleanTake("a", 6, 4, 30, 1);
  ASSERT_TRUE(store->InsertTake(a).ok());
  ASSERT_TRUE(store->CommitModel(HoldTake(*store, store->ListTakes()->at(0), 12)).ok());
  const TakeRecord second = MakeCleanTake("a", 6, 4, 30, 5);
  const TakeRecord third = MakeCleanTake("a", 6, 4, 30, 9);
  ASSERT_TRUE(store->UpdateClean("a", second.clean, second.poses, second.edits, {}).ok());
  ASSERT_TRUE(store->UpdateClean("a", third.clean, third.poses, third.edits, {}).ok());
  EXPECT_EQ(store->ListTakes()->at(0).clean_revision, 3);
  const RetiredFrames retired = store->LoadRetired("a").value();
  EXPECT_EQ(retired.frames, 30);
  EXPECT_TRUE(SameBits(retired.clean, a.clean));  // the first cleaning: the one the model summed
}

TEST_P(ModelStore, ACommitFromAnOldGenerationWritesNothing) {
  auto store = OpenCleanStore(NewDatabase(), 4);
  ASSERT_TRUE(store->InsertTake(MakeCleanTake("a", 6, 4, 30)).ok());
  const auto take = store->ListTakes()->at(0);
  const ModelCommit first = HoldTake(*store, take, 12);
  const ModelCommit second = HoldTake(*store, take, 12);
  ASSERT_TRUE(store->CommitModel(first).ok());
  EXPECT_EQ(store->LoadModel()->generation, 1);
  EXPECT_EQ(store->CommitModel(second).message(),
            "the motion model changed during the rebuild (generation 1, the rebuild started "
            "from 0); rebuild again");
  // A take deleted between the rebuild's start and its commit.
  ModelCommit third = HoldTake(*store, take, 12);
  ASSERT_TRUE(store->DeleteTake("a").ok());
  EXPECT_EQ(store->CommitModel(third).message(),
            "take \"a\" was deleted during the rebuild; rebuild again");
  EXPECT_EQ(store->LoadModel()->generation, 1);
}

TEST_P(ModelStore, NodeIdsAreNeverHandedOutTwice) {
  const std::string location = NewDatabase();
  auto store = OpenCleanStore(location, 4);
  const int64_t a = store->ReserveNodeIds(10).value();
  const int64_t b = store->ReserveNodeIds(1).value();
  auto other = Store::Open(location);
  const int64_t c = (*other)->ReserveNodeIds(5).value();
  EXPECT_EQ(a, 1);
  EXPECT_EQ(b, 11);
  EXPECT_EQ(c, 12);
}

TEST_P(ModelStore, NodesEditsAndDrawnNodes) {
  auto store = OpenCleanStore(NewDatabase(), 4);
  ASSERT_TRUE(store->InsertTake(MakeCleanTake("a", 6, 4, 30)).ok());
  const auto take = store->ListTakes()->at(0);
  ModelCommit commit = HoldTake(*store, take, 12);
  TakeNodes& nodes = commit.nodes.emplace_back();
  nodes.take = "a";
  const int64_t first = store->ReserveNodeIds(2).value();
  for (int i = 0; i < 2; ++i) {
    database::MotionNode n;
    n.id = first + i;
    n.take = "a";
    n.sentence = "s001";
    n.phone = i == 0 ? "hh" : "ay";
    n.prev_phone = i == 0 ? "pau" : "hh";
    n.next_phone = i == 0 ? "ay" : "pau";
    n.emotion = "happy";
    n.first_frame = 10 * i;
    n.frames = 10;
    n.end_s = 0.1;
    n.position = i;
    n.pred = i == 1 ? first : 0;
    n.succ = i == 0 ? first + 1 : 0;
    nodes.nodes.push_back(n);
  }
  ASSERT_TRUE(store->CommitModel(commit).ok());
  const auto listed = store->ListNodes("").value();
  ASSERT_EQ(listed.size(), 2u);
  EXPECT_EQ(listed[0].succ, listed[1].id);
  EXPECT_EQ(listed[1].prev_phone, "hh");
  EXPECT_EQ(store->ListNodes("ay")->size(), 1u);
  EXPECT_FALSE(store->FindNode(999).value().has_value());
  const int64_t g = store->LoadModel()->generation;
  EXPECT_EQ(store->SetNodeDeleted(first, true, "", "x").message(),
            "an edit needs its author on one line, not \"\"");
  ASSERT_TRUE(store->SetNodeDeleted(first, true, "ana", "smear").ok());
  EXPECT_EQ(store->LoadModel()->generation, g + 1);
  EXPECT_EQ(store->SetNodeDeleted(999, true, "ana", "").message(),
            "no motion node 999 in the database");
  // A drawn node: its frames must fit the layout (4 markers) and the node.
  database::MotionNode drawn;
  drawn.id = store->ReserveNodeIds(1).value();
  drawn.origin = database::NodeOrigin::kDrawn;
  drawn.phone = "ay";
  drawn.prev_phone = drawn.next_phone = "pau";
  drawn.emotion = "sad";
  drawn.frames = 3;
  drawn.end_s = 0.025;
  DrawnFrames frames;
  frames.node = drawn.id;
  frames.rate_hz = 120;
  frames.markers.assign(3 * 4 * 3, 1.5f);
  frames.trajectory = database::Embedding::Constant(3, 2, 0.25);
  frames.coefficients.assign(3 * 2, 0.5f);
  DrawnFrames wrong = frames;
  wrong.markers.pop_back();
  EXPECT_FALSE(store->InsertDrawnNode(drawn, wrong, "ana", "").ok());
  ASSERT_TRUE(store->InsertDrawnNode(drawn, frames, "ana", "a wider ay").ok());
  const DrawnFrames back = store->LoadDrawnFrames(drawn.id).value();
  EXPECT_TRUE(SameBits(back.markers, frames.markers));
  EXPECT_EQ(back.trajectory, frames.trajectory);
  EXPECT_EQ(back.coefficients, frames.coefficients);
  const auto edits = store->NodeEdits().value();
  ASSERT_EQ(edits.size(), 2u);
  EXPECT_EQ(edits[0].kind, NodeEditKind::kDelete);
  EXPECT_EQ(edits[0].take, "a");
  EXPECT_EQ(edits[1].kind, NodeEditKind::kDraw);
  EXPECT_EQ(edits[1].note, "a wider ay");
  // Deleting the take deletes its nodes; the drawn node stays.
  ASSERT_TRUE(store->DeleteTake("a").ok());
  const auto left = store->ListNodes("").value();
  ASSERT_EQ(left.size(), 1u);
  EXPECT_EQ(left[0].id, drawn.id);
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
}

TEST_P(ModelStore, MapsRoundTrip) {
  auto store = OpenCleanStore(NewDatabase(), 4);
  EXPECT_FALSE(store->LoadMap("ay", true).value().has_value());
  ModelCommit commit;
  commit.pca.sums = database::EmptySums(12);
  PhonemeMap map;
  map.phone = "ay";
  map.version = 3;
  map.basis_version = 2;
  map.nodes = {5, 5, 6};
  map.frames = {0, 1, 7};
  map.coordinates.resize(3, 2);
  map.coordinates << 0, 0, 1, 0, 0, 1;
  map.triangles = {{0, 1, 2}};
  map.view.x0 = -1;
  map.view.width = 256;
  map.png = {1, 2, 3};
  map.isomap.method = database::IsomapMethod::kExact;
  map.isomap.points = 3;
  map.full_points = 3;
  map.isomap_emotion_accuracy = 0.75;
  map.pca_emotion_accuracy = std::nan("");
  commit.maps.push_back(map);
  ASSERT_TRUE(store->CommitModel(commit).ok());
  const PhonemeMap back = store->LoadMap("ay", true).value().value();
  EXPECT_EQ(back.version, 3);
  EXPECT_EQ(back.nodes, map.nodes);
  EXPECT_EQ(back.frames, map.frames);
  EXPECT_EQ(back.coordinates, map.coordinates);
  EXPECT_EQ(back.triangles, map.triangles);
  EXPECT_EQ(back.view.x0, -1);
  EXPECT_EQ(back.view.width, 256);
  EXPECT_EQ(back.png, map.png);
  EXPECT_EQ(back.isomap.method, database::IsomapMethod::kExact);
  EXPECT_EQ(back.isomap_emotion_accuracy, 0.75);
  EXPECT_TRUE(std::isnan(back.pca_emotion_accuracy));
  EXPECT_TRUE(store->LoadMap("ay", false).value()->png.empty());
  const auto listed = store->ListMaps().value();
  ASSERT_EQ(listed.size(), 1u);
  EXPECT_EQ(listed[0].points, 3);
  ModelCommit drop;
  drop.base_generation = 1;
  drop.pca.sums = database::EmptySums(12);
  drop.maps_dropped = {"ay"};
  ASSERT_TRUE(store->CommitModel(drop).ok());
  EXPECT_TRUE(store->ListMaps()->empty());
}

// A file as version 2 wrote it, with a clean take, migrates on open: the take at clean
// revision 1, an empty model, every model table there.
TEST(ModelStoreFile, MigratesVersion2File) {
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "v2.db").string();
  {
    RawDb raw(path);
    raw.Exec("BEGIN");
    raw.Exec(internal::MigrationSql(0));
    raw.Exec(internal::MigrationSql(1));
    raw.Exec("PRAGMA application_id = " + std::to_string(internal::ApplicationId()));
    raw.Exec("PRAGMA user_version = 2");
    raw.Exec("COMMIT");
    raw.Exec(
        "INSERT INTO takes (id, sentence_id, text, emotion, actor, session, rate_hz, start_time, "
        "source_path, content_hash, state, first_frame, frames, raw_markers, created) VALUES "
        "('old', 's001', 'text', 'sad', 'ana', 'x', 120.0, '', '', NULL, 'clean', 0, 0, 0, "
        "'2026-12-13T10:16:00Z')");
  }
  auto store = Store::Open(path);
  ASSERT_TRUE(store.ok()) << store.message();
  EXPECT_EQ((*store)->schema_version(), Store::CurrentSchemaVersion());
  const auto takes = (*store)->ListTakes().value();
  ASSERT_EQ(takes.size(), 1u);
  EXPECT_EQ(takes[0].clean_revision, 1);
  const ModelState state = (*store)->LoadModel().value();
  EXPECT_EQ(state.generation, 0);
  EXPECT_FALSE(state.pca.has_value());
  EXPECT_TRUE((*store)->ListNodes("").value().empty());
  EXPECT_TRUE((*store)->ListMaps().value().empty());
  EXPECT_EQ(*(*store)->IntegrityCheck(), "ok");
}

TEST(WatchLedger, MigratesVersion3FileAndKeepsOneRowPerFile) {
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "v3.db").string();
  {
    RawDb raw(path);
    raw.Exec("BEGIN");
    for (int i = 0; i < 3; ++i) raw.Exec(internal::MigrationSql(i));
    raw.Exec("PRAGMA application_id = " + std::to_string(internal::ApplicationId()));
    raw.Exec("PRAGMA user_version = 3");
    raw.Exec("COMMIT");
  }
  auto store = Store::Open(path);
  ASSERT_TRUE(store.ok()) << store.message();
  EXPECT_EQ((*store)->schema_version(), Store::CurrentSchemaVersion());
  Store& s = **store;
  EXPECT_TRUE(s.ListWatchedFiles().value().empty());
  EXPECT_FALSE(s.FindWatchedFile("/stage/a.c3d").value().has_value());
  WatchedFile f{"/stage/a.c3d", "/stage", 1200, 77, WatchOutcome::kFailed, "", "truncated", ""};
  ASSERT_TRUE(s.RecordWatchedFile(f).ok());
  f.size = 2400;
  f.outcome = WatchOutcome::kIngested;
  f.take = "a";
  f.message = "";
  ASSERT_TRUE(s.RecordWatchedFile(f).ok());  // the file written again: its row replaced
  ASSERT_TRUE(
      s.RecordWatchedFile({"/other/b.c3d", "/other", 5, 6, WatchOutcome::kSkipped, "b", "", ""})
          .ok());
  const std::optional<WatchedFile> back = s.FindWatchedFile("/stage/a.c3d").value();
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->size, 2400);
  EXPECT_EQ(back->outcome, WatchOutcome::kIngested);
  EXPECT_EQ(back->take, "a");
  EXPECT_FALSE(back->seen.empty());
  EXPECT_EQ(s.ListWatchedFiles("/stage").value().size(), 1u);
  EXPECT_EQ(s.ListWatchedFiles().value().size(), 2u);
  // The outcomes by name, as the ledger's rows and `efase devices --watch` show them.
  for (WatchOutcome o : {WatchOutcome::kIngested, WatchOutcome::kSkipped, WatchOutcome::kFailed}) {
    EXPECT_EQ(ParseWatchOutcome(WatchOutcomeName(o)).value(), o);
  }
  EXPECT_EQ(ParseWatchOutcome("lost").message(),
            "unknown watch outcome \"lost\" (known: ingested, skipped, failed)");
  ASSERT_TRUE(s.RecordWatchFolder({"/stage", "host", 42, "2026-12-18T06:00:00Z", "", ""}).ok());
  const std::vector<WatchFolderRecord> folders = s.ListWatchFolders().value();
  ASSERT_EQ(folders.size(), 1u);
  EXPECT_EQ(folders[0].pid, 42);
  EXPECT_FALSE(folders[0].heartbeat.empty());
  EXPECT_EQ(*s.IntegrityCheck(), "ok");
}

}  // namespace
}  // namespace efase::store
