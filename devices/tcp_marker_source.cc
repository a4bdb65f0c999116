// The TCP marker source: a background thread connects to a marker server, decodes the stream
// (devices/marker_stream.h) and queues frames for Next(); it reconnects whenever the connection
// fails, ends, stalls past the idle timeout, or carries bytes that are not a valid stream.
//
// Every wait of the thread is a poll() that also watches a wake pipe, so the destructor stops it
// at once, and Next() waits on a condition variable with a deadline, so it returns within its
// timeout whatever the server does.

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "devices/frame_queue.h"
#include "devices/marker_source.h"
#include "devices/marker_stream.h"

namespace efase::devices {
namespace {

using Clock = std::chrono::steady_clock;

constexpr size_t kReadBytes = size_t{64} << 10;  // bytes asked of one recv()

using internal::MonotonicSeconds;

double NowSeconds() { return MonotonicSeconds(); }

int TimeoutMs(double seconds) {
  return seconds <= 0 ? 0 : static_cast<int>(std::min(std::ceil(seconds * 1000), 3.6e6));
}

// std::system_category() is thread-safe, where strerror is not.
std::string ErrnoText(int error) { return std::system_category().message(error); }

std::string FormatSeconds(double seconds) {
  char text[32];
  std::snprintf(text, sizeof(text), "%g", seconds);
  return text;
}

bool SameLayout(const MarkerLayout& a, const MarkerLayout& b) {
  return a.names == b.names && a.roles == b.roles;
}

// What a connection ended with.
enum class Ended { kStopped, kFailed, kFatal };

class TcpMarkerSource : public MarkerSource {
 public:
  TcpMarkerSource(const MarkerSourceOptions& options,
                  TcpEndpoint endpoint,
                  std::unique_ptr<internal::WakePipe> wake)
      : options_(options),
        endpoint_(std::move(endpoint)),
        wake_(std::move(wake)),
        wake_read_(wake_->fd()),
        queue_(options.queue_frames) {
    thread_ = std::thread([this] { Run(); });
  }

  ~TcpMarkerSource() override {
    stop_ = true;
    wake_->Wake();
    thread_.join();
  }

  TcpMarkerSource(const TcpMarkerSource&) = delete;
  TcpMarkerSource& operator=(const TcpMarkerSource&) = delete;

  const MarkerLayout& layout() const override { return layout_; }

  Result<std::optional<StreamFrame>> Next(double timeout_s) override {
    Result<std::optional<StreamFrame>> frame = queue_.Pop(timeout_s);
    if (layout_.names.empty()) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (known_layout_) layout_ = *known_layout_;
    }
    return frame;
  }

  SourceStatus status() const override { return queue_.status(); }

 private:
  // Thread entry: nothing may escape it.
  void Run() {
    try {
      Loop();
    } catch (const std::exception& e) {
      queue_.Fail(Status::Error(Name() + ": receiver thread failed: " + e.what()));
    } catch (...) {
      queue_.Fail(Status::Error(Name() + ": receiver thread failed"));
    }
  }

  void Loop() {
    while (!stop_) {
      const int fd = Connect();
      if (fd >= 0) {
        const Ended ended = Receive(fd);
        close(fd);
        SetConnected(false);
        if (ended == Ended::kFatal) return;
      }
      if (stop_ || WaitForWake(options_.reconnect_interval_s)) return;
    }
  }

  std::string Name() const {
    return "tcp://" + endpoint_.host + ":" + std::to_string(endpoint_.port);
  }

  // True when woken (stop), false after `seconds`.
  bool WaitForWake(double seconds) {
    pollfd p{wake_read_, POLLIN, 0};
    return poll(&p, 1, TimeoutMs(seconds)) > 0;
  }

