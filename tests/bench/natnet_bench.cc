// NatNet: decoding Motive's frames, and the latency a NatNet source adds between a packet's
// arrival and the recorder.
//
//   BM_DecodeFrame100    one NatNet 3.0 frame of 100 labelled markers decoded (frames/s)
//   BM_ReceiveFrame100   the same frame through NatNetReceiver: decoded and placed in a
//                        100-marker layout in millimetres (frames/s)
//   LiveLatency          sim::NatNetServer sends Motive 2.1's recorded frames at 240 Hz on the
//                        loopback to a natnet:// source read by a Recorder; latency_p50/p99/max_ms
//                        is the time from the datagram's receipt (StreamFrame::received_s, taken
//                        right after recv) to the recorder's on_frame
//
// The 100-marker frames are the capture's own: a real frame's labelled marker repeated with
// marker ids 1 to 100, and the model definitions' marker set given 100 names.
//
// Run: build/tests/bench/natnet_bench [--latency_seconds=N] (needs ../shared/data/natnet).

#include <algorithm>
#include <chrono>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <benchmark/benchmark.h>

#include "base/text.h"
#include "devices/marker_source.h"
#include "devices/natnet.h"
#include "devices/natnet_receiver.h"
#include "devices/packet_capture.h"
#include "ingest/recorder.h"
#include "sim/natnet_server.h"

#include "tests/bench/bench_flags.h"

