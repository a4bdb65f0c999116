// libFuzzer target for the TRC reader: any bytes must give a take that keeps the data model's
// invariants and survives WriteTrc and ReadTrc unchanged, or a one-line error naming the file.

#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>

#include "base/status.h"
#include "devices/take.h"
#include "devices/trc.h"

namespace {

constexpr char kName[] = "fuzz.trc";

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "trc_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

// What every take ReadTrc returns must satisfy.
void CheckTake(const efase::devices::Take& take) {
  Require(take.markers() >= 1, "at least one marker");
  Require(take.xyz.size() == static_cast<size_t>(take.frames()) * take.markers() * 3,
          "xyz.size() == frames x markers x 3");
  Require(efase::devices::Validate(take).ok(), "Validate() passes");
  Require(std::isfinite(take.meta.rate_hz) && take.meta.rate_hz > 0, "rate is positive");
  Require(!take.units.empty(), "units are set");
  for (size_t i = 0; i < take.xyz.size(); i += 3) {
    const int nans =
        std::isnan(take.xyz[i]) + std::isnan(take.xyz[i + 1]) + std::isnan(take.xyz[i + 2]);
    Require(nans == 0 || nans == 3, "a sample is all NaN or has no NaN");
    for (int c = 0; c < 3; ++c) Require(!std::isinf(take.xyz[i + c]), "no infinite coordinate");
  }
}

bool SameBits(float a, float b) {
  return std::isnan(a) ? std::isnan(b) : std::bit_cast<uint32_t>(a) == std::bit_cast<uint32_t>(b);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  const efase::Result<efase::devices::Take> take = efase::devices::ReadTrc(in, kName);
  if (!take.ok()) {
    const std::string& message = take.message();
    Require(message.rfind(std::string(kName) + ":", 0) == 0, "an error names the file");
    Require(message.find('\n') == std::string::npos, "an error is one line");
    return 0;
  }
  CheckTake(*take);

  std::ostringstream out;
  const efase::Status written = efase::devices::WriteTrc(out, *take, kName);
  if (!written.ok()) std::fprintf(stderr, "%s\n", written.message().c_str());
  Require(written.ok(), "WriteTrc accepts what ReadTrc returns");
  std::istringstream back(out.str());
  const efase::Result<efase::devices::Take> again = efase::devices::ReadTrc(back, kName);
  if (!again.ok()) std::fprintf(stderr, "%s\n", again.message().c_str());
  Require(again.ok(), "ReadTrc reads what WriteTrc wrote");
  Require(again->frames() == take->frames(), "same frame count after a round trip");
  Require(again->layout.names == take->layout.names, "same names after a round trip");
  Require(again->xyz.size() == take->xyz.size(), "same sample count after a round trip");
  Require(again->units == take->units, "same units after a round trip");
  Require(again->meta.rate_hz == take->meta.rate_hz, "same rate after a round trip");
  Require(take->frames() == 0 || again->first_frame == take->first_frame,
          "same first frame after a round trip");
  for (size_t i = 0; i < take->xyz.size(); ++i) {
    Require(SameBits(take->xyz[i], again->xyz[i]), "same samples after a round trip");
  }
  return 0;
}
