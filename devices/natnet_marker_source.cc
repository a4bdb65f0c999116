// The NatNet marker sources: a live connection to Motive (MarkerSourceKind::kNatNet) and a packet
// capture played back at its recorded times (kReplay). Both hand every datagram to a
// NatNetReceiver (devices/natnet_receiver.h) on their own thread and queue its frames.
//
// Live: a UDP command socket connected to the server's command port sends a connect until the
// server answers with its info, then asks for the model definitions (again whenever the receiver
// wants them) and, in unicast, a keep-alive every second; frames come on the multicast group's
// data port or, in unicast, to the command socket. No datagram for `idle_timeout_s` counts as a
// lost connection: the source says so and connects again.

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <system_error>
#include <thread>
#include <variant>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "base/text.h"
#include "devices/frame_queue.h"
#include "devices/marker_source.h"
#include "devices/natnet.h"
#include "devices/natnet_receiver.h"
#include "devices/packet_capture.h"

namespace efase::devices {
namespace {

using internal::MonotonicSeconds;

constexpr size_t kDatagramBytes = 65536;  // the largest UDP payload, and then some
constexpr double kKeepAliveS = 1.0;       // unicast keep-alive and echo period
constexpr double kReplayLeadS = 0.5;      // a replay's first packet after its first Next()

std::string ErrnoText(int error) { return std::system_category().message(error); }

Result<std::optional<natnet::Version>> VersionOption(const std::string& text) {
  if (text.empty()) return std::optional<natnet::Version>();
  Result<natnet::Version> v = natnet::ParseVersion(text);
  if (!v.ok()) return v.status();
  return std::optional<natnet::Version>(*v);
}

// What both sources do with a datagram: the receiver's frames into the queue, its state into the
// status. Receiver thread only.
class Feed {
 public:
  Feed(std::optional<natnet::Version> version, internal::FrameQueue& queue)
      : receiver_(version), queue_(queue) {}

  NatNetReceiver::Update Accept(std::span<const uint8_t> datagram, double received_s) {
    NatNetReceiver::Update u = receiver_.Accept(datagram, received_s);
    // The status's copy of the server and its models changes with them, not with every frame.
    const bool described = receiver_.generation() != generation_;
    const bool rate = receiver_.rate_hz() != rate_hz_;
    if (described || rate || !u.problem.empty()) {
      generation_ = receiver_.generation();
      rate_hz_ = receiver_.rate_hz();
      queue_.Update([&](SourceStatus& s) {
        if (const std::optional<natnet::Version> v = receiver_.version()) {
          s.protocol = "NatNet " + v->ToString();
        }
        s.server = receiver_.ServerName();
        s.models = receiver_.models();
        if (rate_hz_ > 0) s.nominal_rate_hz = rate_hz_;
        if (!u.problem.empty()) s.last_error = u.problem;
      });
    }
    // The layout shows once the rate is known too (a recorder takes both at once), and no frame
    // comes before it.
    if (!published_ && receiver_.rate_hz() > 0 && !receiver_.layout().names.empty()) {
      std::lock_guard<std::mutex> lock(layout_mutex_);
      layout_ = receiver_.layout();
      published_ = true;
    }
    if (u.frame && published_) queue_.Push(std::move(*u.frame), u.restarted ? 0 : u.lost);
    return u;
  }

  const NatNetReceiver& receiver() const { return receiver_; }

  // The layout, once frames and their rate came (consumer thread).
  MarkerLayout Layout() const {
    std::lock_guard<std::mutex> lock(layout_mutex_);
    return layout_;
  }

 private:
  NatNetReceiver receiver_;
  internal::FrameQueue& queue_;
  // Receiver thread only.
  bool published_ = false;
  int64_t generation_ = -1;  // the receiver's, when the status was last told
  double rate_hz_ = 0;
  mutable std::mutex layout_mutex_;
  MarkerLayout layout_;
};

// What the two sources share: the queue, the feed, the consumer's side.
class NatNetSourceBase : public MarkerSource {
 public:
  NatNetSourceBase(const MarkerSourceOptions& options, std::optional<natnet::Version> version)
      : queue_(options.queue_frames), feed_(version, queue_) {}

  const MarkerLayout& layout() const override { return layout_; }

