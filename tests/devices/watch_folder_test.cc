#include "devices/watch_folder.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <sys/time.h>

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

namespace fs = std::filesystem;
using efase::testing::CreateTestDir;

double Seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void Sleep(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

std::unique_ptr<FolderWatcher> Watch(const fs::path& dir, double settle_s = 0.3) {
  WatchFolderOptions options;
  options.dir = dir.string();
  options.settle_s = settle_s;
  Result<std::unique_ptr<FolderWatcher>> w = FolderWatcher::Open(options);
  EXPECT_TRUE(w.ok()) << w.message();
  return w.ok() ? std::move(w).value() : nullptr;
}

// Appends `bytes` to `path`: one open, write and close, as a writer that saves in pieces does.
void Append(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::app);
  out << bytes;
}

// Every file reported within `seconds`, with the time each came.
struct Seen {
  ReadyFile file;
  double at = 0;
};
std::vector<Seen> CollectFor(FolderWatcher& w, double seconds) {
  std::vector<Seen> seen;
  const double end = Seconds() + seconds;
  while (Seconds() < end) {
    Result<std::optional<ReadyFile>> next = w.Next(std::max(0.0, end - Seconds()));
    EXPECT_TRUE(next.ok()) << next.message();
    if (!next.ok()) break;
    if (next->has_value()) seen.push_back({**next, Seconds()});
  }
  return seen;
}

TEST(WatchFolder, FileWrittenInPiecesIsReportedOnceWhenComplete) {
  const fs::path dir = CreateTestDir();
  auto w = Watch(dir);
  ASSERT_TRUE(w);
  std::atomic<double> finished{0};
  std::thread writer([&] {
    for (int piece = 0; piece < 6; ++piece) {  // a piece every 0.15 s, each its own close
      Append(dir / "take01.c3d", std::string(1000, static_cast<char>('a' + piece)));
      Sleep(0.15);
    }
    finished = Seconds();
  });
  const std::vector<Seen> seen = CollectFor(*w, 2.5);
  writer.join();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].file.relative, "take01.c3d");
  EXPECT_EQ(seen[0].file.size, 6000);
  EXPECT_GE(seen[0].at, finished.load()) << "reported before the writer was done";
  EXPECT_EQ(fs::file_size(seen[0].file.path), 6000u);
  EXPECT_EQ(w->status().reported, 1);
  EXPECT_EQ(w->status().pending, 0);
}

TEST(WatchFolder, FileHeldOpenIsNotReportedUntilClosed) {
  const fs::path dir = CreateTestDir();
  auto w = Watch(dir, 0.2);
  ASSERT_TRUE(w);
  std::atomic<double> closed{0};
  std::thread writer([&] {
    std::FILE* f = std::fopen((dir / "long.trc").c_str(), "wb");
    for (int i = 0; i < 4; ++i) {
      std::fputs("row\n", f);
      std::fflush(f);
      Sleep(i == 2 ? 0.6 : 0.1);  // a pause longer than the settling time, still open
    }
    closed = Seconds();
    std::fclose(f);
  });
  const std::vector<Seen> seen = CollectFor(*w, 1.8);
  writer.join();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_GE(seen[0].at, closed.load());
  EXPECT_EQ(seen[0].file.size, 16);
}

TEST(WatchFolder, TemporaryNameIsReportedAfterItsRename) {
  const fs::path dir = CreateTestDir();
  auto w = Watch(dir);
  ASSERT_TRUE(w);
  std::thread writer([&] {
    for (int piece = 0; piece < 3; ++piece) {
      Append(dir / "Trial02.c3d.tmp", std::string(500, 'x'));
      Sleep(0.2);
    }
    fs::rename(dir / "Trial02.c3d.tmp", dir / "Trial02.C3D");  // the capture program's final name
  });
  const std::vector<Seen> seen = CollectFor(*w, 2.0);
  writer.join();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].file.relative, "Trial02.C3D");
  EXPECT_EQ(seen[0].file.size, 1500);
}

