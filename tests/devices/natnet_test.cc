// The NatNet decoder on real traffic: Motive 2.1 (NatNet 3.0) checked frame by frame against the
// vendor's own sample client's decode of the same session, and Motive 1.5 / 1.7 packets (NatNet
// 2.5 / 2.7) against values read independently from their bytes; then packets built here for the
// layouts there is no recording of (2.6, 2.9, 2.11, 4.0, 4.1), and every rejection path.

#include "devices/natnet.h"

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "devices/packet_capture.h"

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices::natnet {
namespace {

using efase::testing::SharedDataDir;

constexpr Version k25{2, 5, 0, 0};
constexpr Version k27{2, 7, 0, 0};
constexpr Version k30{3, 0, 0, 0};

std::vector<uint8_t> ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

std::vector<uint8_t> Bin(const std::string& name) {
  return ReadBytes(SharedDataDir() / "natnet" / "motive-1.5-1.7" / name);
}

// The Motive 2.1 session's datagrams.
const std::vector<UdpDatagram>& Traffic() {
  static const std::vector<UdpDatagram> datagrams = [] {
    PacketCapture c =
        ReadPacketCaptureFile(SharedDataDir() / "natnet" / "motive-2.1" / "traffic.pcapng");
    EXPECT_TRUE(c.status.ok()) << c.status.message();
    return c.datagrams;
  }();
  return datagrams;
}

// The first datagram of the session holding message `id`.
std::vector<uint8_t> FirstOf(MessageId id) {
  for (const UdpDatagram& d : Traffic()) {
    if (d.payload.size() >= 2 && d.payload[0] == static_cast<uint8_t>(id) && d.payload[1] == 0) {
      return d.payload;
    }
  }
  ADD_FAILURE() << "no " << MessageName(id) << " in the capture";
  return {};
}

// ---- The vendor sample client's printout ----

struct SampleRigidBody {
  int id = 0, valid = 0;
  double error = 0;
  double pose[7] = {};  // x y z qx qy qz qw
};

struct SampleMarker {
  int model_id = 0, marker_id = 0, occluded = 0, pc_solved = 0, model_solved = 0;
  double size = 0, pos[3] = {};
};

struct SampleFrame {
  long long id = -1;
  double timestamp = NAN, software_latency_ms = NAN, system_latency_ms = NAN;
  std::string timecode;
  int other_count = -1, rigid_count = -1, skeleton_count = -1, labeled_count = -1;
  int force_plate_count = -1, device_count = -1;
  std::vector<std::array<double, 3>> others;
  std::vector<SampleRigidBody> rigid_bodies;
  std::vector<SampleMarker> labeled;
};

struct SampleRigidBodyDescription {
  std::string name;
  int id = 0, parent = 0;
  double offset[3] = {};
  std::vector<std::array<double, 3>> markers;
};

struct SampleLog {
  std::string app, app_version, natnet_version, server_ip;
  double frame_rate = NAN;
  std::vector<SampleFrame> frames;
  std::vector<SampleRigidBodyDescription> rigid_bodies;
  std::map<std::string, std::vector<std::string>> marker_sets;
};

// The lines of one frame; false when `line` is none of them.
bool ParseFrameLine(const char* l, SampleFrame& f) {
  SampleRigidBody rb;
  SampleMarker m;
  std::array<double, 3> p{};
  int i = 0;
  char text[64];
  if (std::sscanf(l, "Timestamp : %lf", &f.timestamp) == 1) return true;
  if (std::sscanf(l, "Software latency : %lf", &f.software_latency_ms) == 1) return true;
  if (std::sscanf(l, "System latency : %lf", &f.system_latency_ms) == 1) return true;
  if (std::sscanf(l, "Timecode : %63s", text) == 1) return f.timecode = text, true;
  if (std::sscanf(l, "Other Markers [Count=%d]", &f.other_count) == 1) return true;
  if (std::sscanf(l, "Other Marker %d : %lf %lf %lf", &i, &p[0], &p[1], &p[2]) == 4) {
    return f.others.push_back(p), true;
  }
  if (std::sscanf(l, "Rigid Bodies [Count=%d]", &f.rigid_count) == 1) return true;
  if (std::sscanf(l, "Rigid Body [ID=%d Error=%lf Valid=%d]", &rb.id, &rb.error, &rb.valid) == 3) {
    return f.rigid_bodies.push_back(rb), true;
  }
  double* q = f.rigid_bodies.empty() ? rb.pose : f.rigid_bodies.back().pose;
  if (std::sscanf(
          l, "\t%lf %lf %lf %lf %lf %lf %lf", q, q + 1, q + 2, q + 3, q + 4, q + 5, q + 6) == 7) {
    return true;
  }
  if (std::sscanf(l, "Skeletons [Count=%d]", &f.skeleton_count) == 1) return true;
  if (std::sscanf(l, "Labeled Markers [Count=%d]", &f.labeled_count) == 1) return true;
  if (std::sscanf(l,
                  "Labeled Marker [ModelID=%d, MarkerID=%d, Occluded=%d, PCSolved=%d, "
                  "ModelSolved=%d] [size=%lf] [pos=%lf,%lf,%lf]",
                  &m.model_id,
                  &m.marker_id,
                  &m.occluded,
                  &m.pc_solved,
                  &m.model_solved,
                  &m.size,
                  &m.pos[0],
                  &m.pos[1],
                  &m.pos[2]) == 9) {
    return f.labeled.push_back(m), true;
  }
  if (std::sscanf(l, "Force Plate [Count=%d]", &f.force_plate_count) == 1) return true;
  return std::sscanf(l, "Device [Count=%d]", &f.device_count) == 1;
}

// The server and model description lines; false when `line` is none of them. `set` is the
// marker set whose names follow.
bool ParseModelLine(const char* l, SampleLog& log, std::vector<std::string>*& set) {
  char text[128], version[32];
  SampleRigidBodyDescription* rb = log.rigid_bodies.empty() ? nullptr : &log.rigid_bodies.back();
  std::array<double, 3> p{};
  if (std::sscanf(l, "Application: %127s (ver. %31[0-9.])", text, version) == 2) {
    return log.app = text, log.app_version = version, true;
  }
  if (std::sscanf(l, "NatNet Version: %31s", version) == 1)
    return log.natnet_version = version, true;
  if (std::sscanf(l, "Server IP:%127s", text) == 1) return log.server_ip = text, true;
  if (std::sscanf(l, "Mocap Framerate : %lf", &log.frame_rate) == 1) return true;
  if (std::sscanf(l, "RigidBody Name : %127s", text) == 1) {
    return log.rigid_bodies.emplace_back().name = text, true;
  }
  if (rb && std::sscanf(l, "RigidBody ID : %d", &rb->id) == 1) return true;
  if (rb && std::sscanf(l, "RigidBody Parent ID : %d", &rb->parent) == 1) return true;
  if (rb &&
      std::sscanf(l, "Parent Offset : %lf,%lf,%lf", rb->offset, rb->offset + 1, rb->offset + 2) ==
          3) {
    return true;
  }
  if (rb && std::sscanf(l, "\t\tPosition: %lf, %lf, %lf", &p[0], &p[1], &p[2]) == 3) {
    return rb->markers.push_back(p), true;
  }
  if (std::sscanf(l, "MarkerSet Name : %127s", text) == 1)
    return set = &log.marker_sets[text], true;
  return std::string_view(l).starts_with("Data Description") ||
         std::string_view(l).starts_with("\tMarker #");
}

SampleLog ParseSampleClient(const std::filesystem::path& path) {
  std::ifstream in(path);
  SampleLog log;
  std::vector<std::string>* set = nullptr;  // the marker set whose names are being listed
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    long long id = 0;
    std::vector<std::string>* next_set = nullptr;
    if (std::sscanf(line.c_str(), "FrameID : %lld", &id) == 1) {
      log.frames.emplace_back().id = id;
    } else if (ParseModelLine(line.c_str(), log, next_set)) {
    } else if (!log.frames.empty() && ParseFrameLine(line.c_str(), log.frames.back())) {
    } else if (set && !line.empty() && line.find(' ') == std::string::npos) {
      set->push_back(line);
      continue;
    }
    set = next_set;
  }
  return log;
}

// Tallies the values compared and expects each within the sample client's rounding.
struct Compared {
  int fields = 0;
  void Near(double decoded, double printed, double half_unit, const std::string& what) {
    ++fields;
    EXPECT_LE(std::abs(decoded - printed), half_unit + 1e-9) << what << ": " << decoded;
  }
  template <typename A, typename B>
  void Equal(const A& decoded, const B& printed, const std::string& what) {
    ++fields;
    EXPECT_EQ(decoded, printed) << what;
  }
};

void CompareFrame(const SampleFrame& s, const FrameOfData& f, double clock_hz, Compared& c) {
  const std::string at = "frame " + std::to_string(s.id) + " ";
  c.Equal(f.frame_number, s.id, at + "id");
  c.Near(f.timestamp_s.value_or(NAN), s.timestamp, 0.005, at + "timestamp");
  const HighResolutionTimestamps& t = f.high_resolution.value();
  c.Near((t.transmit - t.data_received) * 1000.0 / clock_hz,
         s.software_latency_ms,
         0.005,
         at + "software latency");
  c.Near((t.transmit - t.mid_exposure) * 1000.0 / clock_hz,
         s.system_latency_ms,
         0.005,
         at + "system latency");
  c.Equal(FormatTimecode(f.timecode, f.timecode_subframe), s.timecode, at + "timecode");
  c.Equal(f.other_markers_m.size(), static_cast<size_t>(s.other_count), at + "other markers");
  ASSERT_EQ(s.others.size(), f.other_markers_m.size()) << at;
  for (size_t i = 0; i < s.others.size(); ++i) {
    for (int k = 0; k < 3; ++k)
      c.Near(f.other_markers_m[i][k], s.others[i][k], 0.005, at + "other");
  }
  c.Equal(f.rigid_bodies.size(), static_cast<size_t>(s.rigid_count), at + "rigid bodies");
  ASSERT_EQ(s.rigid_bodies.size(), f.rigid_bodies.size()) << at;
  for (size_t i = 0; i < s.rigid_bodies.size(); ++i) {
    const RigidBodyData& rb = f.rigid_bodies[i];
    c.Equal(rb.id, s.rigid_bodies[i].id, at + "rigid body id");
    c.Near(rb.mean_error_m, s.rigid_bodies[i].error, 0.005, at + "rigid body error");
    c.Equal(rb.tracking_valid, s.rigid_bodies[i].valid == 1, at + "rigid body valid");
    for (int k = 0; k < 7; ++k) {
      const float v = k < 3 ? rb.position_m[k] : rb.orientation[k - 3];
      c.Near(v, s.rigid_bodies[i].pose[k], 0.005, at + "rigid body pose " + std::to_string(k));
    }
  }
  c.Equal(f.skeletons.size(), static_cast<size_t>(s.skeleton_count), at + "skeletons");
  c.Equal(f.labeled_markers.size(), static_cast<size_t>(s.labeled_count), at + "labelled");
  ASSERT_EQ(s.labeled.size(), f.labeled_markers.size()) << at;
  for (size_t i = 0; i < s.labeled.size(); ++i) {
    const LabeledMarker& m = f.labeled_markers[i];
    const SampleMarker& p = s.labeled[i];
    c.Equal(m.model_id(), p.model_id, at + "model id");
    c.Equal(m.marker_id(), p.marker_id, at + "marker id");
    c.Equal(m.occluded, p.occluded == 1, at + "occluded");
    c.Equal(m.point_cloud_solved, p.pc_solved == 1, at + "point-cloud solved");
    c.Equal(m.model_solved, p.model_solved == 1, at + "model solved");
    c.Near(m.size_m, p.size, 0.005, at + "size");
    for (int k = 0; k < 3; ++k) c.Near(m.position_m[k], p.pos[k], 0.005, at + "marker position");
  }
  c.Equal(f.force_plates.size(), static_cast<size_t>(s.force_plate_count), at + "force plates");
  c.Equal(f.devices.size(), static_cast<size_t>(s.device_count), at + "devices");
}

TEST(NatNet, Nominal) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  ASSERT_EQ(Traffic().size(), 550u);
  std::map<MessageId, int> counts;
  std::vector<int32_t> frame_numbers;
  for (const UdpDatagram& d : Traffic()) {
    const Result<Packet> p = DecodePacket(d.payload, k30);
    ASSERT_TRUE(p.ok()) << p.message();
    ++counts[p->id];
    if (const auto* f = std::get_if<FrameOfData>(&p->message)) {
      frame_numbers.push_back(f->frame_number);
    }
  }
  EXPECT_EQ(counts[MessageId::kFrameOfData], 518);
  EXPECT_EQ(counts[MessageId::kServerInfo], 2);
  EXPECT_EQ(counts[MessageId::kModelDef], 1);
  EXPECT_EQ(counts[MessageId::kEchoRequest], 9);
  EXPECT_EQ(counts[MessageId::kEchoResponse], 9);
  EXPECT_EQ(counts[MessageId::kDiscovery], 1);
  EXPECT_EQ(counts[MessageId::kConnect], 1);
  EXPECT_EQ(counts[MessageId::kUnrecognizedRequest], 1);
  ASSERT_EQ(frame_numbers.size(), 518u);
  for (size_t i = 0; i < frame_numbers.size(); ++i) {
    EXPECT_EQ(frame_numbers[i], 162734 + static_cast<int32_t>(i));
  }
}