namespace efase {
namespace {

namespace natnet = devices::natnet;

constexpr int kMarkers = 100;
constexpr size_t kLabelledBytes = 26;  // NatNet 3.0: id, x y z, size, params, residual
constexpr size_t kSuffixBytes = 54;    // plates, devices, timecode, timestamps, params, end

double g_latency_s = 10;

std::string CapturePath() {
  const char* shared = std::getenv("EFASE_SHARED_DATA");
  return std::string(shared ? shared : "../shared/data") + "/natnet/motive-2.1/traffic.pcapng";
}

void SetPayloadLength(std::vector<uint8_t>& p) {
  const size_t n = p.size() - natnet::kHeaderBytes;
  p[2] = static_cast<uint8_t>(n);
  p[3] = static_cast<uint8_t>(n >> 8);
}

// The capture's first frame and model definitions grown to kMarkers markers of the rigid body.
struct Packets {
  std::vector<uint8_t> frame, definitions;
};

Packets HundredMarkers() {
  Packets out;
  devices::PacketCapture c = devices::ReadPacketCaptureFile(CapturePath());
  for (const devices::UdpDatagram& d : c.datagrams) {
    if (d.payload.size() < 2) continue;
    if (d.payload[0] == 7 && out.frame.empty()) out.frame = d.payload;
    if (d.payload[0] == 5 && out.definitions.empty()) out.definitions = d.payload;
  }
  if (out.frame.empty() || out.definitions.empty()) return {};
  // Labelled markers: 6 of 26 bytes before the suffix, their count before them.
  std::vector<uint8_t>& f = out.frame;
  const size_t end = f.size() - kSuffixBytes, start = end - 6 * kLabelledBytes;
  const std::vector<uint8_t> one(f.begin() + static_cast<ptrdiff_t>(start),
                                 f.begin() + static_cast<ptrdiff_t>(start + kLabelledBytes));
  std::vector<uint8_t> section;
  for (int k = 1; k <= kMarkers; ++k) {
    std::vector<uint8_t> m = one;
    const uint32_t id = (2u << 16) | static_cast<uint32_t>(k);
    std::memcpy(m.data(), &id, 4);
    section.insert(section.end(), m.begin(), m.end());
  }
  const uint32_t count = kMarkers;
  std::memcpy(&f[start - 4], &count, 4);
  f.erase(f.begin() + static_cast<ptrdiff_t>(start), f.begin() + static_cast<ptrdiff_t>(end));
  f.insert(f.begin() + static_cast<ptrdiff_t>(start), section.begin(), section.end());
  SetPayloadLength(f);
  // The marker set "RaceQuad": 100 names instead of 5.
  std::vector<uint8_t>& d = out.definitions;
  const std::string set("RaceQuad\0\x05\0\0\0", 13);
  auto at = std::search(d.begin(), d.end(), set.begin(), set.end());
  if (at == d.end()) return {};
  const size_t count_at = static_cast<size_t>(at - d.begin()) + 9;
  std::memcpy(&d[count_at], &count, 4);
  auto names_end = d.begin() + static_cast<ptrdiff_t>(count_at + 4);
  for (int k = 0; k < 5; ++k) names_end = std::find(names_end, d.end(), 0) + 1;
  std::string names;
  for (int k = 1; k <= kMarkers; ++k) names += "M" + std::to_string(k) + std::string(1, '\0');
  const size_t names_at = count_at + 4;
  d.erase(d.begin() + static_cast<ptrdiff_t>(names_at), names_end);
  d.insert(d.begin() + static_cast<ptrdiff_t>(names_at), names.begin(), names.end());
  SetPayloadLength(d);
  return out;
}

const natnet::Version kV3{3, 0, 0, 0};

void BM_DecodeFrame100(benchmark::State& state) {
  const Packets p = HundredMarkers();
  Result<natnet::FrameOfData> check = natnet::DecodeFrameOfData(p.frame, kV3);
  if (p.frame.empty() || !check.ok() || check->labeled_markers.size() != kMarkers) {
    state.SkipWithError(check.ok() ? "no capture" : check.message().c_str());
    return;
  }
  for (auto _ : state) {
    Result<natnet::FrameOfData> f = natnet::DecodeFrameOfData(p.frame, kV3);
    benchmark::DoNotOptimize(f);
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["bytes"] = static_cast<double>(p.frame.size());
}
BENCHMARK(BM_DecodeFrame100);

void BM_ReceiveFrame100(benchmark::State& state) {
  const Packets p = HundredMarkers();
  devices::NatNetReceiver r(kV3);
  if (p.frame.empty() || !r.Accept(p.definitions, 0).problem.empty() ||
      r.layout().size() != kMarkers) {
    state.SkipWithError("the 100-marker definitions did not give 100 markers");
    return;
  }
  // Each frame the next one (a frame number repeated is dropped as a late datagram).
  std::vector<uint8_t> frame = p.frame;
  int32_t number = 0;
  std::memcpy(&number, &frame[natnet::kHeaderBytes], 4);
  for (auto _ : state) {
    ++number;
    std::memcpy(&frame[natnet::kHeaderBytes], &number, 4);
    devices::NatNetReceiver::Update u = r.Accept(frame, 0);
    if (!u.frame) {
      state.SkipWithError("a frame was not placed");
      break;
    }
    benchmark::DoNotOptimize(u);
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ReceiveFrame100);

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
}

void LiveLatency(benchmark::State& state) {
  sim::NatNetServerOptions so;
  so.capture = CapturePath();
  so.speed = 2;  // 240 Hz
  Result<std::unique_ptr<sim::NatNetServer>> server = sim::NatNetServer::Start(so);
  if (!server.ok()) {
    state.SkipWithError(server.message().c_str());
    return;
  }
  devices::MarkerSourceOptions o =
      devices::SourceOptionsFor("natnet://127.0.0.1:" + std::to_string((*server)->port())).value();
  o.multicast_group.clear();
  std::unique_ptr<devices::MarkerSource> source = devices::CreateMarkerSource(o).value();
  std::mutex mu;
  std::vector<double> latency_ms;
  ingest::RecorderOptions ro;
  ro.on_frame = [&](const devices::StreamFrame& f) {
    const double now =
        std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    std::lock_guard<std::mutex> lock(mu);
    latency_ms.push_back((now - f.received_s) * 1000);
  };
  for (auto _ : state) {
    auto recorder = ingest::Recorder::Create(*source, ro).value();
    std::this_thread::sleep_for(std::chrono::duration<double>(g_latency_s));
  }
  std::lock_guard<std::mutex> lock(mu);
  state.counters["frames"] = static_cast<double>(latency_ms.size());
  state.counters["latency_p50_ms"] = Percentile(latency_ms, 0.5);
  state.counters["latency_p99_ms"] = Percentile(latency_ms, 0.99);
  state.counters["latency_max_ms"] = Percentile(latency_ms, 1.0);
  state.counters["rate_hz"] = static_cast<double>(latency_ms.size()) / g_latency_s;
  state.counters["lost_frames"] = static_cast<double>(source->status().frames_lost);
}
BENCHMARK(LiveLatency)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);

}  // namespace
}  // namespace efase

int main(int argc, char** argv) {
  efase::g_latency_s =
      efase::DurationFlag(argc, argv, "latency_seconds", "EFASE_NATNET_BENCH_SECONDS", 10);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  return 0;
}
