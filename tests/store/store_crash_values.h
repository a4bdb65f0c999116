#pragma once

// What the kill test's writer (store_crash_writer) writes, so that the test can check it.

#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>

#include "base/frame_buffer.h"
#include "devices/take.h"

namespace efase::store {

inline devices::MarkerLayout CrashLayout(int markers) {
  devices::MarkerLayout layout;
  for (int m = 0; m < markers; ++m) layout.names.push_back("C" + std::to_string(m));
  return layout;
}

inline std::string CrashTakeId(const std::string& prefix, int n) {
  char suffix[16];
  std::snprintf(suffix, sizeof(suffix), "_%04d", n);
  return prefix + suffix;
}

// Value i of take n: exact small integers in float, every 13th missing.
inline float CrashTakeValue(int64_t n, size_t i) {
  if (i % 13 == 6) return std::numeric_limits<float>::quiet_NaN();
  return static_cast<float>((static_cast<int64_t>(i) + n * 7919) % 4000037);
}

inline void FillCrashTake(int64_t n, FloatBuffer& xyz) {
  for (size_t i = 0; i < xyz.size(); ++i) xyz[i] = CrashTakeValue(n, i);
}

// The alignment the writer saves as revision `revision`: JSON text of about `bytes` bytes, its
// phonemes numbered from the revision so that every revision differs throughout.
inline std::string CrashAlignmentText(int64_t revision, size_t bytes) {
  std::string text = "{\"revision\": " + std::to_string(revision) + ", \"phonemes\": [";
  for (int64_t i = 0; text.size() < bytes; ++i) {
    if (i > 0) text += ", ";
    const int64_t v = (revision * 7919 + i * 31) % 100003;
    text += "{\"label\": \"p" + std::to_string(v) + "\", \"start_ms\": " + std::to_string(i * 10) +
            ", \"end_ms\": " + std::to_string(i * 10 + 10) + "}";
  }
  return text + "]}";
}

// Value i of a recording (counted over all its frames, gaps included).
inline float CrashRecordingValue(int64_t i) { return static_cast<float>(i % 8000009); }

}  // namespace efase::store