TEST(NatNet, ServerInfoOfMotive21MatchesTheSampleClient) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const SampleLog log =
      ParseSampleClient(SharedDataDir() / "natnet" / "motive-2.1" / "SampleClient_output.txt");
  const Result<ServerInfo> info = DecodeServerInfo(FirstOf(MessageId::kServerInfo));
  ASSERT_TRUE(info.ok()) << info.message();
  EXPECT_EQ(info->app_name, log.app);
  EXPECT_EQ(info->app_version.ToString(), log.app_version);
  EXPECT_EQ(info->natnet_version.ToString(), log.natnet_version);
  EXPECT_EQ(info->clock_frequency_hz, 3312787u);
  ASSERT_TRUE(info->connection.has_value());
  EXPECT_EQ(info->connection->data_port, kDataPort);
  EXPECT_TRUE(info->connection->multicast);
  EXPECT_EQ(FormatIpv4(info->connection->multicast_address), kDefaultMulticastAddress);
  for (const UdpDatagram& d : Traffic()) {
    if (d.dst_port == kDataPort) {
      EXPECT_EQ(FormatIpv4(d.src_address), log.server_ip);
    }
  }
  // The answer to the sample client's "FrameRate" request: a 4-byte float.
  bool asked = false;
  for (const UdpDatagram& d : Traffic()) {
    const Result<Packet> p = DecodePacket(d.payload, k30);
    ASSERT_TRUE(p.ok()) << p.message();
    const auto* text = std::get_if<TextMessage>(&p->message);
    if (text && p->id == MessageId::kResponse && asked) {
      ASSERT_EQ(text->payload.size(), 4u);
      float rate = 0;
      std::memcpy(&rate, text->payload.data(), 4);
      EXPECT_FLOAT_EQ(rate, log.frame_rate);
      break;
    }
    asked = asked || (text && text->text == "FrameRate");
  }
  EXPECT_TRUE(asked);
}