  // A connected socket, or -1 (the reason is in last_error).
  int Connect() {
    const int fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) return Fail(-1, "cannot create a socket: " + ErrnoText(errno));
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(endpoint_.port));
    if (inet_pton(AF_INET, endpoint_.host.c_str(), &addr.sin_addr) != 1) {
      return Fail(fd, "bad IPv4 address");
    }
    if (connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
      if (errno != EINPROGRESS) return Fail(fd, "cannot connect: " + ErrnoText(errno));
      pollfd p[2] = {{fd, POLLOUT, 0}, {wake_read_, POLLIN, 0}};
      const int ready = poll(p, 2, TimeoutMs(options_.connect_timeout_s));
      if (ready <= 0 || (p[1].revents & POLLIN)) return Fail(fd, "cannot connect: timed out");
      int error = 0;
      socklen_t length = sizeof(error);
      if (getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &length) != 0 || error != 0) {
        return Fail(fd, "cannot connect: " + ErrnoText(error));
      }
    }
    queue_.Update([](SourceStatus& s) {
      s.connected = true;
      if (++s.connections > 1) ++s.reconnects;
    });
    return fd;
  }

  int Fail(int fd, const std::string& message) {
    if (fd >= 0) close(fd);
    queue_.Update([&](SourceStatus& s) { s.last_error = Name() + ": " + message; });
    return -1;
  }

  // Records why a connection ends.
  Ended Drop(const std::string& message) {
    Fail(-1, message);
    return Ended::kFailed;
  }

  // Reads and decodes until the connection ends.
  Ended Receive(int fd) {
    StreamDecoder decoder;
    std::vector<uint8_t> chunk(kReadBytes);
    double last_byte_s = NowSeconds();
    while (!stop_) {
      const double idle_s = NowSeconds() - last_byte_s;
      const double wait_s = options_.idle_timeout_s > 0 ? options_.idle_timeout_s - idle_s : 1.0;
      if (options_.idle_timeout_s > 0 && wait_s <= 0) {
        return Drop("no data for " + FormatSeconds(options_.idle_timeout_s) + " s; reconnecting");
      }
      pollfd p[2] = {{fd, POLLIN, 0}, {wake_read_, POLLIN, 0}};
      const int ready = poll(p, 2, TimeoutMs(std::min(wait_s, 1.0)));
      if (ready < 0 && errno != EINTR) return Drop("poll: " + ErrnoText(errno));
      if (ready <= 0) continue;
      if (p[1].revents & POLLIN) return Ended::kStopped;
      const ssize_t n = recv(fd, chunk.data(), chunk.size(), 0);
      if (n == 0) return Drop("the server closed the connection");
      if (n < 0) {
        if (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK) continue;
        return Drop("receive: " + ErrnoText(errno));
      }
      last_byte_s = NowSeconds();
      decoder.Append(std::span<const uint8_t>(chunk.data(), static_cast<size_t>(n)));
      const std::optional<Ended> ended = Drain(decoder, last_byte_s);
      if (ended) return *ended;
    }
    return Ended::kStopped;
  }

  // Handles every complete message in `decoder`; a value when the connection must end.
  std::optional<Ended> Drain(StreamDecoder& decoder, double received_s) {
    while (true) {
      Result<std::optional<StreamMessage>> message = decoder.Next();
      if (!message.ok()) return Drop(message.message() + "; reconnecting");
      if (!message->has_value()) return std::nullopt;
      if (auto* hello = std::get_if<HelloMessage>(&**message)) {
        if (!AcceptHello(*hello)) return Ended::kFatal;
      } else {
        Push(std::get<FrameMessage>(std::move(**message)), received_s);
      }
    }
  }

  bool AcceptHello(const HelloMessage& hello) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (known_layout_ && !SameLayout(*known_layout_, hello.layout)) {
      const Status changed = Status::Error(
          Name() + ": the layout changed on reconnect: " + std::to_string(known_layout_->size()) +
          " markers before, " + std::to_string(hello.layout.size()) +
          " now (or other names); create a new source");
      lock.unlock();
      queue_.Fail(changed);
      return false;
    }
    if (!known_layout_) known_layout_ = hello.layout;
    lock.unlock();
    queue_.Update([&](SourceStatus& s) {
      s.nominal_rate_hz = hello.rate_hz;
      s.protocol = "efase " + std::to_string(kStreamVersion);
    });
    // Another run id than the last connection's: the sender started counting from 0 again, so
    // its first frame is a new baseline, not a gap, even when it has counted past the old index.
    // (Two senders that both say 0, "not known", leave only a decreasing index to tell.)
    if (hello.run_id != run_id_) last_index_.reset();
    run_id_ = hello.run_id;
    return true;
  }

  void Push(FrameMessage message, double received_s) {
    StreamFrame frame;
    frame.index = message.index;
    frame.time_s = message.time_s;
    frame.received_s = received_s;
    frame.xyz = std::move(message.xyz);
    // A decreasing index is a restarted sender too: a new baseline, nothing lost.
    const int64_t lost =
        last_index_ && frame.index > *last_index_ ? frame.index - *last_index_ - 1 : 0;
    last_index_ = frame.index;
    queue_.Push(std::move(frame), lost);
  }

  void SetConnected(bool connected) {
    queue_.Update([&](SourceStatus& s) { s.connected = connected; });
  }

  const MarkerSourceOptions options_;
  const TcpEndpoint endpoint_;
  const std::unique_ptr<internal::WakePipe> wake_;  // the destructor wakes the thread
  const int wake_read_;                             // the thread polls it; readable = stop
  std::atomic<bool> stop_{false};

  // Receiver thread only.
  std::optional<int64_t> last_index_;
  uint64_t run_id_ = 0;  // from the last hello

  // Shared between the receiver thread and the consumer.
  internal::FrameQueue queue_;
  mutable std::mutex mutex_;                  // guards known_layout_
  std::optional<MarkerLayout> known_layout_;  // from the first hello

  // Consumer thread only.
  MarkerLayout layout_;

  std::thread thread_;  // last: starts after every member above is constructed
};

}  // namespace

namespace internal {

Result<std::unique_ptr<MarkerSource>> CreateTcpMarkerSource(const MarkerSourceOptions& options) {
  Result<TcpEndpoint> endpoint = ParseTcpAddress(options.address);
  if (!endpoint.ok()) return endpoint.status();
  Result<std::unique_ptr<internal::WakePipe>> wake = internal::WakePipe::Create();
  if (!wake.ok()) return wake.status();
  return std::unique_ptr<MarkerSource>(std::make_unique<TcpMarkerSource>(
      options, std::move(endpoint).value(), std::move(wake).value()));
}

}  // namespace internal
}  // namespace efase::devices
