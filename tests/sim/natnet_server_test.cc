// The NatNet receiver, the replay and live NatNet sources, against the packets Motive 2.1 sent
// on a real stage (shared/data/natnet/motive-2.1): decoded into frames, replayed at their times,
// and served on the loopback by sim::NatNetServer, which sends only those recorded packets.

#include "sim/natnet_server.h"

#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "devices/marker_source.h"
#include "devices/natnet.h"
#include "devices/natnet_receiver.h"
#include "devices/packet_capture.h"

#include "tests/support/test_support.h"

namespace efase {
namespace {

using devices::NatNetReceiver;
using devices::StreamFrame;
namespace natnet = devices::natnet;

std::string CapturePath() {
  return (testing::SharedDataDir() / "natnet" / "motive-2.1" / "traffic.pcapng").string();
}

std::vector<std::vector<uint8_t>> CapturedPayloads() {
  devices::PacketCapture c = devices::ReadPacketCaptureFile(CapturePath());
  EXPECT_TRUE(c.status.ok()) << c.status.message();
  std::vector<std::vector<uint8_t>> out;
  for (devices::UdpDatagram& d : c.datagrams) out.push_back(std::move(d.payload));
  return out;
}

uint16_t IdOf(const std::vector<uint8_t>& p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }

// The model definitions with a sixth marker added to the marker set "RaceQuad" (its count and
// the packet's length patched): what Motive sends after a marker is added to the asset.
std::vector<uint8_t> WithAMarkerAdded(std::vector<uint8_t> packet) {
  // The marker set: its name, then its marker count (5) and the names.
  const std::string set("RaceQuad\0\x05\0\0\0", 13);
  auto at = std::search(packet.begin(), packet.end(), set.begin(), set.end());
  EXPECT_NE(at, packet.end());
  if (at == packet.end()) return packet;
  const size_t count_at = static_cast<size_t>(at - packet.begin()) + 9;
  packet[count_at] = 6;
  auto p = packet.begin() + static_cast<ptrdiff_t>(count_at + 4);
  for (int k = 0; k < 5; ++k) p = std::find(p, packet.end(), 0) + 1;
  const std::string added("Marker6", 8);
  packet.insert(p, added.begin(), added.end());
  const size_t payload = packet.size() - natnet::kHeaderBytes;
  packet[2] = static_cast<uint8_t>(payload & 0xFF);
  packet[3] = static_cast<uint8_t>(payload >> 8);
  return packet;
}

TEST(NatNetReceiver, TheRealSessionBecomesFramesOfItsRigidBodysMarkers) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  NatNetReceiver r;
  std::vector<StreamFrame> frames;
  int dropped = 0, asked = 0;
  std::vector<natnet::FrameOfData> decoded;
  for (const std::vector<uint8_t>& p : CapturedPayloads()) {
    const NatNetReceiver::Update u = r.Accept(p, 0);
    asked += u.wants_definitions ? 1 : 0;
    if (IdOf(p) == 7 && !u.frame) ++dropped;
    if (u.frame) {
      EXPECT_EQ(u.lost, 0);
      frames.push_back(*u.frame);
      decoded.push_back(natnet::DecodeFrameOfData(p, *r.version()).value());
    }
  }
  // Motive streamed 5 frames before the client asked for the models: those cannot be placed.
  EXPECT_EQ(dropped, 5);
  EXPECT_EQ(asked, 1);
  ASSERT_EQ(frames.size(), 513u);
  EXPECT_EQ(frames.front().index, 162739);
  EXPECT_EQ(frames.back().index, 163251);
  EXPECT_EQ(r.ServerName(), "Motive 2.1.0.0");
  EXPECT_EQ(r.layout().names,
            (std::vector<std::string>{"RaceQuad_Marker1",
                                      "RaceQuad_Marker2",
                                      "RaceQuad_Marker3",
                                      "RaceQuad_Marker4",
                                      "RaceQuad_Marker5"}));
  EXPECT_EQ(r.models(), (std::vector<std::string>{"RaceQuad (rigid body 2, 5 markers)"}));
  EXPECT_DOUBLE_EQ(r.rate_hz(), 120);
  // Positions: the labelled markers', in millimetres, in the marker order of the model.
  for (size_t f = 0; f < frames.size(); f += 50) {
    for (const natnet::LabeledMarker& m : decoded[f].labeled_markers) {
      if (m.model_id() != 2) continue;
      const size_t k = m.marker_id() - 1;
      for (int c = 0; c < 3; ++c) {
        EXPECT_FLOAT_EQ(frames[f].xyz[3 * k + c], m.position_m[c] * 1000.0f) << f << " " << k;
      }
    }
    EXPECT_DOUBLE_EQ(frames[f].time_s, *decoded[f].timestamp_s);
  }
}

TEST(NatNetReceiver, GapsRestartsAndChangedModels) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::vector<std::vector<uint8_t>> payloads = CapturedPayloads();
  NatNetReceiver r;
  int frames = 0;
  int64_t lost = 0;
  std::vector<uint8_t> definitions;
  for (size_t i = 0; i < payloads.size(); ++i) {
    if (IdOf(payloads[i]) == 5) definitions = payloads[i];
    // Every 100th packet missing.
    if (i % 100 == 99 && IdOf(payloads[i]) == 7) continue;
    const NatNetReceiver::Update u = r.Accept(payloads[i], 0);
    frames += u.frame ? 1 : 0;
    lost += u.lost;
  }
  EXPECT_EQ(lost, 5);
  EXPECT_EQ(frames, 508);
  // The server starts over: its frame numbers go back, a restart, nothing lost.
  std::vector<size_t> frame_packets;
  for (size_t i = 0; i < payloads.size(); ++i) {
    if (IdOf(payloads[i]) == 7) frame_packets.push_back(i);
  }
  // The last frame again, and one a little behind: late or repeated datagrams, dropped.
  NatNetReceiver::Update twice = r.Accept(payloads[frame_packets.back()], 0);
  EXPECT_FALSE(twice.frame.has_value());
  EXPECT_NE(twice.problem.find("came late or twice"), std::string::npos) << twice.problem;
  EXPECT_FALSE(r.Accept(payloads[frame_packets[frame_packets.size() - 10]], 0).frame.has_value());
  NatNetReceiver::Update again = r.Accept(payloads[frame_packets[0]], 10);
  EXPECT_TRUE(again.restarted);
  EXPECT_EQ(again.lost, 0);
  ASSERT_TRUE(again.frame);
  // After a restart the receiver asks for the models again (at most once a second).
  EXPECT_TRUE(again.wants_definitions);
  // A marker added to the model: the layout stays, the new marker is reported and not streamed.
  NatNetReceiver::Update changed = r.Accept(WithAMarkerAdded(definitions), 0);
  EXPECT_NE(changed.problem.find("1 marker not in the take's layout"), std::string::npos)
      << changed.problem;
  EXPECT_EQ(r.layout().size(), 5);
  EXPECT_EQ(r.models(), (std::vector<std::string>{"RaceQuad (rigid body 2, 6 markers)"}));
  NatNetReceiver::Update next = r.Accept(payloads[frame_packets[1]], 0);
  ASSERT_TRUE(next.frame);
  EXPECT_EQ(next.frame->xyz.size(), 15u);
  EXPECT_FALSE(std::isnan(next.frame->xyz[0]));
}

