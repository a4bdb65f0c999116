// libFuzzer target for the acoustic model's readers (align/acoustic_model.h): the input's first
// byte picks a file (mdef, means, sendump, transition_matrices, feat.params), the rest is its
// bytes; the model's other files are Debian's own. Any bytes load or give one error line, and a
// model that loads answers every phone's HMM with senones it has.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include "align/acoustic_model.h"

namespace {

namespace fs = std::filesystem;

constexpr const char* kFiles[] = {
    "mdef", "means", "sendump", "transition_matrices", "feat.params", "variances"};

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "acoustic_model_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

// A copy of the real model, made once (removed at exit); each input replaces one file and puts
// it back after.
struct Folder {
  fs::path path;
  ~Folder() {
    std::error_code ignored;
    fs::remove_all(path, ignored);
  }
};

const fs::path& ModelCopy() {
  static const Folder folder{[] {
    const fs::path d = fs::temp_directory_path() / ("efase_model_fuzz_" + std::to_string(getpid()));
    fs::create_directories(d);
    for (const char* f : kFiles) {
      fs::copy_file(fs::path(efase::align::kDefaultAcousticModelDir) / f,
                    d / f,
                    fs::copy_options::overwrite_existing);
    }
    return d;
  }()};
  return folder.path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const char* file = kFiles[data[0] % (sizeof kFiles / sizeof kFiles[0])];
  const fs::path& dir = ModelCopy();
  {
    std::ofstream out(dir / file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data + 1), static_cast<std::streamsize>(size - 1));
  }
  auto model = efase::align::AcousticModel::Load(dir.string());
  if (!model.ok()) {
    Require(model.message().find('\n') == std::string::npos, "an error is one line");
  } else {
    const auto& m = **model;
    for (int p = 0; p < m.phone_count(); ++p) {
      for (int q : {0, p, m.phone_count() - 1}) {
        const efase::align::PhoneHmm hmm =
            m.Hmm(p, q, m.silence(), efase::align::WordPosition::kBegin);
        for (int s : hmm.senones) Require(s >= 0 && s < m.senone_count(), "senones in range");
        for (int s : hmm.senones)
          Require(m.SenoneCodebook(s) >= 0 && m.SenoneCodebook(s) < m.phone_count(),
                  "codebooks in range");
      }
    }
  }
  fs::copy_file(fs::path(efase::align::kDefaultAcousticModelDir) / file,
                dir / file,
                fs::copy_options::overwrite_existing);
  return 0;
}
