// Patterns of C3D and TRC files from other labs and tools that the readers must take: each file
// is made here the way the pattern was found (a file of ours with the one field or line
// changed), and the test asserts the values read and the warning given.

#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "devices/c3d_bytes.h"
#include "devices/c3d_parameters.h"
#include "devices/c3d_reader.h"
#include "devices/c3d_writer.h"
#include "devices/motion_file.h"
#include "devices/trc.h"

#include "tests/devices/take_fixtures.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

using ::testing::Contains;

constexpr size_t kBlock = 512;

std::string Bytes(const Take& take) {
  std::ostringstream out(std::ios::binary);
  EXPECT_TRUE(WriteC3d(out, take, {}, "ours.c3d").ok());
  return out.str();
}

uint16_t GetU16(const std::string& b, size_t at) {
  return static_cast<uint16_t>(static_cast<uint8_t>(b[at]) | static_cast<uint8_t>(b[at + 1]) << 8);
}
void PutU16(std::string& b, size_t at, uint16_t v) {
  b[at] = static_cast<char>(v & 0xFF);
  b[at + 1] = static_cast<char>(v >> 8);
}

// An Intel file of ours with its parameters changed by `edit`: the section parsed, edited,
// written again in its place. Header word 9 and POINT:DATA_START keep pointing at the data
// unless `edit` says otherwise (`keep_data_start` false leaves what the edit set).
template <typename Edit>
std::string WithParameters(const std::string& bytes, Edit edit, bool keep_data_start = true) {
  const size_t parameter_block = static_cast<uint8_t>(bytes[0]);
  const size_t data_block = GetU16(bytes, 16);
  const size_t start = (parameter_block - 1) * kBlock, end = (data_block - 1) * kBlock;
  const std::vector<uint8_t> section(bytes.begin() + static_cast<long>(start),
                                     bytes.begin() + static_cast<long>(end));
  Result<C3dParameters> p = ParseC3dParameters(section, C3dProcessor::kIntel, "ours.c3d", start);
  EXPECT_TRUE(p.ok()) << p.message();
  edit(*p);
  std::vector<uint8_t> out = SerializeC3dParameters(*p);
  const size_t new_data_block = parameter_block + out.size() / kBlock;
  if (keep_data_start) {
    p->SetInt("POINT", "DATA_START", {static_cast<int>(new_data_block)});
    out = SerializeC3dParameters(*p);
  }
  std::string file = bytes.substr(0, start);
  file.append(out.begin(), out.end());
  file += bytes.substr(end);
  PutU16(file, 16, static_cast<uint16_t>(new_data_block));
  return file;
}

Result<Take> Read(const std::string& bytes) {
  std::istringstream in(bytes, std::ios::binary);
  return ReadC3d(in, "lab.c3d");
}

// The one warning containing `part`, or a failure.
void ExpectWarning(const std::vector<std::string>& warnings, const std::string& part) {
  EXPECT_TRUE(std::any_of(warnings.begin(),
                          warnings.end(),
                          [&](const std::string& w) { return w.find(part) != std::string::npos; }))
      << "no warning with '" << part << "' among " << ::testing::PrintToString(warnings);
}

TEST(OtherLabs, StaleDataStartParameterGivesWayToTheHeader) {
  const Take want = MakeTake(6, 50, 1);
  const std::string ours = Bytes(want);
  const int data_block = GetU16(ours, 16);
  // Rewritten by a tool that moved the data and left POINT:DATA_START where it was before.
  const std::string file = WithParameters(
      ours, [&](C3dParameters& p) { p.SetInt("POINT", "DATA_START", {data_block + 6}); }, false);
  ASSERT_EQ(GetU16(file, 16), data_block) << "header word 9 is right";
  const Result<Take> got = Read(file);
  ASSERT_TRUE(got.ok()) << got.message();
  ExpectSameTake(want, *got);
  ExpectWarning(got->warnings,
                "POINT:DATA_START is " + std::to_string(data_block + 6) + ", header word 9 is " +
                    std::to_string(data_block) +
                    "; the declared 50 frames fit the file from block " +
                    std::to_string(data_block) + ", not from " + std::to_string(data_block + 6) +
                    ": using header word 9");
}