TEST(NatNetReceiver, FramesWithoutTheServersVersionAreRefusedUntilGivenOne) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::vector<std::vector<uint8_t>> payloads = CapturedPayloads();
  std::vector<uint8_t> frame, definitions;
  for (const auto& p : payloads) {
    if (IdOf(p) == 7 && frame.empty()) frame = p;
    if (IdOf(p) == 5) definitions = p;
  }
  NatNetReceiver unknown;
  const NatNetReceiver::Update u = unknown.Accept(definitions, 0);
  EXPECT_NE(u.problem.find("give one"), std::string::npos) << u.problem;
  NatNetReceiver given(natnet::Version{3, 0, 0, 0});
  EXPECT_TRUE(given.Accept(definitions, 0).problem.empty());
  EXPECT_TRUE(given.Accept(frame, 0).frame.has_value());
  // A cut packet is a problem line, never a frame.
  std::vector<uint8_t> cut(frame.begin(), frame.begin() + 40);
  const NatNetReceiver::Update bad = given.Accept(cut, 0);
  EXPECT_FALSE(bad.frame.has_value());
  EXPECT_FALSE(bad.problem.empty());
}

// Frames from `source` until `count` came or `timeout_s` passed.
std::vector<StreamFrame> Collect(devices::MarkerSource& source, size_t count, double timeout_s) {
  std::vector<StreamFrame> out;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (out.size() < count && std::chrono::steady_clock::now() < end) {
    Result<std::optional<StreamFrame>> f = source.Next(0.1);
    if (!f.ok()) break;
    if (f->has_value()) out.push_back(std::move(**f));
  }
  return out;
}

