#include "devices/marker_stream.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/matchers.h"

namespace efase::devices {
namespace {

HelloMessage MakeHello(int markers) {
  HelloMessage hello;
  hello.rate_hz = 120;
  hello.take_id = "s001_happy";
  for (int m = 0; m < markers; ++m) hello.layout.names.push_back("M" + std::to_string(m + 1));
  return hello;
}

std::vector<float> MakeSamples(int markers) {
  std::vector<float> xyz(3 * static_cast<size_t>(markers));
  for (size_t i = 0; i < xyz.size(); ++i) xyz[i] = 0.25f * static_cast<float>(i) - 3.5f;
  if (markers > 1) xyz[3] = xyz[4] = xyz[5] = NAN;  // marker 1 missing
  return xyz;
}

std::vector<uint8_t> Frame(int64_t index, double time_s, int markers) {
  std::vector<uint8_t> out;
  EncodeFrame(index, time_s, MakeSamples(markers), out);
  return out;
}

std::vector<uint8_t> Hello(int markers) { return EncodeHello(MakeHello(markers)).value(); }

void PutU32At(std::vector<uint8_t>& bytes, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) bytes[at + i] = static_cast<uint8_t>(v >> (8 * i));
}

// The error, which must mention `needle`.
TEST(MarkerStream, Nominal) {
  HelloMessage hello = MakeHello(3);
  hello.layout.roles = {MarkerRole::kFace, MarkerRole::kRigid, MarkerRole::kUnreliable};
  hello.run_id = 0x0102030405060708;
  const std::vector<uint8_t> bytes = EncodeHello(hello).value();
  EXPECT_EQ(std::memcmp(bytes.data(), "EFMS", 4), 0);
  EXPECT_EQ(bytes[4], 2);           // protocol version 2
  EXPECT_EQ(bytes[12 + 12], 0x08);  // the run id, little-endian, after the marker count
  EXPECT_EQ(bytes[12 + 19], 0x01);
  EXPECT_EQ(bytes[12 + 20], 10);  // then the take id's length
  EXPECT_EQ(bytes.size(), 12u + 21 + 10 + 3 * 4);
  const Result<HelloMessage> back = DecodeHello(bytes);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->rate_hz, 120);
  EXPECT_EQ(back->take_id, "s001_happy");
  EXPECT_EQ(back->run_id, 0x0102030405060708u);
  EXPECT_EQ(back->layout.names, hello.layout.names);
  EXPECT_EQ(back->layout.roles, hello.layout.roles);
}

TEST(MarkerStream, HelloWithoutRolesDecodesWithoutRoles) {
  const Result<HelloMessage> back = DecodeHello(Hello(2));
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_TRUE(back->layout.roles.empty());
}

TEST(MarkerStream, FrameRoundTripKeepsEveryBit) {
  const std::vector<float> xyz = MakeSamples(4);
  std::vector<uint8_t> bytes;
  EncodeFrame(1234567890123, 12.5, xyz, bytes);
  ASSERT_EQ(bytes.size(), kStreamHeaderBytes + 20 + size_t{12} * 4);
  const Result<FrameMessage> frame = DecodeFrame(bytes, 4);
  ASSERT_TRUE(frame.ok()) << frame.message();
  EXPECT_EQ(frame->index, 1234567890123);
  EXPECT_EQ(frame->time_s, 12.5);
  ASSERT_EQ(frame->markers(), 4);
  for (size_t i = 0; i < xyz.size(); ++i) {
    if (std::isnan(xyz[i])) {
      EXPECT_TRUE(std::isnan(frame->xyz[i])) << i;
    } else {
      EXPECT_EQ(std::bit_cast<uint32_t>(frame->xyz[i]), std::bit_cast<uint32_t>(xyz[i])) << i;
    }
  }
}

TEST(MarkerStream, FramesAreLittleEndian) {
  const std::vector<uint8_t> bytes = Frame(0x0102, 0, 1);
  EXPECT_EQ(bytes[4], 2);  // version 2, low byte first
  EXPECT_EQ(bytes[6], 2);  // type frame
  EXPECT_EQ(bytes[12], 0x02);
  EXPECT_EQ(bytes[13], 0x01);
}

TEST(MarkerStream, NonFiniteCoordinateMakesTheSampleMissing) {
  std::vector<float> xyz = {1, 2, 3, 4, std::numeric_limits<float>::infinity(), 6};
  std::vector<uint8_t> bytes;
  EncodeFrame(0, 0, xyz, bytes);
  const Result<FrameMessage> frame = DecodeFrame(bytes, 2);
  ASSERT_TRUE(frame.ok()) << frame.message();
  EXPECT_EQ(frame->xyz[0], 1);
  for (int k = 3; k < 6; ++k) EXPECT_TRUE(std::isnan(frame->xyz[k])) << k;
}

