// What every efase command costs before it does anything: `efase help` and `efase inspect` of a
// small file, run as fresh processes, against two programs that do nothing: one linked with
// nothing, and one linked with what efase linked before it stopped loading OpenCV's imgcodecs
// and videoio and libpq at start (startup_peer). Reports wall time per run and the peak
// resident memory of the child (getrusage's ru_maxrss).
//
//   build/tests/bench/startup_bench

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "devices/take.h"
#include "devices/trc.h"

extern char** environ;

namespace {

// Runs `argv` with its output thrown away; its peak resident set in KiB.
long RunOnce(const std::vector<std::string>& args) {
  std::vector<std::string> copy = args;
  std::vector<char*> argv;
  for (std::string& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = -1;
  const int spawned = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) return -1;
  int status = 0;
  rusage usage{};
  if (wait4(pid, &status, 0, &usage) != pid || !WIFEXITED(status)) return -1;
  return usage.ru_maxrss;
}

void Start(benchmark::State& state, const std::vector<std::string>& args) {
  long peak = 0;
  for (auto _ : state) {
    const long kib = RunOnce(args);
    if (kib < 0) {
      state.SkipWithError("the program did not run");
      return;
    }
    peak = std::max(peak, kib);
  }
  state.counters["peak_rss_MB"] = static_cast<double>(peak) / 1024.0;
}

// A small TRC file (3 markers, 10 frames) for `inspect`.
std::string SmallFile() {
  static const std::string path = [] {
    const std::filesystem::path p =
        std::filesystem::temp_directory_path() / ("efase_startup_" + std::to_string(getpid()));
    std::filesystem::create_directories(p);
    efase::devices::Take take;
    take.meta.rate_hz = 120;
    take.layout.names = {"A", "B", "C"};
    take.xyz.assign(10 * 3 * 3, 1.5f);
    const std::string file = (p / "small.trc").string();
    (void)efase::devices::WriteTrcFile(file, take);
    return file;
  }();
  return path;
}

}  // namespace

BENCHMARK_CAPTURE(Start, efase_help, std::vector<std::string>{EFASE_BINARY, "help"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);
BENCHMARK_CAPTURE(Start,
                  efase_inspect_small,
                  std::vector<std::string>{EFASE_BINARY, "inspect", SmallFile()})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);
BENCHMARK_CAPTURE(Start, nothing_linked, std::vector<std::string>{STARTUP_BARE})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);
BENCHMARK_CAPTURE(Start,
                  old_links_opencv_videoio_imgcodecs_libpq,
                  std::vector<std::string>{STARTUP_OLD_LINKS})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  std::error_code ec;
  std::filesystem::remove_all(std::filesystem::path(SmallFile()).parent_path(), ec);
  return 0;
}
