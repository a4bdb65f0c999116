#include "devices/c3d_reader.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "devices/c3d_bytes.h"
#include "devices/c3d_writer.h"

#include "tests/devices/take_fixtures.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

using efase::testing::LoadExpected;
using efase::testing::SharedDataDir;
using nlohmann::json;

// EXPECTED.json gives values to 4 decimals.
void ExpectSample(const json& want, const float* got, const std::string& where) {
  if (want.is_null()) {
    EXPECT_TRUE(std::isnan(got[0]) && std::isnan(got[1]) && std::isnan(got[2]))
        << where << ": expected missing, got " << got[0] << " " << got[1] << " " << got[2];
    return;
  }
  for (int k = 0; k < 3; ++k) {
    const double w = want[k].get<double>();
    EXPECT_NEAR(got[k], w, 1e-3 + 1e-6 * std::abs(w)) << where << " axis " << k;
  }
}

class SharedC3dFile : public ::testing::TestWithParam<std::string> {};

TEST_P(SharedC3dFile, MatchesExpected) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::string file = GetParam();
  const json want = LoadExpected("c3d")[file];
  const std::string path = (SharedDataDir() / "c3d" / file).string();
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::OpenFile(path);
  if (want.value("error", false)) {
    ASSERT_FALSE(reader.ok());
    EXPECT_THAT(reader.message(), HasSubstr(file)) << reader.message();
    return;
  }
  ASSERT_TRUE(reader.ok()) << reader.message();
  const C3dInfo& info = (*reader)->info();
  EXPECT_EQ(C3dProcessorName(info.processor), want["processor"].get<std::string>());
  EXPECT_EQ(info.float_storage ? "float" : "int", want["storage"].get<std::string>());
  EXPECT_EQ(info.points, want["points"].get<int>());
  EXPECT_EQ(info.frames, want["frames"].get<int64_t>());
  EXPECT_EQ(info.first_frame, want["first_frame"].get<int64_t>());
  EXPECT_NEAR(info.rate_hz, want["rate"].get<double>(), 1e-4);
  EXPECT_EQ(info.analog_channels, want["analog_channels"].get<int>());
  EXPECT_EQ(info.labels, want["labels"].get<std::vector<std::string>>());
  FloatBuffer xyz;
  for (const auto& [frame, points] : want["samples"].items()) {
    const int64_t f = std::stoll(frame);
    ASSERT_TRUE((*reader)->ReadPoints(f, 1, xyz).ok());
    ASSERT_EQ(xyz.size(), 3 * points.size());
    for (size_t m = 0; m < points.size(); ++m) {
      ExpectSample(
          points[m], &xyz[3 * m], file + " frame " + frame + " point " + std::to_string(m));
    }
  }
}

std::vector<std::string> SharedFiles() {
  std::vector<std::string> files;
  if (!efase::testing::SharedDataDirIfPresent()) return files;  // no case without the files
  const json expected = LoadExpected("c3d");
  for (const auto& [name, value] : expected.items()) files.push_back(name);
  return files;
}

std::string TestName(const ::testing::TestParamInfo<std::string>& info) {
  std::string name;
  for (char c : info.param) name += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return name;
}

GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(SharedC3dFile);
INSTANTIATE_TEST_SUITE_P(C3dReader, SharedC3dFile, ::testing::ValuesIn(SharedFiles()), TestName);

TEST(C3dReader, EverySharedFileIsListed) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  size_t c3d_files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(SharedDataDir() / "c3d")) {
    if (entry.path().extension() == ".c3d") ++c3d_files;
  }
  EXPECT_EQ(c3d_files, SharedFiles().size());
}

// The bytes of `take` written by our writer, to corrupt in the rejection tests.
std::string Bytes(const Take& take) {
  std::ostringstream out(std::ios::binary);
  EXPECT_TRUE(WriteC3d(out, take, {}, "small.c3d").ok());
  return out.str();
}

std::string SmallFile(int markers = 3, int64_t frames = 10, int channels = 2) {
  return Bytes(MakeTake(markers, frames, channels));
}

