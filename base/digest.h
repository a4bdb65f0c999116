#pragma once

// A fast 128-bit digest of words and bytes, for telling apart things computed from different
// inputs (cache keys, file identities): two independent 64-bit chains, each word mixed in by
// splitmix64's finalizer, under which every input bit reaches every output bit. Not a
// cryptographic hash (base/sha256.h is one).

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace efase {

struct Digest128 {
  uint64_t a = 0x243f6a8885a308d3ULL;
  uint64_t b = 0x13198a2e03707344ULL;

  static uint64_t Mix(uint64_t x) {
    x += 0x9e3779b97f4a7c15ULL;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
  }
  void Add(uint64_t word) {
    a = Mix(a ^ word);
    b = Mix(b + word * 0xd6e8feb86659fd93ULL);
  }
  // The bytes, eight at a time, then their count (so that no input is a prefix of another's).
  void AddBytes(const void* p, size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
      uint64_t w;
      std::memcpy(&w, c + i, 8);
      Add(w);
    }
    uint64_t tail = 0;
    if (i < n) std::memcpy(&tail, c + i, n - i);
    Add(tail);
    Add(n);
  }
  bool operator==(const Digest128& o) const { return a == o.a && b == o.b; }
};

}  // namespace efase