  Result<std::optional<StreamFrame>> Next(double timeout_s) override {
    Started();
    Result<std::optional<StreamFrame>> frame = queue_.Pop(timeout_s);
    if (layout_.names.empty()) layout_ = feed_.Layout();
    return frame;
  }

  SourceStatus status() const override { return queue_.status(); }

 protected:
  // Called by every Next() before it waits.
  virtual void Started() {}

  internal::FrameQueue queue_;
  Feed feed_;
  MarkerLayout layout_;  // consumer thread only (and the constructor)
};

// ---- Live ----

// A file descriptor, closed with its owner.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() { Reset(); }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }
  int Release() {
    const int fd = fd_;
    fd_ = -1;
    return fd;
  }
  void Reset(int fd = -1) {
    if (fd_ >= 0) close(fd_);
    fd_ = fd;
  }

 private:
  int fd_ = -1;
};

class NatNetMarkerSource : public NatNetSourceBase {
 public:
  NatNetMarkerSource(const MarkerSourceOptions& options,
                     std::optional<natnet::Version> version,
                     TcpEndpoint server,
                     std::unique_ptr<internal::WakePipe> wake)
      : NatNetSourceBase(options, version),
        options_(options),
        server_(std::move(server)),
        wake_(std::move(wake)) {
    server_addr_.sin_family = AF_INET;
    server_addr_.sin_port = htons(static_cast<uint16_t>(server_.port));
    inet_pton(AF_INET, server_.host.c_str(), &server_addr_.sin_addr);
    thread_ = std::thread([this] { Run(); });
  }

  ~NatNetMarkerSource() override {
    stop_ = true;
    wake_->Wake();
    thread_.join();
  }

  NatNetMarkerSource(const NatNetMarkerSource&) = delete;
  NatNetMarkerSource& operator=(const NatNetMarkerSource&) = delete;

 private:
  std::string Name() const {
    return "natnet://" + server_.host + ":" + std::to_string(server_.port);
  }

  void Run() {
    try {
      Loop();
    } catch (const std::exception& e) {
      queue_.Fail(Status::Error(Name() + ": receiver thread failed: " + e.what()));
    }
  }

  void Problem(const std::string& message) {
    queue_.Update([&](SourceStatus& s) { s.last_error = Name() + ": " + message; });
  }

  // True when woken (stop), false after `seconds`.
  bool WaitForWake(double seconds) {
    pollfd p{wake_->fd(), POLLIN, 0};
    return poll(&p, 1, static_cast<int>(std::ceil(seconds * 1000))) > 0;
  }

  // The command socket (unconnected: Motive answers from its command port and, in unicast, sends
  // frames from its data port), and the local address the server is reached from.
  bool OpenCommand() {
    Fd fd(socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
    sockaddr_in any{};
    any.sin_family = AF_INET;
    any.sin_addr.s_addr = htonl(INADDR_ANY);
    if (fd.get() < 0 || bind(fd.get(), reinterpret_cast<const sockaddr*>(&any), sizeof(any)) != 0) {
      Problem("cannot open a UDP socket: " + ErrnoText(errno) + "; trying again");
      return false;
    }
    // The interface the route to the server leaves by: the one to join the group on.
    Fd probe(socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0));
    sockaddr_in local{};
    socklen_t length = sizeof(local);
    if (probe.get() >= 0 &&
        connect(probe.get(),
                reinterpret_cast<const sockaddr*>(&server_addr_),
                sizeof(server_addr_)) == 0 &&
        getsockname(probe.get(), reinterpret_cast<sockaddr*>(&local), &length) == 0) {
      interface_ = local.sin_addr;
    }
    command_.Reset(fd.Release());
    return true;
  }

  // Joins the multicast group on the data port; the status says why not (tried again later).
  void JoinGroup() {
    Fd fd(socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
    const int one = 1;
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(options_.data_port));
    addr.sin_addr.s_addr = htonl(INADDR_ANY);
    ip_mreq group{};
    inet_pton(AF_INET, options_.multicast_group.c_str(), &group.imr_multiaddr);
    group.imr_interface = interface_;
    if (fd.get() < 0 || setsockopt(fd.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one)) != 0 ||
        bind(fd.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 ||
        setsockopt(fd.get(), IPPROTO_IP, IP_ADD_MEMBERSHIP, &group, sizeof(group)) != 0) {
      Problem("cannot join " + options_.multicast_group + ":" + std::to_string(options_.data_port) +
              ": " + ErrnoText(errno) + "; trying again");
      return;
    }
    data_.Reset(fd.Release());
  }