Status OpenBytes(const std::string& bytes, const std::string& name = "bad.c3d") {
  std::istringstream in(bytes, std::ios::binary);
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::Open(in, name);
  if (!reader.ok()) return reader.status();
  // Opening is not enough: every frame must decode too.
  FloatBuffer xyz, analog;
  EFASE_RETURN_IF_ERROR((*reader)->ReadPoints(0, (*reader)->info().frames, xyz));
  return (*reader)->ReadAnalog(0, (*reader)->info().frames, analog);
}

void ExpectRejected(const std::string& bytes, const std::string& needle) {
  const Status s = OpenBytes(bytes);
  ASSERT_FALSE(s.ok()) << "expected an error containing '" << needle << "'";
  EXPECT_THAT(s.message(), HasSubstr("bad.c3d")) << s.message();
  EXPECT_THAT(s.message(), HasSubstr(needle)) << s.message();
  EXPECT_EQ(s.message().find('\n'), std::string::npos) << "one line: " << s.message();
}

void PutU16(std::string& bytes, size_t at, uint16_t v) {
  bytes[at] = static_cast<char>(v & 0xFF);
  bytes[at + 1] = static_cast<char>(v >> 8);
}

// The byte offset of parameter GROUP:NAME's record in an Intel file we wrote.
size_t RecordOffset(const std::string& bytes, const std::string& name) {
  const size_t at = bytes.find(name, 512);
  EXPECT_NE(at, std::string::npos) << name;
  return at - 2;
}

TEST(C3dReader, Nominal) {
  const Take want = MakeTake(5, 40, 3);
  std::ostringstream out(std::ios::binary);
  ASSERT_TRUE(WriteC3d(out, want, {}, "small.c3d").ok());
  std::istringstream in(out.str(), std::ios::binary);
  Result<Take> got = ReadC3d(in, "small.c3d");
  ASSERT_TRUE(got.ok()) << got.message();
  ExpectSameTake(want, *got);
  ExpectSameAnalog(want.analog, got->analog, 0.0f);
}

TEST(C3dReader, ReadsAFrameRangeAloneEqualToTheWholeRead) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::string path = (SharedDataDir() / "c3d" / "walking2.c3d").string();
  Result<Take> whole = ReadC3dFile(path);
  ASSERT_TRUE(whole.ok()) << whole.message();
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::OpenFile(path);
  ASSERT_TRUE(reader.ok());
  FloatBuffer part, analog;
  ASSERT_TRUE((*reader)->ReadPoints(600, 77, part).ok());
  ASSERT_TRUE((*reader)->ReadAnalog(600, 77, analog).ok());
  const int m = whole->markers();
  ASSERT_EQ(part.size(), size_t(77 * m * 3));
  for (size_t i = 0; i < part.size(); ++i) {
    const float w = whole->xyz[600 * m * 3 + i];
    ASSERT_TRUE(std::isnan(w) ? std::isnan(part[i]) : part[i] == w) << i;
  }
  const size_t per_frame = size_t(whole->analog.samples_per_frame * whole->analog.channels());
  for (size_t i = 0; i < analog.size(); ++i) {
    ASSERT_EQ(analog[i], whole->analog.samples[600 * per_frame + i]) << i;
  }
}

TEST(C3dReader, AnalogChannelsApplyScaleOffsetAndGenScale) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  // Vicon.c3d: 38 channels at 20 samples per frame (2000 Hz).
  Result<Take> take = ReadC3dFile((SharedDataDir() / "c3d" / "Vicon.c3d").string());
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->analog.channels(), 38);
  EXPECT_EQ(take->analog.samples_per_frame, 20);
  EXPECT_FLOAT_EQ(static_cast<float>(take->analog.rate_hz), 2000.0f);
  EXPECT_EQ(take->analog.num_samples(), take->frames() * 20);
}

TEST(C3dReader, DecodesVaxFloats) {
  // VAX F_floating 1.0 is stored as bytes 80 40 00 00; -2.5 as 20 C1 00 00; 0 as zeros.
  auto dec = [](uint8_t b0, uint8_t b1, uint8_t b2, uint8_t b3) {
    const uint8_t bytes[4] = {b0, b1, b2, b3};
    return c3d::LoadF32(bytes, C3dProcessor::kDec);
  };
  EXPECT_EQ(dec(0x80, 0x40, 0, 0), 1.0f);
  EXPECT_EQ(dec(0x20, 0xC1, 0, 0), -2.5f);
  EXPECT_EQ(dec(0, 0, 0, 0), 0.0f);
  EXPECT_EQ(dec(0x80, 0x00, 0, 0), std::ldexp(1.0f, -128));  // smallest exponent: subnormal
}

