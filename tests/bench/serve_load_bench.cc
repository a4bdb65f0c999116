// The stage server held by clients that take and give nothing: `efase serve` (its own process,
// the simulated stage streaming at 120 Hz) on a simulated session's database, while
//   idle:      N event streams filtered to an event that never fires (N = 1,000), and
//   slow:      M connections that send one header line every 5 s and never finish (M = 200;
//              each is opened again when the server drops it, as an attacker would),
// and then while 20 syntheses run at once. Each phase asks /api/status (a new connection each
// time, as a page that just opened; 200 times unloaded, 1,000 times held, 200 times while
// synthesizing) and reports its latency; a server that leaves five requests in a row without
// an answer for 10 s each is not asked more.
//
// Counters, per phase:
//   status_p50_ms, status_p99_ms, status_max_ms   /api/status latency
//   status_failed                                 requests that got no 200 within 10 s
//   rss_mb                                        the server's resident memory during the phase
//   held                                          connections held open by the phase's clients
//   syntheses_ok                                  (synthesis phase) syntheses answered 200
//
// The clients connect from many loopback addresses (127.0.1.x), as many machines on a studio
// network would; one address may hold 256 connections (the server's default).
//
// Run: build/tests/bench/serve_load_bench [--streams=N] [--slow=M] [--efase=BINARY]
// (--efase: another efase binary to measure, e.g. an older build).

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>
// <resolv.h>, which httplib.h includes, defines _res: a name Eigen's headers use.
#undef _res
#include <nlohmann/json.hpp>

#include "tests/bench/serve_child.h"

namespace efase {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

int g_streams = 1000;
int g_slow = 200;
std::string g_efase = EFASE_BINARY;

std::string Flag(int argc, char** argv, const std::string& name, const std::string& fallback) {
  const std::string prefix = "--" + name + "=";
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], prefix.c_str(), prefix.size()) == 0) return argv[i] + prefix.size();
  }
  return fallback;
}

int Run(const std::vector<std::string>& args) {
  std::string command = g_efase;
  for (const std::string& a : args) command += " '" + a + "'";
  return std::system((command + " > /dev/null 2>&1").c_str());
}

// A connection from loopback address 127.0.1.`host`, non-blocking once connected; -1 when it
// could not connect.
int Connect(int port, int host) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in local{};
  local.sin_family = AF_INET;
  local.sin_addr.s_addr = htonl((127u << 24) | (1u << 8) | static_cast<uint32_t>(host));
  bind(fd, reinterpret_cast<const sockaddr*>(&local), sizeof local);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<uint16_t>(port));
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<const sockaddr*>(&to), sizeof to) != 0) {
    close(fd);
    return -1;
  }
  fcntl(fd, F_SETFL, O_NONBLOCK);
  return fd;
}

void SendAll(int fd, const std::string& s) { (void)!send(fd, s.data(), s.size(), MSG_NOSIGNAL); }

// Whether the server closed `fd` (reads and discards what came).
bool Closed(int fd) {
  char sink[4096];
  for (;;) {
    const ssize_t n = recv(fd, sink, sizeof sink, 0);
    if (n == 0) return true;
    if (n < 0) return errno != EAGAIN && errno != EWOULDBLOCK;
  }
}

struct Latency {
  double p50 = 0, p99 = 0, max = 0;
  int failed = 0;
};

