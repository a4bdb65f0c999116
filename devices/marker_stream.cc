#include "devices/marker_stream.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <unordered_set>

#include "base/text.h"

namespace efase::devices {
namespace {

// Payload bytes of a frame before its samples (index, time, marker count).
constexpr size_t kFrameFixedBytes = 20;
// Bytes of one marker's sample.
constexpr size_t kSampleBytes = 12;

void PutU8(std::vector<uint8_t>& out, uint8_t v) { out.push_back(v); }
void PutU16(std::vector<uint8_t>& out, uint16_t v) {
  out.push_back(static_cast<uint8_t>(v));
  out.push_back(static_cast<uint8_t>(v >> 8));
}
void PutU32(std::vector<uint8_t>& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void PutU64(std::vector<uint8_t>& out, uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void PutString(std::vector<uint8_t>& out, const std::string& s) {
  PutU8(out, static_cast<uint8_t>(s.size()));
  out.insert(out.end(), s.begin(), s.end());
}

void PutHeader(std::vector<uint8_t>& out, MessageType type, size_t payload_bytes) {
  out.insert(out.end(), std::begin(kStreamMagic), std::end(kStreamMagic));
  PutU16(out, kStreamVersion);
  PutU16(out, static_cast<uint16_t>(type));
  PutU32(out, static_cast<uint32_t>(payload_bytes));
}

// Reads little-endian fields from a byte span, remembering the stream offset of its first byte
// so that every error can name the byte it is about.
class Reader {
 public:
  Reader(std::span<const uint8_t> bytes, int64_t offset) : bytes_(bytes), offset_(offset) {}

  size_t remaining() const { return bytes_.size() - pos_; }
  int64_t here() const { return offset_ + static_cast<int64_t>(pos_); }
  // "byte N: " for the current position.
  std::string At() const { return "byte " + std::to_string(here()) + ": "; }

  bool Has(size_t n) const { return remaining() >= n; }
  uint64_t Uint(size_t n) {
    uint64_t v = 0;
    for (size_t i = 0; i < n; ++i) v |= uint64_t{bytes_[pos_ + i]} << (8 * i);
    pos_ += n;
    return v;
  }
  double F64() { return std::bit_cast<double>(Uint(8)); }
  float F32() { return std::bit_cast<float>(static_cast<uint32_t>(Uint(4))); }
  std::string_view Bytes(size_t n) {
    std::string_view s(reinterpret_cast<const char*>(bytes_.data() + pos_), n);
    pos_ += n;
    return s;
  }

 private:
  std::span<const uint8_t> bytes_;
  int64_t offset_;
  size_t pos_ = 0;
};

std::string Truncated(const Reader& r, size_t need, const char* what) {
  return r.At() + "truncated " + what + ": needs " + std::to_string(need) + " bytes, " +
         std::to_string(r.remaining()) + " left";
}

Status CheckName(const std::string& name, const char* what) {
  if (name.size() > kMaxStreamNameBytes) {
    return Status::Error(std::string(what) + " '" + Printable(name) + "' is " +
                         std::to_string(name.size()) + " bytes long, the stream allows 255");
  }
  if (!IsPrintableAscii(name)) {
    return Status::Error(std::string(what) + " '" + Printable(name) + "' is not printable ASCII");
  }
  return Status::Ok();
}

Status CheckHello(const HelloMessage& hello) {
  const MarkerLayout& layout = hello.layout;
  if (!(hello.rate_hz > 0 && hello.rate_hz <= kMaxStreamRateHz)) {
    return Status::Error("rate " + std::to_string(hello.rate_hz) + " Hz is not in (0, 100000]");
  }
  if (layout.size() < 1 || layout.size() > kMaxStreamMarkers) {
    return Status::Error(std::to_string(layout.size()) + " markers; the stream carries 1 to " +
                         std::to_string(kMaxStreamMarkers));
  }
  if (!layout.roles.empty() && layout.roles.size() != layout.names.size()) {
    return Status::Error("roles must be empty or one per marker");
  }
  EFASE_RETURN_IF_ERROR(CheckName(hello.take_id, "take id"));
  std::unordered_set<std::string_view> seen;
  for (const std::string& name : layout.names) {
    if (name.empty()) return Status::Error("a marker name is empty");
    EFASE_RETURN_IF_ERROR(CheckName(name, "marker name"));
    if (!seen.insert(name).second) {
      return Status::Error("marker name '" + name + "' is repeated");
    }
  }
  return Status::Ok();
}

// The header of a whole message, checked to be of `type` and complete.
Result<MessageHeader> WholeMessageHeader(std::span<const uint8_t> message,
                                         int64_t offset,
                                         MessageType type,
                                         const char* name) {
  Result<std::optional<MessageHeader>> header = DecodeHeader(message, offset);
  if (!header.ok()) return header.status();
  if (!header->has_value()) {
    return Status::Error("byte " + std::to_string(offset) + ": truncated header: needs 12 bytes, " +
                         std::to_string(message.size()) + " given");
  }
  const MessageHeader h = **header;
  if (h.type != type) {
    return Status::Error("byte " + std::to_string(offset + 6) + ": expected a " + name + " (type " +
                         std::to_string(static_cast<int>(type)) + "), found type " +
                         std::to_string(static_cast<int>(h.type)));
  }
  if (message.size() < h.message_bytes()) {
    return Status::Error("byte " + std::to_string(offset + static_cast<int64_t>(message.size())) +
                         ": truncated " + name + ": header says " +
                         std::to_string(h.payload_bytes) + " payload bytes, " +
                         std::to_string(message.size() - kStreamHeaderBytes) + " present");
  }
  if (message.size() > h.message_bytes()) {
    return Status::Error("byte " +
                         std::to_string(offset + static_cast<int64_t>(h.message_bytes())) + ": " +
                         std::to_string(message.size() - h.message_bytes()) + " bytes after the " +
                         name + " its header announces");
  }
  return h;
}

// One marker of a hello: role, name. `seen` holds the names so far (views of the message).
Status ReadMarker(Reader& r,
                  MarkerLayout& layout,
                  std::unordered_set<std::string_view>& seen,
                  bool& any_role) {
  if (!r.Has(2)) return Status::Error(Truncated(r, 2, "marker entry"));
  const std::string at = r.At();
  const uint64_t role = r.Uint(1);
  if (role > static_cast<uint64_t>(MarkerRole::kUnreliable)) {
    return Status::Error(at + "marker role " + std::to_string(role) + " is not 0 to 3");
  }
  const std::string name_at = r.At();
  const size_t length = r.Uint(1);
  if (length == 0) return Status::Error(name_at + "marker name is empty");
  if (!r.Has(length)) return Status::Error(Truncated(r, length, "marker name"));
  const std::string_view name = r.Bytes(length);
  if (!IsPrintableAscii(name)) {
    return Status::Error(name_at + "marker name '" + Printable(name) + "' is not printable ASCII");
  }
  if (!seen.insert(name).second) {
    return Status::Error(name_at + "marker name '" + std::string(name) + "' is repeated");
  }
  layout.names.emplace_back(name);
  layout.roles.push_back(static_cast<MarkerRole>(role));
  any_role = any_role || role != 0;
  return Status::Ok();
}

Status ReadHelloFixed(Reader& r, HelloMessage& hello, uint64_t& count) {
  if (!r.Has(21)) return Status::Error(Truncated(r, 21, "hello"));
  const std::string rate_at = r.At();
  hello.rate_hz = r.F64();
  if (!(hello.rate_hz > 0 && hello.rate_hz <= kMaxStreamRateHz)) {
    return Status::Error(rate_at + "rate " + std::to_string(hello.rate_hz) +
                         " Hz is not in (0, 100000]");
  }
  const std::string count_at = r.At();
  count = r.Uint(4);
  if (count < 1 || count > static_cast<uint64_t>(kMaxStreamMarkers)) {
    return Status::Error(count_at + "marker count " + std::to_string(count) + " is not 1 to " +
                         std::to_string(kMaxStreamMarkers));
  }
  hello.run_id = r.Uint(8);
  const std::string id_at = r.At();
  const size_t id_length = r.Uint(1);
  if (!r.Has(id_length)) return Status::Error(Truncated(r, id_length, "take id"));
  hello.take_id = std::string(r.Bytes(id_length));
  if (!IsPrintableAscii(hello.take_id)) {
    return Status::Error(id_at + "take id '" + Printable(hello.take_id) +
                         "' is not printable ASCII");
  }
  return Status::Ok();
}

// A whole message of a known type; frames must have `markers` markers (-1: no hello yet).
Result<StreamMessage> DecodeMessage(std::span<const uint8_t> message,
                                    MessageType type,
                                    int markers,
                                    int64_t offset) {
  if (type == MessageType::kHello) {
    Result<HelloMessage> hello = DecodeHello(message, offset);
    if (!hello.ok()) return hello.status();
    return StreamMessage(std::move(hello).value());
  }
  if (markers < 0) {
    return Status::Error("byte " + std::to_string(offset) + ": a frame before the hello");
  }
  Result<FrameMessage> frame = DecodeFrame(message, markers, offset);
  if (!frame.ok()) return frame.status();
  return StreamMessage(std::move(frame).value());
}

}  // namespace

Result<std::vector<uint8_t>> EncodeHello(const HelloMessage& hello) {
  EFASE_RETURN_IF_ERROR(CheckHello(hello).WithContext("cannot stream this layout"));
  std::vector<uint8_t> payload;
  PutU64(payload, std::bit_cast<uint64_t>(hello.rate_hz));
  PutU32(payload, static_cast<uint32_t>(hello.layout.size()));
  PutU64(payload, hello.run_id);
  PutString(payload, hello.take_id);
  for (int m = 0; m < hello.layout.size(); ++m) {
    PutU8(payload, static_cast<uint8_t>(hello.layout.role(m)));
    PutString(payload, hello.layout.names[m]);
  }
  std::vector<uint8_t> out;
  out.reserve(kStreamHeaderBytes + payload.size());
  PutHeader(out, MessageType::kHello, payload.size());
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

void EncodeFrame(int64_t index,
                 double time_s,
                 std::span<const float> xyz,
                 std::vector<uint8_t>& out) {
  EFASE_CHECK(!xyz.empty() && xyz.size() % 3 == 0 &&
              xyz.size() / 3 <= static_cast<size_t>(kMaxStreamMarkers))
      << "a frame needs 1 to " << kMaxStreamMarkers << " markers × 3 values, got " << xyz.size();
  const size_t markers = xyz.size() / 3;
  PutHeader(out, MessageType::kFrame, kFrameFixedBytes + kSampleBytes * markers);
  PutU64(out, static_cast<uint64_t>(index));
  PutU64(out, std::bit_cast<uint64_t>(time_s));
  PutU32(out, static_cast<uint32_t>(markers));
  for (float v : xyz) PutU32(out, std::bit_cast<uint32_t>(v));
}

Result<std::optional<MessageHeader>> DecodeHeader(std::span<const uint8_t> bytes, int64_t offset) {
  if (bytes.size() < kStreamHeaderBytes) return std::optional<MessageHeader>();
  Reader r(bytes, offset);
  const std::string_view magic = r.Bytes(4);
  if (std::memcmp(magic.data(), kStreamMagic, 4) != 0) {
    return Status::Error("byte " + std::to_string(offset) + ": bad magic '" + Printable(magic) +
                         "', expected 'EFMS'; not an efase marker stream, or out of step");
  }
  MessageHeader h;
  h.version = static_cast<int>(r.Uint(2));
  if (h.version != kStreamVersion) {
    return Status::Error("byte " + std::to_string(offset + 4) + ": protocol version " +
                         std::to_string(h.version) + ", this build speaks version " +
                         std::to_string(kStreamVersion));
  }
  const uint64_t type = r.Uint(2);
  if (type != static_cast<uint64_t>(MessageType::kHello) &&
      type != static_cast<uint64_t>(MessageType::kFrame)) {
    return Status::Error("byte " + std::to_string(offset + 6) + ": unknown message type " +
                         std::to_string(type) + " (1 hello, 2 frame)");
  }
  h.type = static_cast<MessageType>(type);
  h.payload_bytes = static_cast<uint32_t>(r.Uint(4));
  if (h.payload_bytes > kMaxPayloadBytes) {
    return Status::Error("byte " + std::to_string(offset + 8) + ": payload length " +
                         std::to_string(h.payload_bytes) + " is over the maximum " +
                         std::to_string(kMaxPayloadBytes));
  }
  return std::optional<MessageHeader>(h);
}

Result<HelloMessage> DecodeHello(std::span<const uint8_t> message, int64_t offset) {
  Result<MessageHeader> header = WholeMessageHeader(message, offset, MessageType::kHello, "hello");
  if (!header.ok()) return header.status();
  Reader r(message.subspan(kStreamHeaderBytes), offset + static_cast<int64_t>(kStreamHeaderBytes));
  HelloMessage hello;
  uint64_t count = 0;
  EFASE_RETURN_IF_ERROR(ReadHelloFixed(r, hello, count));
  // Each marker takes at least 3 bytes: a count the payload cannot hold is refused before
  // anything is reserved for it.
  if (count * 3 > r.remaining()) {
    return Status::Error(Truncated(r, count * 3, "marker list"));
  }
  hello.layout.names.reserve(count);
  hello.layout.roles.reserve(count);
  std::unordered_set<std::string_view> seen;
  bool any_role = false;
  for (uint64_t m = 0; m < count; ++m) {
    EFASE_RETURN_IF_ERROR(ReadMarker(r, hello.layout, seen, any_role));
  }
  if (r.remaining() != 0) {
    return Status::Error(r.At() + std::to_string(r.remaining()) +
                         " bytes after the last marker of the hello");
  }
  if (!any_role) hello.layout.roles.clear();
  return hello;
}

Result<FrameMessage> DecodeFrame(std::span<const uint8_t> message,
                                 int expected_markers,
                                 int64_t offset) {
  Result<MessageHeader> header = WholeMessageHeader(message, offset, MessageType::kFrame, "frame");
  if (!header.ok()) return header.status();
  Reader r(message.subspan(kStreamHeaderBytes), offset + static_cast<int64_t>(kStreamHeaderBytes));
  if (!r.Has(kFrameFixedBytes)) return Status::Error(Truncated(r, kFrameFixedBytes, "frame"));
  FrameMessage frame;
  const std::string index_at = r.At();
  frame.index = static_cast<int64_t>(r.Uint(8));
  if (frame.index < 0) {
    return Status::Error(index_at + "negative frame index " + std::to_string(frame.index));
  }
  const std::string time_at = r.At();
  frame.time_s = r.F64();
  if (!std::isfinite(frame.time_s)) return Status::Error(time_at + "timestamp is not finite");
  const std::string count_at = r.At();
  const uint64_t count = r.Uint(4);
  if (count != static_cast<uint64_t>(expected_markers)) {
    return Status::Error(count_at + "marker count mismatch: frame has " + std::to_string(count) +
                         " markers, the hello announced " + std::to_string(expected_markers));
  }
  if (r.remaining() != kSampleBytes * count) {
    return Status::Error(r.At() + "a frame of " + std::to_string(count) + " markers needs " +
                         std::to_string(kSampleBytes * count) + " sample bytes, found " +
                         std::to_string(r.remaining()));
  }
  frame.xyz.resize(3 * count);
  for (size_t i = 0; i < frame.xyz.size(); i += 3) {
    const float x = r.F32(), y = r.F32(), z = r.F32();
    const bool ok = std::isfinite(x) && std::isfinite(y) && std::isfinite(z);
    frame.xyz[i] = ok ? x : NAN;
    frame.xyz[i + 1] = ok ? y : NAN;
    frame.xyz[i + 2] = ok ? z : NAN;
  }
  return frame;
}

void StreamDecoder::Append(std::span<const uint8_t> bytes) {
  if (error_) return;  // a failed stream keeps nothing
  if (start_ > 0 && start_ == buffer_.size()) {
    buffer_.clear();
    start_ = 0;
  }
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
}

Result<std::optional<StreamMessage>> StreamDecoder::Next() {
  if (error_) return *error_;
  const std::span<const uint8_t> pending(buffer_.data() + start_, buffer_.size() - start_);
  Result<std::optional<MessageHeader>> header = DecodeHeader(pending, offset_);
  if (!header.ok()) return Fail(header.status());
  if (!header->has_value() || pending.size() < (*header)->message_bytes()) {
    return std::optional<StreamMessage>();
  }
  const MessageHeader h = **header;
  Result<StreamMessage> message =
      DecodeMessage(pending.first(h.message_bytes()), h.type, markers_, offset_);
  if (!message.ok()) return Fail(message.status());
  if (const auto* hello = std::get_if<HelloMessage>(&*message)) markers_ = hello->layout.size();
  Consume(h.message_bytes());
  return std::optional<StreamMessage>(std::move(message).value());
}

Status StreamDecoder::Fail(Status error) {
  error_ = error;
  buffer_.clear();
  buffer_.shrink_to_fit();
  start_ = 0;
  return error;
}

void StreamDecoder::Consume(size_t bytes) {
  start_ += bytes;
  offset_ += static_cast<int64_t>(bytes);
  // Compact once the consumed prefix dominates, so the buffer stays about one message long.
  if (start_ > buffer_.size() / 2) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0;
  }
}

}  // namespace efase::devices