TEST(NatNet, ModelDefinitionsOfMotive21MatchTheSampleClient) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const SampleLog log =
      ParseSampleClient(SharedDataDir() / "natnet" / "motive-2.1" / "SampleClient_output.txt");
  const Result<ModelDefinitions> defs = DecodeModelDefinitions(FirstOf(MessageId::kModelDef), k30);
  ASSERT_TRUE(defs.ok()) << defs.message();
  ASSERT_EQ(defs->rigid_bodies.size(), 1u);
  ASSERT_EQ(log.rigid_bodies.size(), 1u);
  const RigidBodyDescription& rb = defs->rigid_bodies[0];
  const SampleRigidBodyDescription& s = log.rigid_bodies[0];
  EXPECT_EQ(rb.name, s.name);
  EXPECT_EQ(rb.id, s.id);
  EXPECT_EQ(rb.parent_id, s.parent);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(rb.offset_m[k], s.offset[k], 0.005 + 1e-9);
  }
  ASSERT_EQ(rb.markers.size(), s.markers.size());
  ASSERT_EQ(rb.markers.size(), 5u);
  for (size_t i = 0; i < s.markers.size(); ++i) {
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(rb.markers[i].offset_m[k], s.markers[i][k], 0.005 + 1e-9);
    EXPECT_EQ(rb.markers[i].active_label, 0);
    EXPECT_EQ(rb.markers[i].name, "");  // names came with NatNet 4.0
  }
  ASSERT_EQ(defs->marker_sets.size(), 2u);
  EXPECT_EQ(log.marker_sets.size(), 2u);
  for (const MarkerSetDescription& set : defs->marker_sets) {
    ASSERT_TRUE(log.marker_sets.count(set.name)) << set.name;
    EXPECT_EQ(set.marker_names, log.marker_sets.at(set.name)) << set.name;
  }
  EXPECT_TRUE(defs->skeletons.empty() && defs->force_plates.empty() && defs->devices.empty());
}

TEST(NatNet, EveryFrameTheSampleClientListsDecodesToItsValues) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const SampleLog log =
      ParseSampleClient(SharedDataDir() / "natnet" / "motive-2.1" / "SampleClient_output.txt");
  ASSERT_EQ(log.frames.size(), 251u);
  const double clock_hz = static_cast<double>(
      DecodeServerInfo(FirstOf(MessageId::kServerInfo))->clock_frequency_hz.value());
  std::map<int32_t, FrameOfData> frames;
  for (const UdpDatagram& d : Traffic()) {
    const Result<Packet> p = DecodePacket(d.payload, k30);
    ASSERT_TRUE(p.ok()) << p.message();
    if (auto* f = std::get_if<FrameOfData>(&p->message)) frames[f->frame_number] = *f;
  }
  Compared compared;
  for (const SampleFrame& s : log.frames) {
    ASSERT_TRUE(frames.count(static_cast<int32_t>(s.id))) << "frame " << s.id;
    CompareFrame(s, frames.at(static_cast<int32_t>(s.id)), clock_hz, compared);
  }
  EXPECT_EQ(compared.fields, 251 * 90);
  std::cout << "compared " << log.frames.size() << " frames, " << compared.fields << " fields\n";
  RecordProperty("frames_compared", static_cast<int>(log.frames.size()));
  RecordProperty("fields_compared", compared.fields);
}

TEST(NatNet, FramesOfMotive21CarryTheNatNet3Fields) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const Result<FrameOfData> f = DecodeFrameOfData(FirstOf(MessageId::kFrameOfData), k30);
  ASSERT_TRUE(f.ok()) << f.message();
  EXPECT_FALSE(f->latency.has_value());
  EXPECT_FALSE(f->precision.has_value());
  EXPECT_TRUE(f->marker_sets.empty());
  ASSERT_EQ(f->rigid_bodies.size(), 1u);
  EXPECT_TRUE(f->rigid_bodies[0].markers.empty());  // marker lists left frames in NatNet 3.0
  ASSERT_EQ(f->labeled_markers.size(), 6u);
  const LabeledMarker& rigid = f->labeled_markers[0];
  EXPECT_EQ(rigid.id, 2u << 16 | 1);
  EXPECT_TRUE(rigid.has_model && !rigid.unlabeled && !rigid.active);
  EXPECT_TRUE(rigid.residual_m.has_value());
  const LabeledMarker& loose = f->labeled_markers[5];
  EXPECT_EQ(loose.id, 50007u);
  EXPECT_TRUE(!loose.has_model && loose.unlabeled && loose.point_cloud_solved);
  EXPECT_FALSE(f->recording);
  EXPECT_FALSE(f->tracked_models_changed);
}

