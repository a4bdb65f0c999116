#include "sim/stream_server.h"

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <random>
#include <span>
#include <system_error>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "base/text.h"
#include "devices/marker_stream.h"

namespace efase::sim {
namespace {

Status CheckIpv4(const std::string& address, const char* field) {
  in_addr parsed{};
  if (inet_pton(AF_INET, address.c_str(), &parsed) == 1) return Status::Ok();
  return Status::Error(std::string("StreamServerOptions.") + field + ": '" + Printable(address) +
                       "' is not a numeric IPv4 address such as 127.0.0.1");
}

std::string ErrnoText(int error) { return std::system_category().message(error); }

// A value in [0, 1) that depends only on the three arguments (splitmix64 finalizer), so that a
// fault drawn for frame `index` is the same in every run with the same seed.
uint64_t Mix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
double Uniform(uint64_t seed, uint64_t index, uint64_t stream) {
  return static_cast<double>(Mix(seed ^ Mix(index ^ Mix(stream))) >> 11) * 0x1p-53;
}
constexpr uint64_t kJitterStream = 0;
constexpr uint64_t kMissingStream = 1;  // + marker index

int64_t MonotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1000000000 + ts.tv_nsec;
}

// Sleeps until CLOCK_MONOTONIC reads `ns`: an absolute deadline, so that a late wake-up does not
// push every later frame back.
void SleepUntilNs(int64_t ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1000000000);
  ts.tv_nsec = static_cast<long>(ns % 1000000000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

// The socket listening on `address`:`port`; `port` is updated when it was 0.
Result<int> Listen(const std::string& address, int& port) {
  const std::string name = address + ":" + std::to_string(port);
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return Status::Error("cannot create a socket: " + ErrnoText(errno));
  const int one = 1;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  inet_pton(AF_INET, address.c_str(), &addr.sin_addr);
  socklen_t length = sizeof(addr);
  if (bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 ||
      listen(fd, 64) != 0 || getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &length) != 0) {
    const int error = errno;
    close(fd);
    return Status::Error("cannot listen on " + name + ": " + ErrnoText(error));
  }
  port = ntohs(addr.sin_port);
  return fd;
}

// Frame i of a periodic fault window: is schedule time `t_s` inside the window [nP, nP + D),
// n >= 1? `last` remembers the latest window entered, `fired` counts windows entered.
bool InWindow(double t_s, double duration_s, double period_s, int64_t& last, int64_t& fired) {
  if (duration_s <= 0) return false;
  const int64_t n = static_cast<int64_t>(std::floor(t_s / period_s));
  if (n < 1 || t_s - static_cast<double>(n) * period_s >= duration_s) return false;
  if (n != last) {
    last = n;
    ++fired;
  }
  return true;
}

struct Client {
  int fd = -1;
  std::vector<uint8_t> pending;  // bytes the socket did not take yet
};

// A number no earlier start of a server is likely to have had: the wall clock in nanoseconds
// mixed with the system's random source; never 0 (which means "not known").
uint64_t NewRunId() {
  const uint64_t now = static_cast<uint64_t>(std::chrono::system_clock::now().time_since_epoch() /
                                             std::chrono::nanoseconds(1));
  std::random_device random;
  const uint64_t id = now ^ (uint64_t{random()} << 32 | random());
  return id == 0 ? 1 : id;
}

}  // namespace

Status StreamServerOptions::Check() const {
  EFASE_RETURN_IF_ERROR(CheckIpv4(bind_address, "bind_address"));
  if (port < 0 || port > 65535) {
    return Status::Error("StreamServerOptions.port: must be 0 (any free port) to 65535, got " +
                         std::to_string(port));
  }
  if (max_clients < 1 || max_clients > 1024) {
    return Status::Error("StreamServerOptions.max_clients: must be 1 to 1024, got " +
                         std::to_string(max_clients));
  }
  if (max_pending_bytes < devices::kStreamHeaderBytes + devices::kMaxPayloadBytes) {
    return Status::Error("StreamServerOptions.max_pending_bytes: must hold one whole message (" +
                         std::to_string(devices::kStreamHeaderBytes + devices::kMaxPayloadBytes) +
                         " bytes), got " + std::to_string(max_pending_bytes));
  }
  return faults.Check();
}

