// libFuzzer target for the node library's snapshot check (synth/library_format.h), which is all
// that stands between a file beside the database and the library's pointers into it: any bytes
// must be refused, or give a view whose every section, record, string, frame range and rest
// pose can be read within the bytes.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <optional>

#include "synth/library_format.h"

namespace {

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "library_snapshot_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace format = efase::synth::format;
  // The check wants its bytes aligned as a mapped file's are; the buffer ends with them where
  // it can, so that a read past the end is the sanitizer's to catch.
  const size_t rounded = std::max<size_t>(64, (size + 63) / 64 * 64);
  std::unique_ptr<unsigned char, decltype(&std::free)> buffer(
      static_cast<unsigned char*>(std::aligned_alloc(64, rounded)), &std::free);
  if (size > 0) std::memcpy(buffer.get(), data, size);
  const std::optional<format::View> view = format::Check(buffer.get(), size, false, 0, 0);
  if (!view) return 0;
  const format::Header& h = view->header;
  const auto* end = reinterpret_cast<const char*>(buffer.get()) + size;
  Require(h.dims >= 1 && h.samples >= 1, "dimensions");
  double sum = 0;
  size_t text = 0;
  for (uint64_t s = 0; s < h.nodes; ++s) {
    const format::Record r = view->record(s);
    Require(r.frames >= 1, "frames");
    Require(r.predecessor >= -1 && static_cast<uint64_t>(r.predecessor + 1) <= h.nodes,
            "predecessor");
    const float* c = view->coefficients + r.coefficients;
    Require(reinterpret_cast<const char*>(c + r.frames * h.dims) <= end, "frames within");
    for (int64_t i = 0; i < r.frames * h.dims; ++i) sum += c[i];
    const float* f = view->features + s * (h.samples + 5) * h.dims;
    Require(reinterpret_cast<const char*>(f + (h.samples + 5) * h.dims) <= end, "features");
    for (int64_t i = 0; i < (h.samples + 5) * h.dims; ++i) sum += f[i];
    for (const format::Text& t : {r.take, r.sentence, r.phone, r.prev, r.next, r.emotion}) {
      text += view->text(t).size();
    }
  }
  for (uint64_t i = 0; i < h.rest_poses; ++i) text += view->text(view->rest_names[i]).size();
  const float* poses = view->rest_poses;
  Require(reinterpret_cast<const char*>(poses + (h.rest_poses + 1) * h.dims) <= end, "poses");
  for (uint64_t i = 0; i < (h.rest_poses + 1) * h.dims; ++i) sum += poses[i];
  volatile double sink = sum + static_cast<double>(text);
  (void)sink;
  return 0;
}