Latency AskStatus(int port, int count) {
  std::vector<double> ms;
  Latency l;
  for (int i = 0; i < count; ++i) {
    httplib::Client c("127.0.0.1", port);
    c.set_connection_timeout(10, 0);
    c.set_read_timeout(10, 0);
    const auto t0 = Clock::now();
    auto r = c.Get("/api/status");
    const double took = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    ms.push_back(took);
    if (!r || r->status != 200) {
      // A server that does not answer: five in a row say enough (each waited 10 s).
      if (++l.failed >= 5 && l.failed == static_cast<int>(ms.size())) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::sort(ms.begin(), ms.end());
  l.p50 = ms[ms.size() / 2];
  l.p99 = ms[std::min(ms.size() - 1, static_cast<size_t>(ms.size() * 0.99))];
  l.max = ms.back();
  return l;
}

// The clients that hold the server: streams and slow headers, kept open until Stop().
class Holders {
 public:
  Holders(int port, int streams, int slow) : port_(port) {
    const std::string host = "Host: 127.0.0.1:" + std::to_string(port) + "\r\n";
    stream_request_ = "GET /api/events?names=zzz HTTP/1.1\r\n" + host + "\r\n";
    slow_start_ = "GET /api/status HTTP/1.1\r\n" + host;
    for (int i = 0; i < streams; ++i) {
      const int fd = Connect(port, 10 + i / 200);
      if (fd >= 0) SendAll(fd, stream_request_);
      streams_.push_back(fd);
    }
    for (int i = 0; i < slow; ++i) slow_.push_back(OpenSlow(i));
    thread_ = std::thread([this] { Dribble(); });
  }
  ~Holders() { Stop(); }
  void Stop() {
    if (stop_.exchange(true)) return;
    thread_.join();
    for (int fd : streams_) close(fd);
    for (int fd : slow_) close(fd);
  }
  int held() {
    std::lock_guard lock(mu_);
    int n = 0;
    for (int fd : streams_) n += fd >= 0 && !Closed(fd);
    for (int fd : slow_) n += fd >= 0;
    return n;
  }

 private:
  int OpenSlow(int i) {
    const int fd = Connect(port_, 100 + i / 200);
    if (fd >= 0) SendAll(fd, slow_start_);
    return fd;
  }
  void Dribble() {
    for (int tick = 0; !stop_; ++tick) {
      for (int i = 0; i < 50 && !stop_; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      std::lock_guard lock(mu_);
      for (size_t i = 0; i < slow_.size(); ++i) {
        if (slow_[i] < 0 || Closed(slow_[i])) {
          if (slow_[i] >= 0) close(slow_[i]);
          slow_[i] = OpenSlow(static_cast<int>(i));  // dropped at its deadline: again
        } else {
          SendAll(slow_[i], "X-Slow-" + std::to_string(tick) + ": 1\r\n");
        }
      }
    }
  }
  int port_;
  std::string stream_request_, slow_start_;
  std::mutex mu_;
  std::vector<int> streams_, slow_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

const std::string& Database() {
  static const std::string db = [] {
    const fs::path dir =
        fs::temp_directory_path() / ("efase_serve_load_" + std::to_string(getpid()));
    fs::create_directories(dir);
    const std::string path = (dir / "load.sqlite").string();
    Run({"sim",
         "session",
         "--out",
         (dir / "session").string(),
         "--sentences",
         "6",
         "--stage-alignment"});
    Run({"ingest", "--db", path, (dir / "session" / "session.json").string()});
    Run({"db", "rebuild", "--db", path});
    return path;
  }();
  return db;
}

void Report(benchmark::State& state, const Latency& l, double rss, int held) {
  state.counters["status_p50_ms"] = l.p50;
  state.counters["status_p99_ms"] = l.p99;
  state.counters["status_max_ms"] = l.max;
  state.counters["status_failed"] = l.failed;
  state.counters["rss_mb"] = rss;
  state.counters["held"] = held;
}

void Quiet(benchmark::State& state) {
  const ServeChild server = StartServe(g_efase, Database());
  if (server.port <= 0) return state.SkipWithError("efase serve did not start");
  for (auto _ : state) {
    std::this_thread::sleep_for(std::chrono::seconds(1));
    const Latency l = AskStatus(server.port, 200);
    Report(state, l, RssMb(server.pid), 0);
  }
  kill(server.pid, SIGTERM);
  waitpid(server.pid, nullptr, 0);
}

void Held(benchmark::State& state) {
  const ServeChild server = StartServe(g_efase, Database());
  if (server.port <= 0) return state.SkipWithError("efase serve did not start");
  for (auto _ : state) {
    Holders holders(server.port, g_streams, g_slow);
    std::this_thread::sleep_for(std::chrono::seconds(2));
    // 1,000 requests (about 11 s): past the slow connections' deadline, when they are dropped
    // and opened again.
    const Latency l = AskStatus(server.port, 1000);
    Report(state, l, RssMb(server.pid), holders.held());
    holders.Stop();
  }
  kill(server.pid, SIGTERM);
  waitpid(server.pid, nullptr, 0);
}

void HeldWhileSynthesizing(benchmark::State& state) {
  const ServeChild server = StartServe(g_efase, Database());
  if (server.port <= 0) return state.SkipWithError("efase serve did not start");
  for (auto _ : state) {
    Holders holders(server.port, g_streams, g_slow);
    std::atomic<int> ok{0};
    std::atomic<bool> stop{false};
    std::vector<std::thread> synth;
    for (int k = 0; k < 20; ++k) {
      synth.emplace_back([&, k] {
        while (!stop) {
          httplib::Client c("127.0.0.1", server.port);
          c.set_read_timeout(120, 0);
          const nlohmann::json body = {
              {"text", "Please go on, because Jeff's father has no idea " + std::to_string(k)}};
          auto r = c.Post("/api/synth", body.dump(), "application/json");
          if (r && r->status == 200) ++ok;
        }
      });
    }
    std::this_thread::sleep_for(std::chrono::seconds(3));
    const Latency l = AskStatus(server.port, 200);
    const double rss = RssMb(server.pid);
    const int held = holders.held();
    stop = true;
    for (std::thread& t : synth) t.join();
    Report(state, l, rss, held);
    state.counters["syntheses_ok"] = ok.load();
    holders.Stop();
  }
  kill(server.pid, SIGTERM);
  waitpid(server.pid, nullptr, 0);
}

BENCHMARK(Quiet)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);
BENCHMARK(Held)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);
BENCHMARK(HeldWhileSynthesizing)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);

}  // namespace
}  // namespace efase

int main(int argc, char** argv) {
  efase::g_streams = std::stoi(efase::Flag(argc, argv, "streams", "1000"));
  efase::g_slow = std::stoi(efase::Flag(argc, argv, "slow", "200"));
  efase::g_efase = efase::Flag(argc, argv, "efase", EFASE_BINARY);
  // The clients' own descriptors: as many as this process may have.
  rlimit files{};
  if (getrlimit(RLIMIT_NOFILE, &files) == 0) {
    files.rlim_cur = files.rlim_max;
    setrlimit(RLIMIT_NOFILE, &files);
  }
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (i > 0 &&
        (std::strncmp(argv[i], "--streams=", 10) == 0 || std::strncmp(argv[i], "--slow=", 7) == 0 ||
         std::strncmp(argv[i], "--efase=", 8) == 0)) {
      continue;
    }
    rest.push_back(argv[i]);
  }
  int count = static_cast<int>(rest.size());
  benchmark::Initialize(&count, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