TEST(C3dReader, TheThreeProcessorTypesGiveTheSameSamples) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  // The same trial stored by an Intel, a DEC and a MIPS machine, in both storages.
  Result<Take> ref = ReadC3dFile((SharedDataDir() / "c3d" / "Eb015pr.c3d").string());
  ASSERT_TRUE(ref.ok());
  for (const char* file :
       {"Eb015vr.c3d", "Eb015sr.c3d", "Eb015pi.c3d", "Eb015vi.c3d", "Eb015si.c3d"}) {
    SCOPED_TRACE(file);
    Result<Take> other = ReadC3dFile((SharedDataDir() / "c3d" / file).string());
    ASSERT_TRUE(other.ok()) << other.message();
    ASSERT_EQ(other->xyz.size(), ref->xyz.size());
    EXPECT_EQ(other->layout.names, ref->layout.names);
    for (size_t i = 0; i < ref->xyz.size(); ++i) {
      if (std::isnan(ref->xyz[i])) {
        ASSERT_TRUE(std::isnan(other->xyz[i])) << i;
      } else {
        ASSERT_NEAR(other->xyz[i], ref->xyz[i], 0.05) << i;  // int storage: 1/12 mm steps
      }
    }
  }
}

// Reads `bytes` whole, expecting success and a warning containing `warning`.
Take ExpectReadWithWarning(const std::string& bytes, const std::string& warning) {
  std::istringstream in(bytes, std::ios::binary);
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::Open(in, "quirk.c3d");
  EXPECT_TRUE(reader.ok()) << reader.message();
  if (!reader.ok()) return {};
  const std::vector<std::string>& w = (*reader)->info().warnings;
  EXPECT_TRUE(
      std::any_of(w.begin(),
                  w.end(),
                  [&](const std::string& s) { return s.find(warning) != std::string::npos; }))
      << "no warning with '" << warning << "'";
  std::istringstream again(bytes, std::ios::binary);
  Result<Take> take = ReadC3d(again, "quirk.c3d");
  EXPECT_TRUE(take.ok()) << take.message();
  return take.ok() ? std::move(take).value() : Take{};
}

TEST(C3dReader, PointDataStartWinsOverTheHeaderWord) {
  const Take want = MakeTake(3, 10, 2);
  std::string bytes = Bytes(want);
  PutU16(bytes, 16, 77);  // header word 9: a wrong data start block
  const Take got = ExpectReadWithWarning(bytes, "using POINT:DATA_START");
  ExpectSameTake(want, got);
}

TEST(C3dReader, HeaderDataStartServesWhenTheParameterIsInvalid) {
  const Take want = MakeTake(3, 10, 2);
  std::string bytes = Bytes(want);
  PutU16(bytes, RecordOffset(bytes, "DATA_START") + 2 + 10 + 2 + 2, 1);
  const Take got = ExpectReadWithWarning(bytes, "using header word 9");
  ExpectSameTake(want, got);
}

TEST(C3dReader, AnalogLayoutFollowsTheHeaderWhenAnalogUsedDisagrees) {
  // ANALOG:USED says 0 channels while every frame holds 2 x 4 analog words: the points after the
  // first frame must still decode where they are.
  const Take want = MakeTake(3, 10, 2);
  std::string bytes = Bytes(want);
  const size_t analog = bytes.find("ANALOG", 512);
  PutU16(bytes, bytes.find("USED", analog) + 4 + 2 + 2, 0);
  const Take got = ExpectReadWithWarning(bytes, "read as 2 channels x 4 samples");
  ExpectSameTake(want, got);
  EXPECT_EQ(got.analog.channels(), 2);
  EXPECT_EQ(got.analog.samples, want.analog.samples);
}

TEST(C3dReader, RejectsEmptyFile) { ExpectRejected("", "shorter than the 512-byte C3D header"); }

TEST(C3dReader, RejectsWrongMagicByte) {
  std::string bytes = SmallFile();
  bytes[1] = 0x51;
  ExpectRejected(bytes, "not a C3D file");
}

TEST(C3dReader, RejectsParameterBlockOutsideTheFile) {
  std::string bytes = SmallFile();
  bytes[0] = static_cast<char>(200);
  ExpectRejected(bytes, "outside the file");
}