TEST(OtherLabs, PointUsedLargerThanTheHeaderCountGivesWayWhenTheDataSaysSo) {
  // USED 12, header word 2 = 11, LABELS and DESCRIPTIONS 11 entries; the frames fill the data
  // section with 11 points.
  const Take want = MakeTake(11, 340, 0);
  const std::string file =
      WithParameters(Bytes(want), [](C3dParameters& p) { p.SetInt("POINT", "USED", {12}); });
  ASSERT_EQ(GetU16(file, 2), 11);
  const Result<Take> got = Read(file);
  ASSERT_TRUE(got.ok()) << got.message();
  ExpectSameTake(want, *got);
  ExpectWarning(got->warnings,
                "POINT:USED is 12, header word 2 is 11; the declared 340 frames fill the data "
                "section with 11 points, not 12: using header word 2");

  // A short take, where 12 points would fit the last block's padding too: the labels side with
  // the header.
  const Take small = MakeTake(11, 4, 0);
  const Result<Take> short_got =
      Read(WithParameters(Bytes(small), [](C3dParameters& p) { p.SetInt("POINT", "USED", {12}); }));
  ASSERT_TRUE(short_got.ok()) << short_got.message();
  ExpectSameTake(small, *short_got);
  ExpectWarning(short_got->warnings, "using header word 2");
}

TEST(OtherLabs, PointUsedStillWinsWhereTheDataAgreesWithIt) {
  const Take want = MakeTake(5, 60, 0);
  std::string file = Bytes(want);
  PutU16(file, 2, 4);  // header word 2 wrong
  const Result<Take> got = Read(file);
  ASSERT_TRUE(got.ok()) << got.message();
  ExpectSameTake(want, *got);
  ExpectWarning(got->warnings, "POINT:USED is 5, header word 2 is 4; using POINT:USED");
}

TEST(OtherLabs, EventsInAGroupNamedEvents) {
  Take want = MakeTake(3, 120, 0);
  want.events = {{"Foot Strike", "Left", 0.25}, {"Foot Off", "Right", 0.5}};
  const std::string file = WithParameters(Bytes(want), [](C3dParameters& p) {
    for (C3dGroup& g : p.mutable_groups()) {
      if (g.name == "EVENT") g.name = "EVENTS";
    }
  });
  ASSERT_NE(file.find("EVENTS"), std::string::npos);
  const Result<Take> got = Read(file);
  ASSERT_TRUE(got.ok()) << got.message();
  ASSERT_EQ(got->events.size(), 2u);
  EXPECT_EQ(got->events[0].label, "Foot Strike");
  EXPECT_EQ(got->events[0].context, "Left");
  EXPECT_NEAR(got->events[0].time_s, 0.25, 1e-6);
  EXPECT_EQ(got->events[1].label, "Foot Off");
  EXPECT_NEAR(got->events[1].time_s, 0.5, 1e-6);
  ExpectWarning(got->warnings, "events read from group EVENTS");
}

TEST(OtherLabs, OnlyARotationGroupIsRefusedNamingIt) {
  // No points, no analog, 340 frames: the data is a vendor's ROTATION group.
  const Take take = MakeTake(1, 340, 0);
  std::string file = WithParameters(Bytes(take), [](C3dParameters& p) {
    p.SetInt("POINT", "USED", {0});
    p.SetStrings("POINT", "LABELS", {});
    p.SetInt("ROTATION", "USED", {4});
    p.SetInt("ROTATION", "DATA_START", {3});
    p.SetFloat("ROTATION", "RATE", {120});
  });
  PutU16(file, 2, 0);
  std::istringstream in(file, std::ios::binary);
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::Open(in, "rotation.c3d");
  ASSERT_TRUE(reader.ok()) << reader.message();  // inspect describes it
  EXPECT_EQ((*reader)->info().frames, 340);
  ExpectWarning((*reader)->info().warnings, "their data is in group ROTATION");
  EXPECT_THAT(Read(file),
              FailsWith("lab.c3d: 340 frames with no points and no analog channels; "
                        "their data is in group ROTATION, which efase does not carry; "
                        "nothing to read"));
  // Converting it is refused before anything is written.
  const auto dir = testing::CreateTestDir();
  const std::string path = (dir / "rotation.c3d").string();
  std::ofstream(path, std::ios::binary) << file;
  EXPECT_THAT(ReadMotionFile(path), FailsWith("group ROTATION"));
}