  void Send(const std::vector<uint8_t>& packet) {
    if (sendto(command_.get(),
               packet.data(),
               packet.size(),
               0,
               reinterpret_cast<const sockaddr*>(&server_addr_),
               sizeof(server_addr_)) < 0 &&
        errno != EAGAIN) {
      Problem("send: " + ErrnoText(errno));
    }
  }

  // One datagram from `fd` into the feed (one from another host is ignored); false when none
  // was there.
  bool ReceiveFrom(int fd) {
    sockaddr_in from{};
    socklen_t length = sizeof(from);
    const ssize_t n = recvfrom(
        fd, buffer_.data(), buffer_.size(), 0, reinterpret_cast<sockaddr*>(&from), &length);
    if (n < 0) {
      if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR && errno != ECONNREFUSED) {
        Problem("receive: " + ErrnoText(errno));
      }
      return false;
    }
    if (from.sin_addr.s_addr != server_addr_.sin_addr.s_addr) return true;
    last_datagram_s_ = MonotonicSeconds();
    any_datagram_ = true;
    const std::span<const uint8_t> datagram(buffer_.data(), static_cast<size_t>(n));
    EchoAnswered(datagram);
    const NatNetReceiver::Update u = feed_.Accept(datagram, last_datagram_s_);
    // The server answered a connect: ask for its models and its rate.
    const bool answered = feed_.receiver().server_infos() != server_infos_;
    server_infos_ = feed_.receiver().server_infos();
    if (answered) {
      answered_ = true;
      const std::vector<uint8_t> rate = natnet::EncodeRequest("FrameRate");
      feed_.Accept(rate, last_datagram_s_);  // so that the receiver reads the answer as a rate
      Send(rate);
    }
    if (answered || u.wants_definitions) {
      Send(natnet::EncodePacket(natnet::MessageId::kRequestModelDef, {}));
    }
    return true;
  }

  // The server's answer to an echo request: its round trip into the status.
  void EchoAnswered(std::span<const uint8_t> datagram) {
    if (datagram.size() < 2 ||
        datagram[0] != static_cast<uint8_t>(natnet::MessageId::kEchoResponse) || datagram[1] != 0) {
      return;
    }
    Result<natnet::Packet> p = natnet::DecodePacket(datagram, natnet::kNewestKnownVersion);
    if (!p.ok()) return;
    const auto* echo = std::get_if<natnet::EchoResponse>(&p->message);
    const uint64_t now = EchoClock();
    if (echo == nullptr || echo->client_timestamp > now) return;
    const double ms = static_cast<double>(now - echo->client_timestamp) / 1e6;
    queue_.Update([&](SourceStatus& s) { s.round_trip_ms = ms; });
  }

