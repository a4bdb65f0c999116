#pragma once

// Takes and layouts for the store's tests, and what they share (engines.h).

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "store/store.h"
#include "tests/support/engines.h"

namespace efase::store {

// The store at `path` (a file or a postgresql:// URL); fails the test and returns null on an error.
inline std::unique_ptr<Store> OpenOrDie(const std::string& path) {
  Result<std::unique_ptr<Store>> store = Store::Open(path);
  EXPECT_TRUE(store.ok()) << store.message();
  return store.ok() ? std::move(*store) : nullptr;
}

// Markers "M0", "M1", ... with roles cycling face, rigid, unreliable, unknown.
inline devices::MarkerLayout MakeLayout(int markers, const std::string& prefix = "M") {
  devices::MarkerLayout layout;
  for (int m = 0; m < markers; ++m) {
    layout.names.push_back(prefix + std::to_string(m));
    layout.roles.push_back(static_cast<devices::MarkerRole>((m + 1) % 4));
  }
  return layout;
}

// Sample `i` of a take made with `seed`: distinct small integers (exact in float), every 11th
// sample missing, and a few odd bit patterns (a NaN with a payload, -0, a denormal).
inline float SampleValue(int64_t seed, size_t i) {
  if (i % 11 == 5) return std::numeric_limits<float>::quiet_NaN();
  if (i == 7) {
    const uint32_t payload_nan = 0x7fc12345;
    float v;
    std::memcpy(&v, &payload_nan, sizeof(v));
    return v;
  }
  if (i == 8) return -0.0f;
  if (i == 9) return std::numeric_limits<float>::denorm_min();
  return static_cast<float>((static_cast<int64_t>(i) * 37 + seed * 1009) % 1000003) * 0.25f;
}

inline void FillSamples(FloatBuffer& xyz, size_t size, int64_t seed) {
  xyz.resize(size);
  for (size_t i = 0; i < size; ++i) xyz[i] = SampleValue(seed, i);
}

// A raw take: metadata in every field, `markers` × `frames` samples, two edits, an attachment,
// two log lines (one without a time).
inline TakeRecord MakeRawTake(const std::string& id,
                              int markers,
                              int64_t frames,
                              int64_t seed = 1) {
  TakeRecord take;
  take.meta.id = id;
  take.meta.actor = "ana";
  take.meta.session = "2026-12-13";
  take.meta.sentence_id = "s001";
  take.meta.text = "The birch canoe slid on the smooth planks. (\"é\")";
  take.meta.emotion = devices::Emotion::kHappy;
  take.meta.rate_hz = 119.88;
  take.meta.start_time = "2026-12-13T10:15:00Z";
  take.meta.source_path = "/capture/" + id + ".c3d";
  take.content_hash = "hash-" + id;
  take.first_frame = 17;
  take.raw_layout = MakeLayout(markers, "R");
  FillSamples(take.raw, static_cast<size_t>(frames) * markers * 3, seed);
  if (frames > 3 && markers > 1) {
    take.edits.push_back({EditKind::kSplineFill, 1, -1, 0, 2});
    take.edits.push_back({EditKind::kSwapRepaired, 0, 1, 1, 3});
  }
  take.attachments.push_back(
      {AttachmentKind::kAlignment, id + ".lab", {'0', ' ', 'p', 'a', 'u', '\n', 0, 255}});
  take.log.push_back({"2026-12-13T10:16:00Z", "import", "read " + id + ".c3d"});
  take.log.push_back({"", "note", "no time given"});
  return take;
}

// MakeRawTake, cleaned against a database layout of `database_markers` markers.
inline TakeRecord MakeCleanTake(
    const std::string& id, int markers, int database_markers, int64_t frames, int64_t seed = 1) {
  TakeRecord take = MakeRawTake(id, markers, frames, seed);
  take.state = TakeState::kClean;
  FillSamples(take.clean, static_cast<size_t>(frames) * database_markers * 3, seed + 7);
  for (int64_t f = 0; f < frames; ++f) {
    HeadPose pose;
    const double a = 0.001 * static_cast<double>(f);
    pose.q = {std::cos(a), std::sin(a), 0.0, 1e-300};
    pose.t = {static_cast<double>(f), -1.0 / 3.0, std::numeric_limits<double>::quiet_NaN()};
    take.poses.push_back(pose);
  }
  take.edits.push_back({EditKind::kExcluded, 0, -1, 0, 0});
  take.edits.push_back({EditKind::kPoseInterpolated, -1, -1, 1, 2});
  take.attachments.push_back({AttachmentKind::kAudio, id + ".wav", {}});
  return take;
}

// Same bits, NaN payloads included.
inline bool SameBits(const FloatBuffer& a, const FloatBuffer& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
}

inline bool SameBits(const std::vector<HeadPose>& a, const std::vector<HeadPose>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (std::memcmp(a[i].q.data(), b[i].q.data(), sizeof(a[i].q)) != 0) return false;
    if (std::memcmp(a[i].t.data(), b[i].t.data(), sizeof(a[i].t)) != 0) return false;
  }
  return true;
}

