// The capture reader on the real Motive 2.1 session (a pcapng file Wireshark wrote), then on
// captures written here from its datagrams in the other formats, byte orders, timestamp
// resolutions and link types, fragmented, cut short and corrupted.

#include "devices/packet_capture.h"

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

using efase::testing::SharedDataDir;

const PacketCapture& Real() {
  static const PacketCapture capture =
      ReadPacketCaptureFile(SharedDataDir() / "natnet" / "motive-2.1" / "traffic.pcapng");
  return capture;
}

PacketCapture ReadBytes(const std::vector<uint8_t>& bytes, const PacketCaptureOptions& o = {}) {
  std::istringstream in(std::string(bytes.begin(), bytes.end()), std::ios::binary);
  return ReadPacketCapture(in, "test.cap", o);
}

// ---- Writing captures ----

// Fields appended in a byte order.
struct Out {
  bool big = false;
  std::vector<uint8_t> b;
  Out& Uint(uint64_t v, int n) {
    for (int i = 0; i < n; ++i) {
      const int shift = 8 * (big ? n - 1 - i : i);
      b.push_back(static_cast<uint8_t>(v >> shift));
    }
    return *this;
  }
  Out& U16(uint64_t v) { return Uint(v, 2); }
  Out& U32(uint64_t v) { return Uint(v, 4); }
  Out& Add(const std::vector<uint8_t>& o) {
    b.insert(b.end(), o.begin(), o.end());
    return *this;
  }
  Out& Pad() {
    while (b.size() % 4) b.push_back(0);
    return *this;
  }
};

// The IPv4 packets carrying `d`: one, or fragments of at most `mtu` bytes each.
std::vector<std::vector<uint8_t>> Ipv4Packets(const UdpDatagram& d, uint16_t id, size_t mtu) {
  Out udp{true, {}};
  udp.U16(d.src_port).U16(d.dst_port).U16(8 + d.payload.size()).U16(0).Add(d.payload);
  const size_t step = (mtu - 20) / 8 * 8;
  std::vector<std::vector<uint8_t>> packets;
  for (size_t at = 0; at < udp.b.size(); at += step) {
    const size_t n = std::min(step, udp.b.size() - at);
    const bool more = at + n < udp.b.size();
    Out ip{true, {0x45, 0}};
    ip.U16(20 + n).U16(id).U16((more ? 0x2000 : 0) | at / 8).U16(64 << 8 | 17).U16(0);
    ip.b.insert(ip.b.end(), d.src_address.begin(), d.src_address.end());
    ip.b.insert(ip.b.end(), d.dst_address.begin(), d.dst_address.end());
    ip.b.insert(ip.b.end(),
                udp.b.begin() + static_cast<long>(at),
                udp.b.begin() + static_cast<long>(at + n));
    packets.push_back(ip.b);
  }
  return packets;
}

// An IPv4 packet in a frame of `link_type`; `vlans` 802.1Q tags on Ethernet.
std::vector<uint8_t> Frame(int link_type, const std::vector<uint8_t>& ip, int vlans = 0) {
  Out f{true, {}};
  if (link_type == 0) f.b = {2, 0, 0, 0};     // AF_INET, little-endian host
  if (link_type == 1000) f.b = {0, 0, 0, 2};  // the same from a big-endian host
  if (link_type == 1) {
    f.b.assign(12, 0xAB);
    for (int i = 0; i < vlans; ++i) f.U16(i == 0 && vlans > 1 ? 0x88A8 : 0x8100).U16(100 + i);
    f.U16(0x0800);
  }
  if (link_type == 113) f.U16(0).U16(1).U16(6).Uint(0x112233445566, 8).U16(0x0800);
  if (link_type == 276) f.U16(0x0800).U16(0).U32(3).U16(1).Uint(0, 1).Uint(6, 1).Uint(0, 8);
  f.Add(ip);
  if (link_type == 1) f.b.resize(std::max<size_t>(f.b.size(), 60));  // Ethernet padding
  return f.b;
}

struct Record {
  double time_s = 0;
  std::vector<uint8_t> frame;
  uint32_t interface = 0;
};

