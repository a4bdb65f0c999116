#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "store/store.h"
#include "store/store_recording_sink.h"
#include "tests/support/store_fixtures.h"
#include "tests/support/test_support.h"

namespace efase::store {
namespace {

constexpr int kMarkers = 5;

std::unique_ptr<Store> OpenTestStore(const std::string& location) {
  Result<std::unique_ptr<Store>> store = Store::Open(location);
  EXPECT_TRUE(store.ok()) << store.message();
  return std::move(*store);
}

devices::TakeMetadata RecordingMeta() {
  devices::TakeMetadata meta;
  meta.id = "s002_sad";
  meta.actor = "ben";
  meta.sentence_id = "s002";
  meta.text = "Glue the sheet to the dark blue background.";
  meta.emotion = devices::Emotion::kSad;
  meta.rate_hz = 120;
  meta.start_time = "2026-12-13T11:00:00Z";
  return meta;
}

// Frames first .. first + count - 1 of a recording: value depends on frame, marker, axis.
std::vector<float> Frames(int64_t first, int64_t count) {
  std::vector<float> xyz(static_cast<size_t>(count) * kMarkers * 3);
  for (size_t i = 0; i < xyz.size(); ++i) {
    xyz[i] = static_cast<float>(first * kMarkers * 3 + static_cast<int64_t>(i)) * 0.5f;
  }
  if (!xyz.empty()) xyz[1] = std::numeric_limits<float>::quiet_NaN();
  return xyz;
}

class StoreRecordings : public OnEachEngine {};
EFASE_ON_EACH_ENGINE(StoreRecordings);

TEST_P(StoreRecordings, Nominal) {
  std::unique_ptr<Store> store = OpenTestStore(NewDatabase());
  const devices::MarkerLayout layout = MakeLayout(kMarkers);
  const Result<int64_t> id = store->BeginRecording(RecordingMeta(), layout);
  ASSERT_TRUE(id.ok()) << id.message();

  // 10 frames, a gap of 4, 2500 frames in one call (three chunks), a gap of 1, 3 frames.
  std::vector<float> expected;
  const auto append = [&](int64_t first, int64_t count) {
    const std::vector<float> xyz = Frames(first, count);
    ASSERT_TRUE(store->AppendRecordingFrames(*id, xyz.data(), count).ok());
    expected.insert(expected.end(), xyz.begin(), xyz.end());
  };
  const auto gap = [&](int64_t first, int64_t count, const std::string& reason) {
    ASSERT_TRUE(store->AppendRecordingGap(*id, {first, count, reason}).ok());
    expected.insert(expected.end(), count * kMarkers * 3, std::numeric_limits<float>::quiet_NaN());
  };
  append(0, 10);
  gap(10, 4, "connection lost");
  append(14, 2500);
  gap(2514, 1, "sender skipped a frame");
  append(2515, 3);

  const Result<std::vector<RecordingSummary>> list = store->ListRecordings();
  ASSERT_TRUE(list.ok()) << list.message();
  ASSERT_EQ(list->size(), 1u);
  EXPECT_EQ((*list)[0].id, *id);
  ExpectSameMeta(RecordingMeta(), (*list)[0].meta);
  EXPECT_EQ((*list)[0].state, RecordingState::kRecording);
  EXPECT_EQ((*list)[0].frames, 2518);
  EXPECT_EQ((*list)[0].gaps, 2);
  EXPECT_EQ((*list)[0].started.size(), 20u);

  std::vector<RecordingGap> gaps;
  const Result<devices::Take> take = store->LoadRecording(*id, &gaps);
  ASSERT_TRUE(take.ok()) << take.message();
  ExpectSameMeta(RecordingMeta(), take->meta);
  ExpectSameLayout(layout, take->layout);
  EXPECT_EQ(take->units, "mm");
  EXPECT_EQ(take->first_frame, 0);
  EXPECT_EQ(take->frames(), 2518);
  ASSERT_EQ(take->xyz.size(), expected.size());
  EXPECT_EQ(std::memcmp(take->xyz.data(), expected.data(), expected.size() * sizeof(float)), 0);
  ASSERT_EQ(gaps.size(), 2u);
  EXPECT_EQ(gaps[0].first, 10);
  EXPECT_EQ(gaps[0].frames, 4);
  EXPECT_EQ(gaps[0].reason, "connection lost");
  EXPECT_EQ(gaps[1].first, 2514);
  EXPECT_EQ(gaps[1].frames, 1);

  ASSERT_TRUE(store->SetRecordingState(*id, RecordingState::kStopped).ok());
  EXPECT_EQ(store->ListRecordings()->at(0).state, RecordingState::kStopped);
  EXPECT_EQ(*store->IntegrityCheck(), "ok");
}

TEST_P(StoreRecordings, RejectsBadAppends) {
  std::unique_ptr<Store> store = OpenTestStore(NewDatabase());
  const Result<int64_t> id = store->BeginRecording(RecordingMeta(), MakeLayout(kMarkers));
  ASSERT_TRUE(id.ok());
  const std::vector<float> xyz = Frames(0, 3);
  const std::string name = "recording " + std::to_string(*id);
  EXPECT_EQ(store->AppendRecordingFrames(*id, xyz.data(), 0).message(),
            name + ": cannot append 0 frames");
  EXPECT_EQ(store->AppendRecordingFrames(*id, nullptr, 3).message(),
            name + ": no frames to append");
  EXPECT_EQ(store->AppendRecordingFrames(*id + 1, xyz.data(), 3).message(),
            "no recording " + std::to_string(*id + 1) + " in the database");
  ASSERT_TRUE(store->AppendRecordingFrames(*id, xyz.data(), 3).ok());
  EXPECT_EQ(store->AppendRecordingGap(*id, {2, 5, "late"}).message(),
            name + ": a gap must start at the end of the recording, frame 3, not frame 2");
  EXPECT_EQ(store->AppendRecordingGap(*id, {3, 0, "none"}).message(), name + ": a gap of 0 frames");
  EXPECT_EQ(ParseRecordingState("paused").message(),
            "unknown recording state \"paused\" (known: recording, stopped, ingested)");
  EXPECT_EQ(store->SetRecordingState(*id + 1, RecordingState::kStopped).message(),
            "no recording " + std::to_string(*id + 1) + " in the database");
  ASSERT_TRUE(store->SetRecordingState(*id, RecordingState::kStopped).ok());
  EXPECT_EQ(store->AppendRecordingFrames(*id, xyz.data(), 3).message(),
            name + " is stopped; frames can only be appended while it is recording");
  EXPECT_EQ(store->ListRecordings()->at(0).frames, 3);

  devices::MarkerLayout twice = MakeLayout(3);
  twice.names[2] = "M0";
  EXPECT_FALSE(store->BeginRecording(RecordingMeta(), twice).ok());
  EXPECT_FALSE(store->BeginRecording(RecordingMeta(), {}).ok());
  EXPECT_EQ(store->ListRecordings()->size(), 1u);
  EXPECT_EQ(store->LoadRecording(*id + 1).message(),
            "no recording " + std::to_string(*id + 1) + " in the database");
}

TEST_P(StoreRecordings, EmptyRecording) {
  std::unique_ptr<Store> store = OpenTestStore(NewDatabase());
  const Result<int64_t> id = store->BeginRecording({}, MakeLayout(2));
  ASSERT_TRUE(id.ok()) << id.message();
  const Result<devices::Take> take = store->LoadRecording(*id);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->frames(), 0);
  EXPECT_FALSE(take->meta.emotion.has_value());
}

TEST_P(StoreRecordings, SinkAppendsFramesAndGapsAtTheEnd) {
  std::unique_ptr<Store> store = OpenTestStore(NewDatabase());
  const Result<int64_t> id = store->BeginRecording(RecordingMeta(), MakeLayout(kMarkers));
  ASSERT_TRUE(id.ok());
  StoreRecordingSink sink(store.get(), *id);
  const std::vector<float> a = Frames(0, 6);
  const std::vector<float> b = Frames(9, 2);
  ASSERT_TRUE(sink.Append(a.data(), 6).ok());
  ASSERT_TRUE(sink.AppendGap(3, "dropped").ok());
  ASSERT_TRUE(sink.Append(b.data(), 2).ok());
  ASSERT_TRUE(sink.Append(b.data(), 0).ok());
  ASSERT_TRUE(sink.AppendGap(0, "nothing").ok());
  EXPECT_EQ(sink.frames(), 11);
  EXPECT_EQ(sink.recording(), *id);

  std::vector<RecordingGap> gaps;
  const Result<devices::Take> take = store->LoadRecording(*id, &gaps);
  ASSERT_TRUE(take.ok()) << take.message();
  ASSERT_EQ(take->frames(), 11);
  EXPECT_EQ(std::memcmp(take->frame(0), a.data(), a.size() * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(take->frame(9), b.data(), b.size() * sizeof(float)), 0);
  for (int64_t f = 6; f < 9; ++f) {
    for (int i = 0; i < kMarkers * 3; ++i) EXPECT_TRUE(std::isnan(take->frame(f)[i]));
  }
  ASSERT_EQ(gaps.size(), 1u);
  EXPECT_EQ(gaps[0].first, 6);
  EXPECT_EQ(gaps[0].reason, "dropped");

  // A second sink continues an interrupted recording at its end.
  StoreRecordingSink resumed(store.get(), *id, store->ListRecordings()->at(0).frames);
  ASSERT_TRUE(resumed.AppendGap(2, "restart").ok());
  EXPECT_EQ(store->ListRecordings()->at(0).frames, 13);

  // Errors come through.
  ASSERT_TRUE(store->SetRecordingState(*id, RecordingState::kStopped).ok());
  EXPECT_FALSE(sink.Append(a.data(), 6).ok());
  EXPECT_EQ(sink.frames(), 11);
}

}  // namespace
}  // namespace efase::store