inline void ExpectSameMeta(const devices::TakeMetadata& want, const devices::TakeMetadata& got) {
  EXPECT_EQ(got.id, want.id);
  EXPECT_EQ(got.actor, want.actor);
  EXPECT_EQ(got.session, want.session);
  EXPECT_EQ(got.sentence_id, want.sentence_id);
  EXPECT_EQ(got.text, want.text);
  EXPECT_EQ(got.emotion, want.emotion);
  EXPECT_EQ(got.rate_hz, want.rate_hz);
  EXPECT_EQ(got.start_time, want.start_time);
  EXPECT_EQ(got.source_path, want.source_path);
}

inline void ExpectSameLayout(const devices::MarkerLayout& want, const devices::MarkerLayout& got) {
  EXPECT_EQ(got.names, want.names);
  EXPECT_EQ(got.roles, want.roles);
}

// Every field as written; log entries without a time got one.
inline void ExpectSameRecord(const TakeRecord& want, const TakeRecord& got) {
  ExpectSameMeta(want.meta, got.meta);
  EXPECT_EQ(got.content_hash, want.content_hash);
  EXPECT_EQ(got.state, want.state);
  EXPECT_EQ(got.first_frame, want.first_frame);
  ExpectSameLayout(want.raw_layout, got.raw_layout);
  EXPECT_TRUE(SameBits(want.raw, got.raw)) << "raw frames differ";
  EXPECT_TRUE(SameBits(want.clean, got.clean)) << "clean frames differ";
  EXPECT_TRUE(SameBits(want.poses, got.poses)) << "poses differ";
  ASSERT_EQ(got.edits.size(), want.edits.size());
  for (size_t i = 0; i < want.edits.size(); ++i) {
    EXPECT_EQ(got.edits[i].kind, want.edits[i].kind) << i;
    EXPECT_EQ(got.edits[i].marker, want.edits[i].marker) << i;
    EXPECT_EQ(got.edits[i].other_marker, want.edits[i].other_marker) << i;
    EXPECT_EQ(got.edits[i].first, want.edits[i].first) << i;
    EXPECT_EQ(got.edits[i].last, want.edits[i].last) << i;
  }
  ASSERT_EQ(got.attachments.size(), want.attachments.size());
  for (size_t i = 0; i < want.attachments.size(); ++i) {
    EXPECT_EQ(got.attachments[i].kind, want.attachments[i].kind);
    EXPECT_EQ(got.attachments[i].name, want.attachments[i].name);
    EXPECT_EQ(got.attachments[i].bytes, want.attachments[i].bytes);
  }
  ASSERT_EQ(got.log.size(), want.log.size());
  for (size_t i = 0; i < want.log.size(); ++i) {
    if (!want.log[i].time.empty()) {
      EXPECT_EQ(got.log[i].time, want.log[i].time);
    } else {
      EXPECT_EQ(got.log[i].time.size(), 20u) << got.log[i].time;
    }
    EXPECT_EQ(got.log[i].step, want.log[i].step);
    EXPECT_EQ(got.log[i].message, want.log[i].message);
  }
}

}  // namespace efase::store
