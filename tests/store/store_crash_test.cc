// Kills a process that writes to a store at varying moments (between writes, in the middle of a
// transaction, at start-up during the migration) and checks what the next open finds: an intact
// file holding every write that returned, whole, and nothing half-written.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include "store/store.h"
#include "tests/store/store_crash_values.h"
#include "tests/support/test_support.h"
#include "tests/support/writer_process.h"

namespace efase::store {
namespace {

// Frames after the last commit frame in the WAL file `path` (SQLite file format, section 4.1:
// a 32-byte header with the salts, then frames of a 24-byte header and a page; a frame whose
// bytes 4..7 are not zero ends a transaction). Pages a killed writer had spilled from its cache
// before committing: proof that the kill landed inside a transaction.
int UncommittedWalFrames(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  const std::string wal((std::istreambuf_iterator<char>(in)), {});
  if (wal.size() < 32) return 0;
  const auto u32 = [&](size_t at) {
    uint32_t v = 0;
    for (size_t i = 0; i < 4; ++i) v = (v << 8) | static_cast<uint8_t>(wal[at + i]);
    return v;
  };
  const size_t page_size = u32(8);
  int frames = 0;
  int committed = 0;
  for (size_t at = 32; at + 24 + page_size <= wal.size(); at += 24 + page_size) {
    if (wal.compare(at + 8, 8, wal, 16, 8) != 0) break;  // salts of an older generation
    ++frames;
    if (u32(at + 4) != 0) committed = frames;
  }
  return frames - committed;
}

std::unique_ptr<Store> Reopen(const std::string& path) {
  Result<std::unique_ptr<Store>> store = Store::Open(path);
  EXPECT_TRUE(store.ok()) << store.message();
  if (!store.ok()) return nullptr;
  const Result<std::string> check = (*store)->IntegrityCheck();
  EXPECT_TRUE(check.ok()) << check.message();
  EXPECT_EQ(*check, "ok");
  return std::move(*store);
}

// Every take of the round: whole, with the values the writer wrote.
void ExpectWholeTake(Store& store, const std::string& id, int n, int64_t frames, int markers) {
  const Result<TakeRecord> take = store.LoadTake(id);
  ASSERT_TRUE(take.ok()) << take.message();
  ASSERT_EQ(take->frames(), frames) << id;
  FloatBuffer expected(static_cast<size_t>(frames) * markers * 3);
  FillCrashTake(n, expected);
  EXPECT_EQ(std::memcmp(take->raw.data(), expected.data(), expected.size() * sizeof(float)), 0)
      << id << " raw frames differ";
  FillCrashTake(n + 1000000, expected);
  ASSERT_EQ(take->clean.size(), expected.size()) << id;
  EXPECT_EQ(std::memcmp(take->clean.data(), expected.data(), expected.size() * sizeof(float)), 0)
      << id << " clean frames differ";
  ASSERT_EQ(take->poses.size(), static_cast<size_t>(frames));
  EXPECT_EQ(take->poses.back().t[0], n);
}

TEST(StoreCrash, KilledTakeWriterLeavesWholeTakes) {
  constexpr int64_t kFrames = 2000;
  constexpr int kMarkers = 102;
  const std::string path = (testing::CreateTestDir() / "crash.db").string();
  struct Round {
    int inserted;  // takes to see inserted before the kill; -1: kill at start-up
    bool inside;   // then also wait for the next "inserting": the kill lands in InsertTake
    int delay_us;  // then wait this long
  };
  // A take of 2000 frames x 102 markers, raw and clean (4.9 MB), takes 6 to 50 ms to insert, so
  // the kills after "inserting" land inside its transaction; the first round kills the writer as
  // it creates and migrates the file. Most of an insert is the commit's fsync, so only some
  // kills catch the writer with a transaction's pages spilled to the WAL and no commit yet: more
  // rounds follow until one did.
  std::vector<Round> rounds = {{-1, false, 2000},
                               {1, true, 0},
                               {2, true, 500},
                               {1, true, 2000},
                               {3, true, 5000},
                               {2, false, 0},
                               {1, true, 9000},
                               {2, true, 14000},
                               {1, true, 20000}};
  size_t total = 0;
  int inside_transaction = 0;
  for (size_t r = 0; r < std::size(rounds); ++r) {
    SCOPED_TRACE("round " + std::to_string(r));
    const std::string prefix = "r" + std::to_string(r);
    std::vector<std::string> printed;  // ids of the takes InsertTake returned OK for
    {
      Writer writer({path, "takes", prefix, std::to_string(kFrames), std::to_string(kMarkers)});
      const auto record = [&](const std::string& line) {
        if (line.rfind("inserted ", 0) == 0) printed.push_back(line.substr(9));
      };
      while (static_cast<int>(printed.size()) < rounds[r].inserted) {
        std::optional<std::string> line = writer.ReadLine();
        ASSERT_TRUE(line) << "the writer stopped after " << printed.size() << " takes";
        record(*line);
      }
      if (rounds[r].inside) {
        std::optional<std::string> line = writer.ReadLine();
        ASSERT_TRUE(line && line->rfind("inserting ", 0) == 0);
      }
      std::this_thread::sleep_for(std::chrono::microseconds(rounds[r].delay_us));
      for (const std::string& line : writer.Kill()) record(line);
    }
    if (UncommittedWalFrames(path + "-wal") > 0) ++inside_transaction;
    std::unique_ptr<Store> store = Reopen(path);
    ASSERT_TRUE(store);
    const Result<std::vector<TakeSummary>> list = store->ListTakes();
    ASSERT_TRUE(list.ok()) << list.message();
    std::vector<std::string> stored;
    for (const TakeSummary& t : *list) {
      if (t.meta.id.rfind(prefix + "_", 0) == 0) stored.push_back(t.meta.id);
    }
    std::sort(stored.begin(), stored.end());
    for (size_t i = 0; i < printed.size(); ++i) {
      ASSERT_EQ(printed[i], CrashTakeId(prefix, static_cast<int>(i)));
    }
    // Killed between a commit and its line, the next take is there too.
    std::vector<std::string> with_next = printed;
    with_next.push_back(CrashTakeId(prefix, static_cast<int>(printed.size())));
    EXPECT_TRUE(stored == printed || stored == with_next)
        << printed.size() << " takes printed, " << stored.size() << " stored";
    for (size_t i = 0; i < stored.size(); ++i) {
      ExpectWholeTake(*store, stored[i], static_cast<int>(i), kFrames, kMarkers);
    }
    total += stored.size();
    EXPECT_EQ(list->size(), total) << "takes of earlier rounds are gone";
    if (r + 1 == rounds.size() && inside_transaction == 0 && rounds.size() < 30) {
      const int delays_us[] = {3000, 6000, 10000, 15000, 25000};
      rounds.push_back({1, true, delays_us[rounds.size() % std::size(delays_us)]});
    }
  }
  std::cout << inside_transaction << " of " << rounds.size()
            << " kills left a transaction's pages in the WAL\n";
  EXPECT_GE(inside_transaction, 1) << "no kill landed inside a transaction";
}

// The gaps the writer printed: "gap <first> <frames>".
struct PrintedRecording {
  int64_t end = 0;
  std::vector<RecordingGap> gaps;
  int steps = 0;
};

PrintedRecording ParseRecordingLines(const std::vector<std::string>& lines) {
  PrintedRecording p;
  for (const std::string& line : lines) {
    std::istringstream in(line);
    std::string word;
    in >> word;
    if (word == "frames") {
      in >> p.end;
    } else if (word == "gap") {
      RecordingGap gap;
      in >> gap.first >> gap.frames;
      p.gaps.push_back(gap);
      p.end = gap.first + gap.frames;
    }
    ++p.steps;
  }
  return p;
}

TEST(StoreCrash, KilledRecordingKeepsAPrefix) {
  constexpr int kMarkers = 20;
  constexpr int64_t kBatch = 7;
  const std::string path = (testing::CreateTestDir() / "recording.db").string();
  const int delays_us[] = {0, 800, 2300};
  for (size_t r = 0; r < std::size(delays_us); ++r) {
    SCOPED_TRACE("round " + std::to_string(r));
    std::vector<std::string> lines;
    int64_t id = 0;
    {
      Writer writer({path, "recording", std::to_string(kMarkers), std::to_string(kBatch)});
      std::optional<std::string> first = writer.ReadLine();
      ASSERT_TRUE(first && first->rfind("recording ", 0) == 0);
      id = std::stoll(first->substr(10));
      for (int i = 0; i < 20 + 7 * static_cast<int>(r); ++i) {
        std::optional<std::string> line = writer.ReadLine();
        ASSERT_TRUE(line);
        lines.push_back(*line);
      }
      std::this_thread::sleep_for(std::chrono::microseconds(delays_us[r]));
      for (const std::string& line : writer.Kill()) lines.push_back(line);
    }
    const PrintedRecording printed = ParseRecordingLines(lines);
    // The step the writer was in when it died (see store_crash_writer.cc).
    const int n = printed.steps;
    const int64_t next = n % 5 == 4 ? 1 + n % 3 : kBatch;

    std::unique_ptr<Store> store = Reopen(path);
    ASSERT_TRUE(store);
    std::vector<RecordingGap> gaps;
    const Result<devices::Take> take = store->LoadRecording(id, &gaps);
    ASSERT_TRUE(take.ok()) << take.message();
    const int64_t frames = take->frames();
    EXPECT_TRUE(frames == printed.end || frames == printed.end + next)
        << frames << " frames stored, " << printed.end << " printed";
    ASSERT_GE(gaps.size(), printed.gaps.size());
    EXPECT_LE(gaps.size(), printed.gaps.size() + 1);
    for (size_t g = 0; g < printed.gaps.size(); ++g) {
      EXPECT_EQ(gaps[g].first, printed.gaps[g].first);
      EXPECT_EQ(gaps[g].frames, printed.gaps[g].frames);
    }
    size_t gap = 0;
    for (int64_t f = 0; f < frames; ++f) {
      while (gap < gaps.size() && f >= gaps[gap].first + gaps[gap].frames) ++gap;
      const bool missing = gap < gaps.size() && f >= gaps[gap].first;
      for (int i = 0; i < kMarkers * 3; ++i) {
        const float v = take->frame(f)[i];
        if (missing) {
          ASSERT_TRUE(std::isnan(v)) << "frame " << f;
        } else {
          ASSERT_EQ(v, CrashRecordingValue(f * kMarkers * 3 + i)) << "frame " << f;
        }
      }
    }
  }
}

// The revisions of the alignment writer's take: 1 .. the last one printed, or one more when the
// kill came between a commit and its line; each whole, with the text the writer sent.
int64_t ExpectWholeRevisions(Store& store, const std::string& take, int64_t printed, size_t bytes) {
  const Result<std::vector<AlignmentRevision>> history = store.AlignmentHistory(take);
  EXPECT_TRUE(history.ok()) << history.message();
  if (!history.ok()) return 0;
  const int64_t stored = static_cast<int64_t>(history->size());
  EXPECT_TRUE(stored == printed || stored == printed + 1)
      << printed << " revisions printed, " << stored << " stored";
  for (int64_t r = 0; r < stored; ++r) {
    const AlignmentRevision& revision = (*history)[r];
    EXPECT_EQ(revision.revision, r + 1);
    if (r == 0) {
      EXPECT_FALSE(revision.parent.has_value());
    } else {
      EXPECT_EQ(revision.parent, r);
    }
    EXPECT_EQ(revision.description, "revision " + std::to_string(r + 1));
    EXPECT_TRUE(revision.alignment == CrashAlignmentText(r + 1, bytes))
        << "revision " << r + 1 << " differs from what was saved (" << revision.alignment.size()
        << " bytes)";
  }
  const Result<std::optional<AlignmentRevision>> latest = store.LoadAlignment(take);
  EXPECT_TRUE(latest.ok() && latest->has_value() == (stored > 0));
  if (stored > 0 && latest.ok() && latest->has_value()) {
    EXPECT_EQ((*latest)->revision, stored);
    EXPECT_TRUE((*latest)->alignment == CrashAlignmentText(stored, bytes));
  }
  return stored;
}

TEST(StoreCrash, KilledAlignmentWriterKeepsWholeRevisions) {
  // About 13 pages of 32 KiB: a save spills pages to the WAL before its commit.
  constexpr size_t kBytes = 400000;
  const std::string take = "crash_alignment";
  const std::string path = (testing::CreateTestDir() / "alignments.db").string();
  // A repeated run (--gtest_repeat) gets the same directory: start from no file.
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path + suffix);
  struct Round {
    int saved;     // revisions to see saved before the kill
    bool inside;   // then also wait for the next "saving": the kill lands in SaveAlignment
    int delay_us;  // then wait this long
  };
  const Round rounds[] = {
      {2, true, 0}, {1, true, 300}, {3, true, 1500}, {1, false, 0}, {2, true, 4000}};
  int64_t stored = 0;
  int inside_transaction = 0;
  for (size_t r = 0; r < std::size(rounds); ++r) {
    SCOPED_TRACE("round " + std::to_string(r));
    int64_t printed = stored;
    int saved = 0;
    {
      Writer writer({path, "alignments", take, std::to_string(kBytes)});
      const std::optional<std::string> first = writer.ReadLine();
      ASSERT_TRUE(first) << "the writer did not start";
      ASSERT_EQ(*first, "latest " + std::to_string(stored));
      const auto record = [&](const std::string& line) {
        if (line.rfind("saved ", 0) != 0) return;
        printed = std::stoll(line.substr(6));
        ++saved;
      };
      while (saved < rounds[r].saved) {
        std::optional<std::string> line = writer.ReadLine();
        ASSERT_TRUE(line) << "the writer stopped after " << saved << " saves";
        record(*line);
      }
      if (rounds[r].inside) {
        std::optional<std::string> line = writer.ReadLine();
        ASSERT_TRUE(line && line->rfind("saving ", 0) == 0);
      }
      std::this_thread::sleep_for(std::chrono::microseconds(rounds[r].delay_us));
      for (const std::string& line : writer.Kill()) record(line);
    }
    if (UncommittedWalFrames(path + "-wal") > 0) ++inside_transaction;
    std::unique_ptr<Store> store = Reopen(path);
    ASSERT_TRUE(store);
    stored = ExpectWholeRevisions(*store, take, printed, kBytes);
  }
  std::cout << inside_transaction << " of " << std::size(rounds)
            << " kills left a transaction's pages in the WAL\n";
}

}  // namespace
}  // namespace efase::store
