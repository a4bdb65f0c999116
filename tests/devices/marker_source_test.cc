#include "devices/marker_source.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "devices/marker_stream.h"
#include "devices/motion_file.h"

#include "tests/devices/take_fixtures.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

using efase::testing::CreateTestDir;

double Seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string WriteTake(const Take& take, const std::string& name) {
  std::string path = (CreateTestDir() / name).string();
  const Status written = WriteMotionFile(path, take);
  EXPECT_TRUE(written.ok()) << written.message();
  return path;
}

MarkerSourceOptions FileOptions(const std::string& path) {
  MarkerSourceOptions options;
  options.kind = MarkerSourceKind::kFile;
  options.path = path;
  return options;
}

TEST(MarkerSource, Nominal) {
  Take take = MakeTake(3, 12, 0);
  take.meta.rate_hz = 200;
  auto source = CreateMarkerSource(FileOptions(WriteTake(take, "take.c3d")));
  ASSERT_TRUE(source.ok()) << source.message();
  EXPECT_EQ((*source)->layout().names, take.layout.names);
  const double start = Seconds();
  for (int64_t f = 0; f < take.frames(); ++f) {
    Result<std::optional<StreamFrame>> frame = (*source)->Next(1.0);
    ASSERT_TRUE(frame.ok() && frame->has_value()) << f;
    const StreamFrame& got = **frame;
    EXPECT_EQ(got.index, f);
    EXPECT_DOUBLE_EQ(got.time_s, static_cast<double>(f) / 200);
    ASSERT_EQ(got.xyz.size(), 9u);
    for (int i = 0; i < 9; ++i) {
      const float want = take.frame(f)[i];
      if (std::isnan(want)) {
        EXPECT_TRUE(std::isnan(got.xyz[i]));
      } else {
        EXPECT_EQ(got.xyz[i], want);
      }
    }
  }
  // 12 frames at 200 Hz take 55 ms of real time; only a lower bound is safe to assert.
  EXPECT_GE(Seconds() - start, 0.05);
  const SourceStatus status = (*source)->status();
  EXPECT_EQ(status.frames_received, 12);
  EXPECT_EQ(status.frames_lost, 0);
  EXPECT_EQ(status.nominal_rate_hz, 200);
}

TEST(MarkerSource, FileEndsWithoutLoop) {
  auto source = CreateMarkerSource(FileOptions(WriteTake(MakeTake(2, 2, 0), "short.trc")));
  ASSERT_TRUE(source.ok()) << source.message();
  for (int f = 0; f < 2; ++f) ASSERT_TRUE((*source)->Next(1.0)->has_value());
  const double start = Seconds();
  Result<std::optional<StreamFrame>> after = (*source)->Next(0.05);
  ASSERT_TRUE(after.ok());
  EXPECT_FALSE(after->has_value());
  EXPECT_LT(Seconds() - start, 1.0);
  EXPECT_TRUE((*source)->status().ended);
  EXPECT_FALSE((*source)->status().connected);
}

TEST(MarkerSource, FileLoopsAndKeepsCounting) {
  MarkerSourceOptions options = FileOptions(WriteTake(MakeTake(2, 3, 0), "loop.c3d"));
  options.loop = true;
  auto source = CreateMarkerSource(options);
  ASSERT_TRUE(source.ok()) << source.message();
  const Take take = MakeTake(2, 3, 0);
  for (int64_t f = 0; f < 7; ++f) {
    Result<std::optional<StreamFrame>> frame = (*source)->Next(1.0);
    ASSERT_TRUE(frame.ok() && frame->has_value());
    EXPECT_EQ((*frame)->index, f);
    EXPECT_EQ((*frame)->xyz[0], take.frame(f % 3)[0]);
  }
}

TEST(MarkerSource, FileTimeoutReturnsNothingBeforeTheNextDeadline) {
  Take take = MakeTake(1, 4, 0);
  take.meta.rate_hz = 2;  // a frame every 0.5 s
  auto source = CreateMarkerSource(FileOptions(WriteTake(take, "slow.c3d")));
  ASSERT_TRUE(source.ok()) << source.message();
  ASSERT_TRUE((*source)->Next(0.1)->has_value());  // frame 0 is due at once
  const double start = Seconds();
  Result<std::optional<StreamFrame>> next = (*source)->Next(0.05);
  ASSERT_TRUE(next.ok());
  EXPECT_FALSE(next->has_value());
  EXPECT_LT(Seconds() - start, 0.4);
}

TEST(MarkerSource, RejectsMissingFile) {
  ExpectError(CreateMarkerSource(FileOptions("/nonexistent/take.c3d")).status(),
              "/nonexistent/take.c3d");
}