std::string FormatStats(const StreamServerStats& s, double rate_hz) {
  const double seconds = rate_hz > 0 ? static_cast<double>(s.frames_sent) / rate_hz : 0;
  return std::to_string(s.frames_sent) + " frames sent (" + Number(seconds) + " s), " +
         std::to_string(s.bytes_sent) + " bytes; " + std::to_string(s.clients_accepted) +
         " clients (" + std::to_string(s.clients_connected) + " connected, " +
         std::to_string(s.clients_rejected) + " rejected, " +
         std::to_string(s.slow_clients_dropped) + " too slow); faults: " + std::to_string(s.drops) +
         " drops (" + std::to_string(s.connections_dropped) + " connections), " +
         std::to_string(s.stalls) + " stalls (" + std::to_string(s.frames_stalled) + " frames), " +
         std::to_string(s.bursts) + " bursts (" + std::to_string(s.frames_held) +
         " frames held), " + std::to_string(s.samples_missing) + " samples missing; " +
         std::to_string(s.frames_behind) + " frames skipped behind schedule";
}

// The server's state. The sending thread alone touches the sockets and the fault bookkeeping;
// `mutex` guards what other threads read (stats, status).
struct StreamServer::State {
  StreamServerOptions options;
  devices::Take take;  // in millimetres
  std::vector<uint8_t> hello;
  int listen_fd = -1;
  int port = 0;
  std::atomic<bool> stop{false};
  std::atomic<bool> running{false};
  std::atomic<int64_t> start_ns_shared{0};  // Loop's start, for start_s()
  std::thread thread;
  std::mutex stop_mutex;  // serializes Stop()

  mutable std::mutex mutex;
  StreamServerStats stats;
  Status status;

  // Sending thread only.
  std::vector<Client> clients;
  std::vector<uint8_t> frame_bytes;
  std::vector<uint8_t> held;  // frames to send: the current one, after those a burst held back
  int64_t held_frames = 0;
  std::vector<float> scratch;
  int64_t last_drop = 0, last_stall = 0, last_burst = 0;

  void Run();
  void Loop();
  void Emit(int64_t index, double now_s);
  void EncodeAt(int64_t index, double now_s);
  void AcceptClients();
  void ServiceClients();
  void SendToAll(std::span<const uint8_t> bytes);
  bool Write(Client& client, std::span<const uint8_t> bytes);
  void CloseAll(int64_t StreamServerStats::*counter);
  void SetClientCount();
};

void StreamServer::State::Run() {
  try {
    Loop();
  } catch (const std::exception& e) {
    std::lock_guard<std::mutex> lock(mutex);
    status = Status::Error(std::string("stream server thread failed: ") + e.what());
  } catch (...) {
    std::lock_guard<std::mutex> lock(mutex);
    status = Status::Error("stream server thread failed");
  }
  for (Client& c : clients) close(c.fd);
  clients.clear();
  SetClientCount();
  running = false;
}

void StreamServer::State::Loop() {
  constexpr double kMaxLagS = 0.5;  // beyond this the schedule skips ahead instead of bursting
  const double period_s = 1.0 / take.meta.rate_hz;
  const int64_t start_ns = MonotonicNs();
  start_ns_shared = start_ns;
  int64_t index = 0;
  while (!stop) {
    const double deadline_s = static_cast<double>(index) * period_s;
    const double now_s = static_cast<double>(MonotonicNs() - start_ns) * 1e-9;
    if (now_s - deadline_s > kMaxLagS) {
      const int64_t resume = static_cast<int64_t>(std::floor(now_s / period_s));
      std::lock_guard<std::mutex> lock(mutex);
      stats.frames_behind += resume - index;
      index = resume;
      continue;
    }
    AcceptClients();
    ServiceClients();
    const double jitter_s =
        options.faults.jitter_ms * 1e-3 * Uniform(options.seed, index, kJitterStream);
    SleepUntilNs(start_ns + std::llround((deadline_s + jitter_s) * 1e9));
    if (stop) break;
    Emit(index, static_cast<double>(MonotonicNs() - start_ns) * 1e-9);
    ++index;
  }
}

