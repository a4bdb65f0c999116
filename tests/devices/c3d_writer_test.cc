#include "devices/c3d_writer.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "devices/c3d_reader.h"

#include "tests/devices/take_fixtures.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

using efase::testing::CreateTestDir;
using efase::testing::LoadExpected;
using efase::testing::SharedDataDir;

Take WriteAndRead(const Take& take, const C3dWriteOptions& options = {}) {
  std::stringstream buffer(std::ios::in | std::ios::out | std::ios::binary);
  const Status written = WriteC3d(buffer, take, options, "mem.c3d");
  EXPECT_TRUE(written.ok()) << written.message();
  Result<Take> back = ReadC3d(buffer, "mem.c3d");
  EXPECT_TRUE(back.ok()) << back.message();
  return back.ok() ? std::move(back).value() : Take{};
}

std::vector<std::string> ReadableSharedFiles() {
  std::vector<std::string> files;
  const nlohmann::json expected = LoadExpected("c3d");
  for (const auto& [name, value] : expected.items()) {
    if (!value.value("error", false)) files.push_back(name);
  }
  return files;
}

TEST(C3dWriter, FloatRoundTripKeepsEverySharedFileExactly) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  for (const std::string& file : ReadableSharedFiles()) {
    SCOPED_TRACE(file);
    Result<Take> take = ReadC3dFile((SharedDataDir() / "c3d" / file).string());
    ASSERT_TRUE(take.ok()) << take.message();
    const Take back = WriteAndRead(*take);
    ExpectSameTake(*take, back);
    ExpectSameAnalog(take->analog, back.analog, 0.0f);
    ASSERT_EQ(back.events.size(), take->events.size());
    for (size_t i = 0; i < back.events.size(); ++i) {
      EXPECT_EQ(back.events[i].label, take->events[i].label);
      EXPECT_EQ(back.events[i].context, take->events[i].context);
      EXPECT_FLOAT_EQ(back.events[i].time_s, take->events[i].time_s);
    }
  }
}

TEST(C3dWriter, IntRoundTripStaysWithinHalfAStep) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  for (const char* file : {"walking2.c3d", "Vicon.c3d", "Eb015pi.c3d"}) {
    SCOPED_TRACE(file);
    Result<Take> take = ReadC3dFile((SharedDataDir() / "c3d" / file).string());
    ASSERT_TRUE(take.ok()) << take.message();
    C3dWriteOptions options;
    options.float_storage = false;
    const Take back = WriteAndRead(*take, options);
    ASSERT_EQ(back.xyz.size(), take->xyz.size());
    float max_abs = 0;
    for (float v : take->xyz) {
      if (!std::isnan(v)) max_abs = std::max(max_abs, std::abs(v));
    }
    const float half_step = max_abs / 32000 / 2 * 1.001f;
    for (size_t i = 0; i < back.xyz.size(); ++i) {
      if (std::isnan(take->xyz[i])) {
        ASSERT_TRUE(std::isnan(back.xyz[i])) << "sample " << i;
      } else {
        // Half a step, plus the float rounding of steps × scale.
        ASSERT_NEAR(back.xyz[i], take->xyz[i], half_step + 2.5e-7f * std::abs(take->xyz[i]))
            << "sample " << i;
      }
    }
    EXPECT_EQ(back.layout.names, take->layout.names);
    // Analog: within half a step of each channel's own scale.
    float analog_max = 0;
    for (float v : take->analog.samples) analog_max = std::max(analog_max, std::abs(v));
    ExpectSameAnalog(take->analog, back.analog, analog_max / 32000);
  }
}

TEST(C3dWriter, IntStorageRejectsCoordinateOutsideTheScale) {
  Take take = MakeTake(2, 3, 0);
  take.xyz[0] = 1e6f;
  C3dWriteOptions options;
  options.float_storage = false;
  options.int_scale = 0.1;
  std::stringstream out;
  const Status s = WriteC3d(out, take, options, "big.c3d");
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("does not fit")) << s.message();
}

TEST(C3dWriter, MoreThan255PointsGoToLabels2) {
  const Take take = MakeTake(600, 4, 0);
  std::stringstream buffer;
  ASSERT_TRUE(WriteC3d(buffer, take, {}, "many.c3d").ok());
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::Open(buffer, "many.c3d");
  ASSERT_TRUE(reader.ok()) << reader.message();
  EXPECT_EQ((*reader)->parameters().Strings("POINT", "LABELS").size(), 255u);
  EXPECT_EQ((*reader)->parameters().Strings("POINT", "LABELS2").size(), 255u);
  EXPECT_EQ((*reader)->parameters().Strings("POINT", "LABELS3").size(), 90u);
  const Take back = WriteAndRead(take);
  ExpectSameTake(take, back);
}

