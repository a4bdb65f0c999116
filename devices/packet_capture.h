#pragma once

// The UDP datagrams of a packet capture: .pcap files (either byte order, microsecond or
// nanosecond timestamps) and .pcapng files (sections of either byte order; enhanced, simple and
// obsolete packet blocks; other blocks skipped). Our own reader, no libpcap; devices/NATNET.md
// describes it.
//
// Link types read: BSD loopback (0), Ethernet (1, with 802.1Q / 802.1ad VLAN tags), raw IP (101,
// 228), Linux cooked capture (113, and version 2: 276). Datagrams are IPv4 UDP; IPv4 fragments are
// reassembled; everything else (IPv6, TCP, ARP, ...) is skipped and counted. UDP checksums are not
// verified: a capture taken on the sending host has them wrong whenever the network card computes
// them.
//
// Robustness: every length is checked against the bytes there are and against the caps of
// PacketCaptureOptions before anything is allocated for it; fragments wait in bounded memory.
// A structural error (a truncated file, a corrupt block length) stops the reading; the datagrams
// read before it are kept and the error says how many there are. A malformed packet inside a
// sound file only skips that packet, noted in `problems`.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <istream>
#include <string>
#include <vector>

#include "base/status.h"

namespace efase::devices {

using Ipv4Address = std::array<uint8_t, 4>;  // a.b.c.d in order

// "192.168.0.106".
std::string FormatIpv4(const Ipv4Address& address);

// One UDP datagram over IPv4, as captured.
struct UdpDatagram {
  // Capture time, seconds since 1970-01-01 UTC (the file's clock); NaN for a simple packet block,
  // which has none. A reassembled datagram has the time of its last fragment.
  double time_s = NAN;
  Ipv4Address src_address{};
  uint16_t src_port = 0;
  Ipv4Address dst_address{};
  uint16_t dst_port = 0;
  std::vector<uint8_t> payload;  // the UDP payload (its length from the UDP header)
};

enum class CaptureFormat { kPcap, kPcapng };

struct PacketCaptureOptions {
  // The largest pcap record or pcapng block taken, bytes (default 16 MiB): a larger length is
  // taken for corruption.
  size_t max_block_bytes = size_t{16} << 20;
  // The payload bytes of all datagrams kept, at most (default 1 GiB); reading stops past it.
  size_t max_total_payload_bytes = size_t{1} << 30;
  // Datagrams whose fragments are still arriving, at most this many (default 64) holding at most
  // this many bytes (default 4 MiB); the oldest is dropped to make room (a problem).
  size_t max_pending_datagrams = 64;
  size_t max_pending_bytes = size_t{4} << 20;
  // A datagram not complete this long after its first fragment is dropped, s (default 30, as
  // Linux's ipfrag_time).
  double fragment_timeout_s = 30;

  // Errors name the field: a cap of 0, a timeout not finite and positive.
  Status Check() const;
};

// What a capture holds.
struct PacketCapture {
  CaptureFormat format = CaptureFormat::kPcap;
  std::vector<UdpDatagram> datagrams;  // in file order
  int64_t packets = 0;                 // link-layer packets read
  int64_t skipped_packets = 0;         // packets that gave no datagram of their own
  // Packets or fragments skipped for a reason worth telling (malformed, cut by the snapshot
  // length, a link type not read, fragments that never completed), one line each naming the
  // packet; at most kMaxProblems lines, the last one counting the rest.
  std::vector<std::string> problems;
  // Ok when the whole file was read; else why reading stopped: the file name, the byte offset,
  // what was expected and the count of datagrams read before it (those are in `datagrams`).
  Status status;
};

inline constexpr size_t kMaxProblems = 100;

// Reads a whole capture from `in`; `name` prefixes the messages. Bad options: status says so and
// nothing is read. Never throws for bad input.
PacketCapture ReadPacketCapture(std::istream& in,
                                const std::string& name,
                                const PacketCaptureOptions& options = {});

// Opens `path` (a file that cannot be opened: status says so) and reads it.
PacketCapture ReadPacketCaptureFile(const std::filesystem::path& path,
                                    const PacketCaptureOptions& options = {});

}  // namespace efase::devices