TEST(NatNet, SmallMessagesOfMotive21) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const Result<Packet> echo = DecodePacket(FirstOf(MessageId::kEchoResponse), k30);
  ASSERT_TRUE(echo.ok()) << echo.message();
  const Result<Packet> request = DecodePacket(FirstOf(MessageId::kEchoRequest), k30);
  ASSERT_TRUE(request.ok()) << request.message();
  EXPECT_EQ(std::get<EchoResponse>(echo->message).client_timestamp,
            std::get<EchoRequest>(request->message).client_timestamp);
  const Result<Packet> connect = DecodePacket(FirstOf(MessageId::kConnect), k30);
  ASSERT_TRUE(connect.ok()) << connect.message();
  const SenderMessage& sender = std::get<SenderMessage>(connect->message);
  ASSERT_TRUE(sender.sender.has_value());
  EXPECT_EQ(sender.sender->app_name, "NatNetLib");
  EXPECT_EQ(sender.sender->natnet_version, k30);
  EXPECT_TRUE(sender.options.empty());
  const std::vector<uint8_t> built =
      EncodeSender(MessageId::kConnect, "NatNetLib", Version{3, 0, 0, 0}, k30);
  EXPECT_EQ(built, FirstOf(MessageId::kConnect));
  const Result<Packet> unrecognized = DecodePacket(FirstOf(MessageId::kUnrecognizedRequest), k30);
  ASSERT_TRUE(unrecognized.ok());
  EXPECT_EQ(std::get<OtherMessage>(unrecognized->message).payload.size(), 264u);
}

// ---- Motive 1.5 (NatNet 2.5) and 1.7 (NatNet 2.7) ----

TEST(NatNet, PingAnswersOfMotive15And17) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  for (const auto& [file, version] : {std::pair{"frame-motive-1.5.0-000.bin", k25},
                                      std::pair{"frame-motive-1.7.2-000.bin", k27}}) {
    const Result<Packet> p = DecodePacket(Bin(file), Version{});  // server info needs no version
    ASSERT_TRUE(p.ok()) << file << ": " << p.message();
    const ServerInfo& info = std::get<ServerInfo>(p->message);
    EXPECT_EQ(info.app_name, "NatNetLib") << file;
    EXPECT_EQ(info.natnet_version, version) << file;
    EXPECT_EQ(info.app_version, version) << file;
    EXPECT_FALSE(info.clock_frequency_hz.has_value() || info.connection.has_value()) << file;
  }
}

// What the Motive 1.5 and 1.7 frames share: marker sets "Rigid Body 1" and "all", 2 other
// markers, 1 rigid body with 3 markers, no skeleton, 3 labelled markers.
void ExpectOldFrameShape(const FrameOfData& f, const std::string& file) {
  ASSERT_EQ(f.marker_sets.size(), 2u) << file;
  EXPECT_EQ(f.marker_sets[0].name, "Rigid Body 1");
  EXPECT_EQ(f.marker_sets[1].name, "all");
  EXPECT_EQ(f.marker_sets[0].positions_m.size(), 3u);
  EXPECT_EQ(f.marker_sets[1].positions_m, f.marker_sets[0].positions_m);
  EXPECT_EQ(f.other_markers_m.size(), 2u);
  ASSERT_EQ(f.rigid_bodies.size(), 1u);
  EXPECT_EQ(f.rigid_bodies[0].id, 1);
  ASSERT_EQ(f.rigid_bodies[0].markers.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(f.rigid_bodies[0].markers[i].id, i + 1);
    EXPECT_FLOAT_EQ(f.rigid_bodies[0].markers[i].size_m, 0.024f);
  }
  EXPECT_TRUE(f.skeletons.empty());
  ASSERT_EQ(f.labeled_markers.size(), 3u);
  for (uint32_t i = 0; i < 3; ++i) {
    EXPECT_EQ(f.labeled_markers[i].id, i + 1);
    EXPECT_EQ(f.labeled_markers[i].position_m, f.marker_sets[1].positions_m[i]);
    EXPECT_FALSE(f.labeled_markers[i].residual_m.has_value());
  }
  EXPECT_EQ(f.timecode, 0u);
  EXPECT_FALSE(f.high_resolution.has_value());
  EXPECT_TRUE(f.latency.has_value());
}

TEST(NatNet, FramesOfMotive15HaveNoTimestampNorParams) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const Result<FrameOfData> f = DecodeFrameOfData(Bin("frame-motive-1.5.0-001.bin"), k25);
  ASSERT_TRUE(f.ok()) << f.message();
  ExpectOldFrameShape(*f, "1.5.0-001");
  EXPECT_EQ(f->frame_number, 92881);
  EXPECT_FLOAT_EQ(f->marker_sets[0].positions_m[0][0], -0.30156737565994263f);
  EXPECT_FLOAT_EQ(f->other_markers_m[1][2], 1.2400494813919067f);
  EXPECT_FLOAT_EQ(f->rigid_bodies[0].orientation[3], 0.9999975562095642f);
  EXPECT_FLOAT_EQ(f->rigid_bodies[0].mean_error_m, 6.563961505889893e-06f);
  EXPECT_FALSE(f->rigid_bodies[0].params.has_value());
  EXPECT_TRUE(f->rigid_bodies[0].tracking_valid);
  EXPECT_FALSE(f->labeled_markers[0].params.has_value());
  EXPECT_FALSE(f->timestamp_s.has_value());
  EXPECT_FALSE(f->params.has_value());
  EXPECT_FLOAT_EQ(*f->latency, 775.3009033203125f);
  const Result<FrameOfData> next = DecodeFrameOfData(Bin("frame-motive-1.5.0-002.bin"), k25);
  ASSERT_TRUE(next.ok()) << next.message();
  EXPECT_EQ(next->frame_number, 92882);
}

