#pragma once

// A duration flag for the benchmarks that run for a wall-clock time: `--NAME=SECONDS` (removed
// from argv, since benchmark::Initialize rejects flags it does not know) or the environment
// variable `env`. Call it in main, before any thread starts.

#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>

#include "base/text.h"

namespace efase {

inline double DurationFlag(
    int& argc, char** argv, const char* name, const char* env, double seconds) {
  // NOLINTNEXTLINE(concurrency-mt-unsafe)
  if (const char* value = std::getenv(env)) {
    if (std::optional<double> s = ParseDouble(value); s && *s > 0) seconds = *s;
  }
  const std::string flag = std::string("--") + name + "=";
  int out = 1;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], flag.c_str(), flag.size()) == 0) {
      const std::optional<double> s = ParseDouble(argv[i] + flag.size());
      if (s && *s > 0) seconds = *s;
      continue;
    }
    argv[out++] = argv[i];
  }
  argc = out;
  return seconds;
}

}  // namespace efase