// The datagrams as records of `link_type`, fragmented to `mtu`.
std::vector<Record> Records(const std::vector<UdpDatagram>& datagrams,
                            int link_type,
                            size_t mtu = 1500,
                            int vlans = 0) {
  std::vector<Record> records;
  uint16_t id = 1;
  for (const UdpDatagram& d : datagrams) {
    for (const std::vector<uint8_t>& ip : Ipv4Packets(d, id++, mtu)) {
      records.push_back({d.time_s, Frame(link_type, ip, vlans)});
    }
  }
  return records;
}

std::vector<uint8_t> WritePcap(const std::vector<Record>& records,
                               int link_type,
                               bool big,
                               bool nano) {
  Out o{big, {}};
  o.U32(nano ? 0xA1B23C4D : 0xA1B2C3D4).U16(2).U16(4).U32(0).U32(0).U32(65535);
  o.U32(link_type == 1000 ? 0 : link_type);
  for (const Record& r : records) {
    const double seconds = std::floor(r.time_s);
    o.U32(static_cast<uint32_t>(seconds));
    o.U32(static_cast<uint32_t>(std::llround((r.time_s - seconds) * (nano ? 1e9 : 1e6))));
    o.U32(r.frame.size()).U32(r.frame.size()).Add(r.frame);
  }
  return o.b;
}

// A pcapng block: type, length, body, options end, length.
void Block(Out& o, uint32_t type, const std::vector<uint8_t>& body) {
  const size_t length = 12 + (body.size() + 3) / 4 * 4;
  o.U32(type).U32(length).Add(body).Pad().U32(length);
}

// One section, one interface per entry of `link_types` with if_tsresol `resolution` (0: the
// default microseconds), a name resolution and a statistics block to skip, enhanced packet
// blocks.
std::vector<uint8_t> WritePcapng(const std::vector<Record>& records,
                                 const std::vector<int>& link_types,
                                 bool big,
                                 uint8_t resolution) {
  Out o{big, {}};
  Block(o, 0x0A0D0D0A, Out{big, {}}.U32(0x1A2B3C4D).U16(1).U16(0).Uint(~0ull, 8).b);
  for (int link_type : link_types) {
    Out idb{big, {}};
    idb.U16(link_type == 1000 ? 0 : link_type).U16(0).U32(0);
    if (resolution) idb.U16(9).U16(1).Uint(resolution, 1).Pad();
    Block(o, 1, idb.U16(0).U16(0).b);
  }
  Block(o, 4, Out{big, {}}.U16(0).U16(0).b);
  const double units = resolution == 0     ? 1e6
                       : resolution & 0x80 ? std::ldexp(1, resolution & 0x7F)
                                           : std::pow(10, resolution);
  for (const Record& r : records) {
    const uint64_t ticks = static_cast<uint64_t>(std::llround(r.time_s * units));
    Out epb{big, {}};
    epb.U32(r.interface).U32(ticks >> 32).U32(ticks & 0xFFFFFFFF).U32(r.frame.size());
    epb.U32(r.frame.size()).Add(r.frame).Pad();
    Block(o, 6, epb.b);
  }
  Block(o, 5, Out{big, {}}.U32(0).U32(0).U32(0).b);
  return o.b;
}

// A few real datagrams of every kind: discovery, server info, model definitions, echo, frames.
std::vector<UdpDatagram> Some() {
  const std::vector<UdpDatagram>& all = Real().datagrams;
  return std::vector<UdpDatagram>(all.begin(), all.begin() + 24);
}

void ExpectSame(const std::vector<UdpDatagram>& read,
                const std::vector<UdpDatagram>& written,
                double time_tolerance_s = 1e-6) {
  ASSERT_EQ(read.size(), written.size());
  for (size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read[i].payload, written[i].payload) << i;
    EXPECT_EQ(read[i].src_address, written[i].src_address) << i;
    EXPECT_EQ(read[i].dst_address, written[i].dst_address) << i;
    EXPECT_EQ(read[i].src_port, written[i].src_port) << i;
    EXPECT_EQ(read[i].dst_port, written[i].dst_port) << i;
    EXPECT_NEAR(read[i].time_s, written[i].time_s, time_tolerance_s) << i;
  }
}

