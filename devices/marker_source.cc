#include "devices/marker_source.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <mutex>
#include <thread>

#include "base/text.h"
#include "devices/motion_file.h"

namespace efase::devices {
namespace {

using Clock = std::chrono::steady_clock;

using internal::MonotonicSeconds;

double NowSeconds() { return MonotonicSeconds(); }

void SleepUntilSeconds(double t_s) {
  std::this_thread::sleep_until(Clock::time_point(
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t_s))));
}

double ClampTimeout(double timeout_s) { return timeout_s > 0 ? std::min(timeout_s, 3600.0) : 0; }

std::string OptionError(const char* field, const std::string& what) {
  return std::string("MarkerSourceOptions.") + field + ": " + what;
}

Status CheckSeconds(const char* field, double value, bool allow_zero) {
  const bool ok = std::isfinite(value) && value <= 3600 && (allow_zero ? value >= 0 : value > 0);
  if (ok) return Status::Ok();
  return Status::Error(OptionError(field,
                                   std::string("must be ") + (allow_zero ? ">= 0" : "> 0") +
                                       " and at most 3600 seconds, got " + std::to_string(value)));
}

// A decimal number of 1 to `max_digits` digits, nothing else (no sign, no spaces).
std::optional<long long> ParseDigits(std::string_view text, size_t max_digits) {
  if (text.empty() || text.size() > max_digits) return std::nullopt;
  for (char c : text) {
    if (c < '0' || c > '9') return std::nullopt;
  }
  return ParseInt(text);
}

bool IsIpv4(std::string_view host) {
  int parts = 0;
  while (true) {
    const size_t dot = host.find('.');
    const std::optional<long long> part = ParseDigits(host.substr(0, dot), 3);
    if (!part || *part > 255) return false;
    ++parts;
    if (dot == std::string_view::npos) break;
    host.remove_prefix(dot + 1);
  }
  return parts == 4;
}

// Replays a take at its rate in real time. Playback starts at the first Next().
class FileMarkerSource : public MarkerSource {
 public:
  FileMarkerSource(Take take, const MarkerSourceOptions& options)
      : take_(std::move(take)), loop_(options.loop), queue_frames_(options.queue_frames) {
    status_.connected = true;
    status_.nominal_rate_hz = take_.meta.rate_hz;
    status_.protocol = "file";
  }

  const MarkerLayout& layout() const override { return take_.layout; }

  Result<std::optional<StreamFrame>> Next(double timeout_s) override {
    const double now = NowSeconds();
    const double wait_until = now + ClampTimeout(timeout_s);
    if (!start_s_) start_s_ = now;
    if (!loop_ && next_ >= take_.frames()) {
      MarkEnded();
      SleepUntilSeconds(wait_until);
      return std::optional<StreamFrame>();
    }
    SkipOverflow(now);
    const double deadline = *start_s_ + static_cast<double>(next_) / take_.meta.rate_hz;
    if (deadline > wait_until) {
      SleepUntilSeconds(wait_until);
      return std::optional<StreamFrame>();
    }
    SleepUntilSeconds(deadline);
    return std::optional<StreamFrame>(Deliver());
  }