  // Nanoseconds on the steady clock: what an echo request carries.
  static uint64_t EchoClock() {
    return static_cast<uint64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                     std::chrono::steady_clock::now().time_since_epoch())
                                     .count());
  }

  // Connected while datagrams come (within the idle timeout); counts connections and says why
  // one ended.
  void TrackConnection(double now) {
    const bool alive = any_datagram_ && (options_.idle_timeout_s <= 0 ||
                                         now - last_datagram_s_ <= options_.idle_timeout_s);
    if (alive == connected_) return;
    connected_ = alive;
    if (!alive) answered_ = false;  // connect again
    queue_.Update([&](SourceStatus& s) {
      s.connected = alive;
      if (alive && ++s.connections > 1) ++s.reconnects;
      if (!alive) {
        char seconds[32];
        std::snprintf(seconds, sizeof(seconds), "%g", options_.idle_timeout_s);
        s.last_error = Name() + ": nothing from the server for " + seconds + " s; connecting again";
      }
    });
  }

  // What is due now: a connect until the server answers, then a keep-alive (unicast) and an echo
  // every second; the group joined when it is not yet.
  void SendDue(double now) {
    if (!options_.multicast_group.empty() && data_.get() < 0 && now - last_join_s_ >= 1.0) {
      JoinGroup();
      last_join_s_ = now;
    }
    if (!answered_ && now - last_connect_s_ >= options_.reconnect_interval_s) {
      Send(natnet::EncodeSender(natnet::MessageId::kConnect, "efase", {1, 0, 0, 0}, {3, 0, 0, 0}));
      last_connect_s_ = now;
    }
    if (answered_ && now - last_keep_alive_s_ >= kKeepAliveS) {
      if (options_.multicast_group.empty()) {
        Send(natnet::EncodePacket(natnet::MessageId::kKeepAlive, {}));
      }
      Send(natnet::EncodeEchoRequest(EchoClock()));
      last_keep_alive_s_ = now;
    }
  }

  void Loop() {
    buffer_.resize(kDatagramBytes);
    while (!stop_) {
      if (command_.get() < 0 && !OpenCommand()) {
        if (WaitForWake(options_.reconnect_interval_s)) return;
        continue;
      }
      const double now = MonotonicSeconds();
      TrackConnection(now);
      SendDue(now);
      pollfd p[3] = {
          {wake_->fd(), POLLIN, 0}, {command_.get(), POLLIN, 0}, {data_.get(), POLLIN, 0}};
      const int ready = poll(p, data_.get() >= 0 ? 3 : 2, 50);
      if (ready <= 0) continue;
      if (p[0].revents & POLLIN) return;
      if (p[1].revents & (POLLIN | POLLERR)) {
        while (ReceiveFrom(command_.get())) {
        }
      }
      if (data_.get() >= 0 && (p[2].revents & POLLIN)) {
        while (ReceiveFrom(data_.get())) {
        }
      }
    }
  }

  const MarkerSourceOptions options_;
  const TcpEndpoint server_;
  const std::unique_ptr<internal::WakePipe> wake_;
  std::atomic<bool> stop_{false};
  // Receiver thread only.
  sockaddr_in server_addr_{};
  in_addr interface_{htonl(INADDR_ANY)};
  Fd command_, data_;
  std::vector<uint8_t> buffer_;
  double last_datagram_s_ = 0, last_connect_s_ = -1e9, last_keep_alive_s_ = -1e9,
         last_join_s_ = -1e9;
  bool any_datagram_ = false;
  bool connected_ = false;
  bool answered_ = false;  // the server answered the last connect with its info
  int64_t server_infos_ = 0;
  std::thread thread_;  // last: starts after every member above is constructed
};

// ---- Replay ----

// The capture's server info and first model definitions, so that a replay knows its layout
// before its first frame (a capture often starts streaming before the client asked for them).
std::vector<const UdpDatagram*> Preamble(const std::vector<UdpDatagram>& datagrams) {
  std::vector<const UdpDatagram*> out;
  bool info = false, definitions = false;
  for (const UdpDatagram& d : datagrams) {
    Result<natnet::PacketHeader> h = natnet::DecodeHeader(d.payload);
    if (!h.ok()) continue;
    const auto id = static_cast<natnet::MessageId>(h->message_id);
    if (id == natnet::MessageId::kServerInfo && !info) {
      out.insert(out.begin(), &d);
      info = true;
    } else if (id == natnet::MessageId::kModelDef && !definitions) {
      out.push_back(&d);
      definitions = true;
    }
  }
  return out;
}

class ReplayMarkerSource : public NatNetSourceBase {
 public:
  ReplayMarkerSource(const MarkerSourceOptions& options,
                     std::optional<natnet::Version> version,
                     std::vector<UdpDatagram> datagrams)
      : NatNetSourceBase(options, version), loop_(options.loop), datagrams_(std::move(datagrams)) {
    // Known before playback: the layout (from the preamble) and the rate (from the first frames).
    NatNetReceiver scan(version);
    for (const UdpDatagram* d : Preamble(datagrams_)) {
      feed_.Accept(d->payload, 0);
      scan.Accept(d->payload, 0);
    }
    for (const UdpDatagram& d : datagrams_) {
      if (scan.rate_hz() > 0) break;
      scan.Accept(d.payload, std::isfinite(d.time_s) ? d.time_s : 0);
    }
    if (scan.rate_hz() > 0) layout_ = scan.layout();
    queue_.Update([&](SourceStatus& s) {
      s.connected = true;
      s.connections = 1;
      s.nominal_rate_hz = scan.rate_hz();
    });
  }