TEST(MarkerStream, DecoderSplitsAStreamFedByteByByte) {
  std::vector<uint8_t> stream = Hello(3);
  for (int64_t i = 0; i < 3; ++i) {
    const std::vector<uint8_t> f = Frame(i, 0.5 * static_cast<double>(i), 3);
    stream.insert(stream.end(), f.begin(), f.end());
  }
  StreamDecoder decoder;
  std::vector<StreamMessage> messages;
  for (uint8_t byte : stream) {
    decoder.Append(std::span<const uint8_t>(&byte, 1));
    while (true) {
      Result<std::optional<StreamMessage>> m = decoder.Next();
      ASSERT_TRUE(m.ok()) << m.message();
      if (!m->has_value()) break;
      messages.push_back(std::move(**m));
    }
  }
  ASSERT_EQ(messages.size(), 4u);
  EXPECT_TRUE(std::holds_alternative<HelloMessage>(messages[0]));
  EXPECT_EQ(std::get<FrameMessage>(messages[3]).index, 2);
  EXPECT_EQ(decoder.offset(), static_cast<int64_t>(stream.size()));
  EXPECT_EQ(decoder.buffered(), 0u);
  EXPECT_EQ(decoder.markers(), 3);
}

TEST(MarkerStream, HeaderNeedsTwelveBytes) {
  const std::vector<uint8_t> bytes = Hello(1);
  const Result<std::optional<MessageHeader>> h =
      DecodeHeader(std::span<const uint8_t>(bytes).first(11));
  ASSERT_TRUE(h.ok());
  EXPECT_FALSE(h->has_value());
}

TEST(MarkerStream, RejectsBadMagic) {
  std::vector<uint8_t> bytes = Hello(2);
  bytes[0] = 'X';
  ExpectError(DecodeHello(bytes, 100).status(), "byte 100: bad magic 'XFMS'");
}

TEST(MarkerStream, RejectsWrongVersion) {
  std::vector<uint8_t> bytes = Frame(0, 0, 2);
  bytes[4] = 7;
  ExpectError(DecodeFrame(bytes, 2).status(), "byte 4: protocol version 7");
  bytes[4] = 1;  // version 1 had no run id in its hello
  ExpectError(DecodeFrame(bytes, 2).status(), "protocol version 1, this build speaks version 2");
}

TEST(MarkerStream, RejectsUnknownType) {
  std::vector<uint8_t> bytes = Frame(0, 0, 2);
  bytes[6] = 9;
  ExpectError(DecodeFrame(bytes, 2).status(), "byte 6: unknown message type 9");
}

TEST(MarkerStream, RejectsOversizeLength) {
  std::vector<uint8_t> bytes = Hello(2);
  PutU32At(bytes, 8, 0xFFFFFFF0u);
  ExpectError(DecodeHeader(bytes).status(), "byte 8: payload length 4294967280 is over");
  StreamDecoder decoder;
  decoder.Append(std::span<const uint8_t>(bytes).first(12));
  ExpectError(decoder.Next().status(), "over the maximum");
}

TEST(MarkerStream, RejectsTruncatedFrame) {
  std::vector<uint8_t> bytes = Frame(5, 0, 3);
  bytes.resize(bytes.size() - 5);
  ExpectError(DecodeFrame(bytes, 3).status(), "truncated frame");
}

TEST(MarkerStream, RejectsTruncatedHello) {
  std::vector<uint8_t> bytes = Hello(3);
  bytes.resize(bytes.size() - 1);
  ExpectError(DecodeHello(bytes).status(), "truncated hello");
  ExpectError(DecodeHello(std::span<const uint8_t>(bytes).first(5)).status(), "truncated header");
}

TEST(MarkerStream, RejectsHelloWhoseNamesOverrunThePayload) {
  std::vector<uint8_t> bytes = Hello(2);
  bytes[bytes.size() - 3] = 50;  // the last name's length: past the end of the payload
  ExpectError(DecodeHello(bytes).status(), "truncated marker name");
}

TEST(MarkerStream, RejectsMarkerCountTheHelloCannotHold) {
  std::vector<uint8_t> bytes = Hello(2);
  PutU32At(bytes, 12 + 8, 4000);  // 4000 markers announced in a few bytes
  ExpectError(DecodeHello(bytes).status(), "byte 43: truncated marker list");
  PutU32At(bytes, 12 + 8, 5000);
  ExpectError(DecodeHello(bytes).status(), "byte 20: marker count 5000 is not 1 to 4096");
}

TEST(MarkerStream, RejectsMarkerCountMismatch) {
  ExpectError(DecodeFrame(Frame(0, 0, 3), 4).status(),
              "byte 28: marker count mismatch: frame has 3 markers, the hello announced 4");
}

TEST(MarkerStream, RejectsFrameLengthThatDisagreesWithItsCount) {
  std::vector<uint8_t> bytes = Frame(0, 0, 3);
  bytes.resize(bytes.size() - 12);
  PutU32At(bytes, 8, static_cast<uint32_t>(bytes.size() - kStreamHeaderBytes));
  ExpectError(DecodeFrame(bytes, 3).status(), "needs 36 sample bytes, found 24");
}

