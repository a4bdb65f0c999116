#include "devices/packet_capture.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <list>
#include <optional>
#include <span>
#include <utility>

namespace efase::devices {
namespace {

// pcap: the magic of the global header as read in the file's byte order (libpcap's
// savefile.c documents the two; the nanosecond one is 0xA1B23C4D).
constexpr uint32_t kPcapMicroseconds = 0xA1B2C3D4;
constexpr uint32_t kPcapNanoseconds = 0xA1B23C4D;
constexpr size_t kPcapHeaderBytes = 24;
constexpr size_t kPcapRecordBytes = 16;

// pcapng (draft-ietf-opsawg-pcapng): block types and the section header's byte-order magic.
constexpr uint32_t kSectionHeaderBlock = 0x0A0D0D0A;
constexpr uint32_t kByteOrderMagic = 0x1A2B3C4D;
constexpr uint32_t kInterfaceBlock = 1;
constexpr uint32_t kObsoletePacketBlock = 2;
constexpr uint32_t kSimplePacketBlock = 3;
constexpr uint32_t kEnhancedPacketBlock = 6;
constexpr uint16_t kOptionEnd = 0;
constexpr uint16_t kOptionTsResolution = 9;
constexpr uint16_t kOptionTsOffset = 14;

// Link types (tcpdump.org/linktypes.html).
constexpr int kLinkNull = 0;
constexpr int kLinkEthernet = 1;
constexpr int kLinkRaw = 101;
constexpr int kLinkLinuxSll = 113;
constexpr int kLinkIpv4 = 228;
constexpr int kLinkLinuxSll2 = 276;

constexpr uint16_t kEtherIpv4 = 0x0800;
constexpr uint8_t kProtocolUdp = 17;
constexpr size_t kMaxIpv4Bytes = 65535;

uint16_t Get16(const uint8_t* p, bool big) {
  return big ? static_cast<uint16_t>(p[0] << 8 | p[1]) : static_cast<uint16_t>(p[1] << 8 | p[0]);
}
uint32_t Get32(const uint8_t* p, bool big) {
  const uint32_t hi = Get16(big ? p : p + 2, big), lo = Get16(big ? p + 2 : p, big);
  return hi << 16 | lo;
}
uint64_t Get64(const uint8_t* p, bool big) {
  const uint64_t hi = Get32(big ? p : p + 4, big), lo = Get32(big ? p + 4 : p, big);
  return hi << 32 | lo;
}
// Network byte order.
uint16_t Net16(const uint8_t* p) { return Get16(p, true); }

size_t Pad4(size_t n) { return (n + 3) & ~size_t{3}; }

// The file, read in pieces, with the offset of what was read.
class Source {
 public:
  explicit Source(std::istream& in) : in_(in) {}
  // Reads up to `n` bytes into `out` (resized to what was read); returns that count. Reads in
  // pieces, so that a length field claiming more than the file holds costs no more memory than
  // the file.
  size_t Read(size_t n, std::vector<uint8_t>& out) {
    constexpr size_t kPiece = size_t{64} << 10;
    out.clear();
    while (out.size() < n && in_) {
      const size_t at = out.size(), want = std::min(kPiece, n - at);
      out.resize(at + want);
      in_.read(reinterpret_cast<char*>(out.data() + at), static_cast<std::streamsize>(want));
      out.resize(at + static_cast<size_t>(in_.gcount()));
    }
    offset_ += out.size();
    return out.size();
  }
  uint64_t offset() const { return offset_; }

 private:
  std::istream& in_;
  uint64_t offset_ = 0;
};

// Where a packet is, for messages.
struct PacketRef {
  int64_t index = 0;    // from 0, in file order
  uint64_t offset = 0;  // file offset of its record or block
  std::string Name() const {
    return "packet " + std::to_string(index) + " (byte " + std::to_string(offset) + ")";
  }
};

// The IPv4 header fields the reader uses.
struct Ipv4Header {
  Ipv4Address src{}, dst{};
  uint16_t id = 0;
  uint8_t protocol = 0;
  bool more_fragments = false;
  size_t fragment_offset = 0;  // bytes
};

// The fragments of one IPv4 datagram.
struct Pending {
  Ipv4Header ip;
  double first_time_s = 0;
  PacketRef first;
  std::vector<std::pair<size_t, std::vector<uint8_t>>> pieces;  // offset, bytes
  std::optional<size_t> total;                                  // known from the last fragment
  size_t bytes = 0;
};

// Turns link-layer packets into datagrams, reassembling fragments.
class Datagrams {
 public:
  Datagrams(const PacketCaptureOptions& options, PacketCapture& out)
      : options_(options), out_(out) {}