TEST(PacketCapture, Nominal) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const PacketCapture& c = Real();
  ASSERT_TRUE(c.status.ok()) << c.status.message();
  EXPECT_EQ(c.format, CaptureFormat::kPcapng);
  EXPECT_EQ(c.packets, 550);
  EXPECT_EQ(c.skipped_packets, 0);
  EXPECT_TRUE(c.problems.empty());
  ASSERT_EQ(c.datagrams.size(), 550u);
  const UdpDatagram& first = c.datagrams[0];
  EXPECT_EQ(FormatIpv4(first.src_address), "192.168.0.100");
  EXPECT_EQ(first.src_port, 49465);
  EXPECT_EQ(FormatIpv4(first.dst_address), "192.168.0.255");
  EXPECT_EQ(first.dst_port, 1510);
  EXPECT_EQ(first.payload.size(), 268u);  // a discovery message: 4-byte header, 264-byte sender
  // The 14-byte answers are padded to Ethernet's 60 bytes: the UDP length cuts the padding off.
  EXPECT_EQ(c.datagrams[8].payload.size(), 8u);
  int frames = 0;
  for (size_t i = 0; i < c.datagrams.size(); ++i) {
    const UdpDatagram& d = c.datagrams[i];
    frames += FormatIpv4(d.dst_address) == "239.255.42.99" && d.dst_port == 1511;
    if (i > 0) {
      EXPECT_GE(d.time_s, c.datagrams[i - 1].time_s);
    }
  }
  EXPECT_EQ(frames, 518);
  EXPECT_GT(first.time_s, 1.4e9);  // 2017 or so
  EXPECT_LT(c.datagrams.back().time_s - first.time_s, 10);
}

TEST(PacketCapture, ReadsEveryPcapByteOrderAndResolution) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  for (bool big : {false, true}) {
    for (bool nano : {false, true}) {
      SCOPED_TRACE(std::string(big ? "big" : "little") + (nano ? " ns" : " µs"));
      const PacketCapture c = ReadBytes(WritePcap(Records(Real().datagrams, 1), 1, big, nano));
      ASSERT_TRUE(c.status.ok()) << c.status.message();
      EXPECT_EQ(c.format, CaptureFormat::kPcap);
      ExpectSame(c.datagrams, Real().datagrams);
    }
  }
}

TEST(PacketCapture, ReadsEveryPcapngByteOrderAndResolution) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  for (bool big : {false, true}) {
    for (uint8_t resolution : {uint8_t{0}, uint8_t{9}, uint8_t{0x80 | 20}}) {
      SCOPED_TRACE(std::string(big ? "big" : "little") + " if_tsresol " +
                   std::to_string(resolution));
      const PacketCapture c =
          ReadBytes(WritePcapng(Records(Real().datagrams, 1), {1}, big, resolution));
      ASSERT_TRUE(c.status.ok()) << c.status.message();
      ExpectSame(c.datagrams, Real().datagrams);
    }
  }
}

TEST(PacketCapture, ReadsEveryLinkType) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  for (int link_type : {0, 1000, 1, 101, 228, 113, 276}) {
    SCOPED_TRACE(link_type);
    const PacketCapture c =
        ReadBytes(WritePcap(Records(Some(), link_type), link_type, false, false));
    ASSERT_TRUE(c.status.ok()) << c.status.message();
    ExpectSame(c.datagrams, Some());
  }
  for (int vlans : {1, 2}) {
    const PacketCapture c = ReadBytes(WritePcapng(Records(Some(), 1, 1500, vlans), {1}, true, 0));
    ASSERT_TRUE(c.status.ok()) << c.status.message();
    ExpectSame(c.datagrams, Some());
  }
}

TEST(PacketCapture, InterfacesOfAPcapngEachHaveTheirLinkType) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  std::vector<Record> records = Records(Some(), 1);
  const std::vector<Record> raw = Records(Some(), 101);
  for (size_t i = 0; i < records.size(); i += 2) records[i] = raw[i], records[i].interface = 1;
  const PacketCapture c = ReadBytes(WritePcapng(records, {1, 101}, false, 9));
  ASSERT_TRUE(c.status.ok()) << c.status.message();
  ExpectSame(c.datagrams, Some());
}