TEST(MarkerSource, RejectsBadOptions) {
  MarkerSourceOptions options;
  ExpectError(options.Check(), "MarkerSourceOptions.address");
  options.address = "tcp://127.0.0.1:9000";
  EXPECT_TRUE(options.Check().ok());
  options.reconnect_interval_s = 0;
  ExpectError(options.Check(), "MarkerSourceOptions.reconnect_interval_s: must be > 0");
  options.reconnect_interval_s = 0.2;
  options.connect_timeout_s = NAN;
  ExpectError(options.Check(), "connect_timeout_s");
  options.connect_timeout_s = 1;
  options.idle_timeout_s = -1;
  ExpectError(options.Check(), "idle_timeout_s: must be >= 0");
  options.idle_timeout_s = 0;
  options.queue_frames = 0;
  ExpectError(options.Check(), "queue_frames");
  ExpectError(FileOptions("").Check(), "MarkerSourceOptions.path");
}

TEST(MarkerSource, ParsesTcpAddresses) {
  Result<TcpEndpoint> e = ParseTcpAddress("tcp://127.0.0.1:8123");
  ASSERT_TRUE(e.ok()) << e.message();
  EXPECT_EQ(e->host, "127.0.0.1");
  EXPECT_EQ(e->port, 8123);
  EXPECT_EQ(ParseTcpAddress("tcp://localhost:1")->host, "127.0.0.1");
  ExpectError(ParseTcpAddress("udp://127.0.0.1:1").status(), "expected tcp://");
  ExpectError(ParseTcpAddress("tcp://127.0.0.1").status(), "no port");
  ExpectError(ParseTcpAddress("tcp://127.0.0.1:0").status(), "port '0' is not 1 to 65535");
  ExpectError(ParseTcpAddress("tcp://127.0.0.1:65536").status(), "not 1 to 65535");
  ExpectError(ParseTcpAddress("tcp://127.0.0.1:+80").status(), "not 1 to 65535");
  ExpectError(ParseTcpAddress("tcp://256.0.0.1:80").status(), "not a numeric IPv4");
  ExpectError(ParseTcpAddress("tcp://stage.example:80").status(), "not a numeric IPv4");
  ExpectError(ParseTcpAddress("tcp://1.2.3:80").status(), "not a numeric IPv4");
}

TEST(MarkerSource, TcpSourceWithoutServerTimesOutAndReports) {
  MarkerSourceOptions options;
  options.address = "tcp://127.0.0.1:1";  // nothing listens on port 1
  options.reconnect_interval_s = 0.05;
  auto source = CreateMarkerSource(options);
  ASSERT_TRUE(source.ok()) << source.message();
  const double start = Seconds();
  Result<std::optional<StreamFrame>> frame = (*source)->Next(0.2);
  ASSERT_TRUE(frame.ok());
  EXPECT_FALSE(frame->has_value());
  EXPECT_LT(Seconds() - start, 1.5);
  const SourceStatus status = (*source)->status();
  EXPECT_FALSE(status.connected);
  EXPECT_THAT(status.last_error, HasSubstr("tcp://127.0.0.1:1: cannot connect"))
      << status.last_error;
  EXPECT_TRUE((*source)->layout().names.empty());
}

// A server on 127.0.0.1 (a free port) that answers every connection with fixed bytes, then
// closes it or, with `keep_open`, leaves it silent: what a broken or stalled sender does.
// Connection k gets replies[k], the last reply once they run out.
class RawServer {
 public:
  RawServer(std::string reply, bool keep_open)
      : RawServer(std::vector{std::move(reply)}, keep_open) {}
  RawServer(std::vector<std::string> replies, bool keep_open)
      : replies_(std::move(replies)), keep_open_(keep_open) {
    fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t length = sizeof(addr);
    EXPECT_EQ(bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
    EXPECT_EQ(listen(fd_, 8), 0);
    getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &length);
    port_ = ntohs(addr.sin_port);
    thread_ = std::thread([this] { Serve(); });
  }
  ~RawServer() {
    stop_ = true;
    thread_.join();
    for (int fd : open_) close(fd);
    close(fd_);
  }
  int port() const { return port_; }
  int accepted() const { return accepted_; }

 private:
  void Serve() {
    while (!stop_) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 20) <= 0) continue;
      const int client = accept(fd_, nullptr, nullptr);
      if (client < 0) continue;
      const std::string& reply = replies_[std::min<size_t>(accepted_, replies_.size() - 1)];
      ++accepted_;
      [[maybe_unused]] const ssize_t n = send(client, reply.data(), reply.size(), MSG_NOSIGNAL);
      if (keep_open_) {
        open_.push_back(client);
      } else {
        close(client);
      }
    }
  }

  const std::vector<std::string> replies_;
  const bool keep_open_;
  int fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<int> accepted_{0};
  std::vector<int> open_;  // server thread only until it is joined
  std::thread thread_;
};

