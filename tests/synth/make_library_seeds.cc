// Writes node-library snapshots of small libraries built in memory into the folder given, as
// seeds for library_snapshot_fuzz (tests/fuzz/seeds/library was written by it): different
// sizes, dimensions, deleted nodes.
//   build/tests/synth/make_library_seeds tests/fuzz/seeds/library

#include <cstdio>
#include <filesystem>
#include <string>

#include "tests/synth/small_library.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_library_seeds DIR\n");
    return 2;
  }
  std::filesystem::create_directories(argv[1]);
  int written = 0;
  for (int k = 0; k < 3; ++k) {
    efase::synth::SmallLibrarySpec spec;
    spec.seed = 11 + k;
    spec.dims = 2 + k;
    spec.takes = 2 + k;
    if (k == 1) spec.deleted = {2};
    auto lib = efase::synth::SmallLibrary(spec);
    const std::string path =
        (std::filesystem::path(argv[1]) / ("seed" + std::to_string(k))).string();
    const efase::Status s = lib->WriteSnapshot(path, {1, 2});
    if (!s.ok()) {
      std::fprintf(stderr, "make_library_seeds: %s\n", s.message().c_str());
      return 1;
    }
    ++written;
  }
  std::printf("make_library_seeds: %d snapshots in %s\n", written, argv[1]);
  return 0;
}
