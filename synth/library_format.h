#pragma once

// The node library's snapshot file (synth/library.h) as bytes: its layout and the check that
// a file is one, with no other part of efase behind them (so that the reader can be fuzzed on
// its own, tests/fuzz/library_snapshot_fuzz.cc).
//
// Layout (native byte order and sizes, which the header records; every section starts on a
// 64-byte boundary): Header, the string table, one Record per node in slot order (increasing
// node id), the coefficients (each node's frames × dims floats), the features (stride floats a
// node, stride = (samples + 5) · dims), the rest poses (count string references, count × dims
// floats, then dims floats of the overall pose).

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

namespace efase::synth::format {

inline constexpr char kMagic[8] = {'E', 'F', 'A', 'S', 'E', 'L', 'I', 'B'};
inline constexpr uint32_t kFormat = 1;
inline constexpr uint32_t kByteOrder = 0x01020304;
inline constexpr uint64_t kAlign = 64;
inline constexpr int32_t kDeleted = 1, kCandidate = 2;  // Record::flags
inline constexpr int32_t kCaptured = 0, kDrawn = 1;     // Record::origin

struct Header {
  char magic[8];
  uint32_t format;
  uint32_t byte_order;
  uint64_t digest_a, digest_b;
  int32_t dims, samples;
  int32_t record_bytes, header_bytes;
  double rate_hz, variance, velocity_variance;
  uint64_t nodes, rest_poses;
  uint64_t strings_offset, strings_bytes;
  uint64_t records_offset;
  uint64_t coefficients_offset, coefficient_floats;
  uint64_t features_offset, feature_floats;
  uint64_t rest_offset;
  uint64_t file_bytes;
};

struct Text {
  uint32_t offset = 0, length = 0;
};

struct Record {
  int64_t id, first_frame, frames, pred, succ, alignment_revision;
  double start_s, end_s;
  uint64_t coefficients;  // float offset into the coefficients
  int32_t sub_sentence, position, origin, flags;
  int32_t predecessor, unused[3];  // predecessor: its slot, or −1
  Text take, sentence, phone, prev, next, emotion;
};

// A checked snapshot: every section, record, string and frame range within the bytes.
struct View {
  Header header;
  const char* strings = nullptr;
  const unsigned char* records = nullptr;
  const float* coefficients = nullptr;
  const float* features = nullptr;
  const Text* rest_names = nullptr;
  const float* rest_poses = nullptr;  // rest_poses × dims, then the overall pose
  Record record(uint64_t slot) const;
  std::string text(const Text& t) const { return std::string(strings + t.offset, t.length); }
};

// The view of `bytes` (64-byte aligned), or nullopt unless they are a whole, consistent
// snapshot whose digest is (digest_a, digest_b) (any, when `check_digest` is false): sizes
// within bounds (dims and samples at most 65,536), the rate and scales finite and positive.
std::optional<View> Check(const unsigned char* bytes,
                          size_t size,
                          bool check_digest,
                          uint64_t digest_a,
                          uint64_t digest_b);

}  // namespace efase::synth::format