TEST(PacketCapture, ReassemblesFragmentedDatagrams) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  // The model definitions made bigger than one MTU, as Motive's are with many assets.
  std::vector<UdpDatagram> datagrams = Some();
  UdpDatagram& defs = datagrams[20];
  ASSERT_EQ(defs.payload[0], 5);
  for (int i = 0; i < 3; ++i)
    defs.payload.insert(defs.payload.end(), defs.payload.begin(), defs.payload.end());
  ASSERT_GT(defs.payload.size(), 1500u);
  PacketCapture c = ReadBytes(WritePcap(Records(datagrams, 1, 1500), 1, false, false));
  ASSERT_TRUE(c.status.ok()) << c.status.message();
  ExpectSame(c.datagrams, datagrams);
  EXPECT_EQ(c.packets, 25);
  EXPECT_EQ(c.skipped_packets, 1);  // the first fragment gives no datagram of its own
  // Small fragments, every datagram's in reverse order.
  std::vector<Record> records;
  uint16_t id = 1;
  for (const UdpDatagram& d : datagrams) {
    std::vector<std::vector<uint8_t>> fragments = Ipv4Packets(d, id++, 68);
    std::reverse(fragments.begin(), fragments.end());
    for (const auto& f : fragments) records.push_back({d.time_s, Frame(1, f)});
  }
  c = ReadBytes(WritePcapng(records, {1}, false, 0));
  ASSERT_TRUE(c.status.ok()) << c.status.message();
  ExpectSame(c.datagrams, datagrams);
  EXPECT_TRUE(c.problems.empty());
}

TEST(PacketCapture, DropsFragmentsThatDoNotMakeADatagram) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const UdpDatagram& d = Real().datagrams[1];  // server info: 287 bytes of UDP
  std::vector<std::vector<uint8_t>> f = Ipv4Packets(d, 7, 100);
  ASSERT_EQ(f.size(), 4u);
  // The third fragment twice (an overlap), then a datagram missing its second fragment, whose
  // id comes back 40 s later.
  std::vector<Record> records = {{0, Frame(1, f[0])},
                                 {0, Frame(1, f[2])},
                                 {0, Frame(1, f[2])},
                                 {0, Frame(1, f[1])},
                                 {0, Frame(1, f[3])}};
  std::vector<std::vector<uint8_t>> g = Ipv4Packets(d, 8, 100);
  for (size_t i : {0, 2, 3}) records.push_back({1, Frame(1, g[i])});
  for (const auto& h : Ipv4Packets(d, 9, 100)) records.push_back({41, Frame(1, h)});
  records.push_back({42, Frame(1, g[0])});
  const PacketCapture c = ReadBytes(WritePcap(records, 1, false, false));
  ASSERT_TRUE(c.status.ok()) << c.status.message();
  ASSERT_EQ(c.datagrams.size(), 1u);  // id 9
  EXPECT_EQ(c.datagrams[0].payload, d.payload);
  ASSERT_EQ(c.problems.size(), 3u);
  EXPECT_THAT(c.problems[0], HasSubstr("datagram 7"));
  EXPECT_THAT(c.problems[0], HasSubstr("overlap"));
  EXPECT_THAT(c.problems[1], HasSubstr("datagram 8"));
  EXPECT_THAT(c.problems[1], HasSubstr("incomplete after 30"));
  EXPECT_THAT(c.problems[2], HasSubstr("incomplete at the end of the file"));
}

