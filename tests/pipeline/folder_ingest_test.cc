// The watch folder on real takes of a simulated session: written slowly, in pieces and renamed
// the way capture software does, one of them corrupt, and the watcher started again.

#include "pipeline/folder_ingest.h"

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "store/alignments.h"
#include "tests/support/matchers.h"
#include "tests/support/sim_session.h"
#include "tests/support/test_support.h"

namespace efase::pipeline {
namespace {

namespace fs = std::filesystem;
using efase::testing::CachedSession;
using efase::testing::CreateTestDir;

double Seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
void Sleep(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

std::string Bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Writes `bytes` to dir/name the way capture software does: into a temporary name in pieces,
// closing it between them, then renamed to its final name.
void WriteSlowly(const fs::path& dir, const std::string& name, const std::string& bytes) {
  const fs::path temporary = dir / (name + ".tmp");
  const size_t piece = bytes.size() / 4 + 1;
  for (size_t at = 0; at < bytes.size(); at += piece) {
    std::ofstream out(temporary, std::ios::binary | std::ios::app);
    out << bytes.substr(at, piece);
    out.close();
    Sleep(0.05);
  }
  fs::rename(temporary, dir / name);
}

FolderIngestOptions Options(const fs::path& dir) {
  FolderIngestOptions options;
  options.folder.dir = dir.string();
  options.folder.settle_s = 0.3;
  options.tags.session = "stage-test";
  return options;
}

// Events until `count` came or `seconds` passed.
std::vector<FolderIngestEvent> Events(FolderIngest& watch, size_t count, double seconds) {
  std::vector<FolderIngestEvent> events;
  const double end = Seconds() + seconds;
  while (events.size() < count && Seconds() < end) {
    Result<std::optional<FolderIngestEvent>> next = watch.Next(0.1);
    EXPECT_TRUE(next.ok()) << next.message();
    if (!next.ok()) break;
    if (next->has_value()) events.push_back(std::move(**next));
  }
  return events;
}

TEST(FolderIngest, TakesWrittenDuringTheSessionAreIngestedOnce) {
  const fs::path session = CachedSession(3, 11) / "takes";
  const fs::path dir = CreateTestDir() / "vicon";
  fs::create_directories(dir);
  const std::string db = (CreateTestDir() / "stage.db").string();
  std::unique_ptr<store::Store> store = store::Store::Open(db).value();
  auto watch = FolderIngest::Start(*store, Options(dir));
  ASSERT_TRUE(watch.ok()) << watch.message();

  // Three takes with their audio and alignment (and tags for one), and a corrupt C3D between
  // them, as the capture program writes them.
  const std::vector<std::string> takes = {"s001_neutral", "s001_happy", "s001_sad"};
  std::atomic<bool> written{false};
  std::thread stage([&] {
    for (size_t i = 0; i < takes.size(); ++i) {
      const std::string& t = takes[i];
      WriteSlowly(dir, t + ".wav", Bytes(session / (t + ".wav")));
      WriteSlowly(dir, t + ".lab", Bytes(session / (t + ".lab")));
      if (i == 1) WriteSlowly(dir, t + ".tags.json", R"({"sentence": "s001", "emotion": "happy"})");
      WriteSlowly(dir, t + ".c3d", Bytes(session / (t + ".c3d")));
      if (i == 0) WriteSlowly(dir, "broken.c3d", Bytes(session / (t + ".c3d")).substr(0, 700));
    }
    written = true;
  });
  const std::vector<FolderIngestEvent> events = Events(**watch, 4, 30);
  stage.join();
  ASSERT_TRUE(written);
  ASSERT_EQ(events.size(), 4u);
  std::map<std::string, const FolderIngestEvent*> by_file;
  for (const FolderIngestEvent& e : events) by_file[fs::path(e.outcome.path).filename()] = &e;
  ASSERT_EQ(by_file.size(), 4u) << "each file once";
  for (const std::string& t : takes) {
    const FolderIngestEvent& e = *by_file.at(t + ".c3d");
    EXPECT_EQ(e.outcome.what, ImportOutcome::What::kIngested) << t << ": " << e.outcome.message;
    EXPECT_EQ(e.outcome.id, t);
    EXPECT_GE(e.companions.size(), 2u) << t;
  }
  const FolderIngestEvent& broken = *by_file.at("broken.c3d");
  EXPECT_EQ(broken.outcome.what, ImportOutcome::What::kFailed);
  EXPECT_THAT(broken.outcome.message, HasSubstr("broken.c3d")) << broken.outcome.message;
  EXPECT_TRUE(fs::exists(dir / "broken.c3d")) << "a failed file is left where it is";

  const std::vector<store::TakeSummary> stored = store->ListTakes().value();
  ASSERT_EQ(stored.size(), 3u);
  for (const store::TakeSummary& t : stored) {
    EXPECT_EQ(t.meta.session, "stage-test");
    EXPECT_EQ(t.attachments.size(), 2u) << t.meta.id << ": audio and alignment";
    EXPECT_EQ(t.alignment_revision, 1) << t.meta.id;
    if (t.meta.id == "s001_happy") {
      ASSERT_TRUE(t.meta.emotion.has_value());
      EXPECT_EQ(*t.meta.emotion, devices::Emotion::kHappy);
      EXPECT_EQ(t.meta.sentence_id, "s001");
    }
  }
  const std::vector<store::WatchedFile> ledger =
      store->ListWatchedFiles(watch.value()->folder()).value();
  ASSERT_EQ(ledger.size(), 4u);
  EXPECT_EQ(watch.value()->counts().ingested, 3);
  EXPECT_EQ(watch.value()->counts().failed, 1);
  std::vector<store::WatchFolderRecord> folders = store->ListWatchFolders().value();
  ASSERT_EQ(folders.size(), 1u);
  EXPECT_TRUE(folders[0].stopped.empty());
  watch->reset();
  folders = store->ListWatchFolders().value();
  ASSERT_EQ(folders.size(), 1u);
  EXPECT_FALSE(folders[0].stopped.empty());

  // Started again: nothing is ingested twice, the failed file is not tried again.
  auto again = FolderIngest::Start(*store, Options(dir));
  ASSERT_TRUE(again.ok()) << again.message();
  EXPECT_TRUE(Events(**again, 1, 1.0).empty());
  EXPECT_EQ(again.value()->counts().done_before, 4);
  EXPECT_EQ(again.value()->counts().failed_before, 1);
  EXPECT_EQ(store->ListTakes().value().size(), 3u);

  // The technician exports the broken take again, whole: now it is ingested.
  WriteSlowly(dir, "broken.c3d.new", Bytes(session / "s002_angry.c3d"));
  fs::rename(dir / "broken.c3d.new", dir / "broken.c3d");
  const std::vector<FolderIngestEvent> fixed = Events(**again, 1, 5);
  ASSERT_EQ(fixed.size(), 1u);
  EXPECT_EQ(fixed[0].outcome.what, ImportOutcome::What::kIngested) << fixed[0].outcome.message;
  EXPECT_EQ(fixed[0].outcome.id, "broken");
  EXPECT_EQ(store->ListTakes().value().size(), 4u);
}

TEST(FolderIngest, SameContentUnderAnotherNameIsSkipped) {
  const fs::path session = CachedSession(3, 11) / "takes";
  const fs::path dir = CreateTestDir();
  const std::string db = (CreateTestDir() / "stage.db").string();
  std::unique_ptr<store::Store> store = store::Store::Open(db).value();
  auto watch = FolderIngest::Start(*store, Options(dir));
  ASSERT_TRUE(watch.ok()) << watch.message();
  fs::copy_file(session / "s001_angry.c3d", dir / "first.c3d");
  ASSERT_EQ(Events(**watch, 1, 5).size(), 1u);
  fs::copy_file(session / "s001_angry.c3d", dir / "copy.c3d");
  const std::vector<FolderIngestEvent> events = Events(**watch, 1, 5);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].outcome.what, ImportOutcome::What::kSkipped);
  EXPECT_EQ(store->ListTakes().value().size(), 1u);
}

TEST(FolderIngest, BadTagsFailThatTakeOnly) {
  const fs::path dir = CreateTestDir();
  std::ofstream(dir / "t.tags.json") << R"({"emotion": "bored"})";
  EXPECT_FALSE(ReadTagsFile((dir / "t.tags.json").string()).ok());
  std::ofstream(dir / "u.tags.json") << R"({"mood": "happy"})";
  Result<devices::TakeMetadata> unknown = ReadTagsFile((dir / "u.tags.json").string());
  ASSERT_FALSE(unknown.ok());
  EXPECT_THAT(unknown.message(), HasSubstr("unknown tag \"mood\""));
  std::ofstream(dir / "v.tags.json") << R"({"id": "s9", "text": "Hello.", "emotion": "sad"})";
  Result<devices::TakeMetadata> good = ReadTagsFile((dir / "v.tags.json").string());
  ASSERT_TRUE(good.ok()) << good.message();
  EXPECT_EQ(good->id, "s9");
  EXPECT_EQ(good->text, "Hello.");
  EXPECT_EQ(*good->emotion, devices::Emotion::kSad);
  // A take without words says its kind; one that is not a label is refused.
  std::ofstream(dir / "w.tags.json") << R"({"id": "ns_laugh", "nonspeech": "laugh"})";
  std::string kind;
  ASSERT_TRUE(ReadTagsFile((dir / "w.tags.json").string(), &kind).ok());
  EXPECT_EQ(kind, "laugh");
  std::ofstream(dir / "x.tags.json") << R"({"nonspeech": "Big Laugh!"})";
  Result<devices::TakeMetadata> bad_kind = ReadTagsFile((dir / "x.tags.json").string(), &kind);
  ASSERT_FALSE(bad_kind.ok());
  EXPECT_THAT(bad_kind.message(), HasSubstr("non-speech kind"));
}

}  // namespace
}  // namespace efase::pipeline
