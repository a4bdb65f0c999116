// `efase stream decode` and `efase record` from a replayed NatNet capture, on the packets Motive
// sent on a real stage (shared/data/natnet).

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "devices/packet_capture.h"
#include "sim/natnet_server.h"

#include "tests/app/cli_support.h"
#include "tests/support/test_support.h"

namespace efase {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Efase;
using ::testing::HasSubstr;
using testing::RunJson;

fs::path NatNetData() { return testing::SharedDataDir() / "natnet"; }
fs::path Capture() { return NatNetData() / "motive-2.1" / "traffic.pcapng"; }

void Put16(std::vector<uint8_t>& b, uint16_t v) {  // big-endian, as IP and UDP are
  b.push_back(static_cast<uint8_t>(v >> 8));
  b.push_back(static_cast<uint8_t>(v));
}

void PutLe32(std::ofstream& out, uint32_t v) {
  const uint8_t b[4] = {static_cast<uint8_t>(v),
                        static_cast<uint8_t>(v >> 8),
                        static_cast<uint8_t>(v >> 16),
                        static_cast<uint8_t>(v >> 24)};
  out.write(reinterpret_cast<const char*>(b), 4);
}

// Writes `datagrams` as a classic pcap of raw IPv4 packets (link type 228), as tcpdump on a
// tunnel would: another capture format than Motive's pcapng, with the same payloads and times.
void WritePcap(const fs::path& path, const std::vector<devices::UdpDatagram>& datagrams) {
  std::ofstream out(path, std::ios::binary);
  for (uint32_t v : {0xa1b2c3d4u}) PutLe32(out, v);
  const uint8_t version[4] = {2, 0, 4, 0};
  out.write(reinterpret_cast<const char*>(version), 4);
  PutLe32(out, 0);
  PutLe32(out, 0);
  PutLe32(out, 65535);
  PutLe32(out, 228);
  for (const devices::UdpDatagram& d : datagrams) {
    std::vector<uint8_t> p = {0x45, 0};
    Put16(p, static_cast<uint16_t>(28 + d.payload.size()));
    Put16(p, 0);
    Put16(p, 0);
    p.push_back(64);
    p.push_back(17);
    Put16(p, 0);
    p.insert(p.end(), d.src_address.begin(), d.src_address.end());
    p.insert(p.end(), d.dst_address.begin(), d.dst_address.end());
    Put16(p, d.src_port);
    Put16(p, d.dst_port);
    Put16(p, static_cast<uint16_t>(8 + d.payload.size()));
    Put16(p, 0);
    p.insert(p.end(), d.payload.begin(), d.payload.end());
    const auto us = static_cast<uint64_t>(std::llround(d.time_s * 1e6));
    PutLe32(out, static_cast<uint32_t>(us / 1000000));
    PutLe32(out, static_cast<uint32_t>(us % 1000000));
    PutLe32(out, static_cast<uint32_t>(p.size()));
    PutLe32(out, static_cast<uint32_t>(p.size()));
    out.write(reinterpret_cast<const char*>(p.data()), static_cast<std::streamsize>(p.size()));
  }
}

TEST(StreamCli, DecodesMotivesCaptureAndSinglePackets) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const json d =
      RunJson({"stream", "decode", "--protocol", "natnet", Capture().string(), "--json"});
  EXPECT_EQ(d["version"], "3.0.0.0");
  EXPECT_EQ(d["packets"], 550);
  ASSERT_EQ(d["frames"].size(), 518u);
  EXPECT_EQ(d["frames"][0]["frame"], 162734);
  EXPECT_EQ(d["frames"][517]["frame"], 163251);
  EXPECT_EQ(d["server"]["app"], "Motive");
  EXPECT_EQ(d["server"]["app_version"], "2.1.0.0");
  EXPECT_EQ(d["models"], json::array({"RaceQuad (rigid body 2, 5 markers)"}));
  // The vendor client's first frame: 5 other markers, the rigid body's 5 labelled markers and
  // one unlabelled one (ModelID 0, MarkerID 50007) at (0.17, 1.51, -0.84) m.
  const json& first = d["frames"][0];
  EXPECT_EQ(first["unlabelled"].size(), 5u);
  ASSERT_EQ(first["labelled"].size(), 6u);
  EXPECT_EQ(first["labelled"][5]["model"], 0);
  EXPECT_EQ(first["labelled"][5]["marker"], 50007);
  EXPECT_NEAR(first["labelled"][5]["xyz"][0].get<double>(), 170, 5);
  EXPECT_NEAR(first["labelled"][5]["xyz"][1].get<double>(), 1510, 5);
  EXPECT_NEAR(first["labelled"][5]["xyz"][2].get<double>(), -840, 5);
  EXPECT_EQ(d["frames"][100]["labelled"][0]["name"], "RaceQuad_Marker1");
  EXPECT_TRUE(d["problems"].empty()) << d["problems"].dump();
  // A frame alone needs the version; Motive 1.7's gives NatNet 2.7's timestamp.
  const fs::path frame = NatNetData() / "motive-1.5-1.7" / "frame-motive-1.7.2-001.bin";
  const testing::CommandRun bare =
      Efase({"stream", "decode", "--protocol", "natnet", frame.string()});
  EXPECT_EQ(bare.exit_code, 1);
  EXPECT_THAT(bare.out, HasSubstr("give --version"));
  const json one = RunJson(
      {"stream", "decode", "--protocol", "natnet", "--version", "2.7", frame.string(), "--json"});
  ASSERT_EQ(one["frames"].size(), 1u);
  EXPECT_EQ(one["frames"][0]["labelled"].size(), 3u);
  EXPECT_FALSE(one["frames"][0]["timestamp"].is_null());
}

