// The stream server and the TCP marker source together, over real sockets on 127.0.0.1 (port 0:
// a free port per test). Every wait is bounded; timing assertions are loose bounds that only
// catch a hang, never a speed target.

#include "sim/stream_server.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "devices/marker_source.h"

#include "tests/devices/take_fixtures.h"
#include "tests/support/matchers.h"

namespace efase::sim {
namespace {

using devices::MakeTake;
using devices::MarkerSource;
using devices::StreamFrame;
using devices::Take;

double Seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::unique_ptr<StreamServer> StartServer(const Take& take,
                                          const std::string& faults = "",
                                          int port = 0,
                                          uint64_t seed = 1) {
  StreamServerOptions options;
  options.port = port;
  options.seed = seed;
  Result<FaultSpec> spec = ParseFaultSpec(faults);
  EXPECT_TRUE(spec.ok()) << spec.message();
  if (spec.ok()) options.faults = *spec;
  Result<std::unique_ptr<StreamServer>> server = StreamServer::Start(options, take);
  EXPECT_TRUE(server.ok()) << server.message();
  return server.ok() ? std::move(server).value() : nullptr;
}

std::unique_ptr<MarkerSource> Connect(int port, double idle_timeout_s = 5) {
  devices::MarkerSourceOptions options;
  options.kind = devices::MarkerSourceKind::kTcp;
  options.address = "tcp://127.0.0.1:" + std::to_string(port);
  options.reconnect_interval_s = 0.05;
  options.idle_timeout_s = idle_timeout_s;
  Result<std::unique_ptr<MarkerSource>> source = devices::CreateMarkerSource(options);
  EXPECT_TRUE(source.ok()) << source.message();
  return source.ok() ? std::move(source).value() : nullptr;
}

// Up to `count` frames, for at most `max_s` seconds.
std::vector<StreamFrame> Collect(MarkerSource& source, size_t count, double max_s) {
  std::vector<StreamFrame> frames;
  const double end = Seconds() + max_s;
  while (frames.size() < count && Seconds() < end) {
    Result<std::optional<StreamFrame>> frame = source.Next(0.1);
    EXPECT_TRUE(frame.ok()) << frame.message();
    if (!frame.ok()) break;
    if (frame->has_value()) frames.push_back(std::move(**frame));
  }
  return frames;
}

// Frames for `seconds` of wall time.
std::vector<StreamFrame> CollectFor(MarkerSource& source, double seconds) {
  return Collect(source, static_cast<size_t>(-1), seconds);
}

// Sum of (jump - 1) over consecutive indices: the frames the sequence misses.
int64_t Gaps(const std::vector<StreamFrame>& frames) {
  int64_t lost = 0;
  for (size_t i = 1; i < frames.size(); ++i) {
    if (frames[i].index > frames[i - 1].index) lost += frames[i].index - frames[i - 1].index - 1;
  }
  return lost;
}

void ExpectSameSamples(const Take& take, const StreamFrame& frame) {
  const float* want = take.frame(frame.index % take.frames());
  ASSERT_EQ(frame.xyz.size(), static_cast<size_t>(3 * take.markers()));
  for (size_t i = 0; i < frame.xyz.size(); ++i) {
    if (std::isnan(want[i])) {
      ASSERT_TRUE(std::isnan(frame.xyz[i])) << "frame " << frame.index << " sample " << i;
    } else {
      ASSERT_EQ(frame.xyz[i], want[i]) << "frame " << frame.index << " sample " << i;
    }
  }
}

TEST(StreamServer, Nominal) {
  const Take take = MakeTake(5, 600, 0);
  auto server = StartServer(take);
  ASSERT_TRUE(server);
  EXPECT_GT(server->port(), 0);
  auto source = Connect(server->port());
  const std::vector<StreamFrame> frames = Collect(*source, 30, 2.5);
  ASSERT_EQ(frames.size(), 30u);
  EXPECT_EQ(source->layout().names, take.layout.names);
  for (size_t i = 0; i < frames.size(); ++i) {
    if (i > 0) {
      EXPECT_EQ(frames[i].index, frames[i - 1].index + 1);
    }
    ExpectSameSamples(take, frames[i]);
  }
  const devices::SourceStatus status = source->status();
  EXPECT_TRUE(status.connected);
  EXPECT_EQ(status.frames_lost, 0);
  EXPECT_EQ(status.nominal_rate_hz, 120);
  EXPECT_EQ(status.connections, 1);
  EXPECT_EQ(status.reconnects, 0);
  EXPECT_GT(status.rate_hz, 0);
  // The server counts a frame once its send returns, which may be after the client read it.
  StreamServerStats stats = server->stats();
  for (int i = 0; i < 200 && stats.frames_sent < 30; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    stats = server->stats();
  }
  EXPECT_GE(stats.frames_sent, 30);
  EXPECT_EQ(stats.clients_accepted, 1);
  EXPECT_THAT(FormatStats(stats, 120), HasSubstr("frames sent"));
}

TEST(StreamServer, LoopsOverTheTake) {
  const Take take = MakeTake(2, 5, 0);
  auto server = StartServer(take);
  ASSERT_TRUE(server);
  auto source = Connect(server->port());
  const std::vector<StreamFrame> frames = Collect(*source, 13, 2.5);
  ASSERT_EQ(frames.size(), 13u);
  for (const StreamFrame& frame : frames) ExpectSameSamples(take, frame);
}

TEST(StreamServer, SendsMillimetres) {
  Take take = MakeTake(2, 10, 0);
  take.units = "m";
  auto server = StartServer(take);
  ASSERT_TRUE(server);
  auto source = Connect(server->port());
  const std::vector<StreamFrame> frames = Collect(*source, 1, 2.5);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_FLOAT_EQ(frames[0].xyz[1], take.frame(frames[0].index % 10)[1] * 1000);
}

TEST(StreamServer, ServesSeveralClients) {
  const Take take = MakeTake(3, 100, 0);
  auto server = StartServer(take);
  ASSERT_TRUE(server);
  std::vector<std::unique_ptr<MarkerSource>> sources;
  sources.reserve(3);
  for (int c = 0; c < 3; ++c) sources.push_back(Connect(server->port()));
  for (auto& source : sources) {
    const std::vector<StreamFrame> frames = Collect(*source, 10, 2.5);
    ASSERT_EQ(frames.size(), 10u);
    EXPECT_EQ(Gaps(frames), 0);
  }
  EXPECT_EQ(server->stats().clients_accepted, 3);
  EXPECT_EQ(server->stats().clients_connected, 3);
}

TEST(StreamServer, RejectsClientsBeyondTheLimit) {
  StreamServerOptions options;
  options.max_clients = 1;
  Result<std::unique_ptr<StreamServer>> server = StreamServer::Start(options, MakeTake(1, 10, 0));
  ASSERT_TRUE(server.ok()) << server.message();
  auto first = Connect((*server)->port());
  ASSERT_EQ(Collect(*first, 1, 2.5).size(), 1u);
  auto second = Connect((*server)->port());
  EXPECT_TRUE(Collect(*second, 1, 0.4).empty());
  EXPECT_GE((*server)->stats().clients_rejected, 1);
}

TEST(StreamServer, SurvivesDroppedConnections) {
  const Take take = MakeTake(3, 120, 0);
  auto server = StartServer(take, "drop:0.4");
  ASSERT_TRUE(server);
  auto source = Connect(server->port());
  const std::vector<StreamFrame> frames = CollectFor(*source, 1.3);
  ASSERT_GT(frames.size(), 10u);
  const devices::SourceStatus status = source->status();
  EXPECT_GE(status.reconnects, 1);
  EXPECT_GT(Gaps(frames), 0) << "a dropped connection loses the frames sent meanwhile";
  EXPECT_EQ(status.frames_lost, Gaps(frames));
  EXPECT_THAT(status.last_error, HasSubstr("closed the connection")) << status.last_error;
  EXPECT_GE(server->stats().drops, 1);
  EXPECT_GE(server->stats().connections_dropped, 1);
  for (const StreamFrame& frame : frames) ExpectSameSamples(take, frame);
}

TEST(StreamServer, SurvivesStall) {
  auto server = StartServer(MakeTake(3, 120, 0), "stall:0.5@0.6");
  ASSERT_TRUE(server);
  auto source = Connect(server->port());
  ASSERT_FALSE(Collect(*source, 1, 2.5).empty());
  // Read until the stall: then Next(0.1) comes back empty after about 0.1 s.
  double empty_call_s = -1;
  const double end = Seconds() + 2.0;
  while (empty_call_s < 0 && Seconds() < end) {
    const double start = Seconds();
    Result<std::optional<StreamFrame>> frame = source->Next(0.1);
    ASSERT_TRUE(frame.ok()) << frame.message();
    if (!frame->has_value()) empty_call_s = Seconds() - start;
  }
  ASSERT_GE(empty_call_s, 0) << "no stall seen";
  EXPECT_GE(empty_call_s, 0.05);
  EXPECT_LT(empty_call_s, 1.0);
  const std::vector<StreamFrame> after = Collect(*source, 5, 1.5);
  ASSERT_EQ(after.size(), 5u) << "frames resume after the stall";
  const devices::SourceStatus status = source->status();
  EXPECT_TRUE(status.connected);
  EXPECT_EQ(status.reconnects, 0);
  EXPECT_GE(status.frames_lost, 30) << "0.5 s of skipped frames at 120 Hz is 60";
  EXPECT_GE(server->stats().stalls, 1);
  EXPECT_GE(server->stats().frames_stalled, 30);
}

TEST(StreamServer, SurvivesJitter) {
  const Take take = MakeTake(3, 120, 0);
  auto server = StartServer(take, "jitter:20");
  ASSERT_TRUE(server);
  auto source = Connect(server->port());
  const std::vector<StreamFrame> frames = Collect(*source, 40, 2.5);
  ASSERT_EQ(frames.size(), 40u);
  EXPECT_EQ(Gaps(frames), 0);
  for (const StreamFrame& frame : frames) ExpectSameSamples(take, frame);
}

TEST(StreamServer, SurvivesBurst) {
  auto server = StartServer(MakeTake(3, 120, 0), "burst:0.3@0.4");
  ASSERT_TRUE(server);
  auto source = Connect(server->port());
  const std::vector<StreamFrame> frames = CollectFor(*source, 1.0);
  ASSERT_GT(frames.size(), 40u);
  EXPECT_EQ(Gaps(frames), 0) << "a burst delays frames, it does not lose them";
  double longest_gap_s = 0;
  int together = 0;  // frames that arrived with the one before them
  for (size_t i = 1; i < frames.size(); ++i) {
    const double gap = frames[i].received_s - frames[i - 1].received_s;
    longest_gap_s = std::max(longest_gap_s, gap);
    together += gap < 0.002;
  }
  EXPECT_GT(longest_gap_s, 0.15);
  EXPECT_GE(together, 10);
  EXPECT_GE(server->stats().bursts, 1);
}

TEST(StreamServer, MissingMarkersArriveAsNaN) {
  Take take = MakeTake(10, 120, 0);
  for (float& v : take.xyz) v = std::isnan(v) ? 1.0f : v;  // nothing missing in the take
  auto server = StartServer(take, "missing:0.5");
  ASSERT_TRUE(server);
  auto source = Connect(server->port());
  const std::vector<StreamFrame> frames = Collect(*source, 40, 2.5);
  ASSERT_EQ(frames.size(), 40u);
  int missing = 0;
  for (const StreamFrame& frame : frames) {
    for (size_t m = 0; m < 10; ++m) {
      const int nans = std::isnan(frame.xyz[3 * m]) + std::isnan(frame.xyz[3 * m + 1]) +
                       std::isnan(frame.xyz[3 * m + 2]);
      EXPECT_TRUE(nans == 0 || nans == 3);
      missing += nans == 3;
    }
  }
  EXPECT_GT(missing, 400 * 0.3);
  EXPECT_LT(missing, 400 * 0.7);
  EXPECT_GE(server->stats().samples_missing, missing);
}

// The missing pattern of each frame index, as a bit mask of its markers.
std::vector<std::pair<int64_t, uint32_t>> MissingPattern(uint64_t seed) {
  Take take = MakeTake(16, 60, 0);
  for (float& v : take.xyz) v = std::isnan(v) ? 1.0f : v;
  auto server = StartServer(take, "missing:0.4", 0, seed);
  auto source = Connect(server->port());
  std::vector<std::pair<int64_t, uint32_t>> pattern;
  for (const StreamFrame& frame : Collect(*source, 20, 2.5)) {
    uint32_t mask = 0;
    for (size_t m = 0; m < 16; ++m) mask |= std::isnan(frame.xyz[3 * m]) ? 1u << m : 0u;
    pattern.emplace_back(frame.index, mask);
  }
  return pattern;
}

TEST(StreamServer, SameSeedGivesSameFaults) {
  const auto a = MissingPattern(7), b = MissingPattern(7), c = MissingPattern(8);
  int compared = 0, differ = 0;
  for (const auto& [index, mask] : a) {
    for (const auto& [index_b, mask_b] : b) {
      if (index_b != index) continue;
      EXPECT_EQ(mask_b, mask) << "frame " << index;
      ++compared;
    }
    for (const auto& [index_c, mask_c] : c) differ += index_c == index && mask_c != mask;
  }
  EXPECT_GT(compared, 0);
  EXPECT_GT(differ, 0);
}

TEST(StreamServer, RejectsPortInUse) {
  auto first = StartServer(MakeTake(1, 10, 0));
  ASSERT_TRUE(first);
  StreamServerOptions options;
  options.port = first->port();
  Result<std::unique_ptr<StreamServer>> second = StreamServer::Start(options, MakeTake(1, 10, 0));
  ASSERT_FALSE(second.ok());
  EXPECT_THAT(second.message(),
              HasSubstr("cannot listen on 127.0.0.1:" + std::to_string(first->port())))
      << second.message();
}

TEST(StreamServer, RejectsTakesItCannotStream) {
  Take empty = MakeTake(2, 0, 0);
  EXPECT_THAT(StreamServer::Start({}, empty).message(), HasSubstr("0 frames"));
  Take no_rate = MakeTake(2, 3, 0);
  no_rate.meta.rate_hz = 0;
  EXPECT_THAT(StreamServer::Start({}, no_rate).message(), HasSubstr("at 0 Hz"));
  Take repeated = MakeTake(2, 3, 0);
  repeated.layout.names[1] = "M1";
  EXPECT_THAT(StreamServer::Start({}, repeated).message(), HasSubstr("repeated"));
}

TEST(StreamServer, RunStopsWhenAsked) {
  std::atomic<bool> stop{false};
  std::atomic<int> port{0};
  Status result = Status::Error("not run");
  std::thread runner(
      [&] { result = RunStreamServer({}, MakeTake(2, 10, 0), stop, [&](int p) { port = p; }); });
  const double end = Seconds() + 2;
  while (port == 0 && Seconds() < end) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_GT(port, 0);
  auto source = Connect(port);
  EXPECT_EQ(Collect(*source, 2, 2.0).size(), 2u);
  stop = true;
  runner.join();
  EXPECT_TRUE(result.ok()) << result.message();
}

TEST(TcpMarkerSource, ReconnectsWhenTheServerComesBack) {
  const Take take = MakeTake(3, 50, 0);
  auto server = StartServer(take);
  ASSERT_TRUE(server);
  const int port = server->port();
  auto source = Connect(port);
  ASSERT_EQ(Collect(*source, 5, 2.5).size(), 5u);
  server.reset();  // the server is gone: Next keeps returning on time
  for (int i = 0; i < 3; ++i) {
    const double start = Seconds();
    Result<std::optional<StreamFrame>> frame = source->Next(0.1);
    ASSERT_TRUE(frame.ok()) << frame.message();
    EXPECT_LT(Seconds() - start, 1.0);
  }
  EXPECT_FALSE(source->status().connected);
  server = StartServer(take, "", port);  // a restarted sender counts from 0 again
  ASSERT_TRUE(server);
  const std::vector<StreamFrame> frames = Collect(*source, 5, 2.5);
  ASSERT_EQ(frames.size(), 5u);
  for (const StreamFrame& frame : frames) ExpectSameSamples(take, frame);
  const devices::SourceStatus status = source->status();
  EXPECT_TRUE(status.connected);
  EXPECT_GE(status.reconnects, 1);
  EXPECT_EQ(status.frames_lost, 0) << "a restart is a new baseline, not a gap";
}

TEST(TcpMarkerSource, FailsWhenTheLayoutChanges) {
  auto server = StartServer(MakeTake(3, 50, 0));
  ASSERT_TRUE(server);
  const int port = server->port();
  auto source = Connect(port);
  ASSERT_EQ(Collect(*source, 2, 2.5).size(), 2u);
  server.reset();
  server = StartServer(MakeTake(4, 50, 0), "", port);
  ASSERT_TRUE(server);
  Status error;
  const double end = Seconds() + 2.5;
  while (error.ok() && Seconds() < end) {
    Result<std::optional<StreamFrame>> frame = source->Next(0.1);
    if (!frame.ok()) error = frame.status();
  }
  ASSERT_FALSE(error.ok());
  EXPECT_THAT(error.message(), HasSubstr("layout changed on reconnect: 3 markers before, 4 now"))
      << error.message();
  EXPECT_EQ(source->layout().size(), 3);
}

TEST(TcpMarkerSource, IdleTimeoutReconnectsDuringALongStall) {
  auto server = StartServer(MakeTake(2, 50, 0), "stall:1@1.2");
  ASSERT_TRUE(server);
  auto source = Connect(server->port(), /*idle_timeout_s=*/0.3);
  const std::vector<StreamFrame> frames = CollectFor(*source, 1.8);
  ASSERT_FALSE(frames.empty());
  const devices::SourceStatus status = source->status();
  EXPECT_GE(status.reconnects, 1);
  EXPECT_GE(server->stats().clients_accepted, 2);
}

TEST(FaultSpec, Nominal) {
  Result<FaultSpec> f = ParseFaultSpec(" drop:5, stall:2@10 ,jitter:3,burst:0.5@3,missing:0.05");
  ASSERT_TRUE(f.ok()) << f.message();
  EXPECT_EQ(f->drop_period_s, 5);
  EXPECT_EQ(f->stall_s, 2);
  EXPECT_EQ(f->stall_period_s, 10);
  EXPECT_EQ(f->jitter_ms, 3);
  EXPECT_EQ(f->burst_s, 0.5);
  EXPECT_EQ(f->burst_period_s, 3);
  EXPECT_EQ(f->missing_fraction, 0.05);
  EXPECT_FALSE(f->empty());
  EXPECT_EQ(FormatFaultSpec(*f), "drop:5,stall:2@10,jitter:3,burst:0.5@3,missing:0.05");
  Result<FaultSpec> again = ParseFaultSpec(FormatFaultSpec(*f));
  ASSERT_TRUE(again.ok()) << again.message();
  EXPECT_EQ(FormatFaultSpec(*again), FormatFaultSpec(*f));
  EXPECT_EQ(ParseFaultSpec("stall:2")->stall_period_s, 10);  // the default period
}

TEST(FaultSpec, EmptyAndNoneMeanNoFaults) {
  EXPECT_TRUE(ParseFaultSpec("")->empty());
  EXPECT_TRUE(ParseFaultSpec(" none ")->empty());
  EXPECT_EQ(FormatFaultSpec(FaultSpec{}), "none");
}

void ExpectSpecError(const std::string& spec, const std::string& needle) {
  Result<FaultSpec> f = ParseFaultSpec(spec);
  ASSERT_FALSE(f.ok()) << spec;
  EXPECT_THAT(f.message(), HasSubstr(needle)) << f.message();
}

TEST(FaultSpec, RejectsBadTokensByName) {
  ExpectSpecError("drop:5,wobble:1", "bad fault spec \"wobble:1\": unknown fault \"wobble\"");
  ExpectSpecError("drop", "bad fault spec \"drop\": expected NAME:VALUE");
  ExpectSpecError("stall:x", "bad fault spec \"stall:x\": \"x\" is not a number of seconds");
  ExpectSpecError("stall:1@y", "\"y\" is not a period in seconds");
  ExpectSpecError("drop:5@2", "drop takes no @PERIOD");
  ExpectSpecError("jitter:1,jitter:2", "\"jitter:2\": jitter given twice");
  ExpectSpecError("drop:-1", "drop must be above 0 to 86400 seconds, got -1");
  ExpectSpecError("drop:0", "drop must be above 0");
  ExpectSpecError("missing:1.5", "missing must be 0 to 1, got 1.5");
  ExpectSpecError("stall:3@2", "stall of 3 s must be shorter than its period of 2 s");
  ExpectSpecError("burst:11@20", "burst must be above 0 to 10 seconds");
  ExpectSpecError("jitter:nan", "is not a number of milliseconds");
  ExpectSpecError("drop:5,", "bad fault spec \"\": expected NAME:VALUE");
}

TEST(StreamServerOptions, RejectsBadOptions) {
  StreamServerOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.bind_address = "localhost";
  EXPECT_THAT(options.Check().message(), HasSubstr("StreamServerOptions.bind_address"));
  options.bind_address = "127.0.0.1";
  options.port = 70000;
  EXPECT_THAT(options.Check().message(), HasSubstr("StreamServerOptions.port"));
  options.port = 0;
  options.max_clients = 0;
  EXPECT_THAT(options.Check().message(), HasSubstr("max_clients"));
  options.max_clients = 1;
  options.faults.stall_s = 20;
  EXPECT_THAT(options.Check().message(), HasSubstr("FaultSpec: stall of 20 s must be shorter"));
}

}  // namespace
}  // namespace efase::sim