  ~ReplayMarkerSource() override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

  ReplayMarkerSource(const ReplayMarkerSource&) = delete;
  ReplayMarkerSource& operator=(const ReplayMarkerSource&) = delete;

  void Note(const std::string& problem) {
    queue_.Update([&](SourceStatus& s) { s.last_error = problem; });
  }

 private:
  // Playback starts at the first Next(), after a lead-in that lets a recorder started with the
  // source catch the first frame.
  void Started() override {
    if (!thread_.joinable()) thread_ = std::thread([this] { Run(); });
  }

  // Waits until `t_s` on the steady clock; false when stopped first.
  bool WaitUntil(double t_s) {
    using Clock = std::chrono::steady_clock;
    const Clock::time_point at(
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t_s)));
    std::unique_lock<std::mutex> lock(mutex_);
    return !cv_.wait_until(lock, at, [&] { return stop_; });
  }

  void Run() {
    double start_s = MonotonicSeconds() + kReplayLeadS;
    // The first packet time there is (a simple packet block has none: it keeps the last one's).
    double first_s = 0;
    for (const UdpDatagram& d : datagrams_) {
      if (std::isfinite(d.time_s)) {
        first_s = d.time_s;
        break;
      }
    }
    do {
      double offset = 0;
      for (const UdpDatagram& d : datagrams_) {
        if (std::isfinite(d.time_s)) offset = std::max(offset, d.time_s - first_s);
        if (!WaitUntil(start_s + offset)) return;
        feed_.Accept(d.payload, MonotonicSeconds());
      }
      start_s += offset + 1.0 / std::max(1.0, layout_rate_hz());
    } while (loop_);
    queue_.Update([](SourceStatus& s) {
      s.connected = false;
      s.ended = true;
    });
  }

  double layout_rate_hz() const { return queue_.status().nominal_rate_hz; }

  const bool loop_;
  const std::vector<UdpDatagram> datagrams_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;  // started by the first Next()
};

}  // namespace

namespace internal {

Result<std::unique_ptr<MarkerSource>> CreateNatNetMarkerSource(const MarkerSourceOptions& options) {
  Result<TcpEndpoint> server = ParseNatNetAddress(options.address);
  if (!server.ok()) return server.status();
  Result<std::optional<natnet::Version>> version = VersionOption(options.natnet_version);
  if (!version.ok()) return version.status();
  Result<std::unique_ptr<internal::WakePipe>> wake = internal::WakePipe::Create();
  if (!wake.ok()) return wake.status();
  return std::unique_ptr<MarkerSource>(std::make_unique<NatNetMarkerSource>(
      options, *version, std::move(server).value(), std::move(wake).value()));
}

Result<std::unique_ptr<MarkerSource>> CreateReplayMarkerSource(const MarkerSourceOptions& options) {
  Result<std::optional<natnet::Version>> version = VersionOption(options.natnet_version);
  if (!version.ok()) return version.status();
  PacketCapture capture = ReadPacketCaptureFile(options.path);
  if (capture.datagrams.empty()) {
    if (!capture.status.ok()) return capture.status;
    return Status::Error(options.path + ": the capture holds no UDP datagrams (" +
                         std::to_string(capture.packets) + " packets)");
  }
  const bool timed = std::any_of(capture.datagrams.begin(),
                                 capture.datagrams.end(),
                                 [](const UdpDatagram& d) { return std::isfinite(d.time_s); });
  if (!timed) {
    return Status::Error(options.path +
                         ": no packet of the capture has a time (simple packet blocks), so it "
                         "cannot be played at its pace");
  }
  auto source =
      std::make_unique<ReplayMarkerSource>(options, *version, std::move(capture.datagrams));
  // A capture cut short plays what it has; the status says where it stopped.
  if (!capture.status.ok()) {
    const std::string why = capture.status.message();
    source->Note(why);
  }
  return std::unique_ptr<MarkerSource>(std::move(source));
}

}  // namespace internal
}  // namespace efase::devices