TEST(PacketCapture, SkipsWhatIsNotIpv4Udp) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  std::vector<Record> records = Records(Some(), 1);
  std::vector<uint8_t> tcp = Ipv4Packets(Some()[0], 1, 1500)[0];
  tcp[9] = 6;
  std::vector<uint8_t> arp(42, 0);
  arp[12] = 0x08, arp[13] = 0x06;
  std::vector<uint8_t> ipv6 = Frame(1, std::vector<uint8_t>(60, 0x60));
  ipv6[12] = 0x86, ipv6[13] = 0xDD;
  std::vector<uint8_t> cut = Frame(1, Ipv4Packets(Some()[1], 2, 1500)[0]);
  cut.resize(100);  // as a snapshot length of 100 would
  for (const auto& frame : {Frame(1, tcp), arp, ipv6, cut}) records.push_back({5, frame});
  const PacketCapture c = ReadBytes(WritePcap(records, 1, true, true));
  ASSERT_TRUE(c.status.ok()) << c.status.message();
  ExpectSame(c.datagrams, Some());
  EXPECT_EQ(c.skipped_packets, 4);
  ASSERT_EQ(c.problems.size(), 1u);
  EXPECT_THAT(c.problems[0], HasSubstr("cut by the snapshot length"));
  const PacketCapture other = ReadBytes(WritePcap(Records(Some(), 1), 105, false, false));
  ASSERT_TRUE(other.status.ok());
  EXPECT_TRUE(other.datagrams.empty());
  EXPECT_EQ(other.skipped_packets, other.packets);
  ASSERT_EQ(other.problems.size(), 1u);
  EXPECT_THAT(other.problems[0], HasSubstr("link type 105 is not read"));
}

// Every prefix: either a whole capture of the records before it, or an error keeping them.
void ExpectEveryTruncationHandled(const std::vector<uint8_t>& whole,
                                  const std::vector<UdpDatagram>& datagrams,
                                  size_t step) {
  int complete = 0;
  for (size_t n = 0; n < whole.size(); n += step) {
    const PacketCapture c =
        ReadBytes(std::vector<uint8_t>(whole.begin(), whole.begin() + static_cast<long>(n)));
    ASSERT_LE(c.datagrams.size(), datagrams.size());
    ExpectSame(c.datagrams,
               std::vector<UdpDatagram>(datagrams.begin(),
                                        datagrams.begin() + static_cast<long>(c.datagrams.size())));
    if (c.status.ok()) {
      ++complete;
      continue;
    }
    if (n < 4) {
      EXPECT_THAT(c.status, FailsWith("test.cap: not a capture"));
      continue;
    }
    EXPECT_THAT(
        c.status,
        FailsWith("test.cap", std::to_string(c.datagrams.size()) + " UDP datagrams read before it"))
        << n;
  }
  EXPECT_GT(complete, 0);
}

TEST(PacketCapture, EveryTruncationKeepsWhatCameBefore) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::vector<UdpDatagram> some = Some();
  const std::vector<UdpDatagram> few(some.begin(), some.begin() + 5);
  ExpectEveryTruncationHandled(WritePcap(Records(few, 1), 1, true, false), few, 1);
  ExpectEveryTruncationHandled(WritePcapng(Records(few, 1), {1}, true, 9), few, 1);
  std::ifstream in(SharedDataDir() / "natnet" / "motive-2.1" / "traffic.pcapng", std::ios::binary);
  const std::vector<uint8_t> real(std::istreambuf_iterator<char>(in), {});
  ExpectEveryTruncationHandled(real, Real().datagrams, 997);
  // Cut inside the last packet block (a 108-byte statistics block follows it).
  const PacketCapture c = ReadBytes(std::vector<uint8_t>(real.begin(), real.end() - 138));
  EXPECT_EQ(c.datagrams.size(), 549u);
  EXPECT_THAT(c.status,
              FailsWith("test.cap: byte ", "truncated block", "549 UDP datagrams read before it"));
}

TEST(PacketCapture, RejectsWhatIsNoCapture) {
  EXPECT_THAT(ReadBytes({}).status, FailsWith("test.cap: not a capture"));
  EXPECT_THAT(ReadBytes({'G', 'I', 'F', '8', '9', 'a'}).status,
              FailsWith("not a pcap or pcapng file (it starts 47494638)"));
  std::vector<uint8_t> pcap = WritePcap({}, 1, false, false);
  pcap[4] = 3;
  EXPECT_THAT(ReadBytes(pcap).status, FailsWith("byte 4: pcap version 3, expected 2"));
  EXPECT_THAT(ReadPacketCaptureFile("/nonexistent/x.pcap").status, FailsWith("cannot open"));
}