std::unique_ptr<MarkerSource> ConnectTo(int port, double idle_timeout_s) {
  MarkerSourceOptions options;
  options.address = "tcp://127.0.0.1:" + std::to_string(port);
  options.reconnect_interval_s = 0.05;
  options.idle_timeout_s = idle_timeout_s;
  Result<std::unique_ptr<MarkerSource>> source = CreateMarkerSource(options);
  EXPECT_TRUE(source.ok()) << source.message();
  return source.ok() ? std::move(source).value() : nullptr;
}

TEST(TcpMarkerSource, RejectsGarbageAndReconnects) {
  RawServer server("HTTP/1.1 200 OK\r\nContent-Length: 0\r\n\r\n", /*keep_open=*/false);
  auto source = ConnectTo(server.port(), 5);
  const double end = Seconds() + 2;
  while (server.accepted() < 3 && Seconds() < end) {
    Result<std::optional<StreamFrame>> frame = source->Next(0.05);
    ASSERT_TRUE(frame.ok()) << frame.message();
    EXPECT_FALSE(frame->has_value());
  }
  EXPECT_GE(server.accepted(), 3) << "the source keeps reconnecting";
  const SourceStatus status = source->status();
  EXPECT_GE(status.reconnects, 2);
  EXPECT_EQ(status.frames_received, 0);
  EXPECT_THAT(status.last_error, HasSubstr("byte 0: bad magic 'HTTP'")) << status.last_error;
}

// A hello with run id `run`, then frames first .. first + count - 1 of two markers.
std::string Stream(uint64_t run, int64_t first, int count) {
  HelloMessage hello;
  hello.rate_hz = 120;
  hello.layout.names = {"A", "B"};
  hello.run_id = run;
  Result<std::vector<uint8_t>> bytes = EncodeHello(hello);
  EXPECT_TRUE(bytes.ok()) << bytes.message();
  std::vector<uint8_t> out = bytes.ok() ? *bytes : std::vector<uint8_t>{};
  const std::vector<float> xyz = {1, 2, 3, 4, 5, 6};
  for (int64_t i = first; i < first + count; ++i) EncodeFrame(i, i / 120.0, xyz, out);
  return std::string(out.begin(), out.end());
}

TEST(TcpMarkerSource, RunIdTellsARestartFromADroppedConnection) {
  // Run 7 sends frames 0-4; run 8 (a restarted sender) has counted to 100 when the receiver is
  // back: a new baseline. Run 8 again from 110 is the same sender after a dropped connection:
  // frames 105-109 were lost. Later connections repeat 110-114: a decrease, a new baseline.
  RawServer server(std::vector{Stream(7, 0, 5), Stream(8, 100, 5), Stream(8, 110, 5)},
                   /*keep_open=*/false);
  auto source = ConnectTo(server.port(), 5);
  std::vector<int64_t> indices;
  const double end = Seconds() + 3;
  while (indices.size() < 20 && Seconds() < end) {
    Result<std::optional<StreamFrame>> frame = source->Next(0.05);
    ASSERT_TRUE(frame.ok()) << frame.message();
    if (frame->has_value()) indices.push_back((*frame)->index);
  }
  ASSERT_EQ(indices.size(), 20u);
  EXPECT_EQ(indices[4], 4);
  EXPECT_EQ(indices[5], 100);
  EXPECT_EQ(indices[10], 110);
  EXPECT_EQ(indices[15], 110);
  EXPECT_EQ(source->status().frames_lost, 5);
  EXPECT_GE(source->status().reconnects, 3);
}

TEST(TcpMarkerSource, SilentServerDoesNotBlockNext) {
  RawServer server("", /*keep_open=*/true);
  auto source = ConnectTo(server.port(), 0);
  for (int i = 0; i < 3; ++i) {
    const double start = Seconds();
    Result<std::optional<StreamFrame>> frame = source->Next(0.1);
    const double took = Seconds() - start;
    ASSERT_TRUE(frame.ok());
    EXPECT_FALSE(frame->has_value());
    EXPECT_GE(took, 0.09);
    EXPECT_LT(took, 1.0);
  }
  EXPECT_TRUE(source->status().connected);
  EXPECT_EQ(source->status().reconnects, 0);
}

TEST(TcpMarkerSource, IdleTimeoutClosesASilentConnection) {
  RawServer server("", /*keep_open=*/true);
  auto source = ConnectTo(server.port(), 0.1);
  const double end = Seconds() + 2;
  while (source->status().reconnects < 1 && Seconds() < end) ASSERT_TRUE(source->Next(0.05).ok());
  EXPECT_GE(source->status().reconnects, 1);
  EXPECT_THAT(source->status().last_error, HasSubstr("no data for 0.1 s"))
      << source->status().last_error;
}

TEST(TcpMarkerSource, DestroyedAtOnceWhileConnecting) {
  RawServer server("", /*keep_open=*/true);
  const double start = Seconds();
  { auto source = ConnectTo(server.port(), 0); }
  EXPECT_LT(Seconds() - start, 1.0);
}

}  // namespace
}  // namespace efase::devices