TEST(NatNetSource, ReplaysACaptureAtItsRecordedTimes) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  devices::MarkerSourceOptions o = devices::SourceOptionsFor("replay:" + CapturePath()).value();
  std::unique_ptr<devices::MarkerSource> source = devices::CreateMarkerSource(o).value();
  // Known before it plays: the layout and rate, as a file's are.
  EXPECT_EQ(source->layout().size(), 5);
  EXPECT_DOUBLE_EQ(source->status().nominal_rate_hz, 120);
  const std::vector<StreamFrame> frames = Collect(*source, 518, 15);
  ASSERT_EQ(frames.size(), 518u);
  for (size_t i = 1; i < frames.size(); ++i) EXPECT_EQ(frames[i].index, frames[i - 1].index + 1);
  // At their pace: 517 steps of 1/120 s, within the scheduler's reach.
  EXPECT_NEAR(frames.back().received_s - frames.front().received_s, 517 / 120.0, 0.1);
  const devices::SourceStatus s = source->status();
  EXPECT_EQ(s.frames_lost, 0);
  EXPECT_EQ(s.protocol, "NatNet 3.0.0.0");
  EXPECT_EQ(s.server, "Motive 2.1.0.0");
  for (int k = 0; k < 20 && !source->status().ended; ++k) Collect(*source, 1, 0.1);
  EXPECT_TRUE(source->status().ended);
}

TEST(NatNetSource, ConnectsToMotiveAndStreamsItsFrames) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  sim::NatNetServerOptions so;
  so.capture = CapturePath();
  so.skip_frames = {100, 101, 102, 300};
  std::unique_ptr<sim::NatNetServer> server = sim::NatNetServer::Start(so).value();
  devices::MarkerSourceOptions o =
      devices::SourceOptionsFor("natnet://127.0.0.1:" + std::to_string(server->port())).value();
  o.multicast_group.clear();  // unicast: frames come back to the command socket
  std::unique_ptr<devices::MarkerSource> source = devices::CreateMarkerSource(o).value();
  const std::vector<StreamFrame> frames = Collect(*source, 400, 10);
  ASSERT_GE(frames.size(), 390u);
  EXPECT_EQ(source->layout().size(), 5);
  EXPECT_EQ(source->layout().names[0], "RaceQuad_Marker1");
  const devices::SourceStatus s = source->status();
  EXPECT_TRUE(s.connected);
  EXPECT_EQ(s.connections, 1);
  EXPECT_EQ(s.frames_lost, 4);
  EXPECT_EQ(s.protocol, "NatNet 3.0.0.0");
  EXPECT_EQ(s.models, (std::vector<std::string>{"RaceQuad (rigid body 2, 5 markers)"}));
  EXPECT_DOUBLE_EQ(s.nominal_rate_hz, 120);
  // One connect answered; then a keep-alive every second keeps the unicast frames coming.
  EXPECT_EQ(server->connects(), 1);
  EXPECT_GE(server->keep_alives(), 2);
  // The echo of a second ago came back on the loopback.
  EXPECT_GT(s.round_trip_ms, 0);
  EXPECT_LT(s.round_trip_ms, 500);
  for (float v : frames.back().xyz) EXPECT_FALSE(std::isnan(v));
}

TEST(NatNetSource, SurvivesARestartedServerAndChangedModels) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  sim::NatNetServerOptions so;
  so.capture = CapturePath();
  auto server = sim::NatNetServer::Start(so).value();
  so.port = server->port();
  devices::MarkerSourceOptions o =
      devices::SourceOptionsFor("natnet://127.0.0.1:" + std::to_string(so.port)).value();
  o.multicast_group.clear();
  o.idle_timeout_s = 1.0;
  std::unique_ptr<devices::MarkerSource> source = devices::CreateMarkerSource(o).value();
  ASSERT_EQ(Collect(*source, 60, 10).size(), 60u);
  // A marker added in Motive: the frames say so, the source asks again, the layout stays.
  server->ReplaceDefinitions(WithAMarkerAdded(server->definitions()));
  ASSERT_EQ(Collect(*source, 60, 5).size(), 60u);
  EXPECT_EQ(source->status().models,
            (std::vector<std::string>{"RaceQuad (rigid body 2, 6 markers)"}));
  EXPECT_NE(source->status().last_error.find("models changed"), std::string::npos)
      << source->status().last_error;
  EXPECT_EQ(source->layout().size(), 5);
  // Motive quits and starts again on the same port: the source connects again; the frame
  // numbers start over, which is a restart, not a loss.
  server.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(1600));
  EXPECT_FALSE(source->status().connected);
  server = sim::NatNetServer::Start(so).value();
  const std::vector<StreamFrame> after = Collect(*source, 60, 10);
  ASSERT_EQ(after.size(), 60u);
  const devices::SourceStatus s = source->status();
  EXPECT_TRUE(s.connected);
  EXPECT_GE(s.reconnects, 1);
  EXPECT_EQ(s.frames_lost, 0);
  EXPECT_EQ(server->connects(), 1);
}

}  // namespace
}  // namespace efase