  SourceStatus status() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    SourceStatus s = status_;
    const double now = NowSeconds();
    s.rate_hz = arrivals_.PerSecond(now);
    return s;
  }

 private:
  // A consumer more than `queue_frames` frames behind the clock loses the oldest ones, as it
  // would with a live stream.
  void SkipOverflow(double now) {
    int64_t due = static_cast<int64_t>(std::floor((now - *start_s_) * take_.meta.rate_hz));
    if (!loop_) due = std::min(due, take_.frames() - 1);
    const int64_t behind = due - next_ - queue_frames_;
    if (behind <= 0) return;
    next_ += behind;
    std::lock_guard<std::mutex> lock(mutex_);
    status_.frames_overflowed += behind;
  }

  StreamFrame Deliver() {
    StreamFrame frame;
    frame.index = next_;
    frame.time_s = static_cast<double>(next_) / take_.meta.rate_hz;
    frame.received_s = NowSeconds();
    const float* src = take_.frame(next_ % take_.frames());
    frame.xyz.assign(src, src + 3 * static_cast<ptrdiff_t>(take_.markers()));
    ++next_;
    std::lock_guard<std::mutex> lock(mutex_);
    ++status_.frames_received;
    arrivals_.Add(frame.received_s);
    return frame;
  }

  void MarkEnded() {
    std::lock_guard<std::mutex> lock(mutex_);
    status_.ended = true;
    status_.connected = false;
  }

  const Take take_;
  const bool loop_;
  const int64_t queue_frames_;
  std::optional<double> start_s_;  // steady clock seconds of frame 0's deadline
  int64_t next_ = 0;               // index of the next frame to deliver

  mutable std::mutex mutex_;  // guards status_ and arrivals_ (status() is for any thread)
  SourceStatus status_;
  internal::ArrivalCounter arrivals_;  // receive times of the last second
};

}  // namespace

std::string_view MarkerSourceKindName(MarkerSourceKind kind) {
  switch (kind) {
    case MarkerSourceKind::kFile:
      return "file";
    case MarkerSourceKind::kTcp:
      return "tcp";
    case MarkerSourceKind::kNatNet:
      return "natnet";
    case MarkerSourceKind::kReplay:
      return "replay";
  }
  return "tcp";
}

Status MarkerSourceOptions::Check() const {
  if (queue_frames < 1 || queue_frames > 1000000) {
    return Status::Error(OptionError(
        "queue_frames", "must be 1 to 1000000 frames, got " + std::to_string(queue_frames)));
  }
  if (kind == MarkerSourceKind::kFile || kind == MarkerSourceKind::kReplay) {
    if (path.empty()) return Status::Error(OptionError("path", "a file source needs a path"));
    return Status::Ok();
  }
  Result<TcpEndpoint> endpoint =
      kind == MarkerSourceKind::kNatNet ? ParseNatNetAddress(address) : ParseTcpAddress(address);
  if (!endpoint.ok()) return Status::Error(OptionError("address", endpoint.message()));
  if (kind == MarkerSourceKind::kNatNet) {
    if (!multicast_group.empty() && !IsIpv4(multicast_group)) {
      return Status::Error(OptionError(
          "multicast_group", "'" + Printable(multicast_group) + "' is not a numeric IPv4 address"));
    }
    if (data_port < 1 || data_port > 65535) {
      return Status::Error(
          OptionError("data_port", "must be 1 to 65535, got " + std::to_string(data_port)));
    }
  }
  EFASE_RETURN_IF_ERROR(CheckSeconds("reconnect_interval_s", reconnect_interval_s, false));
  EFASE_RETURN_IF_ERROR(CheckSeconds("connect_timeout_s", connect_timeout_s, false));
  EFASE_RETURN_IF_ERROR(CheckSeconds("idle_timeout_s", idle_timeout_s, true));
  return Status::Ok();
}

namespace {

// "<scheme>A.B.C.D:PORT", the port optional when `default_port` is not 0.
Result<TcpEndpoint> ParseEndpoint(std::string_view address,
                                  std::string_view scheme,
                                  int default_port) {
  const std::string quoted = "'" + Printable(address, 80) + "'";
  const std::string expected =
      "expected " + std::string(scheme) + "A.B.C.D" + (default_port != 0 ? "[:PORT]" : ":PORT");
  if (address.substr(0, scheme.size()) != scheme) return Status::Error(quoted + ": " + expected);
  const std::string_view rest = address.substr(scheme.size());
  const size_t colon = rest.rfind(':');
  if (colon == std::string_view::npos && default_port == 0) {
    return Status::Error(quoted + ": no port; " + expected);
  }
  TcpEndpoint endpoint;
  endpoint.host = std::string(rest.substr(0, colon));
  if (endpoint.host == "localhost") endpoint.host = "127.0.0.1";
  if (!IsIpv4(endpoint.host)) {
    return Status::Error(quoted + ": host '" + Printable(endpoint.host) +
                         "' is not a numeric IPv4 address such as 127.0.0.1");
  }
  if (colon == std::string_view::npos) {
    endpoint.port = default_port;
    return endpoint;
  }
  const std::optional<long long> port = ParseDigits(rest.substr(colon + 1), 5);
  if (!port || *port < 1 || *port > 65535) {
    return Status::Error(quoted + ": port '" + Printable(rest.substr(colon + 1)) +
                         "' is not 1 to 65535");
  }
  endpoint.port = static_cast<int>(*port);
  return endpoint;
}

}  // namespace

