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

#include <arpa/inet.h>
#include <fcntl.h>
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
constexpr double kKeepAliveS = 1.0;       // unicast keep-alive period
constexpr double kReplayLeadS = 0.2;      // a replay's first packet after its first Next()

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
    queue_.Update([&](SourceStatus& s) {
      if (const std::optional<natnet::Version> v = receiver_.version()) {
        s.protocol = "NatNet " + v->ToString();
      }
      s.server = receiver_.ServerName();
      s.models = receiver_.models();
      if (receiver_.rate_hz() > 0) s.nominal_rate_hz = receiver_.rate_hz();
      if (!u.problem.empty()) s.last_error = u.problem;
    });
    // The layout shows once the rate is known too (a recorder takes both at once).
    if (u.frame && receiver_.rate_hz() > 0) {
      std::lock_guard<std::mutex> lock(layout_mutex_);
      if (layout_.names.empty()) layout_ = receiver_.layout();
    }
    if (u.frame) queue_.Push(std::move(*u.frame), u.restarted ? 0 : u.lost);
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

class NatNetMarkerSource : public NatNetSourceBase {
 public:
  NatNetMarkerSource(const MarkerSourceOptions& options,
                     std::optional<natnet::Version> version,
                     TcpEndpoint server,
                     std::unique_ptr<internal::WakePipe> wake)
      : NatNetSourceBase(options, version),
        options_(options),
        server_(std::move(server)),
        wake_(std::move(wake)),
        wake_read_(wake_->fd()) {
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
      const int command = CommandSocket();
      const int data = command >= 0 && !options_.multicast_group.empty() ? DataSocket() : -1;
      if (command >= 0) Loop(command, data);
      if (command >= 0) close(command);
      if (data >= 0) close(data);
    } catch (const std::exception& e) {
      queue_.Fail(Status::Error(Name() + ": receiver thread failed: " + e.what()));
    }
  }

  void Problem(const std::string& message) {
    queue_.Update([&](SourceStatus& s) { s.last_error = Name() + ": " + message; });
  }

  int CommandSocket() {
    const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) {
      queue_.Fail(Status::Error(Name() + ": cannot create a socket: " + ErrnoText(errno)));
      return -1;
    }
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(server_.port));
    inet_pton(AF_INET, server_.host.c_str(), &addr.sin_addr);
    if (connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
      queue_.Fail(Status::Error(Name() + ": cannot connect: " + ErrnoText(errno)));
      close(fd);
      return -1;
    }
    return fd;
  }

  // A socket on the data port in the multicast group, or -1 (the status says why; unicast frames
  // still come to the command socket).
  int DataSocket() {
    const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    const int one = 1;
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(options_.data_port));
    addr.sin_addr.s_addr = htonl(INADDR_ANY);
    ip_mreq group{};
    inet_pton(AF_INET, options_.multicast_group.c_str(), &group.imr_multiaddr);
    group.imr_interface.s_addr = htonl(INADDR_ANY);
    if (fd < 0 || setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one)) != 0 ||
        bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 ||
        setsockopt(fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &group, sizeof(group)) != 0) {
      Problem("cannot join " + options_.multicast_group + ":" + std::to_string(options_.data_port) +
              ": " + ErrnoText(errno));
      if (fd >= 0) close(fd);
      return -1;
    }
    return fd;
  }

  void Send(int fd, const std::vector<uint8_t>& packet) {
    if (send(fd, packet.data(), packet.size(), 0) < 0 && errno != EAGAIN) {
      Problem("send: " + ErrnoText(errno));
    }
  }

  // One datagram from `fd` into the feed; false when none was there.
  bool ReceiveFrom(int fd, int command) {
    const ssize_t n = recv(fd, buffer_.data(), buffer_.size(), 0);
    if (n < 0) {
      // A connected UDP socket reports the server's port unreachable here: nobody is there yet.
      if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR && errno != ECONNREFUSED) {
        Problem("receive: " + ErrnoText(errno));
      }
      return false;
    }
    last_datagram_s_ = MonotonicSeconds();
    any_datagram_ = true;
    const NatNetReceiver::Update u = feed_.Accept(
        std::span<const uint8_t>(buffer_.data(), static_cast<size_t>(n)), last_datagram_s_);
    // The server answered a connect: ask for its models.
    const bool answered = feed_.receiver().server_infos() != server_infos_;
    server_infos_ = feed_.receiver().server_infos();
    if (answered) answered_ = true;
    if (answered || u.wants_definitions) {
      Send(command, natnet::EncodePacket(natnet::MessageId::kRequestModelDef, {}));
    }
    return true;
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
        s.last_error = Name() + ": nothing from the server for " +
                       std::to_string(options_.idle_timeout_s) + " s; connecting again";
      }
    });
  }

  void Loop(int command, int data) {
    buffer_.resize(kDatagramBytes);
    double last_connect_s = -1e9, last_keep_alive_s = -1e9;
    while (!stop_) {
      const double now = MonotonicSeconds();
      TrackConnection(now);
      if (!answered_ && now - last_connect_s >= options_.reconnect_interval_s) {
        Send(
            command,
            natnet::EncodeSender(natnet::MessageId::kConnect, "efase", {1, 0, 0, 0}, {3, 0, 0, 0}));
        last_connect_s = now;
      }
      if (answered_ && options_.multicast_group.empty() && now - last_keep_alive_s >= kKeepAliveS) {
        Send(command, natnet::EncodePacket(natnet::MessageId::kKeepAlive, {}));
        last_keep_alive_s = now;
      }
      pollfd p[3] = {{wake_read_, POLLIN, 0}, {command, POLLIN, 0}, {data, POLLIN, 0}};
      const int ready = poll(p, data >= 0 ? 3 : 2, 50);
      if (ready <= 0) continue;
      if (p[0].revents & POLLIN) return;
      if (p[1].revents & (POLLIN | POLLERR)) {
        while (ReceiveFrom(command, command)) {
        }
      }
      if (data >= 0 && (p[2].revents & POLLIN)) {
        while (ReceiveFrom(data, command)) {
        }
      }
    }
  }

  const MarkerSourceOptions options_;
  const TcpEndpoint server_;
  const std::unique_ptr<internal::WakePipe> wake_;
  const int wake_read_;
  std::atomic<bool> stop_{false};
  // Receiver thread only.
  std::vector<uint8_t> buffer_;
  double last_datagram_s_ = 0;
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
    do {
      const double first_s = datagrams_.front().time_s;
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
  if (!capture.status.ok()) return capture.status;
  if (capture.datagrams.empty()) {
    return Status::Error(options.path + ": the capture holds no UDP datagrams (" +
                         std::to_string(capture.packets) + " packets)");
  }
  return std::unique_ptr<MarkerSource>(
      std::make_unique<ReplayMarkerSource>(options, *version, std::move(capture.datagrams)));
}

}  // namespace internal
}  // namespace efase::devices
