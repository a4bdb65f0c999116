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
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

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
                  int wake_read,
                  int wake_write)
      : options_(options),
        endpoint_(std::move(endpoint)),
        wake_read_(wake_read),
        wake_write_(wake_write) {
    thread_ = std::thread([this] { Run(); });
  }

  ~TcpMarkerSource() override {
    stop_ = true;
    const char byte = 1;
    [[maybe_unused]] const ssize_t n = write(wake_write_, &byte, 1);
    thread_.join();
    close(wake_read_);
    close(wake_write_);
  }

  TcpMarkerSource(const TcpMarkerSource&) = delete;
  TcpMarkerSource& operator=(const TcpMarkerSource&) = delete;

  const MarkerLayout& layout() const override { return layout_; }

  Result<std::optional<StreamFrame>> Next(double timeout_s) override {
    const auto deadline =
        Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                           timeout_s > 0 ? std::min(timeout_s, 3600.0) : 0.0));
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_until(lock, deadline, [&] { return !queue_.empty() || fatal_.has_value(); });
    if (layout_.names.empty() && known_layout_) layout_ = *known_layout_;
    if (!queue_.empty()) {
      StreamFrame frame = std::move(queue_.front());
      queue_.pop_front();
      return std::optional<StreamFrame>(std::move(frame));
    }
    if (fatal_) return *fatal_;
    return std::optional<StreamFrame>();
  }

  SourceStatus status() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    SourceStatus s = status_;
    const double now = NowSeconds();
    s.rate_hz = arrivals_.PerSecond(now);
    return s;
  }

 private:
  // Thread entry: nothing may escape it.
  void Run() {
    try {
      Loop();
    } catch (const std::exception& e) {
      SetFatal(Status::Error(Name() + ": receiver thread failed: " + e.what()));
    } catch (...) {
      SetFatal(Status::Error(Name() + ": receiver thread failed"));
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
    std::lock_guard<std::mutex> lock(mutex_);
    status_.connected = true;
    if (++status_.connections > 1) ++status_.reconnects;
    return fd;
  }

  int Fail(int fd, const std::string& message) {
    if (fd >= 0) close(fd);
    std::lock_guard<std::mutex> lock(mutex_);
    status_.last_error = Name() + ": " + message;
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
    std::lock_guard<std::mutex> lock(mutex_);
    if (known_layout_ && !SameLayout(*known_layout_, hello.layout)) {
      fatal_ = Status::Error(
          Name() + ": the layout changed on reconnect: " + std::to_string(known_layout_->size()) +
          " markers before, " + std::to_string(hello.layout.size()) +
          " now (or other names); create a new source");
      status_.last_error = fatal_->message();
      cv_.notify_all();
      return false;
    }
    if (!known_layout_) known_layout_ = hello.layout;
    status_.nominal_rate_hz = hello.rate_hz;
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
    std::lock_guard<std::mutex> lock(mutex_);
    status_.frames_lost += lost;
    ++status_.frames_received;
    if (static_cast<int>(queue_.size()) >= options_.queue_frames) {
      queue_.pop_front();
      ++status_.frames_overflowed;
    }
    queue_.push_back(std::move(frame));
    arrivals_.Add(received_s);
    cv_.notify_one();
  }

  void SetConnected(bool connected) {
    std::lock_guard<std::mutex> lock(mutex_);
    status_.connected = connected;
  }

  void SetFatal(const Status& error) {
    std::lock_guard<std::mutex> lock(mutex_);
    fatal_ = error;
    status_.last_error = error.message();
    status_.connected = false;
    cv_.notify_all();
  }

  const MarkerSourceOptions options_;
  const TcpEndpoint endpoint_;
  const int wake_read_;   // the thread polls it; readable = stop
  const int wake_write_;  // the destructor writes one byte to it
  std::atomic<bool> stop_{false};

  // Receiver thread only.
  std::optional<int64_t> last_index_;
  uint64_t run_id_ = 0;  // from the last hello

  // Shared between the receiver thread and the consumer; guarded by mutex_.
  mutable std::mutex mutex_;
  std::condition_variable cv_;  // a frame was queued, or fatal_ was set
  std::deque<StreamFrame> queue_;
  internal::ArrivalCounter arrivals_;  // receive times of the last second
  SourceStatus status_;
  std::optional<MarkerLayout> known_layout_;  // from the first hello
  std::optional<Status> fatal_;

  // Consumer thread only.
  MarkerLayout layout_;

  std::thread thread_;  // last: starts after every member above is constructed
};

}  // namespace

namespace internal {

Result<std::unique_ptr<MarkerSource>> CreateTcpMarkerSource(const MarkerSourceOptions& options) {
  Result<TcpEndpoint> endpoint = ParseTcpAddress(options.address);
  if (!endpoint.ok()) return endpoint.status();
  int wake[2];
  if (pipe2(wake, O_CLOEXEC | O_NONBLOCK) != 0) {
    return Status::Error("cannot create the receiver's wake pipe: " + ErrnoText(errno));
  }
  return std::unique_ptr<MarkerSource>(
      std::make_unique<TcpMarkerSource>(options, std::move(endpoint).value(), wake[0], wake[1]));
}

}  // namespace internal
}  // namespace efase::devices
