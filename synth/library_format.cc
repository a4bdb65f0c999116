#include "synth/library_format.h"

#include <cmath>
#include <cstring>

namespace efase::synth::format {

Record View::record(uint64_t slot) const {
  Record r;
  std::memcpy(&r, records + slot * sizeof(Record), sizeof r);
  return r;
}

std::optional<View> Check(const unsigned char* bytes,
                          size_t size,
                          bool check_digest,
                          uint64_t digest_a,
                          uint64_t digest_b) {
  if (size < sizeof(Header) || reinterpret_cast<uintptr_t>(bytes) % kAlign != 0) return {};
  View v;
  Header& h = v.header;
  std::memcpy(&h, bytes, sizeof h);
  const auto within = [&](uint64_t offset, uint64_t count, uint64_t each) {
    return offset <= size && count <= (size - offset) / each;
  };
  uint64_t features = 0;
  const bool sized =
      h.dims >= 1 && h.dims <= (1 << 16) && h.samples >= 1 && h.samples <= (1 << 16) &&
      std::isfinite(h.rate_hz) && h.rate_hz > 0 && std::isfinite(h.variance) && h.variance > 0 &&
      std::isfinite(h.velocity_variance) && h.velocity_variance > 0 &&
      !__builtin_mul_overflow(
          static_cast<uint64_t>(h.samples) + 5, static_cast<uint64_t>(h.dims), &features) &&
      !__builtin_mul_overflow(features, h.nodes, &features);
  const uint64_t pose_bytes = sizeof(float) * static_cast<uint64_t>(h.dims);
  if (std::memcmp(h.magic, kMagic, sizeof kMagic) != 0 || h.format != kFormat ||
      h.byte_order != kByteOrder || h.record_bytes != sizeof(Record) ||
      h.header_bytes != sizeof(Header) ||
      (check_digest && (h.digest_a != digest_a || h.digest_b != digest_b)) ||
      h.file_bytes != size || !sized || h.feature_floats != features ||
      !within(h.strings_offset, h.strings_bytes, 1) ||
      !within(h.records_offset, h.nodes, sizeof(Record)) ||
      !within(h.coefficients_offset, h.coefficient_floats, sizeof(float)) ||
      !within(h.features_offset, h.feature_floats, sizeof(float)) ||
      !within(h.rest_offset, h.rest_poses, sizeof(Text) + pose_bytes) ||
      !within(h.rest_offset + h.rest_poses * (sizeof(Text) + pose_bytes), 1, pose_bytes) ||
      h.coefficients_offset % alignof(float) != 0 || h.features_offset % alignof(float) != 0 ||
      h.rest_offset % alignof(float) != 0) {
    return {};
  }
  v.strings = reinterpret_cast<const char*>(bytes + h.strings_offset);
  v.records = bytes + h.records_offset;
  v.coefficients = reinterpret_cast<const float*>(bytes + h.coefficients_offset);
  v.features = reinterpret_cast<const float*>(bytes + h.features_offset);
  v.rest_names = reinterpret_cast<const Text*>(bytes + h.rest_offset);
  v.rest_poses =
      reinterpret_cast<const float*>(bytes + h.rest_offset + h.rest_poses * sizeof(Text));
  const auto text_ok = [&](const Text& t) {
    return t.offset <= h.strings_bytes && t.length <= h.strings_bytes - t.offset;
  };
  for (uint64_t s = 0; s < h.nodes; ++s) {
    const Record r = v.record(s);
    const bool ok =
        r.frames >= 1 && r.predecessor >= -1 && r.predecessor < static_cast<int64_t>(h.nodes) &&
        (r.origin == kCaptured || r.origin == kDrawn) && r.coefficients <= h.coefficient_floats &&
        static_cast<uint64_t>(r.frames) <= (h.coefficient_floats - r.coefficients) / h.dims &&
        (s == 0 || v.record(s - 1).id < r.id) && text_ok(r.take) && text_ok(r.sentence) &&
        text_ok(r.phone) && text_ok(r.prev) && text_ok(r.next) && text_ok(r.emotion);
    if (!ok) return {};
  }
  for (uint64_t i = 0; i < h.rest_poses; ++i) {
    if (!text_ok(v.rest_names[i])) return {};
  }
  return v;
}

}  // namespace efase::synth::format
