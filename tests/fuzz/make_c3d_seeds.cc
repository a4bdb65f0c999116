// Writes small fuzzing seeds: each C3D file given, cut to its header, parameter section and
// first few frames, with the header's last-frame word patched to match. Small seeds keep the
// fuzzer fast while covering every processor type and storage the real files have.
//
//   make_c3d_seeds OUT_DIR [FILE.c3d...]
//
// With no file (a clone without ../shared/data beside it) it only makes OUT_DIR, and says so: the
// fuzzer then starts from the seeds kept in tests/fuzz/seeds/c3d.

#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>

#include "devices/c3d_reader.h"

int main(int argc, char** argv) {
  using namespace efase::devices;
  if (argc < 2) {
    std::cerr << "usage: make_c3d_seeds OUT_DIR [FILE.c3d...]\n";
    return 2;
  }
  if (argc == 2) {
    std::filesystem::create_directories(argv[1]);
    std::cout << "make_c3d_seeds: no C3D files given (no shared data): no seeds made from them\n";
    return 0;
  }
  const std::filesystem::path out_dir = argv[1];
  std::filesystem::create_directories(out_dir);
  int written = 0;
  for (int i = 2; i < argc; ++i) {
    efase::Result<std::unique_ptr<C3dReader>> reader = C3dReader::OpenFile(argv[i]);
    if (!reader.ok()) continue;  // the rejected files are seeds as they are, elsewhere
    const C3dInfo& info = (*reader)->info();
    // Files whose frame range is in TRIAL's 32-bit fields would need those patched too.
    if ((*reader)->parameters().Find("TRIAL", "ACTUAL_END_FIELD") != nullptr) continue;
    const int64_t frames = std::min<int64_t>(info.frames, 3);
    std::ifstream in(argv[i], std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    bytes.resize(static_cast<size_t>(info.data_start + frames * info.frame_bytes));
    // Header word 5: the last frame number, in the file's byte order.
    const auto last = static_cast<uint16_t>(info.first_frame + frames - 1);
    const bool big = info.processor == C3dProcessor::kMips;
    bytes[8] = static_cast<char>(big ? last >> 8 : last & 0xFF);
    bytes[9] = static_cast<char>(big ? last & 0xFF : last >> 8);
    std::ofstream out(out_dir / std::filesystem::path(argv[i]).filename(), std::ios::binary);
    out << bytes;
    ++written;
  }
  std::cout << "make_c3d_seeds: " << written << " seeds in " << out_dir.string() << "\n";
  return 0;
}