TEST(NatNet, FramesOfMotive17HaveADoubleTimestampAndFlags) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const Result<FrameOfData> f = DecodeFrameOfData(Bin("frame-motive-1.7.2-001.bin"), k27);
  ASSERT_TRUE(f.ok()) << f.message();
  ExpectOldFrameShape(*f, "1.7.2-001");
  EXPECT_EQ(f->frame_number, 411213);
  EXPECT_EQ(f->timestamp_s, 3426.775);
  EXPECT_EQ(f->params, 0);
  EXPECT_FALSE(f->recording);
  EXPECT_FALSE(f->tracked_models_changed);
  EXPECT_EQ(f->rigid_bodies[0].params, 1);
  EXPECT_TRUE(f->rigid_bodies[0].tracking_valid);
  EXPECT_FLOAT_EQ(f->rigid_bodies[0].position_m[2], -1.4075971841812134f);
  for (const LabeledMarker& m : f->labeled_markers) {
    EXPECT_EQ(m.params, 2);
    EXPECT_TRUE(m.point_cloud_solved && !m.occluded && !m.model_solved);
  }
  const Result<FrameOfData> next = DecodeFrameOfData(Bin("frame-motive-1.7.2-002.bin"), k27);
  ASSERT_TRUE(next.ok()) << next.message();
  EXPECT_EQ(next->frame_number, 411214);
  EXPECT_DOUBLE_EQ(*next->timestamp_s, 3426.7833333333333);
}

TEST(NatNet, AFrameReadAsAnotherVersionIsRefusedNotMisread) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::vector<std::pair<std::vector<uint8_t>, Version>> frames = {
      {Bin("frame-motive-1.5.0-001.bin"), k25},
      {Bin("frame-motive-1.7.2-001.bin"), k27},
      {FirstOf(MessageId::kFrameOfData), k30}};
  for (const auto& [bytes, own] : frames) {
    for (const Version& other : {k25,
                                 Version{2, 6, 0, 0},
                                 k27,
                                 Version{2, 9, 0, 0},
                                 Version{2, 11, 0, 0},
                                 k30,
                                 Version{4, 1, 0, 0}}) {
      if (other == own) continue;
      const Result<FrameOfData> f = DecodeFrameOfData(bytes, other);
      EXPECT_THAT(f, FailsWith("byte ")) << own.ToString() << " read as " << other.ToString();
    }
  }
}

// ---- Robustness on the real packets ----

// Every real packet of each kind, with the version it is laid out for.
std::vector<std::pair<std::vector<uint8_t>, Version>> RealPackets() {
  return {{Bin("frame-motive-1.5.0-000.bin"), k25},
          {Bin("frame-motive-1.5.0-001.bin"), k25},
          {Bin("frame-motive-1.7.2-001.bin"), k27},
          {FirstOf(MessageId::kServerInfo), k30},
          {FirstOf(MessageId::kModelDef), k30},
          {FirstOf(MessageId::kFrameOfData), k30},
          {FirstOf(MessageId::kEchoResponse), k30}};
}

TEST(NatNet, RejectsEveryTruncation) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  int cases = 0;
  for (const auto& [bytes, version] : RealPackets()) {
    for (size_t n = 0; n < bytes.size(); ++n) {
      std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + static_cast<long>(n));
      EXPECT_THAT(DecodePacket(cut, version), FailsWith("byte ")) << n;
      if (n < kHeaderBytes) continue;
      // The header made to agree, so that the payload's own layout must notice.
      cut[2] = static_cast<uint8_t>(n - 4);
      cut[3] = static_cast<uint8_t>((n - 4) >> 8);
      const Result<Packet> p = DecodePacket(cut, version);
      ++cases;
      // A NatNet 3 server info may legitimately end after its versions.
      const bool bare_info = bytes[0] == 1 && n == kHeaderBytes + 264;
      if (bare_info) {
        ASSERT_TRUE(p.ok()) << p.message();
        EXPECT_FALSE(std::get<ServerInfo>(p->message).connection.has_value());
      } else {
        EXPECT_THAT(p, FailsWith("byte ")) << "message " << int{bytes[0]} << " cut to " << n;
      }
    }
  }
  EXPECT_GT(cases, 1000);
}

void PutU32(std::vector<uint8_t>& b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = static_cast<uint8_t>(v >> (8 * i));
}

TEST(NatNet, RefusesAForgedHugeCountBeforeAllocating) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  std::vector<uint8_t> frame = FirstOf(MessageId::kFrameOfData);
  // Motive 2.1's frame: number, 0 marker sets, 5 other markers, 1 rigid body (38 bytes), 0
  // skeletons, then the labelled marker count at byte 4 + 4 + 4 + 4 + 60 + 4 + 38 + 4 = 122.
  ASSERT_EQ(frame[122], 6);
  PutU32(frame, 122, 70000);
  EXPECT_THAT(DecodeFrameOfData(frame, k30),
              FailsWith("byte 122: labelled marker count 70000 needs 1,820,000 bytes, " +
                        std::to_string(frame.size() - 126) + " left"));
  // Whatever 4 bytes are made a huge count, nothing that large is allocated and nothing throws.
  for (const std::vector<uint8_t>& original : {FirstOf(MessageId::kFrameOfData),
                                               FirstOf(MessageId::kModelDef),
                                               Bin("frame-motive-1.5.0-001.bin")}) {
    for (size_t at = 4; at + 4 <= original.size(); ++at) {
      for (uint32_t huge : {0x7FFFFFFFu, 0xFFFFFFFFu, 70000u}) {
        std::vector<uint8_t> forged = original;
        PutU32(forged, at, huge);
        const Version v = original.size() == 325 ? k25 : k30;
        EXPECT_NO_THROW({ (void)DecodePacket(forged, v); }) << at;
      }
    }
  }
}

TEST(NatNet, ErrorsAreOneLineWithTheByteOffset) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  std::vector<uint8_t> frame = Bin("frame-motive-1.7.2-001.bin");
  frame.push_back(0);
  ++frame[2];
  EXPECT_THAT(DecodeFrameOfData(frame, k27),
              FailsWith("byte 343: 1 bytes after the end of the frame of data", "2.7.0.0"));
  EXPECT_THAT(DecodePacket(std::vector<uint8_t>{7, 0, 9, 0, 1}, k27),
              FailsWith("byte 2: header says 9 payload bytes, the datagram has 1"));
  EXPECT_THAT(DecodePacket(std::vector<uint8_t>{1, 0}, k27), FailsWith("byte 0: truncated header"));
  EXPECT_THAT(DecodePacket(EncodePacket(static_cast<MessageId>(77), {}), k27),
              FailsWith("byte 0: unknown message id 77"));
  EXPECT_THAT(DecodeFrameOfData(Bin("frame-motive-1.7.2-000.bin"), k27),
              FailsWith("expected a frame of data packet (id 7), found id 1 (server info)"));
  std::vector<uint8_t> echo = EncodeEchoRequest(5);
  echo.resize(10);
  echo[2] = 6;
  EXPECT_THAT(DecodePacket(echo, k30), FailsWith("byte 4: truncated echo client timestamp"));
}