  void Packet(int link_type, double time_s, std::span<const uint8_t> frame, const PacketRef& ref);
  // Notes the fragments still waiting at the end of the file.
  void Finish();
  void Problem(const std::string& line);
  // Set when the payload cap is reached: reading stops.
  const std::optional<std::string>& stop() const { return stop_; }

 private:
  void Ipv4(std::span<const uint8_t> packet, double time_s, const PacketRef& ref);
  void Fragment(const Ipv4Header& ip,
                std::span<const uint8_t> payload,
                double time_s,
                const PacketRef& ref);
  void Reassemble(std::list<Pending>::iterator it, double time_s, const PacketRef& ref);
  void Udp(const Ipv4Header& ip,
           std::span<const uint8_t> payload,
           double time_s,
           const PacketRef& ref);
  void Drop(std::list<Pending>::iterator it, const std::string& why);
  void Expire(double time_s);

  const PacketCaptureOptions& options_;
  PacketCapture& out_;
  std::list<Pending> pending_;
  size_t pending_bytes_ = 0;
  size_t payload_bytes_ = 0;
  size_t unlisted_ = 0;
  std::optional<std::string> stop_;
};

void Datagrams::Problem(const std::string& line) {
  if (out_.problems.size() + 1 < kMaxProblems) {
    out_.problems.push_back(line);
  } else {
    ++unlisted_;  // the last line counts them
  }
}

bool KnownLinkType(int t) {
  return t == kLinkNull || t == kLinkEthernet || t == kLinkRaw || t == kLinkIpv4 ||
         t == kLinkLinuxSll || t == kLinkLinuxSll2;
}

std::string LinkTypeProblem(int link_type) {
  return "link type " + std::to_string(link_type) +
         " is not read (0 BSD loopback, 1 Ethernet, 101 and 228 raw IP, 113 and 276 Linux "
         "cooked); its packets are skipped";
}

// The IP packet inside a link-layer frame, or an empty span when the frame holds something else
// (`is_ipv4` false) or is too short.
std::span<const uint8_t> LinkPayload(int link_type, std::span<const uint8_t> f, bool& is_ipv4) {
  is_ipv4 = false;
  size_t start = 0;
  uint16_t ether_type = 0;
  if (link_type == kLinkNull) {
    // The address family in the capturing host's byte order: AF_INET is 2 everywhere.
    if (f.size() < 4) return {};
    is_ipv4 = Get32(f.data(), false) == 2 || Get32(f.data(), true) == 2;
    return is_ipv4 ? f.subspan(4) : std::span<const uint8_t>();
  }
  if (link_type == kLinkRaw || link_type == kLinkIpv4) {
    is_ipv4 = !f.empty() && f[0] >> 4 == 4;
    return f;
  }
  if (link_type == kLinkEthernet) {
    start = 14;
    if (f.size() < start) return {};
    ether_type = Net16(&f[12]);
    // 802.1Q, 802.1ad and the older QinQ tag: 2 bytes of tag control, then the next type.
    while ((ether_type == 0x8100 || ether_type == 0x88A8 || ether_type == 0x9100) &&
           f.size() >= start + 4) {
      ether_type = Net16(&f[start + 2]);
      start += 4;
    }
  } else if (link_type == kLinkLinuxSll) {
    start = 16;
    if (f.size() < start) return {};
    ether_type = Net16(&f[14]);
  } else if (link_type == kLinkLinuxSll2) {
    start = 20;
    if (f.size() < start) return {};
    ether_type = Net16(&f[0]);
  }
  is_ipv4 = ether_type == kEtherIpv4;
  return is_ipv4 ? f.subspan(start) : std::span<const uint8_t>();
}

void Datagrams::Packet(int link_type,
                       double time_s,
                       std::span<const uint8_t> frame,
                       const PacketRef& ref) {
  ++out_.packets;
  if (std::isfinite(time_s)) Expire(time_s);
  bool is_ipv4 = false;
  const std::span<const uint8_t> ip = LinkPayload(link_type, frame, is_ipv4);
  if (!is_ipv4) {
    ++out_.skipped_packets;
    return;
  }
  Ipv4(ip, time_s, ref);
}

void Datagrams::Ipv4(std::span<const uint8_t> p, double time_s, const PacketRef& ref) {
  const size_t header_bytes = p.size() >= 1 ? size_t{p[0] & 0x0Fu} * 4 : 0;
  if (p.size() < 20 || header_bytes < 20 || p.size() < header_bytes) {
    ++out_.skipped_packets;
    Problem(ref.Name() + ": IPv4 header cut short (" + std::to_string(p.size()) + " bytes)");
    return;
  }
  const size_t total = Net16(&p[2]);
  if (total < header_bytes || total > p.size()) {
    ++out_.skipped_packets;
    Problem(ref.Name() + ": IPv4 total length " + std::to_string(total) + ", " +
            std::to_string(p.size()) + " bytes captured" +
            (total > p.size() ? " (cut by the snapshot length?)" : ""));
    return;
  }
  Ipv4Header ip;
  ip.id = Net16(&p[4]);
  const uint16_t fragment = Net16(&p[6]);
  ip.more_fragments = (fragment & 0x2000) != 0;
  ip.fragment_offset = size_t{fragment & 0x1FFFu} * 8;
  ip.protocol = p[9];
  std::copy_n(&p[12], 4, ip.src.begin());
  std::copy_n(&p[16], 4, ip.dst.begin());
  if (ip.protocol != kProtocolUdp) {
    ++out_.skipped_packets;
    return;
  }
  // The bytes past the total length are link padding (Ethernet's 60-byte minimum) or a trailer.
  const std::span<const uint8_t> payload = p.subspan(header_bytes, total - header_bytes);
  if (ip.more_fragments || ip.fragment_offset > 0) {
    Fragment(ip, payload, time_s, ref);
  } else {
    Udp(ip, payload, time_s, ref);
  }
}

void Datagrams::Udp(const Ipv4Header& ip,
                    std::span<const uint8_t> payload,
                    double time_s,
                    const PacketRef& ref) {
  const size_t length = payload.size() >= 8 ? Net16(&payload[4]) : 0;
  if (payload.size() < 8 || length < 8 || length > payload.size()) {
    ++out_.skipped_packets;
    Problem(ref.Name() + ": UDP length " + std::to_string(length) + " in " +
            std::to_string(payload.size()) + " bytes of IPv4 payload");
    return;
  }
  if (payload_bytes_ + length - 8 > options_.max_total_payload_bytes) {
    stop_ = "the datagrams' payload passes max_total_payload_bytes (" +
            std::to_string(options_.max_total_payload_bytes) + ")";
    return;
  }
  payload_bytes_ += length - 8;
  UdpDatagram& d = out_.datagrams.emplace_back();
  d.time_s = time_s;
  d.src_address = ip.src;
  d.dst_address = ip.dst;
  d.src_port = Net16(&payload[0]);
  d.dst_port = Net16(&payload[2]);
  d.payload.assign(payload.begin() + 8, payload.begin() + static_cast<std::ptrdiff_t>(length));
}

void Datagrams::Fragment(const Ipv4Header& ip,
                         std::span<const uint8_t> payload,
                         double time_s,
                         const PacketRef& ref) {
  ++out_.skipped_packets;  // counted back when its datagram completes
  const size_t end = ip.fragment_offset + payload.size();
  if (end > kMaxIpv4Bytes || (ip.more_fragments && payload.size() % 8 != 0)) {
    Problem(ref.Name() + ": IPv4 fragment of datagram " + std::to_string(ip.id) + " at offset " +
            std::to_string(ip.fragment_offset) + " with " + std::to_string(payload.size()) +
            " bytes is not a valid fragment");
    return;
  }
  auto it = std::find_if(pending_.begin(), pending_.end(), [&](const Pending& p) {
    return p.ip.id == ip.id && p.ip.src == ip.src && p.ip.dst == ip.dst;
  });
  if (it != pending_.end() && it->bytes + payload.size() > kMaxIpv4Bytes) {
    Drop(it, "its fragments hold more bytes than an IPv4 datagram can");
    return;
  }
  if (payload.size() > options_.max_pending_bytes) {
    Problem(ref.Name() + ": IPv4 fragment larger than max_pending_bytes");
    return;
  }
  if (it == pending_.end()) {
    while (pending_.size() >= options_.max_pending_datagrams) {
      Drop(pending_.begin(), "dropped to make room for newer fragments");
    }
    it = pending_.insert(pending_.end(), Pending{ip, time_s, ref, {}, std::nullopt, 0});
  }
  // The oldest other datagrams make room for these bytes; the list keeps `it` valid.
  while (pending_bytes_ + payload.size() > options_.max_pending_bytes && pending_.begin() != it) {
    Drop(pending_.begin(), "dropped to make room for newer fragments");
  }
  it->pieces.emplace_back(ip.fragment_offset, std::vector<uint8_t>(payload.begin(), payload.end()));
  it->bytes += payload.size();
  pending_bytes_ += payload.size();
  if (!ip.more_fragments) it->total = end;
  Reassemble(it, time_s, ref);
}

// Emits the datagram when its fragments cover it exactly; drops it when they overlap.
void Datagrams::Reassemble(std::list<Pending>::iterator it, double time_s, const PacketRef& ref) {
  if (!it->total || it->bytes < *it->total) return;
  std::sort(it->pieces.begin(), it->pieces.end(), [](const auto& a, const auto& b) {
    return a.first < b.first;
  });
  std::vector<uint8_t> whole;
  whole.reserve(*it->total);
  for (const auto& [offset, bytes] : it->pieces) {
    if (offset != whole.size()) {
      Drop(it, "its fragments overlap or pass the last one's end");
      return;
    }
    whole.insert(whole.end(), bytes.begin(), bytes.end());
  }
  if (whole.size() != *it->total) {
    Drop(it, "its fragments pass the last one's end");
    return;
  }
  const Ipv4Header ip = it->ip;
  pending_bytes_ -= it->bytes;
  --out_.skipped_packets;  // the fragment completing it gives the datagram
  pending_.erase(it);
  Udp(ip, whole, time_s, ref);
}

void Datagrams::Drop(std::list<Pending>::iterator it, const std::string& why) {
  Problem(it->first.Name() + ": IPv4 datagram " + std::to_string(it->ip.id) + " from " +
          FormatIpv4(it->ip.src) + " to " + FormatIpv4(it->ip.dst) + ", " +
          std::to_string(it->pieces.size()) + " fragments holding " + std::to_string(it->bytes) +
          " bytes: " + why);
  pending_bytes_ -= it->bytes;
  pending_.erase(it);
}

void Datagrams::Expire(double time_s) {
  while (true) {
    const auto it = std::find_if(pending_.begin(), pending_.end(), [&](const Pending& p) {
      return time_s - p.first_time_s > options_.fragment_timeout_s;
    });
    if (it == pending_.end()) return;
    Drop(it, "incomplete after " + std::to_string(options_.fragment_timeout_s) + " s");
  }
}

void Datagrams::Finish() {
  while (!pending_.empty()) Drop(pending_.begin(), "incomplete at the end of the file");
  if (unlisted_ > 0) out_.problems.push_back(std::to_string(unlisted_) + " more problems");
}

// Reading stops: the error names the file, the byte, and what was read before it.
Status Stop(const std::string& name, uint64_t at, const std::string& what, const PacketCapture& c) {
  return Status::Error(name + ": byte " + std::to_string(at) + ": " + what + "; " +
                       std::to_string(c.datagrams.size()) + " UDP datagrams read before it");
}

// ---- pcap ----

// `head` holds the global header's first 4 bytes.
Status ReadPcap(Source& src,
                const std::vector<uint8_t>& head,
                const std::string& name,
                const PacketCaptureOptions& options,
                Datagrams& datagrams,
                PacketCapture& out) {
  const bool big =
      Get32(head.data(), true) == kPcapMicroseconds || Get32(head.data(), true) == kPcapNanoseconds;
  const double units = Get32(head.data(), big) == kPcapNanoseconds ? 1e9 : 1e6;
  std::vector<uint8_t> rest, data;
  if (src.Read(kPcapHeaderBytes - 4, rest) < kPcapHeaderBytes - 4) {
    return Stop(name, src.offset(), "truncated pcap header: needs 24 bytes", out);
  }
  if (Get16(&rest[0], big) != 2) {
    return Stop(
        name, 4, "pcap version " + std::to_string(Get16(&rest[0], big)) + ", expected 2", out);
  }
  const int link_type = static_cast<int>(Get32(&rest[16], big) & 0xFFFF);
  if (!KnownLinkType(link_type)) datagrams.Problem(LinkTypeProblem(link_type));
  for (int64_t index = 0;; ++index) {
    const uint64_t at = src.offset();
    const size_t got = src.Read(kPcapRecordBytes, rest);
    if (got == 0) return Status::Ok();
    if (got < kPcapRecordBytes) {
      return Stop(name,
                  at,
                  "truncated record header: needs 16 bytes, " + std::to_string(got) + " left",
                  out);
    }
    const uint32_t captured = Get32(&rest[8], big);
    if (captured > options.max_block_bytes) {
      return Stop(name,
                  at + 8,
                  "record of " + std::to_string(captured) +
                      " bytes, over max_block_bytes; a corrupt length?",
                  out);
    }
    if (src.Read(captured, data) < captured) {
      return Stop(name,
                  at,
                  "truncated record: needs " + std::to_string(captured) + " bytes, " +
                      std::to_string(data.size()) + " left",
                  out);
    }
    const double time_s = Get32(&rest[0], big) + Get32(&rest[4], big) / units;
    datagrams.Packet(link_type, time_s, data, PacketRef{index, at});
    if (datagrams.stop()) return Stop(name, at, *datagrams.stop(), out);
  }
}

// ---- pcapng ----

struct Interface {
  int link_type = 0;
  uint32_t snap_length = 0;
  uint64_t units_per_second = 1000000;  // if_tsresol; microseconds by default
  int64_t offset_s = 0;                 // if_tsoffset
  bool noted = false;                   // a link type not read was noted once
};

class PcapngReader {
 public:
  PcapngReader(Source& src,
               const std::string& name,
               const PacketCaptureOptions& options,
               Datagrams& datagrams,
               PacketCapture& out)
      : src_(src), name_(name), options_(options), datagrams_(datagrams), out_(out) {}

