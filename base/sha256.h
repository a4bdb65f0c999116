#pragma once

// SHA-256 (FIPS 180-4, section 6.2): content hashes of imported files, so that the database can
// tell a file it already holds from a new one.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

#include "base/status.h"

namespace efase {

// An incremental SHA-256: Update with the bytes in any number of pieces, then HexDigest. Not
// thread-safe; one object per stream of bytes.
class Sha256 {
 public:
  Sha256();
  // Appends `size` bytes at `bytes` (may be null when size is 0).
  void Update(const void* bytes, size_t size);
  // The 64 lowercase hex digits of the digest of everything appended so far. Finishes the hash:
  // the object starts over empty afterwards.
  std::string HexDigest();

 private:
  void Reset();
  void Compress(const uint8_t* block);

  std::array<uint32_t, 8> state_;
  std::array<uint8_t, 64> block_;
  size_t block_size_ = 0;     // bytes waiting in block_
  uint64_t total_bytes_ = 0;  // bytes appended since the start
};

// The SHA-256 of `size` bytes as 64 lowercase hex digits.
std::string Sha256Hex(const void* bytes, size_t size);

// The SHA-256 of a file's content, read in 1 MiB pieces. Errors name the file (missing,
// unreadable).
Result<std::string> Sha256OfFile(const std::string& path);

}  // namespace efase