TEST(MarkerStream, RejectsTrailingBytes) {
  std::vector<uint8_t> bytes = Frame(0, 0, 1);
  bytes.push_back(0);
  ExpectError(DecodeFrame(bytes, 1).status(), "1 bytes after the frame");
}

TEST(MarkerStream, RejectsTypeMismatch) {
  ExpectError(DecodeHello(Frame(0, 0, 1)).status(), "expected a hello (type 1), found type 2");
}

TEST(MarkerStream, RejectsFrameBeforeHello) {
  StreamDecoder decoder;
  decoder.Append(Frame(0, 0, 2));
  ExpectError(decoder.Next().status(), "byte 0: a frame before the hello");
  ExpectError(decoder.Next().status(), "a frame before the hello");  // stays failed
}

TEST(MarkerStream, DecoderErrorNamesTheStreamOffset) {
  std::vector<uint8_t> stream = Hello(2);
  const size_t second = stream.size();
  std::vector<uint8_t> frame = Frame(0, 0, 2);
  frame[1] = '?';
  stream.insert(stream.end(), frame.begin(), frame.end());
  StreamDecoder decoder;
  decoder.Append(stream);
  ASSERT_TRUE(decoder.Next().ok());
  ExpectError(decoder.Next().status(), "byte " + std::to_string(second) + ": bad magic");
}

TEST(MarkerStream, RejectsBadHelloFields) {
  std::vector<uint8_t> bytes = Hello(2);
  const uint64_t nan_bits = std::bit_cast<uint64_t>(std::nan(""));
  for (int i = 0; i < 8; ++i) bytes[12 + i] = static_cast<uint8_t>(nan_bits >> (8 * i));
  ExpectError(DecodeHello(bytes).status(), "byte 12: rate nan Hz");
  bytes = Hello(2);
  bytes.back() = '1';  // the second name "M2" becomes "M1"
  ExpectError(DecodeHello(bytes).status(), "marker name 'M1' is repeated");
  bytes = Hello(2);
  bytes.back() = 0x07;
  ExpectError(DecodeHello(bytes).status(), "not printable ASCII");
  bytes = Hello(2);
  bytes[bytes.size() - 4] = 9;  // the second marker's role
  ExpectError(DecodeHello(bytes).status(), "marker role 9 is not 0 to 3");
}

TEST(MarkerStream, RejectsNegativeIndexAndNonFiniteTime) {
  ExpectError(DecodeFrame(Frame(-1, 0, 1), 1).status(), "byte 12: negative frame index");
  ExpectError(DecodeFrame(Frame(0, INFINITY, 1), 1).status(), "byte 20: timestamp is not finite");
}

TEST(MarkerStream, EncodeRejectsLayoutsTheStreamCannotCarry) {
  ExpectError(EncodeHello(MakeHello(0)).status(), "0 markers");
  ExpectError(EncodeHello(MakeHello(kMaxStreamMarkers + 1)).status(), "4097 markers");
  HelloMessage hello = MakeHello(2);
  hello.layout.names[1] = std::string(256, 'a');
  ExpectError(EncodeHello(hello).status(), "256 bytes long");
  hello.layout.names[1] = "M1";
  ExpectError(EncodeHello(hello).status(), "'M1' is repeated");
  hello.layout.names[1] = "caf\xc3\xa9";
  ExpectError(EncodeHello(hello).status(), "not printable ASCII");
  hello = MakeHello(2);
  hello.rate_hz = 0;
  ExpectError(EncodeHello(hello).status(), "rate");
  EXPECT_TRUE(EncodeHello(MakeHello(kMaxStreamMarkers)).ok());
}

TEST(MarkerStream, EncodeFrameChecksItsArguments) {
  std::vector<uint8_t> out;
  EXPECT_THROW(EncodeFrame(0, 0, std::vector<float>(4), out), InternalError);
  EXPECT_THROW(EncodeFrame(0, 0, std::vector<float>(), out), InternalError);
}

// Every single-bit flip of a hello and two frames: the decoder returns a message or an error,
// never crashes, and never returns a frame of the wrong size.
TEST(MarkerStream, BitFlipsNeverCrash) {
  std::vector<uint8_t> stream = Hello(3);
  for (int64_t i = 0; i < 2; ++i) {
    const std::vector<uint8_t> f = Frame(i, 1.0, 3);
    stream.insert(stream.end(), f.begin(), f.end());
  }
  int errors = 0;
  for (size_t byte = 0; byte < stream.size(); ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      std::vector<uint8_t> flipped = stream;
      flipped[byte] ^= static_cast<uint8_t>(1u << bit);
      StreamDecoder decoder;
      decoder.Append(flipped);
      for (int n = 0; n < 8; ++n) {
        Result<std::optional<StreamMessage>> m = decoder.Next();
        if (!m.ok()) {
          ++errors;
          break;
        }
        if (!m->has_value()) break;
        if (const auto* frame = std::get_if<FrameMessage>(&**m)) {
          ASSERT_EQ(frame->markers(), decoder.markers());
        }
      }
    }
  }
  EXPECT_GT(errors, 0);
}

}  // namespace
}  // namespace efase::devices