TEST(NatNet, RefusesVersionsItDoesNotKnow) {
  EXPECT_TRUE(CheckVersion(Version{4, 2, 0, 0}).ok());
  EXPECT_TRUE(CheckVersion(k25).ok());
  EXPECT_THAT(CheckVersion(Version{2, 4, 0, 0}), FailsWith("NatNet 2.4.0.0", "2.5 to 4.x"));
  EXPECT_THAT(CheckVersion(Version{5, 0, 0, 0}), FailsWith("NatNet 5.0.0.0"));
  EXPECT_THAT(DecodeFrameOfData(EncodePacket(MessageId::kFrameOfData, {}), Version{5, 0, 0, 0}),
              FailsWith("not a version this decoder knows"));
  EXPECT_THAT(DecodeModelDefinitions(EncodePacket(MessageId::kModelDef, {}), Version{}),
              FailsWith("NatNet 0.0.0.0"));
  EXPECT_LT(k25, k27);
  EXPECT_LT(k27, (Version{2, 7, 0, 1}));
  EXPECT_TRUE(k30.AtLeast(2, 11) && !k27.AtLeast(2, 9));
}

// ---- Packets built here for the layouts there is no recording of ----

// Little-endian fields, appended.
struct Bytes {
  std::vector<uint8_t> b;
  Bytes& Uint(uint64_t v, int n) {
    for (int i = 0; i < n; ++i) b.push_back(static_cast<uint8_t>(v >> (8 * i)));
    return *this;
  }
  Bytes& I16(int16_t v) { return Uint(static_cast<uint16_t>(v), 2); }
  Bytes& I32(int32_t v) { return Uint(static_cast<uint32_t>(v), 4); }
  Bytes& U64(uint64_t v) { return Uint(v, 8); }
  Bytes& F32(float v) { return Uint(std::bit_cast<uint32_t>(v), 4); }
  Bytes& F64(double v) { return Uint(std::bit_cast<uint64_t>(v), 8); }
  Bytes& Vec(float x) { return F32(x).F32(x + 1).F32(x + 2); }
  Bytes& Str(std::string_view s) {
    b.insert(b.end(), s.begin(), s.end());
    b.push_back(0);
    return *this;
  }
  Bytes& Add(const Bytes& o) {
    b.insert(b.end(), o.b.begin(), o.b.end());
    return *this;
  }
  int32_t size() const { return static_cast<int32_t>(b.size()); }
};

// A frame section: its count, from 4.1 its byte count, its items.
Bytes Section(const Version& v, int32_t count, const Bytes& items) {
  Bytes s;
  s.I32(count);
  if (v.AtLeast(4, 1)) s.I32(items.size());
  return s.Add(items);
}

Bytes RigidBody(const Version& v, int32_t id, float x) {
  Bytes b;
  b.I32(id).Vec(x).F32(0).F32(0).F32(0).F32(1);
  if (!v.AtLeast(3, 0)) b.I32(2).Vec(x + 10).Vec(x + 20).I32(7).I32(8).F32(0.01f).F32(0.02f);
  b.F32(0.001f);
  if (v.AtLeast(2, 6)) b.I16(0);  // not tracked
  return b;
}

Bytes Marker(const Version& v, uint32_t id, float x) {
  Bytes b;
  b.Uint(id, 4).Vec(x).F32(0.015f);
  if (v.AtLeast(2, 6)) b.I16(0x3F);
  if (v.AtLeast(3, 0)) b.F32(0.0005f);
  return b;
}

Bytes Asset() {
  Bytes a;
  a.I32(7).I32(1).I32(70).Vec(40).F32(0).F32(0).F32(0).F32(1).F32(0.002f).I16(1);
  return a.I32(1).Add(Marker(Version{4, 1, 0, 0}, 7u << 16 | 3, 50));
}

Bytes Analog(int32_t id, const std::vector<std::vector<float>>& channels) {
  Bytes a;
  a.I32(id).I32(static_cast<int32_t>(channels.size()));
  for (const std::vector<float>& c : channels) {
    a.I32(static_cast<int32_t>(c.size()));
    for (float f : c) a.F32(f);
  }
  return a;
}

void Suffix(const Version& v, bool precision, Bytes& f) {
  if (!v.AtLeast(3, 0)) f.F32(99.5f);
  f.Uint(0x01020304, 4).Uint(5, 4);
  if (v.AtLeast(2, 7)) f.F64(12.25);
  if (v == Version{2, 6, 0, 0}) f.F32(12.25f);
  if (v.AtLeast(3, 0)) f.U64(100).U64(200).U64(300);
  if (precision) f.Uint(1700000000, 4).Uint(42, 4);
  if (v.AtLeast(2, 6)) f.I16(3);
  f.I32(0);
}

// A frame of every section the version has, one or two items each.
std::vector<uint8_t> SyntheticFrame(const Version& v, bool precision) {
  Bytes f, set, other, skeleton, plates;
  f.I32(1234);
  set.Str("S").I32(1).Vec(0.1f);
  f.Add(Section(v, 1, set));
  f.Add(Section(v, 1, other.Vec(1)));
  f.Add(Section(v, 2, RigidBody(v, 5, 10).Add(RigidBody(v, 6, 20))));
  f.Add(Section(v, 1, skeleton.I32(9).I32(1).Add(RigidBody(v, 9 << 16 | 1, 30))));
  if (v.AtLeast(4, 1)) f.Add(Section(v, 1, Asset()));
  f.Add(Section(v, 1, Marker(v, 5u << 16 | 1, 60)));
  if (v.AtLeast(2, 9)) f.Add(Section(v, 2, Analog(1, {{1, 2, 3}, {}}).Add(Analog(2, {{4}}))));
  if (v.AtLeast(2, 11)) f.Add(Section(v, 1, Analog(3, {{4.5f}})));
  Suffix(v, precision, f);
  return EncodePacket(MessageId::kFrameOfData, f.b);
}