// Frame `index`: drop, stall, hold or send it, as the faults say at its schedule time.
void StreamServer::State::Emit(int64_t index, double now_s) {
  const FaultSpec& f = options.faults;
  const double t_s = static_cast<double>(index) / take.meta.rate_hz;
  if (f.drop_period_s > 0) {
    const int64_t n = static_cast<int64_t>(std::floor(t_s / f.drop_period_s));
    if (n > last_drop) {
      last_drop = n;
      CloseAll(&StreamServerStats::connections_dropped);
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.drops;
    }
  }
  std::unique_lock<std::mutex> lock(mutex);
  if (InWindow(t_s, f.stall_s, f.stall_period_s, last_stall, stats.stalls)) {
    ++stats.frames_stalled;
    return;
  }
  const bool hold = InWindow(t_s, f.burst_s, f.burst_period_s, last_burst, stats.bursts);
  lock.unlock();
  EncodeAt(index, now_s);
  held.insert(held.end(), frame_bytes.begin(), frame_bytes.end());
  ++held_frames;
  if (hold) {
    std::lock_guard<std::mutex> held_lock(mutex);
    ++stats.frames_held;
    return;
  }
  SendToAll(held);
  std::lock_guard<std::mutex> sent_lock(mutex);
  stats.frames_sent += held_frames;
  held.clear();
  held_frames = 0;
}

// Encodes frame `index` (take frame index mod frames) into frame_bytes, with missing markers
// drawn from the seed.
void StreamServer::State::EncodeAt(int64_t index, double now_s) {
  const int markers = take.markers();
  const float* src = take.frame(index % take.frames());
  scratch.assign(src, src + 3 * static_cast<ptrdiff_t>(markers));
  int64_t missing = 0;
  if (options.faults.missing_fraction > 0) {
    for (int m = 0; m < markers; ++m) {
      const double u = Uniform(options.seed, index, kMissingStream + static_cast<uint64_t>(m));
      if (u >= options.faults.missing_fraction) continue;
      const size_t at = 3 * static_cast<size_t>(m);
      scratch[at] = scratch[at + 1] = scratch[at + 2] = NAN;
      ++missing;
    }
  }
  frame_bytes.clear();
  devices::EncodeFrame(index, now_s, scratch, frame_bytes);
  std::lock_guard<std::mutex> lock(mutex);
  stats.samples_missing += missing;
}

void StreamServer::State::AcceptClients() {
  while (true) {
    const int fd = accept4(listen_fd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;  // EAGAIN: no one waiting; other errors: the client gave up
    if (static_cast<int>(clients.size()) >= options.max_clients) {
      close(fd);
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.clients_rejected;
      continue;
    }
    // Frames are small and latency matters more than packet count.
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
    clients.push_back(Client{fd, {}});
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.clients_accepted;
    }
    if (!Write(clients.back(), hello)) {
      close(fd);
      clients.pop_back();
    }
    SetClientCount();
  }
}

// Discards what clients send (nothing is expected), notices closed connections, and sends what
// is pending.
void StreamServer::State::ServiceClients() {
  std::erase_if(clients, [&](Client& c) {
    uint8_t sink[256];
    const ssize_t n = recv(c.fd, sink, sizeof(sink), MSG_DONTWAIT);
    const bool closed = n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK);
    if (closed || !Write(c, {})) {
      close(c.fd);
      return true;
    }
    return false;
  });
  SetClientCount();
}

void StreamServer::State::SendToAll(std::span<const uint8_t> bytes) {
  std::erase_if(clients, [&](Client& c) {
    if (Write(c, bytes)) return false;
    close(c.fd);
    return true;
  });
  SetClientCount();
}