TEST(StreamCli, ACutPacketIsAProblemLineNotACrash) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const fs::path dir = testing::CreateTestDir();
  std::ifstream in(NatNetData() / "motive-1.5-1.7" / "frame-motive-1.5.0-001.bin",
                   std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  bytes.resize(bytes.size() / 2);
  std::ofstream(dir / "cut.bin", std::ios::binary)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  const testing::CommandRun run = Efase(
      {"stream", "decode", "--protocol", "natnet", "--version", "2.5", (dir / "cut.bin").string()});
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.out, HasSubstr("problem: packet 0: "));
  EXPECT_THAT(run.out, HasSubstr("byte "));
  testing::ExpectOneErrorLine(
      Efase({"stream", "decode", "--protocol", "vicon", (dir / "cut.bin").string()}), "vicon");
}

TEST(StreamCli, DevicesSaysWhatMotiveSends) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  sim::NatNetServerOptions so;
  so.capture = Capture().string();
  std::unique_ptr<sim::NatNetServer> server = sim::NatNetServer::Start(so).value();
  const std::string address = "natnet://127.0.0.1:" + std::to_string(server->port());
  const json d = RunJson({"devices", "--stream", address, "--json"});
  ASSERT_EQ(d["streams"].size(), 1u);
  const json& s = d["streams"][0];
  EXPECT_EQ(s["connected"], true);
  EXPECT_EQ(s["markers"], 5);
  EXPECT_EQ(s["rate_hz"], 120);
  EXPECT_EQ(s["protocol"], "NatNet 3.0.0.0");
  EXPECT_EQ(s["server"], "Motive 2.1.0.0");
  EXPECT_EQ(s["models"], json::array({"RaceQuad (rigid body 2, 5 markers)"}));
  const testing::CommandRun text = Efase({"devices", "--stream", address});
  EXPECT_THAT(text.out,
              HasSubstr("streaming NatNet 3.0.0.0 from Motive 2.1.0.0, 5 markers at 120"));
}

json RecordingOf(const fs::path& db) {
  const json list = RunJson({"recordings", "--db", db.string(), "--json"});
  EXPECT_EQ(list.size(), 1u);
  return list.empty() ? json() : list[0];
}

TEST(StreamCli, AReplayedCaptureRecordsAsATake) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const fs::path db = testing::CreateTestDir() / "natnet.sqlite";
  const testing::CommandRun run = Efase({"record",
                                         "--db",
                                         db.string(),
                                         "--source",
                                         "replay:" + Capture().string(),
                                         "--id",
                                         "quad",
                                         "--seconds",
                                         "30"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_THAT(run.err, HasSubstr("5 markers at 120 Hz"));
  const json r = RecordingOf(db);
  EXPECT_EQ(r["frames"], 518);
  EXPECT_EQ(r["gaps"], 0);
  EXPECT_EQ(r["rate"], 120);
  const fs::path trc = db.parent_path() / "quad.trc";
  ASSERT_EQ(Efase({"export",
                   "--db",
                   db.string(),
                   "--take",
                   "quad",
                   "--stage",
                   "raw",
                   "--out",
                   trc.string()})
                .exit_code,
            0);
  EXPECT_THAT(testing::Slurp(trc), HasSubstr("RaceQuad_Marker1\t\t\tRaceQuad_Marker2"));
}

TEST(StreamCli, PacketsMissingFromACaptureAreTheTakesGaps) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  devices::PacketCapture capture = devices::ReadPacketCaptureFile(Capture());
  ASSERT_TRUE(capture.status.ok());
  // Frames 100-102 and 300 of the capture removed, and the 2.5 s before the client connected.
  std::vector<devices::UdpDatagram> kept;
  int frame = 0;
  const std::set<int> removed = {100, 101, 102, 300};
  for (devices::UdpDatagram& d : capture.datagrams) {
    const bool is_frame = d.payload.size() > 2 && d.payload[0] == 7 && d.payload[1] == 0;
    if (is_frame && removed.count(frame++) != 0) continue;
    if (d.time_s < capture.datagrams[2].time_s) continue;
    kept.push_back(std::move(d));
  }
  const fs::path dir = testing::CreateTestDir();
  WritePcap(dir / "gaps.pcap", kept);
  const fs::path db = dir / "gaps.sqlite";
  const testing::CommandRun run = Efase({"record",
                                         "--db",
                                         db.string(),
                                         "--source",
                                         "replay:" + (dir / "gaps.pcap").string(),
                                         "--id",
                                         "gaps",
                                         "--seconds",
                                         "30"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_THAT(run.err, HasSubstr("2 gaps (4 frames missing)"));
  const json r = RecordingOf(db);
  EXPECT_EQ(r["gaps"], 2);
  EXPECT_EQ(r["frames"], 518);
}

}  // namespace
}  // namespace efase
