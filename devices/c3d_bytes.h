#pragma once

// Byte-level decoding for C3D files: the three processor types' integer and float layouts.
// Internal to devices/ (used by the C3D parameter, reader and writer units).

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string_view>

namespace efase::devices {

// The processor type byte of the parameter section (C3D spec: 83 + type).
enum class C3dProcessor {
  kIntel = 84,  // little-endian integers, IEEE floats
  kDec = 85,    // little-endian integers, VAX F_floating floats
  kMips = 86,   // big-endian integers and IEEE floats (SGI/MIPS)
};

// "intel", "dec", "mips".
std::string_view C3dProcessorName(C3dProcessor processor);

namespace c3d {

inline uint16_t LoadU16(const uint8_t* p, C3dProcessor proc) {
  return proc == C3dProcessor::kMips ? static_cast<uint16_t>(p[0] << 8 | p[1])
                                     : static_cast<uint16_t>(p[1] << 8 | p[0]);
}

inline int16_t LoadI16(const uint8_t* p, C3dProcessor proc) {
  return static_cast<int16_t>(LoadU16(p, proc));
}

// VAX F_floating (DEC): the two 16-bit halves are swapped relative to a little-endian IEEE float,
// and the value is 0.1f x 2^(e-128) where IEEE has 1.f x 2^(e-127): the same bits read as IEEE
// are 4 times too large. For exponents 3..254 subtracting 2 from the exponent field is exact.
inline float DecBitsToFloat(uint32_t vax) {
  const uint32_t bits = (vax << 16) | (vax >> 16);  // swap the 16-bit halves
  const uint32_t exponent = (bits >> 23) & 0xFF;
  if (exponent > 2 && exponent < 255) return std::bit_cast<float>(bits - (2u << 23));
  if (exponent == 0) return 0.0f;  // VAX zero (a set sign bit with e=0 is reserved: read as 0)
  const float mantissa = static_cast<float>((bits & 0x7FFFFF) | 0x800000) / 16777216.0f;
  const float magnitude = std::ldexp(mantissa, static_cast<int>(exponent) - 128);
  return (bits & 0x80000000u) ? -magnitude : magnitude;
}

inline float LoadF32(const uint8_t* p, C3dProcessor proc) {
  uint32_t raw;
  std::memcpy(&raw, p, 4);
  if constexpr (std::endian::native == std::endian::little) {
    if (proc == C3dProcessor::kIntel) return std::bit_cast<float>(raw);
    if (proc == C3dProcessor::kMips) return std::bit_cast<float>(__builtin_bswap32(raw));
    return DecBitsToFloat(raw);
  } else {
    static_assert(std::endian::native == std::endian::little, "big-endian hosts not supported");
  }
}

// Intel (little-endian) stores, for the writer.
inline void StoreU16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v & 0xFF);
  p[1] = static_cast<uint8_t>(v >> 8);
}
inline void StoreI16(uint8_t* p, int16_t v) { StoreU16(p, static_cast<uint16_t>(v)); }
inline void StoreF32(uint8_t* p, float v) {
  const auto bits = std::bit_cast<uint32_t>(v);
  std::memcpy(p, &bits, 4);
}

}  // namespace c3d
}  // namespace efase::devices