// Sends the client's pending bytes, then `bytes`, keeping what the socket does not take. False
// when the client must be closed (an error, or too much pending: it does not read).
bool StreamServer::State::Write(Client& c, std::span<const uint8_t> bytes) {
  c.pending.insert(c.pending.end(), bytes.begin(), bytes.end());
  size_t sent = 0;
  while (sent < c.pending.size()) {
    const ssize_t n =
        send(c.fd, c.pending.data() + sent, c.pending.size() - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
    if (n <= 0) return false;
    sent += static_cast<size_t>(n);
  }
  c.pending.erase(c.pending.begin(), c.pending.begin() + static_cast<std::ptrdiff_t>(sent));
  std::lock_guard<std::mutex> lock(mutex);
  stats.bytes_sent += static_cast<int64_t>(sent);
  if (c.pending.size() <= options.max_pending_bytes) return true;
  ++stats.slow_clients_dropped;
  return false;
}

void StreamServer::State::CloseAll(int64_t StreamServerStats::*counter) {
  {
    std::lock_guard<std::mutex> lock(mutex);
    stats.*counter += static_cast<int64_t>(clients.size());
  }
  for (Client& c : clients) close(c.fd);
  clients.clear();
  SetClientCount();
}

void StreamServer::State::SetClientCount() {
  std::lock_guard<std::mutex> lock(mutex);
  stats.clients_connected = static_cast<int>(clients.size());
}

Result<std::unique_ptr<StreamServer>> StreamServer::Start(const StreamServerOptions& options,
                                                          const devices::Take& take) {
  EFASE_RETURN_IF_ERROR(options.Check());
  auto state = std::make_unique<State>();
  state->options = options;
  state->take = take;
  EFASE_RETURN_IF_ERROR(devices::ConvertToMillimetres(state->take));
  const devices::Take& t = state->take;
  if (t.markers() < 1 || t.frames() < 1 || !(t.meta.rate_hz > 0 && t.meta.rate_hz <= 10000)) {
    return Status::Error("cannot stream a take of " + std::to_string(t.markers()) +
                         " markers and " + std::to_string(t.frames()) + " frames at " +
                         Number(t.meta.rate_hz) +
                         " Hz: needs markers, frames and a rate of "
                         "up to 10000 Hz");
  }
  // Every start counts from frame 0 again: a new run id tells receivers so.
  const uint64_t run_id = NewRunId();
  Result<std::vector<uint8_t>> hello =
      devices::EncodeHello({t.meta.rate_hz, t.meta.id, t.layout, run_id});
  if (!hello.ok()) return hello.status();
  state->hello = std::move(hello).value();
  state->port = options.port;
  Result<int> fd = Listen(options.bind_address, state->port);
  if (!fd.ok()) return fd.status();
  state->listen_fd = *fd;
  state->running = true;
  State* raw = state.get();
  state->thread = std::thread([raw] { raw->Run(); });
  return std::unique_ptr<StreamServer>(new StreamServer(std::move(state)));
}

StreamServer::StreamServer(std::unique_ptr<State> state) : state_(std::move(state)) {}

StreamServer::~StreamServer() { Stop(); }

double StreamServer::start_s() const {
  return static_cast<double>(state_->start_ns_shared.load()) * 1e-9;
}

int StreamServer::port() const { return state_->port; }

void StreamServer::Stop() {
  std::lock_guard<std::mutex> lock(state_->stop_mutex);
  state_->stop = true;
  if (state_->thread.joinable()) state_->thread.join();
  if (state_->listen_fd >= 0) close(state_->listen_fd);
  state_->listen_fd = -1;
}

bool StreamServer::running() const { return state_->running; }

StreamServerStats StreamServer::stats() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->stats;
}

Status StreamServer::status() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->status;
}

Status RunStreamServer(const StreamServerOptions& options,
                       const devices::Take& take,
                       const std::atomic<bool>& stop,
                       const std::function<void(int port)>& on_listening) {
  Result<std::unique_ptr<StreamServer>> server = StreamServer::Start(options, take);
  if (!server.ok()) return server.status();
  if (on_listening) on_listening((*server)->port());
  while (!stop && (*server)->running()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  (*server)->Stop();
  return (*server)->status();
}

}  // namespace efase::sim