TEST(PacketCapture, RefusesCorruptLengthsBeforeAllocating) {
  std::vector<uint8_t> pcap = WritePcap({{1.5, std::vector<uint8_t>(60, 0)}}, 1, false, false);
  for (int i = 0; i < 4; ++i) pcap[24 + 8 + i] = 0xFF;
  EXPECT_THAT(ReadBytes(pcap).status,
              FailsWith("byte 32: record of 4294967295 bytes, over max_block_bytes"));
  std::vector<uint8_t> ng = WritePcapng({{1.5, std::vector<uint8_t>(60, 0)}}, {1}, false, 0);
  const size_t idb = 28;  // the interface block follows the 28-byte section header
  ng[idb + 4] = 0xF0, ng[idb + 5] = 0xFF, ng[idb + 6] = 0xFF, ng[idb + 7] = 0x7F;
  EXPECT_THAT(ReadBytes(ng).status, FailsWith("byte 32: block length 2147483632"));
  ng = WritePcapng({{1.5, std::vector<uint8_t>(60, 0)}}, {1}, false, 0);
  ng[idb + 4] = 21;
  EXPECT_THAT(ReadBytes(ng).status, FailsWith("byte 32: block length 21 (a multiple of 4"));
  ng = WritePcapng({{1.5, std::vector<uint8_t>(60, 0)}}, {1}, false, 0);
  ng[idb + 24 - 4] = 28;  // the trailing length of the 24-byte interface block
  EXPECT_THAT(ReadBytes(ng).status, FailsWith("byte 48: block's trailing length differs"));
  ng = WritePcapng({{1.5, std::vector<uint8_t>(60, 0)}}, {1}, false, 0);
  ng[8] = 0x00;
  EXPECT_THAT(ReadBytes(ng).status,
              FailsWith("byte 8: section header without the byte-order magic"));
}

TEST(PacketCapture, NotesPacketBlocksThatDoNotHoldTogether) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  std::vector<Record> records = Records(Some(), 1);
  records[3].interface = 5;
  const PacketCapture c = ReadBytes(WritePcapng(records, {1}, false, 0));
  ASSERT_TRUE(c.status.ok()) << c.status.message();
  EXPECT_EQ(c.datagrams.size(), Some().size() - 1);
  ASSERT_EQ(c.problems.size(), 1u);
  EXPECT_THAT(c.problems[0], HasSubstr("packet 3 "));
  EXPECT_THAT(c.problems[0], HasSubstr("on interface 5 of 1"));
}

TEST(PacketCapture, ReadsSimplePacketBlocksWithoutTime) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  Out o{false, {}};
  Block(o, 0x0A0D0D0A, Out{false, {}}.U32(0x1A2B3C4D).U16(1).U16(0).Uint(~0ull, 8).b);
  Block(o, 1, Out{false, {}}.U16(1).U16(0).U32(0).b);
  for (const Record& r : Records(Some(), 1))
    Block(o, 3, Out{false, {}}.U32(r.frame.size()).Add(r.frame).b);
  const PacketCapture c = ReadBytes(o.b);
  ASSERT_TRUE(c.status.ok()) << c.status.message();
  ASSERT_EQ(c.datagrams.size(), Some().size());
  for (size_t i = 0; i < c.datagrams.size(); ++i) {
    EXPECT_EQ(c.datagrams[i].payload, Some()[i].payload);
    EXPECT_TRUE(std::isnan(c.datagrams[i].time_s));
  }
}

TEST(PacketCapture, OptionsNameTheFieldTheyViolate) {
  PacketCaptureOptions o;
  EXPECT_TRUE(o.Check().ok());
  o.fragment_timeout_s = NAN;
  EXPECT_THAT(o.Check(), FailsWith("fragment_timeout_s"));
  o = {};
  o.max_pending_datagrams = 0;
  EXPECT_THAT(o.Check(), FailsWith("max_pending_datagrams"));
  EXPECT_THAT(ReadBytes({1, 2, 3, 4}, o).status, FailsWith("max_pending_datagrams"));
  o = {};
  o.max_total_payload_bytes = 1000;
  if (!efase::testing::SharedDataDirIfPresent()) return;
  const PacketCapture c = ReadBytes(WritePcap(Records(Some(), 1), 1, false, false), o);
  EXPECT_THAT(c.status,
              FailsWith("max_total_payload_bytes (1000)", "3 UDP datagrams read before it"));
  EXPECT_EQ(c.datagrams.size(), 3u);
}

}  // namespace
}  // namespace efase::devices