TEST(C3dWriter, MoreThan255AnalogChannelsChainScaleAndOffset) {
  const Take take = MakeTake(2, 3, 300);
  for (bool float_storage : {true, false}) {
    C3dWriteOptions options;
    options.float_storage = float_storage;
    const Take back = WriteAndRead(take, options);
    ExpectSameAnalog(take.analog, back.analog, float_storage ? 0.0f : 1.0f / 32000);
  }
}

TEST(C3dWriter, LongLabelsSplitByRecordSize) {
  Take take = MakeTake(200, 2, 0);
  for (std::string& name : take.layout.names) name += std::string(200, '_');
  const Take back = WriteAndRead(take);
  EXPECT_EQ(back.layout.names, take.layout.names);
}

TEST(C3dWriter, RejectsMoreThan255Events) {
  Take take = MakeTake(1, 2, 0);
  take.events.assign(256, Event{"E", "General", 0.0});
  std::stringstream out;
  const Status s = WriteC3d(out, take, {}, "events.c3d");
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("256 events")) << s.message();
}

TEST(C3dWriter, MoreThan65535FramesUseTrialFields) {
  Take take = MakeTake(1, 70000, 1);
  take.first_frame = 65000;  // the last frame number needs the TRIAL fields' high word
  std::stringstream buffer;
  ASSERT_TRUE(WriteC3d(buffer, take, {}, "long.c3d").ok());
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::Open(buffer, "long.c3d");
  ASSERT_TRUE(reader.ok()) << reader.message();
  EXPECT_EQ((*reader)->info().frames, 70000);
  EXPECT_EQ((*reader)->info().first_frame, 65000);
  const Take back = WriteAndRead(take);
  ExpectSameTake(take, back);
  ExpectSameAnalog(take.analog, back.analog, 0.0f);
}

// The bytes of `take` as our writer writes it, with the records named in `hide` renamed so the
// reader does not find them, and header words 4-5 (first and last frame) set.
std::string Rewritten(const Take& take,
                      const std::vector<std::string>& hide,
                      uint16_t first,
                      uint16_t last) {
  std::stringstream buffer;
  EXPECT_TRUE(WriteC3d(buffer, take, {}, "t.c3d").ok());
  std::string bytes = buffer.str();
  for (const std::string& name : hide) {
    const size_t at = bytes.find(name, 512);
    EXPECT_NE(at, std::string::npos) << name;
    bytes[at] = 'X';
  }
  bytes[6] = static_cast<char>(first & 0xFF);
  bytes[7] = static_cast<char>(first >> 8);
  bytes[8] = static_cast<char>(last & 0xFF);
  bytes[9] = static_cast<char>(last >> 8);
  return bytes;
}

C3dInfo OpenInfo(const std::string& bytes) {
  std::istringstream in(bytes, std::ios::binary);
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::Open(in, "t.c3d");
  EXPECT_TRUE(reader.ok()) << reader.message();
  return reader.ok() ? (*reader)->info() : C3dInfo{};
}

TEST(C3dReader, LongFramesGiveTheCountWhenPointFramesSaturated) {
  // Over 65535 frames without TRIAL fields: POINT:FRAMES says 65535, LONG_FRAMES the count.
  const std::string bytes =
      Rewritten(MakeTake(1, 70000, 0), {"ACTUAL_START_FIELD", "ACTUAL_END_FIELD"}, 1, 65535);
  EXPECT_EQ(OpenInfo(bytes).frames, 70000);
}

TEST(C3dReader, PointFramesWinsOverTheHeaderRange) {
  // The header's words 4-5 are the capture's frame numbers, not the count: a trimmed trial may
  // keep them while POINT:FRAMES gives what the file holds.
  const std::string bytes =
      Rewritten(MakeTake(2, 200, 0), {"ACTUAL_START_FIELD", "ACTUAL_END_FIELD"}, 1, 500);
  const C3dInfo info = OpenInfo(bytes);
  EXPECT_EQ(info.frames, 200);
  ASSERT_FALSE(info.warnings.empty());
  EXPECT_THAT(info.warnings.back(), HasSubstr("using POINT:FRAMES")) << info.warnings.back();
}

TEST(C3dReader, ReadsInt16CountsAbove32767AsUnsigned) {
  // 40000 frames: POINT:FRAMES is the int16 word 0x9C40 (negative when read signed).
  const std::string bytes =
      Rewritten(MakeTake(1, 40000, 0), {"ACTUAL_START_FIELD", "ACTUAL_END_FIELD"}, 30001, 65535);
  const C3dInfo info = OpenInfo(bytes);
  EXPECT_EQ(info.frames, 40000);
  EXPECT_EQ(info.first_frame, 30001);
}