void ExpectSyntheticFrame(const FrameOfData& f, const Version& v, bool precision) {
  EXPECT_EQ(f.frame_number, 1234);
  ASSERT_EQ(f.marker_sets.size(), 1u);
  EXPECT_EQ(f.marker_sets[0].name, "S");
  EXPECT_EQ(f.marker_sets[0].positions_m, (std::vector<std::array<float, 3>>{{0.1f, 1.1f, 2.1f}}));
  EXPECT_EQ(f.other_markers_m, (std::vector<std::array<float, 3>>{{1, 2, 3}}));
  ASSERT_EQ(f.rigid_bodies.size(), 2u);
  EXPECT_EQ(f.rigid_bodies[1].id, 6);
  EXPECT_EQ(f.rigid_bodies[1].position_m, (std::array<float, 3>{20, 21, 22}));
  EXPECT_EQ(f.rigid_bodies[1].markers.size(), v.AtLeast(3, 0) ? 0u : 2u);
  EXPECT_EQ(f.rigid_bodies[0].tracking_valid, !v.AtLeast(2, 6));
  ASSERT_EQ(f.skeletons.size(), 1u);
  ASSERT_EQ(f.skeletons[0].bones.size(), 1u);
  EXPECT_EQ(f.skeletons[0].bones[0].id, 9 << 16 | 1);
  EXPECT_EQ(f.assets.size(), v.AtLeast(4, 1) ? 1u : 0u);
  if (!f.assets.empty()) {
    EXPECT_EQ(f.assets[0].rigid_bodies.at(0).id, 70);
    EXPECT_EQ(f.assets[0].markers.at(0).marker_id(), 3);
  }
  ASSERT_EQ(f.labeled_markers.size(), 1u);
  const LabeledMarker& m = f.labeled_markers[0];
  EXPECT_EQ(m.model_id(), 5);
  EXPECT_EQ(m.occluded && m.point_cloud_solved && m.model_solved, v.AtLeast(2, 6));
  EXPECT_EQ(m.has_model && m.unlabeled && m.active, v.AtLeast(3, 0));
  EXPECT_EQ(m.residual_m.has_value(), v.AtLeast(3, 0));
  EXPECT_EQ(f.force_plates.size(), v.AtLeast(2, 9) ? 2u : 0u);
  if (v.AtLeast(2, 9)) {
    EXPECT_EQ(f.force_plates[0].channels[0], (std::vector<float>{1, 2, 3}));
  }
  EXPECT_EQ(f.devices.size(), v.AtLeast(2, 11) ? 1u : 0u);
  EXPECT_EQ(f.latency.has_value(), !v.AtLeast(3, 0));
  EXPECT_EQ(FormatTimecode(f.timecode, f.timecode_subframe), "01:02:03:04.5");
  EXPECT_EQ(f.timestamp_s, v.AtLeast(2, 6) ? std::optional<double>(12.25) : std::nullopt);
  EXPECT_EQ(f.high_resolution.has_value(), v.AtLeast(3, 0));
  if (f.high_resolution) {
    EXPECT_EQ(f.high_resolution->transmit, 300u);
  }
  EXPECT_EQ(f.precision.has_value(), precision);
  if (precision) {
    EXPECT_EQ(f.precision->seconds, 1700000000u);
  }
  EXPECT_EQ(f.recording && f.tracked_models_changed, v.AtLeast(2, 6));
}

const std::vector<Version>& EveryLayout() {
  static const std::vector<Version> versions = {k25,
                                                {2, 6, 0, 0},
                                                k27,
                                                {2, 8, 0, 0},
                                                {2, 9, 0, 0},
                                                {2, 10, 0, 0},
                                                {2, 11, 0, 0},
                                                k30,
                                                {3, 1, 0, 0},
                                                {4, 0, 0, 0},
                                                {4, 1, 0, 0},
                                                {4, 2, 0, 0}};
  return versions;
}

TEST(NatNet, DecodesTheFrameLayoutOfEveryVersion) {
  for (const Version& v : EveryLayout()) {
    for (bool precision : {false, true}) {
      if (precision && !v.AtLeast(4, 0)) continue;
      SCOPED_TRACE(v.ToString() + (precision ? " with precision timestamp" : ""));
      const Result<FrameOfData> f = DecodeFrameOfData(SyntheticFrame(v, precision), v);
      ASSERT_TRUE(f.ok()) << f.message();
      ExpectSyntheticFrame(*f, v, precision);
    }
  }
}

TEST(NatNet, RejectsEveryTruncationOfEveryFrameLayout) {
  for (const Version& v : EveryLayout()) {
    const std::vector<uint8_t> whole = SyntheticFrame(v, v.AtLeast(4, 0));
    for (size_t n = kHeaderBytes; n < whole.size(); ++n) {
      std::vector<uint8_t> cut(whole.begin(), whole.begin() + static_cast<long>(n));
      cut[2] = static_cast<uint8_t>(n - 4);
      const Result<FrameOfData> f = DecodeFrameOfData(cut, v);
      // A NatNet 4 frame without its optional precision timestamp is still a frame.
      if (v.AtLeast(4, 0) && n == whole.size() - 8) {
        EXPECT_TRUE(f.ok()) << v.ToString() << ": " << f.message();
        continue;
      }
      EXPECT_THAT(f, FailsWith("byte ")) << v.ToString() << " cut to " << n;
    }
  }
}

TEST(NatNet, ChecksTheByteCountsOfNatNet41) {
  const Version v{4, 1, 0, 0};
  std::vector<uint8_t> frame = SyntheticFrame(v, false);
  // Marker sets (count, byte count 18, 18 bytes), other markers (count, byte count 12, 12
  // bytes): the rigid body section's byte count is at 4 + 4 + 8 + 18 + 8 + 12 + 4 = 58.
  const uint32_t bodies = frame[58];
  ASSERT_EQ(bodies, 2u * 38);
  PutU32(frame, 58, bodies + 4);
  EXPECT_THAT(DecodeFrameOfData(frame, v), FailsWith("byte 58: rigid body byte count 80"));
  PutU32(frame, 58, bodies - 1);
  EXPECT_THAT(DecodeFrameOfData(frame, v), FailsWith("byte "));
  PutU32(frame, 58, 100000);
  EXPECT_THAT(DecodeFrameOfData(frame, v), FailsWith("byte 58: rigid body byte count 100000"));
  PutU32(frame, 58, bodies);
  PutU32(frame, 54, 3);  // one more rigid body than the byte count holds
  EXPECT_THAT(DecodeFrameOfData(frame, v),
              FailsWith("byte 54: rigid body count 3 needs 114 bytes, 76 left"));
}