  // `head` holds the first block's type.
  Status Run(std::vector<uint8_t> head);

 private:
  Status Block(uint32_t type, std::span<const uint8_t> body, uint64_t at);
  Status Section(std::span<const uint8_t> body, uint64_t at);
  Status InterfaceBlock(std::span<const uint8_t> body, uint64_t at);
  void PacketBlock(uint32_t type, std::span<const uint8_t> body, uint64_t at);
  Status Fail(uint64_t at, const std::string& what) const { return Stop(name_, at, what, out_); }

  Source& src_;
  const std::string& name_;
  const PacketCaptureOptions& options_;
  Datagrams& datagrams_;
  PacketCapture& out_;
  bool big_ = false;
  std::vector<Interface> interfaces_;
  int64_t packets_ = 0;
};

Status PcapngReader::Run(std::vector<uint8_t> head) {
  std::vector<uint8_t> rest, block;
  for (uint64_t at = 0;; at = src_.offset()) {
    if (at > 0 && src_.Read(4, head) == 0) return Status::Ok();
    const uint32_t type_raw = head.size() == 4 ? Get32(head.data(), false) : 0;
    const size_t lead = type_raw == kSectionHeaderBlock ? 8 : 4;  // a section: its magic too
    if (head.size() < 4 || src_.Read(lead, rest) < lead) {
      return Fail(at, "truncated block header: needs " + std::to_string(4 + lead) + " bytes");
    }
    if (type_raw == kSectionHeaderBlock) {
      if (Get32(&rest[4], false) != kByteOrderMagic && Get32(&rest[4], true) != kByteOrderMagic) {
        return Fail(at + 8, "section header without the byte-order magic 1A2B3C4D");
      }
      big_ = Get32(&rest[4], true) == kByteOrderMagic;
    }
    const uint32_t type = Get32(head.data(), big_);
    const uint32_t length = Get32(&rest[0], big_);
    if (length < 12 + (lead - 4) || length % 4 != 0 || length > options_.max_block_bytes) {
      return Fail(at + 4,
                  "block length " + std::to_string(length) +
                      " (a multiple of 4, at least 12, at most max_block_bytes)");
    }
    block.assign(rest.begin() + 4, rest.end());  // the section's magic belongs to its body
    const size_t left = length - 4 - lead;
    if (src_.Read(left, rest) < left) {
      return Fail(at,
                  "truncated block of " + std::to_string(length) +
                      " bytes: " + std::to_string(rest.size() + 4 + lead) + " there");
    }
    block.insert(block.end(), rest.begin(), rest.end() - 4);
    if (Get32(&*(rest.end() - 4), big_) != length) {
      return Fail(at + length - 4,
                  "block's trailing length differs from its leading " + std::to_string(length));
    }
    EFASE_RETURN_IF_ERROR(Block(type, block, at));
    if (datagrams_.stop()) return Fail(at, *datagrams_.stop());
  }
}

Status PcapngReader::Block(uint32_t type, std::span<const uint8_t> body, uint64_t at) {
  switch (type) {
    case kSectionHeaderBlock:
      return Section(body, at);
    case kInterfaceBlock:
      return InterfaceBlock(body, at);
    case kEnhancedPacketBlock:
    case kSimplePacketBlock:
    case kObsoletePacketBlock:
      PacketBlock(type, body, at);
      return Status::Ok();
    default:
      return Status::Ok();  // name resolution, statistics, journal, custom: not needed
  }
}

Status PcapngReader::Section(std::span<const uint8_t> body, uint64_t at) {
  if (body.size() < 16) return Fail(at, "section header block shorter than 28 bytes");
  if (Get16(&body[4], big_) != 1) {
    return Fail(at + 12,
                "pcapng major version " + std::to_string(Get16(&body[4], big_)) + ", expected 1");
  }
  interfaces_.clear();  // interface ids count from 0 in each section
  return Status::Ok();
}

Status PcapngReader::InterfaceBlock(std::span<const uint8_t> body, uint64_t at) {
  if (body.size() < 8) return Fail(at, "interface description block shorter than 20 bytes");
  Interface& i = interfaces_.emplace_back();
  i.link_type = Get16(&body[0], big_);
  i.snap_length = Get32(&body[4], big_);
  for (size_t o = 8; o + 4 <= body.size();) {
    const uint16_t code = Get16(&body[o], big_), length = Get16(&body[o + 2], big_);
    if (code == kOptionEnd) break;
    if (o + 4 + length > body.size()) {
      return Fail(at + 8 + o,
                  "interface option " + std::to_string(code) + " of " + std::to_string(length) +
                      " bytes runs past its block");
    }
    const uint8_t* value = &body[o + 4];
    if (code == kOptionTsResolution && length >= 1) {
      const int exponent = value[0] & 0x7F;
      if ((value[0] & 0x80 ? exponent > 63 : exponent > 19)) {
        return Fail(at + 12 + o, "if_tsresol " + std::to_string(value[0]) + " is too fine");
      }
      uint64_t units = 1;
      for (int e = 0; e < exponent; ++e) units *= (value[0] & 0x80) ? 2 : 10;
      i.units_per_second = units;
    } else if (code == kOptionTsOffset && length >= 8) {
      i.offset_s = static_cast<int64_t>(Get64(value, big_));
    }
    o += 4 + Pad4(length);
  }
  return Status::Ok();
}

// A packet block's interface, time and captured bytes; a block that does not hold together is
// a problem and is skipped (the file's framing is intact, reading goes on).
void PcapngReader::PacketBlock(uint32_t type, std::span<const uint8_t> body, uint64_t at) {
  const PacketRef ref{packets_++, at};
  const size_t fixed = type == kSimplePacketBlock ? 4 : 20;
  size_t interface = 0, captured = 0;
  uint64_t ticks = 0;
  if (body.size() >= fixed && type == kSimplePacketBlock) {
    captured = std::min<size_t>(Get32(&body[0], big_), body.size() - 4);
  } else if (body.size() >= fixed) {
    const bool obsolete = type == kObsoletePacketBlock;
    interface = obsolete ? Get16(&body[0], big_) : Get32(&body[0], big_);
    ticks = uint64_t{Get32(&body[4], big_)} << 32 | Get32(&body[8], big_);
    captured = Get32(&body[12], big_);
  }
  if (body.size() < fixed || captured > body.size() - fixed || interface >= interfaces_.size()) {
    ++out_.packets;
    ++out_.skipped_packets;
    datagrams_.Problem(ref.Name() + ": packet block with " + std::to_string(captured) +
                       " captured bytes in a body of " + std::to_string(body.size()) +
                       " on interface " + std::to_string(interface) + " of " +
                       std::to_string(interfaces_.size()));
    return;
  }
  Interface& i = interfaces_[interface];
  if (type == kSimplePacketBlock && i.snap_length > 0)
    captured = std::min<size_t>(captured, i.snap_length);
  if (!KnownLinkType(i.link_type) && !i.noted) {
    i.noted = true;
    datagrams_.Problem(ref.Name() + ": interface " + std::to_string(interface) + ": " +
                       LinkTypeProblem(i.link_type));
  }
  const double time_s = type == kSimplePacketBlock
                            ? NAN
                            : static_cast<double>(ticks / i.units_per_second) +
                                  static_cast<double>(ticks % i.units_per_second) /
                                      static_cast<double>(i.units_per_second) +
                                  static_cast<double>(i.offset_s);
  datagrams_.Packet(i.link_type, time_s, body.subspan(fixed, captured), ref);
}

PacketCapture Read(std::istream& in, const std::string& name, const PacketCaptureOptions& options) {
  PacketCapture out;
  out.status = options.Check();
  if (!out.status.ok()) return out;
  Source src(in);
  std::vector<uint8_t> head;
  if (src.Read(4, head) < 4) {
    out.status = Status::Error(name + ": not a capture: fewer than 4 bytes");
    return out;
  }
  Datagrams datagrams(options, out);
  const uint32_t magic = Get32(head.data(), false);
  if (magic == kSectionHeaderBlock) {
    out.format = CaptureFormat::kPcapng;
    out.status = PcapngReader(src, name, options, datagrams, out).Run(head);
  } else if (magic == kPcapMicroseconds || magic == kPcapNanoseconds ||
             Get32(head.data(), true) == kPcapMicroseconds ||
             Get32(head.data(), true) == kPcapNanoseconds) {
    out.status = ReadPcap(src, head, name, options, datagrams, out);
  } else {
    char hex[16];
    std::snprintf(hex, sizeof hex, "%08X", Get32(head.data(), true));
    out.status = Status::Error(name + ": not a pcap or pcapng file (it starts " + hex + ")");
  }
  datagrams.Finish();
  return out;
}

}  // namespace

std::string FormatIpv4(const Ipv4Address& a) {
  return std::to_string(a[0]) + "." + std::to_string(a[1]) + "." + std::to_string(a[2]) + "." +
         std::to_string(a[3]);
}

Status PacketCaptureOptions::Check() const {
  if (max_block_bytes == 0) return Status::Error("max_block_bytes must be positive");
  if (max_total_payload_bytes == 0) {
    return Status::Error("max_total_payload_bytes must be positive");
  }
  if (max_pending_datagrams == 0) return Status::Error("max_pending_datagrams must be positive");
  if (max_pending_bytes == 0) return Status::Error("max_pending_bytes must be positive");
  if (!(std::isfinite(fragment_timeout_s) && fragment_timeout_s > 0)) {
    return Status::Error("fragment_timeout_s must be finite and positive");
  }
  return Status::Ok();
}

PacketCapture ReadPacketCapture(std::istream& in,
                                const std::string& name,
                                const PacketCaptureOptions& options) {
  return Read(in, name, options);
}

PacketCapture ReadPacketCaptureFile(const std::filesystem::path& path,
                                    const PacketCaptureOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    PacketCapture out;
    out.status = Status::Error(path.string() + ": cannot open");
    return out;
  }
  return Read(in, path.filename().string(), options);
}

}  // namespace efase::devices