TEST(WatchFolder, FilesThereBeforeAreReportedOldestFirst) {
  const fs::path dir = CreateTestDir();
  Append(dir / "b.trc", "second");
  Append(dir / "a.c3d", "first");
  Append(dir / "notes.txt", "not a take");
  const auto past = [](int seconds_ago) {
    timeval times[2];
    gettimeofday(&times[0], nullptr);
    times[0].tv_sec -= seconds_ago;
    times[1] = times[0];
    return std::vector<timeval>{times[0], times[1]};
  };
  std::vector<timeval> older = past(100), newer = past(50);
  ASSERT_EQ(utimes((dir / "a.c3d").c_str(), older.data()), 0);
  ASSERT_EQ(utimes((dir / "b.trc").c_str(), newer.data()), 0);
  auto w = Watch(dir, 5);  // old files need not wait the settling time
  ASSERT_TRUE(w);
  const double start = Seconds();
  const std::vector<Seen> seen = CollectFor(*w, 2.0);
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0].file.relative, "a.c3d");
  EXPECT_EQ(seen[1].file.relative, "b.trc");
  EXPECT_LT(seen[1].at - start, 2.0) << "not the settling time (5 s)";
}

TEST(WatchFolder, WaitsForACompanionStillBeingWritten) {
  const fs::path dir = CreateTestDir();
  auto w = Watch(dir, 0.25);
  ASSERT_TRUE(w);
  std::atomic<double> audio_done{0};
  std::thread writer([&] {
    Append(dir / "s01.c3d", std::string(800, 'c'));
    Append(dir / "s01.tags.json", R"({"emotion": "happy"})");
    std::FILE* f = std::fopen((dir / "s01.wav").c_str(), "wb");
    for (int i = 0; i < 6; ++i) {
      std::fputs("RIFFdata", f);
      std::fflush(f);
      Sleep(0.1);
    }
    audio_done = Seconds();
    std::fclose(f);
  });
  const std::vector<Seen> seen = CollectFor(*w, 2.0);
  writer.join();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_GE(seen[0].at, audio_done.load());
  const std::vector<std::string> want = {(dir / "s01.tags.json").string(),
                                         (dir / "s01.wav").string()};
  EXPECT_EQ(seen[0].file.companions, want);
}

TEST(WatchFolder, FileWrittenAgainIsReportedAgainAndDeletedOnesForgotten) {
  const fs::path dir = CreateTestDir();
  auto w = Watch(dir, 0.15);
  ASSERT_TRUE(w);
  Append(dir / "t.c3d", "one");
  std::vector<Seen> seen = CollectFor(*w, 0.6);
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].file.size, 3);
  EXPECT_TRUE(CollectFor(*w, 0.4).empty()) << "a version is reported once";
  Append(dir / "t.c3d", "two");
  seen = CollectFor(*w, 0.6);
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].file.size, 6);
  fs::remove(dir / "t.c3d");
  Append(dir / "t.c3d", "six");  // a new file of the same name and size
  seen = CollectFor(*w, 0.6);
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].file.size, 3);
}

TEST(WatchFolder, SubfoldersCreatedWhileWatching) {
  const fs::path dir = CreateTestDir();
  fs::create_directories(dir / "Subject" / "Session 1");
  auto w = Watch(dir, 0.15);
  ASSERT_TRUE(w);
  Append(dir / "Subject" / "Session 1" / "Trial01.c3d", "a");
  fs::create_directories(dir / "Subject" / "Session 2");
  Sleep(0.05);  // the new folder's watch is added when its event is read
  const std::vector<Seen> first = CollectFor(*w, 0.5);
  Append(dir / "Subject" / "Session 2" / "Trial01.c3d", "b");
  const std::vector<Seen> second = CollectFor(*w, 0.5);
  ASSERT_EQ(first.size(), 1u);
  EXPECT_EQ(first[0].file.relative, "Subject/Session 1/Trial01.c3d");
  ASSERT_EQ(second.size(), 1u);
  EXPECT_EQ(second[0].file.relative, "Subject/Session 2/Trial01.c3d");
  EXPECT_EQ(w->status().folders, 4);
}

