#pragma once

#include <cstddef>
#include <new>
#include <vector>

namespace efase {

namespace internal {
// Memory for large sample arrays: blocks of 4 MiB and more are 2 MiB-aligned and advised to use
// transparent huge pages, so that first touching them costs one page fault per 2 MiB instead of
// one per 4 KiB (about 15 µs each on this kind of machine: 0.3 s for a 120 MB take). Smaller
// blocks come from malloc. Both go back through Free.
void* AllocateSamples(size_t bytes);
void FreeSamples(void* p) noexcept;
}  // namespace internal

// A std::allocator replacement for large, long-lived arrays of samples (a take's frames, a
// database's motion frames). Values are value-initialized as with std::allocator.
template <typename T>
struct SampleAllocator {
  using value_type = T;
  SampleAllocator() noexcept = default;
  template <typename U>
  SampleAllocator(const SampleAllocator<U>&) noexcept {}  // NOLINT(google-explicit-constructor)

  T* allocate(size_t n) {
    if (n > static_cast<size_t>(-1) / sizeof(T)) throw std::bad_array_new_length();
    return static_cast<T*>(internal::AllocateSamples(n * sizeof(T)));
  }
  void deallocate(T* p, size_t) noexcept { internal::FreeSamples(p); }

  template <typename U>
  bool operator==(const SampleAllocator<U>&) const noexcept {
    return true;
  }
};

// Frames and other large float arrays: a std::vector whose big allocations use huge pages.
using FloatBuffer = std::vector<float, SampleAllocator<float>>;

}  // namespace efase
