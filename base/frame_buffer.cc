#include "base/frame_buffer.h"

#include <cstdlib>

#include <sys/mman.h>

namespace efase::internal {
namespace {

constexpr size_t kHugePage = size_t{2} << 20;
constexpr size_t kHugeThreshold = size_t{4} << 20;

}  // namespace

void* AllocateSamples(size_t bytes) {
  void* p = nullptr;
  if (bytes >= kHugeThreshold) {
    const size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    p = std::aligned_alloc(kHugePage, rounded);
    // Advice only: where transparent huge pages are off this changes nothing.
    if (p != nullptr) madvise(p, rounded, MADV_HUGEPAGE);
  } else {
    p = std::malloc(bytes == 0 ? 1 : bytes);
  }
  if (p == nullptr) throw std::bad_alloc();
  return p;
}

void FreeSamples(void* p) noexcept { std::free(p); }

}  // namespace efase::internal
