// libFuzzer target for the NatNet decoder and the packet capture reader, on the same bytes:
// decoded as a packet of every NatNet version from 2.5 to 4.1 (and a later 4.x), and as the
// payload of a server-info, model-definitions and frame packet, the bytes give a packet whose
// contents fit in the bytes, or a one-line error naming a byte offset; read as a capture, they
// give datagrams that fit in the file, and an error that counts the datagrams read before it;
// cut into datagrams, they go through the receiver that makes frames of them.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/natnet.h"
#include "devices/natnet_receiver.h"
#include "devices/packet_capture.h"

namespace {

namespace natnet = efase::devices::natnet;

constexpr natnet::Version kVersions[] = {{2, 5, 0, 0},
                                         {2, 6, 0, 0},
                                         {2, 7, 0, 0},
                                         {2, 9, 0, 0},
                                         {2, 11, 0, 0},
                                         {3, 0, 0, 0},
                                         {3, 1, 0, 0},
                                         {4, 0, 0, 0},
                                         {4, 1, 0, 0},
                                         {4, 2, 0, 0}};

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "natnet_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

void CheckOneLine(const std::string& message) {
  Require(message.find('\n') == std::string::npos, "a message is one line");
}

void CheckPacketError(const efase::Status& status) {
  const std::string& m = status.message();
  CheckOneLine(m);
  Require(m.rfind("byte ", 0) == 0 || m.rfind("NatNet ", 0) == 0,
          "a packet error starts with its byte offset (or names the version refused)");
}

// The elements decoded, each at least 4 bytes on the wire: their count bounds the memory kept.
size_t Elements(const natnet::FrameOfData& f) {
  size_t n = f.marker_sets.size() + f.other_markers_m.size() + f.labeled_markers.size();
  for (const auto& s : f.marker_sets) n += s.positions_m.size();
  for (const auto& b : f.rigid_bodies) n += 1 + b.markers.size();
  for (const auto& s : f.skeletons) n += 1 + s.bones.size();
  for (const auto& a : f.assets) n += 1 + a.rigid_bodies.size() + a.markers.size();
  for (const auto* list : {&f.force_plates, &f.devices}) {
    for (const auto& d : *list) {
      n += 1 + d.channels.size();
      for (const auto& c : d.channels) n += c.size();
    }
  }
  return n;
}

size_t Elements(const natnet::ModelDefinitions& d) {
  size_t n = d.force_plates.size() + d.cameras.size();
  for (const auto& s : d.marker_sets) n += 1 + s.marker_names.size();
  for (const auto& b : d.rigid_bodies) n += 1 + b.markers.size();
  for (const auto& s : d.skeletons) {
    n += 1 + s.bones.size();
    for (const auto& b : s.bones) n += b.markers.size();
  }
  for (const auto& x : d.devices) n += 1 + x.channel_names.size();
  for (const auto& a : d.assets) n += 1 + a.rigid_bodies.size() + a.markers.size();
  return n;
}

void CheckPacket(const natnet::Packet& p, size_t size) {
  if (const auto* f = std::get_if<natnet::FrameOfData>(&p.message)) {
    Require(Elements(*f) * 4 <= size, "a frame holds no more than its bytes");
    for (const auto& m : f->labeled_markers) {
      Require(m.params.has_value() || !(m.occluded || m.has_model), "flags come from params");
    }
  }
  if (const auto* d = std::get_if<natnet::ModelDefinitions>(&p.message)) {
    Require(Elements(*d) <= size, "definitions hold no more than their bytes");
  }
  if (const auto* s = std::get_if<natnet::ServerInfo>(&p.message)) {
    Require(s->app_name.size() <= natnet::kNameFieldBytes, "the name fits its field");
    Require(s->connection.has_value() == s->clock_frequency_hz.has_value(),
            "connection info comes whole");
  }
}

void DecodeEveryVersion(std::span<const uint8_t> packet) {
  for (const natnet::Version& v : kVersions) {
    const efase::Result<natnet::Packet> p = natnet::DecodePacket(packet, v);
    if (p.ok()) {
      CheckPacket(*p, packet.size());
    } else {
      CheckPacketError(p.status());
    }
  }
}

void ReadAsCapture(const uint8_t* data, size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size), std::ios::binary);
  const efase::devices::PacketCapture c = efase::devices::ReadPacketCapture(in, "fuzz");
  size_t payload = 0;
  for (const efase::devices::UdpDatagram& d : c.datagrams) payload += d.payload.size();
  Require(payload <= size, "the datagrams fit in the file");
  Require(static_cast<size_t>(c.packets) <= size, "no more packets than bytes");
  Require(c.skipped_packets <= c.packets, "no more packets skipped than read");
  Require(c.problems.size() <= efase::devices::kMaxProblems, "problems are capped");
  for (const std::string& p : c.problems) CheckOneLine(p);
  if (!c.status.ok()) {
    const std::string& m = c.status.message();
    CheckOneLine(m);
    Require(m.rfind("fuzz: ", 0) == 0, "a capture error names the file");
    Require(m.find("not a") != std::string::npos ||
                m.find(std::to_string(c.datagrams.size()) + " UDP datagrams read before it") !=
                    std::string::npos,
            "a capture error counts the datagrams read before it");
  }
  // What a capture carries is what the NatNet decoder gets in the field.
  for (size_t i = 0; i < std::min<size_t>(c.datagrams.size(), 8); ++i) {
    DecodeEveryVersion(c.datagrams[i].payload);
  }
}

}  // namespace

// The bytes through the receiver that turns packets into frames, split into datagrams at every
// 0x07 0x00 (a frame's id), after the real session's definitions would have come: frame numbers
// anywhere in int32 (restarts, late frames, gaps near the limits) never overflow or crash, and a
// frame fits its layout.
void ReceiveAsStream(std::span<const uint8_t> bytes) {
  for (const natnet::Version& v : {natnet::Version{3, 0, 0, 0}, natnet::Version{2, 5, 0, 0}}) {
    efase::devices::NatNetReceiver r(v);
    size_t start = 0;
    double t = 0;
    for (size_t i = 1; i <= bytes.size(); ++i) {
      if (i < bytes.size() && !(bytes[i] == 0x07 && i + 1 < bytes.size() && bytes[i + 1] == 0)) {
        continue;
      }
      const efase::devices::NatNetReceiver::Update u = r.Accept(bytes.subspan(start, i - start), t);
      if (u.frame) {
        Require(u.frame->xyz.size() == 3 * r.layout().names.size(), "a frame fits its layout");
      }
      Require(u.lost >= 0, "lost frames are never negative");
      CheckOneLine(u.problem);
      start = i;
      t += 1.0 / 120;
    }
  }
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const uint8_t> bytes(data, size);
  DecodeEveryVersion(bytes);
  // The bytes as the payload of the packets with a layout of their own, whatever header they
  // start with.
  const std::span<const uint8_t> payload = bytes.first(std::min<size_t>(size, 0xFFFF));
  for (natnet::MessageId id : {natnet::MessageId::kServerInfo,
                               natnet::MessageId::kModelDef,
                               natnet::MessageId::kFrameOfData}) {
    DecodeEveryVersion(natnet::EncodePacket(id, payload));
    if (size >= natnet::kHeaderBytes) {
      DecodeEveryVersion(natnet::EncodePacket(id, payload.subspan(natnet::kHeaderBytes)));
    }
  }
  ReadAsCapture(data, size);
  ReceiveAsStream(bytes);
  return 0;
}