TEST(C3dReader, FallsBackToACountTheFileHoldsAndSaysSo) {
  // TRIAL claims frames 1..200 while POINT:FRAMES and the data have 100.
  Take take = MakeTake(1, 100, 0);
  std::stringstream buffer;
  ASSERT_TRUE(WriteC3d(buffer, take, {}, "t.c3d").ok());
  std::string bytes = buffer.str();
  const size_t end = bytes.find("ACTUAL_END_FIELD", 512) + 16 + 2 + 3;
  bytes[end] = static_cast<char>(200);
  bytes[end + 1] = 0;
  // POINT:FRAMES (100) is first in line and fits: TRIAL's disagreement is only noted.
  EXPECT_EQ(OpenInfo(bytes).frames, 100);
}

TEST(C3dReader, AnalogOnlyFilesRoundTrip) {
  Take take = MakeTake(0, 0, 2);
  take.analog.samples.assign(3 * 4 * 2, 0.5f);  // 3 frames of 4 samples, 2 channels
  ASSERT_EQ(take.frames(), 3);
  const Take back = WriteAndRead(take);
  EXPECT_EQ(back.frames(), 3);
  ExpectSameAnalog(take.analog, back.analog, 0.0f);
  C3dWriteOptions int_storage;
  int_storage.float_storage = false;
  EXPECT_EQ(WriteAndRead(take, int_storage).frames(), 3);
}

TEST(C3dWriter, IntStorageOfAnEmptyTakeWithAnalogChannels) {
  // No frames at all, two channels: nothing to scale, nothing read out of bounds.
  Take take = MakeTake(1, 0, 2);
  C3dWriteOptions options;
  options.float_storage = false;
  const Take back = WriteAndRead(take, options);
  EXPECT_EQ(back.frames(), 0);
}

TEST(C3dWriter, RejectsNonAsciiLabels) {
  Take take = MakeTake(2, 2, 0);
  take.layout.names[0] = "l\xc3\xa8vre";
  std::stringstream out;
  const Status s = WriteC3d(out, take, {}, "utf8.c3d");
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("not printable ASCII")) << s.message();
}

TEST(C3dWriter, RejectsEventsThatDoNotFitOneRecord) {
  Take take = MakeTake(1, 2, 0);
  take.events.assign(255, Event{std::string(130, 'e'), "General", 0.0});
  std::stringstream out;
  const Status s = WriteC3d(out, take, {}, "events.c3d");
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("do not fit one C3D parameter")) << s.message();
}

TEST(C3dWriter, TagsRoundTripThroughTheEfaseGroup) {
  Take take = MakeTake(3, 5, 0);
  take.meta.id = "s001_happy";
  take.meta.actor = "actress A";
  take.meta.session = "2026-12-13";
  take.meta.sentence_id = "s001";
  take.meta.text = std::string(300, 'a') + " long sentence, with UTF-8: caf\xc3\xa9";
  take.meta.emotion = Emotion::kHappy;
  take.meta.start_time = "2026-12-13T10:15:00Z";
  const Take back = WriteAndRead(take);
  EXPECT_EQ(back.meta.id, take.meta.id);
  EXPECT_EQ(back.meta.actor, take.meta.actor);
  EXPECT_EQ(back.meta.session, take.meta.session);
  EXPECT_EQ(back.meta.sentence_id, take.meta.sentence_id);
  EXPECT_EQ(back.meta.text, take.meta.text);
  EXPECT_EQ(back.meta.emotion, Emotion::kHappy);
  EXPECT_EQ(back.meta.start_time, take.meta.start_time);
}

TEST(C3dWriter, EventsRoundTrip) {
  Take take = MakeTake(2, 100, 0);
  take.events = {{"Foot Strike", "Left", 0.25}, {"Slate", "General", 0.5}};
  const Take back = WriteAndRead(take);
  ASSERT_EQ(back.events.size(), 2u);
  EXPECT_EQ(back.events[0].label, "Foot Strike");
  EXPECT_EQ(back.events[0].context, "Left");
  EXPECT_FLOAT_EQ(back.events[1].time_s, 0.5);
}

TEST(C3dWriter, WritesAFileOnANonAsciiPath) {
  const Take take = MakeTake(4, 10, 2);
  const std::string path = (CreateTestDir() / "prise \xc3\xa9t\xc3\xa9.c3d").string();
  ASSERT_TRUE(WriteC3dFile(path, take).ok());
  Result<Take> back = ReadC3dFile(path);
  ASSERT_TRUE(back.ok()) << back.message();
  ExpectSameTake(take, *back);
}

TEST(C3dWriter, RejectsLabelLongerThan255) {
  Take take = MakeTake(2, 2, 0);
  take.layout.names[1] = std::string(300, 'x');
  std::stringstream out;
  const Status s = WriteC3d(out, take, {}, "long_label.c3d");
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("longer than 255")) << s.message();
}

TEST(C3dWriter, RejectsInconsistentTake) {
  Take take = MakeTake(2, 2, 0);
  take.xyz.pop_back();
  std::stringstream out;
  const Status s = WriteC3d(out, take, {}, "ragged.c3d");
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("ragged.c3d")) << s.message();
}

}  // namespace
}  // namespace efase::devices
