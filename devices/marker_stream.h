#pragma once

// The efase live marker stream: the bytes a marker server sends to its clients over one TCP
// connection. Pure encode/decode functions; no sockets here (see devices/marker_source.h for the
// receiver and sim/stream_server.h for a sender). The same text is in devices/STREAM.md.
//
// Protocol version 2. All integers and floats are little-endian; floats are IEEE 754.
//
// A connection carries a sequence of messages. Every message is a 12-byte header and a payload:
//
//   byte  size  field
//   0     4     magic: the ASCII bytes "EFMS" (45 46 4D 53)
//   4     2     u16 protocol version (2)
//   6     2     u16 message type: 1 = hello, 2 = frame
//   8     4     u32 payload length in bytes, at most kMaxPayloadBytes (2 MiB)
//   12    ...   payload
//
// The server sends one hello first, then frames. A client sends nothing.
//
// Hello payload (type 1): the layout of the frames that follow.
//
//   0     8     f64 nominal frame rate, Hz (finite, > 0, <= 100000)
//   8     4     u32 marker count M (1 .. kMaxStreamMarkers = 4096)
//   12    8     u64 run id: chosen anew each time the sender starts counting frames from 0 (its
//               start time in nanoseconds will do); 0 = not known
//   20    1     u8 take id length L (0 .. 255), then L bytes of printable ASCII
//   21+L  ...   M markers, each: u8 role (0 unknown, 1 face, 2 rigid, 3 unreliable),
//               u8 name length n (1 .. 255), n bytes of printable ASCII; names are unique
//
// The payload ends exactly after the last marker.
//
// Frame payload (type 2): one sample of every marker, exactly 20 + 12·M bytes.
//
//   0     8     i64 frame index (>= 0): the sender's frame counter; consecutive frames differ by
//               1, so a jump of k means k - 1 frames were lost; a decrease, or a hello with
//               another run id than the last connection's, means the sender restarted
//   8     8     f64 sender timestamp, seconds on the sender's clock (finite)
//   16    4     u32 marker count (must equal the hello's M)
//   20    12·M  M × (x, y, z) f32, millimetres, in the capture volume's frame; NaN = missing
//
// A sample with any non-finite coordinate decodes as missing (NaN in all three), as the data
// model requires.
//
// Robustness: a decoder checks the magic, version, type and length before it keeps any payload
// bytes, so it never holds more than kHeaderBytes + kMaxPayloadBytes of one message, and it
// never sizes an allocation from a length field beyond what the payload can hold. An invalid
// message is an error naming its byte offset in the stream; the stream cannot be resynchronized
// after one, so a receiver closes the connection and reconnects.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "devices/take.h"

namespace efase::devices {

inline constexpr uint8_t kStreamMagic[4] = {'E', 'F', 'M', 'S'};
inline constexpr int kStreamVersion = 2;
inline constexpr size_t kStreamHeaderBytes = 12;
inline constexpr size_t kMaxPayloadBytes = size_t{2} << 20;  // 2 MiB
inline constexpr int kMaxStreamMarkers = 4096;
inline constexpr size_t kMaxStreamNameBytes = 255;  // marker names and the take id
inline constexpr double kMaxStreamRateHz = 100000;

enum class MessageType : uint16_t { kHello = 1, kFrame = 2 };

// A validated message header.
struct MessageHeader {
  int version = kStreamVersion;
  MessageType type = MessageType::kHello;
  uint32_t payload_bytes = 0;

  // Header plus payload, bytes.
  size_t message_bytes() const { return kStreamHeaderBytes + payload_bytes; }
};

// The hello: what the frames that follow hold.
struct HelloMessage {
  double rate_hz = 0;   // nominal frame rate, Hz
  std::string take_id;  // may be empty
  // Names in frame order; roles empty when the sender knows none (all kUnknown decode as empty).
  MarkerLayout layout;
  uint64_t run_id = 0;  // new each time the sender starts counting from 0; 0 = not known
};

// One frame.
struct FrameMessage {
  int64_t index = 0;  // sender's frame counter
  double time_s = 0;  // sender's clock, seconds
  FloatBuffer xyz;    // markers × 3, mm, NaN = missing

  int markers() const { return static_cast<int>(xyz.size() / 3); }
};

using StreamMessage = std::variant<HelloMessage, FrameMessage>;

// The bytes of a hello. Errors (the layout cannot be sent): no markers or more than
// kMaxStreamMarkers, a name empty, longer than 255 bytes, not printable ASCII or repeated, a
// take id too long or not printable, a rate not in (0, kMaxStreamRateHz], roles neither empty nor
// one per marker.
Result<std::vector<uint8_t>> EncodeHello(const HelloMessage& hello);

// Appends the bytes of one frame to `out`. `xyz`: markers × 3 floats, mm, NaN = missing; its
// size must be a positive multiple of 3 of at most kMaxStreamMarkers markers (checked:
// EFASE_CHECK, a caller's bug). `out` keeps its capacity, so a sender can reuse one buffer.
void EncodeFrame(int64_t index,
                 double time_s,
                 std::span<const float> xyz,
                 std::vector<uint8_t>& out);

// Decodes the header at the start of `bytes`. nullopt when fewer than kStreamHeaderBytes bytes
// are given. Errors: bad magic, unsupported version, unknown type, payload length over
// kMaxPayloadBytes; each names the byte at `offset` + its position in `bytes`.
Result<std::optional<MessageHeader>> DecodeHeader(std::span<const uint8_t> bytes,
                                                  int64_t offset = 0);

// Decodes one whole hello message (header and payload, nothing after). `offset`: the stream
// position of `message[0]`, for messages. Errors: any header error, not a hello, truncated,
// trailing bytes, and every field constraint of the spec above.
Result<HelloMessage> DecodeHello(std::span<const uint8_t> message, int64_t offset = 0);

// Decodes one whole frame message of `expected_markers` markers (the hello's count). Errors:
// any header error, not a frame, truncated, marker count mismatch, payload length not
// 20 + 12·markers, negative index, non-finite time.
Result<FrameMessage> DecodeFrame(std::span<const uint8_t> message,
                                 int expected_markers,
                                 int64_t offset = 0);

// Splits the bytes of one connection into messages, in order. Frames are checked against the
// marker count of the latest hello; a frame before any hello is an error. After an error the
// decoder stays failed (returns the same error): close the connection.
// Not thread-safe: one decoder per connection, used by one thread.
class StreamDecoder {
 public:
  // Adds bytes received from the connection. Call Next() until it returns nullopt after each
  // Append, so that at most one incomplete message is buffered.
  void Append(std::span<const uint8_t> bytes);

  // The next complete message; nullopt when more bytes are needed. Errors name the byte offset
  // in the connection's stream.
  Result<std::optional<StreamMessage>> Next();

  // Bytes of the stream consumed as complete messages so far.
  int64_t offset() const { return offset_; }
  // Bytes appended but not yet consumed.
  size_t buffered() const { return buffer_.size() - start_; }
  // The marker count of the latest hello, or -1 before one.
  int markers() const { return markers_; }

 private:
  Status Fail(Status error);
  void Consume(size_t bytes);

  std::vector<uint8_t> buffer_;
  size_t start_ = 0;    // first unconsumed byte of buffer_
  int64_t offset_ = 0;  // stream position of buffer_[start_]
  int markers_ = -1;
  std::optional<Status> error_;
};

}  // namespace efase::devices