TEST(OtherLabs, RepeatedLabelsAreWrittenToTrcUnique) {
  Take take = MakeTake(4, 10, 0);
  take.layout.names = {"RKNE", "LKNE", "RKNE", "RKNE_2"};
  std::vector<std::string> names = take.layout.names;
  EXPECT_EQ(MakeNamesUnique(names),
            (std::vector<std::string>{"marker name 'RKNE' repeats; marker 3 is 'RKNE_3'"}));
  EXPECT_EQ(names, (std::vector<std::string>{"RKNE", "LKNE", "RKNE_3", "RKNE_2"}));
  // As many repeats as a C3D file can label, made unique in one pass.
  std::vector<std::string> many(65535, "M");
  ASSERT_EQ(MakeNamesUnique(many).size(), 1u);
  EXPECT_EQ(std::set<std::string>(many.begin(), many.end()).size(), many.size());
  EXPECT_EQ(many[1], "M_2");
  EXPECT_EQ(many.back(), "M_65535");

  // A C3D file with the repeat, as 14 of the files tried had: C3D keeps it, TRC makes it unique.
  std::istringstream in(Bytes(take), std::ios::binary);
  Result<Take> read = ReadC3d(in, "repeats.c3d");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_EQ(read->layout.names, take.layout.names);
  std::ostringstream trc;
  std::vector<std::string> notes;
  ASSERT_TRUE(WriteTrc(trc, *read, "repeats.trc", &notes).ok());
  EXPECT_THAT(notes, Contains("marker name 'RKNE' repeats; marker 3 is 'RKNE_3'"));
  std::istringstream back(trc.str());
  Result<Take> again = ReadTrc(back, "repeats.trc");
  ASSERT_TRUE(again.ok()) << again.message();
  Take unique = *read;
  unique.layout.names = names;
  ExpectSameTake(unique, *again);
}

// A TRC file of ours (four markers, ten frames) as text, to change line by line.
std::string TrcText(const Take& take) {
  std::ostringstream out;
  EXPECT_TRUE(WriteTrc(out, take, "lab.trc").ok());
  return out.str();
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::string Joined(const std::vector<std::string>& lines) {
  std::string text;
  for (const std::string& l : lines) text += l + "\n";
  return text;
}

Result<Take> ReadTrcText(const std::string& text) {
  std::istringstream in(text);
  return ReadTrc(in, "lab.trc");
}

TEST(OtherLabs, TrcWithAnEmptyCoordinateLabelsLine) {
  const Take want = MakeTake(4, 10, 0);
  std::vector<std::string> lines = Lines(TrcText(want));
  ASSERT_EQ(lines[4].substr(0, 4), "\t\tX1");
  lines[4] = "";
  const Result<Take> got = ReadTrcText(Joined(lines));
  ASSERT_TRUE(got.ok()) << got.message();
  ExpectSameTake(want, *got);
  ExpectWarning(got->warnings, "line 5 has no coordinate labels");
}

TEST(OtherLabs, TrcDeclaringMoreFramesThanItHas) {
  const Take want = MakeTake(4, 73, 0);
  std::vector<std::string> lines = Lines(TrcText(want));
  std::string& values = lines[2];  // DataRate CameraRate NumFrames ...
  std::vector<std::string> fields;
  std::istringstream split(values);
  for (std::string f; std::getline(split, f, '\t');) fields.push_back(f);
  ASSERT_EQ(fields[2], "73");
  fields[2] = "900";
  values.clear();
  for (size_t i = 0; i < fields.size(); ++i) values += (i ? "\t" : "") + fields[i];
  const Result<Take> got = ReadTrcText(Joined(lines));
  ASSERT_TRUE(got.ok()) << got.message();
  EXPECT_EQ(got->frames(), 73);
  ExpectSameTake(want, *got);
  ExpectWarning(got->warnings, "NumFrames says 900 but the file has 73 rows; read the 73 there");
}

TEST(OtherLabs, CommaSeparatedTrcIsRead) {
  const Take want = MakeTake(4, 10, 0);
  std::string text = TrcText(want);
  std::replace(text.begin(), text.end(), '\t', ',');
  ASSERT_EQ(text.rfind("PathFileType,4,", 0), 0u);
  const Result<Take> got = ReadTrcText(text);
  ASSERT_TRUE(got.ok()) << got.message();
  ExpectSameTake(want, *got);
  ExpectWarning(got->warnings, "the file is comma-separated");
}

}  // namespace
}  // namespace efase::devices