// One definition: its type, from 4.1 its byte count, its body.
Bytes Definition(const Version& v, int32_t type, const Bytes& body) {
  Bytes d;
  d.I32(type);
  if (v.AtLeast(4, 1)) d.I32(body.size());
  return d.Add(body);
}

Bytes RigidBodyDescriptionBytes(const Version& v, const std::string& name, int32_t id) {
  Bytes b;
  b.Str(name).I32(id).I32(-1).Vec(0);
  if (!v.AtLeast(3, 0)) return b;
  b.I32(2).Vec(0.1f).Vec(0.2f).I32(0).I32(11);
  if (v.AtLeast(4, 0)) b.Str("tip").Str("tail");
  return b;
}

std::vector<uint8_t> SyntheticDefinitions(const Version& v) {
  Bytes m, set, skeleton, plate, device, camera, asset;
  set.Str("face").I32(2).Str("chin").Str("nose");
  skeleton.Str("actor").I32(3).I32(1).Add(RigidBodyDescriptionBytes(v, "hip", 3 << 16 | 1));
  plate.I32(1).Str("FP-01").F32(0.4f).F32(0.6f).Vec(0);
  for (int i = 0; i < 144 + 12; ++i) plate.F32(static_cast<float>(i));
  plate.I32(2).I32(1).I32(2).Str("Fx").Str("Fy");
  device.I32(2).Str("NI-DAQ").Str("SN9").I32(1).I32(3).I32(1).Str("ai0");
  camera.Str("Prime 13").Vec(1).F32(0).F32(0).F32(0).F32(1);
  asset.Str("wand").I32(1).I32(8).I32(1).Add(RigidBodyDescriptionBytes(v, "w", 80));
  asset.I32(1).Str("w1").I32(81).Vec(2).F32(0.01f).I16(4);
  m.I32(v.AtLeast(4, 1) ? 7 : v.AtLeast(4, 0) ? 6 : v.AtLeast(3, 0) ? 5 : 3);
  m.Add(Definition(v, 0, set)).Add(Definition(v, 1, RigidBodyDescriptionBytes(v, "head", 4)));
  m.Add(Definition(v, 2, skeleton));
  if (v.AtLeast(3, 0)) m.Add(Definition(v, 3, plate)).Add(Definition(v, 4, device));
  if (v.AtLeast(4, 0)) m.Add(Definition(v, 5, camera));
  if (v.AtLeast(4, 1)) m.Add(Definition(v, 6, asset));
  return EncodePacket(MessageId::kModelDef, m.b);
}

TEST(NatNet, DecodesTheModelDefinitionsOfEveryVersion) {
  for (const Version& v : EveryLayout()) {
    SCOPED_TRACE(v.ToString());
    const Result<ModelDefinitions> d = DecodeModelDefinitions(SyntheticDefinitions(v), v);
    ASSERT_TRUE(d.ok()) << d.message();
    ASSERT_EQ(d->marker_sets.size(), 1u);
    EXPECT_EQ(d->marker_sets[0].marker_names, (std::vector<std::string>{"chin", "nose"}));
    ASSERT_EQ(d->rigid_bodies.size(), 1u);
    EXPECT_EQ(d->rigid_bodies[0].name, "head");
    EXPECT_EQ(d->rigid_bodies[0].parent_id, -1);
    EXPECT_EQ(d->rigid_bodies[0].markers.size(), v.AtLeast(3, 0) ? 2u : 0u);
    if (v.AtLeast(3, 0)) {
      EXPECT_EQ(d->rigid_bodies[0].markers[1].active_label, 11);
    }
    if (v.AtLeast(4, 0)) {
      EXPECT_EQ(d->rigid_bodies[0].markers[1].name, "tail");
    }
    ASSERT_EQ(d->skeletons.size(), 1u);
    EXPECT_EQ(d->skeletons[0].bones.at(0).name, "hip");
    EXPECT_EQ(d->force_plates.size(), v.AtLeast(3, 0) ? 1u : 0u);
    if (v.AtLeast(3, 0)) {
      EXPECT_EQ(d->force_plates[0].serial_number, "FP-01");
      EXPECT_EQ(d->force_plates[0].corners[11], 155.0f);
      EXPECT_EQ(d->force_plates[0].channel_names, (std::vector<std::string>{"Fx", "Fy"}));
      EXPECT_EQ(d->devices.at(0).channel_names, (std::vector<std::string>{"ai0"}));
    }
    EXPECT_EQ(d->cameras.size(), v.AtLeast(4, 0) ? 1u : 0u);
    EXPECT_EQ(d->assets.size(), v.AtLeast(4, 1) ? 1u : 0u);
    if (v.AtLeast(4, 1)) {
      EXPECT_EQ(d->assets[0].markers.at(0).name, "w1");
    }
  }
}

TEST(NatNet, RejectsEveryTruncationOfEveryDefinitionLayout) {
  for (const Version& v : EveryLayout()) {
    const std::vector<uint8_t> whole = SyntheticDefinitions(v);
    for (size_t n = kHeaderBytes; n < whole.size(); ++n) {
      std::vector<uint8_t> cut(whole.begin(), whole.begin() + static_cast<long>(n));
      cut[2] = static_cast<uint8_t>(n - 4);
      cut[3] = static_cast<uint8_t>((n - 4) >> 8);
      EXPECT_THAT(DecodeModelDefinitions(cut, v), FailsWith("byte ")) << v.ToString() << " " << n;
    }
  }
}

TEST(NatNet, RejectsDefinitionsTheVersionDoesNotHave) {
  Bytes camera, unknown;
  camera.I32(1).Add(Definition(k30, 5, Bytes().Str("cam").Vec(0).F32(0).F32(0).F32(0).F32(1)));
  EXPECT_THAT(DecodeModelDefinitions(EncodePacket(MessageId::kModelDef, camera.b), k30),
              FailsWith("byte 8: a camera definition (type 5) needs NatNet 4.0 or later, the "
                        "stream is 3.0.0.0"));
  const Version v41{4, 1, 0, 0};
  unknown.I32(1).Add(Definition(v41, 9, Bytes().Str("x").I32(0)));
  EXPECT_THAT(DecodeModelDefinitions(EncodePacket(MessageId::kModelDef, unknown.b), v41),
              FailsWith("byte 8: unknown model definition type 9"));
  std::vector<uint8_t> defs = SyntheticDefinitions(v41);
  PutU32(defs, 12, 100);  // the marker set's byte count, 19, made 100
  EXPECT_THAT(DecodeModelDefinitions(defs, v41),
              FailsWith("byte 12: model definition byte count 100 is"));
}

}  // namespace
}  // namespace efase::devices::natnet
