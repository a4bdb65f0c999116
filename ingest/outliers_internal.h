#pragma once

// Private to the ingest outlier code: helpers shared by swaps.cc and spikes.cc.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

#include "base/status.h"

namespace efase::ingest::internal {

// A view of frames × markers × 3 samples.
struct Samples {
  float* xyz = nullptr;
  int64_t frames = 0;
  int markers = 0;

  float* at(int64_t f, int m) const { return xyz + (f * markers + m) * 3; }
  bool present(int64_t f, int m) const { return !std::isnan(at(f, m)[0]); }
};

// Squared distance between p and q (3 coordinates each), mm².
inline double Distance2(const float* p, const double* q) {
  double d = 0;
  for (int k = 0; k < 3; ++k) d += (p[k] - q[k]) * (p[k] - q[k]);
  return d;
}

// Squared distance between two single-precision points, mm², computed in double.
inline double Distance2(const float* p, const float* q) {
  double d = 0;
  for (int k = 0; k < 3; ++k) d += (static_cast<double>(p[k]) - q[k]) * (p[k] - q[k]);
  return d;
}

// `v` formatted with %g, for error messages.
inline std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// Ok when `value` is finite and > 0; otherwise an error naming `type`.`field` and the value.
inline Status Positive(const char* type, const char* field, double value) {
  if (std::isfinite(value) && value > 0) return Status::Ok();
  return Status::Error(std::string(type) + "." + field + " must be > 0, got " + Number(value));
}

}  // namespace efase::ingest::internal
