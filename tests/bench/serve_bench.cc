// The stage server's live event stream under load: `efase serve` (its own process, the simulated
// stage at 120 Hz) with ten clients reading the frame events for a fixed wall-clock time (60 s
// by default), and one more client that connects and never reads.
//
// Counters:
//   clients            clients that read (10)
//   frames_min, _max   frames each reading client received
//   gaps               frame indices a reading client missed, summed over the clients
//   drops              reading clients whose stream ended before the time was up
//   rate_hz            frames a second, per reading client (mean)
//   rss_start_mb,      the server's resident memory after the clients connected, its largest
//   rss_max_mb,        over the run (sampled every second) and at the end
//   rss_end_mb
//   stalled_dropped    events the server dropped from the stalled client's queue
//   stalled_closed     1 when the server had closed the stalled client's connection by the end
//   server_lost        frames the server's device adapter lost on the way from the stage
//
// Run: build/tests/bench/serve_bench [--serve_seconds=N] (or EFASE_SERVE_BENCH_SECONDS=N).

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>
// <resolv.h>, which httplib.h includes, defines _res: a name Eigen's headers use.
#undef _res
#include <nlohmann/json.hpp>

#include "store/store.h"
#include "tests/bench/bench_flags.h"
#include "tests/bench/serve_child.h"

namespace efase {
namespace {

namespace fs = std::filesystem;

double g_duration_s = 60;
constexpr int kClients = 10;

struct ClientResult {
  int64_t frames = 0, gaps = 0;
  bool dropped = false;
};

// Reads the frame events until `end`; counts frames and missed indices.
ClientResult ReadFrames(int port, std::chrono::steady_clock::time_point end) {
  ClientResult r;
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(5, 0);
  std::string buffer;
  int64_t last = -1;
  bool ended_early = true;
  c.Get("/api/events?names=frame", [&](const char* data, size_t n) {
    buffer.append(data, n);
    size_t at;
    while ((at = buffer.find("\"i\":")) != std::string::npos) {
      const int64_t i = std::atoll(buffer.c_str() + at + 4);
      if (last >= 0 && i != last + 1) r.gaps += std::max<int64_t>(0, i - last - 1);
      last = i;
      ++r.frames;
      const size_t next = buffer.find("\n\n", at);
      if (next == std::string::npos) {
        buffer.erase(0, at + 4);
        break;
      }
      buffer.erase(0, next + 2);
    }
    if (std::chrono::steady_clock::now() >= end) {
      ended_early = false;
      return false;
    }
    return true;
  });
  r.dropped = ended_early;
  return r;
}

void ServeEvents(benchmark::State& state) {
  const fs::path dir =
      fs::temp_directory_path() / ("efase_serve_bench_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string db = (dir / "bench.sqlite").string();
  {
    auto store = store::Store::Open(db);
    if (!store.ok()) {
      state.SkipWithError(store.message().c_str());
      return;
    }
  }
  for (auto _ : state) {
    const ServeChild server = StartServe(EFASE_BINARY, db);
    if (server.port <= 0) {
      state.SkipWithError("efase serve did not start");
      return;
    }
    std::this_thread::sleep_for(std::chrono::seconds(2));  // the simulated stage starts streaming
    // The stalled client: asks for the stream and never reads it.
    const int stalled = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(server.port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    int small = 4096;
    setsockopt(stalled, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    if (connect(stalled, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0) {
      const std::string request =
          "GET /api/events HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(server.port) + "\r\n\r\n";
      (void)!write(stalled, request.data(), request.size());
    }
    const auto end = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(g_duration_s));
    std::vector<ClientResult> results(kClients);
    std::vector<std::thread> clients;
    for (int k = 0; k < kClients; ++k) {
      clients.emplace_back([&, k] { results[k] = ReadFrames(server.port, end); });
    }
    std::this_thread::sleep_for(std::chrono::seconds(1));
    const double rss_start = RssMb(server.pid);
    double rss_max = rss_start;
    while (std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(std::chrono::seconds(1));
      rss_max = std::max(rss_max, RssMb(server.pid));
    }
    for (std::thread& t : clients) t.join();
    const double rss_end = RssMb(server.pid);
    nlohmann::json status;
    {
      httplib::Client c("127.0.0.1", server.port);
      if (auto r = c.Get("/api/status")) status = nlohmann::json::parse(r->body, nullptr, false);
    }
    // Whether the server let go of the stalled client (its writes time out): its socket ends.
    fcntl(stalled, F_SETFL, O_NONBLOCK);
    char sink[65536];
    ssize_t got;
    while ((got = recv(stalled, sink, sizeof sink, 0)) > 0) {
    }
    const bool stalled_closed = got == 0;
    close(stalled);
    kill(server.pid, SIGTERM);
    waitpid(server.pid, nullptr, 0);
    int64_t lo = INT64_MAX, hi = 0, gaps = 0, drops = 0, sum = 0;
    for (const ClientResult& r : results) {
      lo = std::min(lo, r.frames);
      hi = std::max(hi, r.frames);
      gaps += r.gaps;
      drops += r.dropped ? 1 : 0;
      sum += r.frames;
    }
    state.counters["clients"] = kClients;
    state.counters["frames_min"] = static_cast<double>(lo);
    state.counters["frames_max"] = static_cast<double>(hi);
    state.counters["gaps"] = static_cast<double>(gaps);
    state.counters["drops"] = static_cast<double>(drops);
    state.counters["rate_hz"] = static_cast<double>(sum) / kClients / g_duration_s;
    state.counters["rss_start_mb"] = rss_start;
    state.counters["rss_max_mb"] = rss_max;
    state.counters["rss_end_mb"] = rss_end;
    state.counters["stalled_closed"] = stalled_closed ? 1 : 0;
    if (status.is_object()) {
      state.counters["stalled_dropped"] = status["events"].value("dropped", 0.0);
      state.counters["server_lost"] = status["device"].value("frames_lost", 0.0);
    }
  }
  fs::remove_all(dir);
}
BENCHMARK(ServeEvents)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);

}  // namespace
}  // namespace efase

int main(int argc, char** argv) {
  efase::g_duration_s =
      efase::DurationFlag(argc, argv, "serve_seconds", "EFASE_SERVE_BENCH_SECONDS", 60);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