Result<TcpEndpoint> ParseTcpAddress(std::string_view address) {
  return ParseEndpoint(address, "tcp://", 0);
}

Result<TcpEndpoint> ParseNatNetAddress(std::string_view address) {
  return ParseEndpoint(address, "natnet://", 1510);
}

Result<MarkerSourceOptions> SourceOptionsFor(std::string_view spec) {
  MarkerSourceOptions o;
  if (spec.rfind("tcp://", 0) == 0) {
    o.kind = MarkerSourceKind::kTcp;
    o.address = std::string(spec);
  } else if (spec.rfind("natnet://", 0) == 0) {
    o.kind = MarkerSourceKind::kNatNet;
    o.address = std::string(spec);
  } else if (spec.rfind("replay:", 0) == 0) {
    o.kind = MarkerSourceKind::kReplay;
    o.path = std::string(spec.substr(7));
  } else if (spec.find("://") != std::string_view::npos) {
    return Status::Error("'" + Printable(spec, 80) +
                         "': expected tcp://A.B.C.D:PORT, natnet://A.B.C.D[:PORT], "
                         "replay:FILE.pcapng or a C3D / TRC file");
  } else {
    o.kind = MarkerSourceKind::kFile;
    o.path = std::string(spec);
  }
  EFASE_RETURN_IF_ERROR(o.Check());
  return o;
}

Result<std::unique_ptr<MarkerSource>> CreateMarkerSource(const MarkerSourceOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  switch (options.kind) {
    case MarkerSourceKind::kFile:
      return internal::CreateFileMarkerSource(options);
    case MarkerSourceKind::kTcp:
      return internal::CreateTcpMarkerSource(options);
    case MarkerSourceKind::kNatNet:
      return internal::CreateNatNetMarkerSource(options);
    case MarkerSourceKind::kReplay:
      return internal::CreateReplayMarkerSource(options);
  }
  return Status::Error("unknown marker source kind");
}

namespace internal {

Result<std::unique_ptr<MarkerSource>> CreateFileMarkerSource(const MarkerSourceOptions& options) {
  Result<Take> take = ReadMotionFile(options.path);
  if (!take.ok()) return take.status();
  EFASE_RETURN_IF_ERROR(ConvertToMillimetres(*take).WithContext(options.path));
  if (take->markers() < 1 || take->frames() < 1) {
    return Status::Error(options.path + ": nothing to replay: " + std::to_string(take->markers()) +
                         " markers, " + std::to_string(take->frames()) + " frames");
  }
  if (!(take->meta.rate_hz > 0) || !std::isfinite(take->meta.rate_hz)) {
    return Status::Error(options.path + ": cannot replay at a rate of " +
                         std::to_string(take->meta.rate_hz) + " Hz");
  }
  return std::unique_ptr<MarkerSource>(
      std::make_unique<FileMarkerSource>(std::move(take).value(), options));
}

}  // namespace internal
namespace internal {

double MonotonicSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void ArrivalCounter::Add(double received_s) {
  times_.push_back(received_s);
  while (!times_.empty() && times_.front() < received_s - 1) times_.pop_front();
}

double ArrivalCounter::PerSecond(double now_s) const {
  return static_cast<double>(
      std::count_if(times_.begin(), times_.end(), [&](double t) { return t > now_s - 1; }));
}

}  // namespace internal

}  // namespace efase::devices