TEST(C3dReader, RejectsUnknownProcessorType) {
  std::string bytes = SmallFile();
  bytes[512 + 3] = 90;
  ExpectRejected(bytes, "unknown processor type 90");
}

TEST(C3dReader, RejectsTruncatedData) {
  std::string bytes = SmallFile(3, 100, 2);
  bytes.resize(bytes.size() - 2000);
  ExpectRejected(bytes, "truncated file?");
}

TEST(C3dReader, RejectsTruncatedParameterSection) {
  std::string bytes = SmallFile();
  bytes.resize(512 + 40);
  ExpectRejected(bytes, "parameter");
}

TEST(C3dReader, RejectsAbsurdCountsWithoutAllocating) {
  // 65535 points and 4 billion frames claimed by a 1.5 KB file: rejected from the sizes alone.
  std::string bytes = SmallFile(1, 1, 0);
  PutU16(bytes, 2, 65535);                                 // header: points
  PutU16(bytes, RecordOffset(bytes, "USED") + 10, 65535);  // POINT:USED value
  const size_t end = RecordOffset(bytes, "ACTUAL_END_FIELD") + 2 + 16 + 2 + 3;
  PutU16(bytes, end, 0xFFFF);
  PutU16(bytes, end + 2, 0xFFFF);
  ExpectRejected(bytes, "truncated file?");
}

TEST(C3dReader, RejectsParameterDataRunningPastTheSection) {
  std::string bytes = SmallFile();
  const size_t labels = RecordOffset(bytes, "LABELS");
  bytes[labels + 2 + 6 + 2 + 1 + 1 + 1] = static_cast<char>(255);  // 255 labels of 255 chars
  bytes[labels + 2 + 6 + 2 + 1 + 1] = static_cast<char>(255);
  ExpectRejected(bytes, "remain in the section");
}

TEST(C3dReader, RejectsBadParameterType) {
  std::string bytes = SmallFile();
  bytes[RecordOffset(bytes, "SCALE") + 2 + 5 + 2] = 3;
  ExpectRejected(bytes, "data type 3");
}

TEST(C3dReader, RejectsNonAsciiParameterName) {
  std::string bytes = SmallFile();
  bytes[RecordOffset(bytes, "RATE") + 2] = static_cast<char>(0xC3);
  ExpectRejected(bytes, "not printable ASCII");
}

TEST(C3dReader, RejectsFrameRangeOutsideTheFile) {
  const std::string bytes = SmallFile(3, 10, 0);
  std::istringstream in(bytes, std::ios::binary);
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::Open(in, "small.c3d");
  ASSERT_TRUE(reader.ok());
  FloatBuffer xyz;
  const Status s = (*reader)->ReadPoints(5, 6, xyz);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("frames 5..10 requested, file has 0..9")) << s.message();
}

TEST(C3dReader, LockedNamesReadAsLocked) {
  std::string bytes = SmallFile();
  const size_t rate = RecordOffset(bytes, "RATE");
  bytes[rate] = static_cast<char>(-4);  // a negative name length locks the parameter
  std::istringstream in(bytes, std::ios::binary);
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::Open(in, "locked.c3d");
  ASSERT_TRUE(reader.ok()) << reader.message();
  const C3dParameter* p = (*reader)->parameters().Find("POINT", "RATE");
  ASSERT_NE(p, nullptr);
  EXPECT_TRUE(p->locked);
  EXPECT_FLOAT_EQ((*reader)->info().rate_hz, 120.0f);
}

TEST(C3dReader, FlippedBytesNeverCrash) {
  // Every byte of the header and parameter section flipped in turn: each read either succeeds
  // or gives a one-line error naming the file.
  const std::string good = SmallFile(4, 20, 2);
  for (size_t i = 0; i < 512 + 1024 && i < good.size(); ++i) {
    std::string bytes = good;
    bytes[i] = static_cast<char>(~bytes[i]);
    const Status s = OpenBytes(bytes);
    if (!s.ok()) {
      ASSERT_THAT(s.message(), HasSubstr("bad.c3d")) << i << ": " << s.message();
      ASSERT_EQ(s.message().find('\n'), std::string::npos) << i << ": " << s.message();
    }
  }
}

}  // namespace
}  // namespace efase::devices
