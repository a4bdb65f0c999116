#pragma once

// The glTF 2.0 numbers both the writer (gltf.cc) and the reader (gltf_reader.cc) use: component
// types, buffer targets, the primitive mode, the GLB container's magic and chunk types. Internal
// to face/.

#include <cstdint>

namespace efase::face::gltf_format {

inline constexpr double kMetresPerMm = 0.001;
inline constexpr double kMmPerMetre = 1000;
inline constexpr int kByte = 5120;           // componentType BYTE
inline constexpr int kUnsignedByte = 5121;   // componentType UNSIGNED_BYTE
inline constexpr int kShort = 5122;          // componentType SHORT
inline constexpr int kUnsignedShort = 5123;  // componentType UNSIGNED_SHORT
inline constexpr int kUnsignedInt = 5125;    // componentType UNSIGNED_INT
inline constexpr int kFloat = 5126;          // componentType FLOAT
inline constexpr int kArrayBuffer = 34962;
inline constexpr int kElementArrayBuffer = 34963;
inline constexpr int kTriangles = 4;               // primitive mode TRIANGLES
inline constexpr uint32_t kGlbMagic = 0x46546C67;  // "glTF", little-endian
inline constexpr uint32_t kJsonChunk = 0x4E4F534A;
inline constexpr uint32_t kBinChunk = 0x004E4942;

}  // namespace efase::face::gltf_format
