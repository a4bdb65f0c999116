// libFuzzer target for the C3D reader: any bytes either read or give one error line; a file
// that reads writes back and reads again with the same shape.

#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>

#include "devices/c3d_reader.h"
#include "devices/c3d_writer.h"

namespace {

void Require(bool condition) {
  if (!condition) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efase::devices;
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size), std::ios::binary);
  efase::Result<Take> take = ReadC3d(in, "fuzz.c3d");
  if (!take.ok()) {
    Require(take.message().find('\n') == std::string::npos);
    return 0;
  }
  Require(take->xyz.size() == static_cast<size_t>(take->frames() * take->markers() * 3));
  std::ostringstream out(std::ios::binary);
  // A file may carry labels or counts our writer refuses (duplicate rules, 255-char limits);
  // what it writes must read back.
  if (!WriteC3d(out, *take, {}, "fuzz_out.c3d").ok()) return 0;
  std::istringstream again(out.str(), std::ios::binary);
  efase::Result<Take> back = ReadC3d(again, "fuzz_out.c3d");
  Require(back.ok());
  Require(back->xyz.size() == take->xyz.size());
  Require(back->layout.names == take->layout.names);
  return 0;
}