TEST(WatchFolder, FlatWatchIgnoresSubfolders) {
  const fs::path dir = CreateTestDir();
  fs::create_directories(dir / "sub");
  WatchFolderOptions options;
  options.dir = dir.string();
  options.settle_s = 0.1;
  options.recursive = false;
  auto w = FolderWatcher::Open(options);
  ASSERT_TRUE(w.ok()) << w.message();
  Append(dir / "sub" / "x.c3d", "x");
  Append(dir / "y.c3d", "y");
  const std::vector<Seen> seen = CollectFor(**w, 0.5);
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].file.relative, "y.c3d");
}

TEST(WatchFolder, AnOverflowingEventQueueLosesNothing) {
  const fs::path dir = CreateTestDir();
  auto w = Watch(dir, 0.2);
  ASSERT_TRUE(w);
  // More events than the kernel queues (max_queued_events, 16384 by default) while nobody
  // reads them: two files written in turns (so that no two events in a row are alike), and a
  // session folder with a take made meanwhile.
  int limit = 16384;
  if (std::FILE* f = std::fopen("/proc/sys/fs/inotify/max_queued_events", "r")) {
    if (std::fscanf(f, "%d", &limit) != 1) limit = 16384;
    std::fclose(f);
  }
  fs::create_directories(dir / "late");
  Append(dir / "late" / "x.c3d", "late");
  for (int i = 0; i < limit / 2 + 2000; ++i) {
    Append(dir / "a.c3d", "a");
    Append(dir / "b.trc", "b");
  }
  const std::vector<Seen> seen = CollectFor(*w, 2.0);
  std::vector<std::string> names;
  for (const Seen& s : seen) names.push_back(s.file.relative);
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"a.c3d", "b.trc", "late/x.c3d"}));
  EXPECT_GE(w->status().overflows, 1);
  EXPECT_EQ(w->status().folders, 2);
}

TEST(WatchFolder, RemovedFolderIsAnError) {
  const fs::path dir = CreateTestDir() / "stage";
  fs::create_directories(dir);
  auto w = Watch(dir);
  ASSERT_TRUE(w);
  fs::remove_all(dir);
  Result<std::optional<ReadyFile>> next = w->Next(1.0);
  ASSERT_FALSE(next.ok());
  EXPECT_THAT(next.message(), HasSubstr("the watched folder was removed, moved away or unmounted"))
      << next.message();
}

TEST(WatchFolder, RejectsBadOptions) {
  WatchFolderOptions options;
  options.dir = (CreateTestDir() / "missing").string();
  Result<std::unique_ptr<FolderWatcher>> w = FolderWatcher::Open(options);
  ASSERT_FALSE(w.ok());
  EXPECT_THAT(w.message(), HasSubstr("not a folder")) << w.message();
  options.dir = CreateTestDir().string();
  options.settle_s = -1;
  EXPECT_FALSE(FolderWatcher::Open(options).ok());
  options.settle_s = 1;
  options.extensions = {"C3D"};
  EXPECT_FALSE(FolderWatcher::Open(options).ok());
}

TEST(WatchFolder, TemporaryNames) {
  for (const char* name : {".take.c3d",
                           "~take.c3d",
                           "take.c3d~",
                           "take.c3d.tmp",
                           "take.c3d.PART",
                           "take.c3d.partial",
                           "take.c3d.crdownload"}) {
    EXPECT_TRUE(IsTemporaryName(name)) << name;
  }
  for (const char* name : {"take.c3d", "Trial 01.C3D", "s001_happy.wav", "part.c3d"}) {
    EXPECT_FALSE(IsTemporaryName(name)) << name;
  }
}

}  // namespace
}  // namespace efase::devices
