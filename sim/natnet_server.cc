#include "sim/natnet_server.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <mutex>
#include <system_error>
#include <thread>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "devices/packet_capture.h"

namespace efase::sim {
namespace {

constexpr uint16_t kServerInfo = 1, kConnect = 0, kRequestModelDef = 4, kModelDef = 5,
                   kFrameOfData = 7, kKeepAlive = 10, kEchoRequest = 12, kEchoResponse = 13;
// The frame's params word lies before the 4-byte end-of-data marker that ends a frame.
constexpr size_t kParamsFromEnd = 6;
constexpr uint8_t kModelsChangedBit = 0x02;
constexpr int kChangedFrames = 3;  // frames that carry "models changed" after a change

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

uint16_t MessageId(const std::vector<uint8_t>& p) {
  return p.size() < 2 ? 0xFFFF : static_cast<uint16_t>(p[0] | (p[1] << 8));
}

}  // namespace

struct NatNetServer::State {
  NatNetServerOptions options;
  int fd = -1;       // the command port
  int data_fd = -1;  // frames are sent from another port, as Motive's come from its data port
  int port = 0;
  std::vector<uint8_t> server_info;
  std::vector<std::vector<uint8_t>> frames;
  std::vector<double> frame_times;  // seconds after the first frame
  std::atomic<bool> stop{false};
  std::atomic<int64_t> frames_sent{0}, connects{0}, keep_alives{0};
  mutable std::mutex mu;  // guards definitions and changed_frames
  std::vector<uint8_t> definitions;
  int changed_frames = 0;
  std::thread thread;

  void Answer(const sockaddr_in& from, socklen_t length, const std::vector<uint8_t>& packet) {
    sendto(fd, packet.data(), packet.size(), 0, reinterpret_cast<const sockaddr*>(&from), length);
  }

  void SendFrame(size_t k, const sockaddr_in& client) {
    std::vector<uint8_t> packet = frames[k];
    {
      std::lock_guard<std::mutex> lock(mu);
      if (changed_frames > 0 && packet.size() >= kParamsFromEnd) {
        packet[packet.size() - kParamsFromEnd] |= kModelsChangedBit;
        --changed_frames;
      }
    }
    sendto(data_fd,
           packet.data(),
           packet.size(),
           0,
           reinterpret_cast<const sockaddr*>(&client),
           sizeof(client));
    ++frames_sent;
  }

  // Answers the client's requests; true when one came.
  bool Serve(sockaddr_in& client, bool& has_client) {
    std::vector<uint8_t> buffer(65536);
    sockaddr_in from{};
    socklen_t length = sizeof(from);
    const ssize_t n =
        recvfrom(fd, buffer.data(), buffer.size(), 0, reinterpret_cast<sockaddr*>(&from), &length);
    if (n < 2) return false;
    buffer.resize(static_cast<size_t>(n));
    const uint16_t id = MessageId(buffer);
    if (id == kConnect) {
      ++connects;
      client = from;
      has_client = true;
      Answer(from, length, server_info);
    } else if (id == kRequestModelDef) {
      std::lock_guard<std::mutex> lock(mu);
      Answer(from, length, definitions);
    } else if (id == kKeepAlive) {
      ++keep_alives;
    } else if (id == kEchoRequest && buffer.size() == 12) {
      // The one answer not from the capture: the request's timestamp back, and the server's.
      std::vector<uint8_t> echo = {kEchoResponse, 0, 16, 0};
      echo.insert(echo.end(), buffer.begin() + 4, buffer.end());
      const auto ticks = static_cast<uint64_t>(Now() * 1e7);
      for (int k = 0; k < 8; ++k) echo.push_back(static_cast<uint8_t>(ticks >> (8 * k)));
      Answer(from, length, echo);
    }
    return true;
  }

  void Run() {
    sockaddr_in client{};
    bool has_client = false;
    size_t next = 0;
    double start = 0;
    while (!stop) {
      double wait_s = 0.05;
      if (has_client) {
        if (next == 0) start = Now() - frame_times[0];
        const double due = start + frame_times[next];
        wait_s = std::max(0.0, std::min(wait_s, due - Now()));
        if (wait_s == 0) {
          if (options.skip_frames.count(static_cast<int64_t>(next)) == 0) SendFrame(next, client);
          if (++next == frames.size()) {
            if (!options.loop) has_client = false;
            next = 0;
          }
          continue;
        }
      }
      pollfd p{fd, POLLIN, 0};
      if (poll(&p, 1, static_cast<int>(std::ceil(wait_s * 1000))) > 0) {
        while (Serve(client, has_client)) {
        }
      }
    }
  }
};

Result<std::unique_ptr<NatNetServer>> NatNetServer::Start(const NatNetServerOptions& options) {
  auto s = std::make_unique<State>();
  s->options = options;
  devices::PacketCapture capture = devices::ReadPacketCaptureFile(options.capture);
  if (!capture.status.ok()) return capture.status;
  double first = NAN;
  for (devices::UdpDatagram& d : capture.datagrams) {
    const uint16_t id = MessageId(d.payload);
    if (id == kServerInfo && s->server_info.empty()) s->server_info = d.payload;
    if (id == kModelDef && s->definitions.empty()) s->definitions = d.payload;
    if (id == kFrameOfData) {
      if (std::isnan(first)) first = d.time_s;
      s->frame_times.push_back((d.time_s - first) / std::max(options.speed, 1e-3));
      s->frames.push_back(std::move(d.payload));
    }
  }
  if (s->server_info.empty() || s->definitions.empty() || s->frames.empty()) {
    return Status::Error(options.capture +
                         ": a NatNet server needs a server info, model definitions and frames");
  }
  s->fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(options.port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t length = sizeof(addr);
  if (s->fd < 0 || bind(s->fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 ||
      getsockname(s->fd, reinterpret_cast<sockaddr*>(&addr), &length) != 0) {
    const std::string why = std::system_category().message(errno);
    if (s->fd >= 0) close(s->fd);
    return Status::Error("NatNet server: cannot bind port " + std::to_string(options.port) + ": " +
                         why);
  }
  s->port = ntohs(addr.sin_port);
  s->data_fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  sockaddr_in data{};
  data.sin_family = AF_INET;
  data.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (s->data_fd < 0 ||
      bind(s->data_fd, reinterpret_cast<const sockaddr*>(&data), sizeof(data)) != 0) {
    const std::string why = std::system_category().message(errno);
    close(s->fd);
    if (s->data_fd >= 0) close(s->data_fd);
    return Status::Error("NatNet server: cannot open its data socket: " + why);
  }
  State* state = s.get();
  s->thread = std::thread([state] { state->Run(); });
  return std::unique_ptr<NatNetServer>(new NatNetServer(std::move(s)));
}

NatNetServer::NatNetServer(std::unique_ptr<State> state) : state_(std::move(state)) {}

NatNetServer::~NatNetServer() {
  state_->stop = true;
  state_->thread.join();
  close(state_->fd);
  close(state_->data_fd);
}

int NatNetServer::port() const { return state_->port; }

void NatNetServer::ReplaceDefinitions(std::vector<uint8_t> packet) {
  std::lock_guard<std::mutex> lock(state_->mu);
  state_->definitions = std::move(packet);
  state_->changed_frames = kChangedFrames;
}

std::vector<uint8_t> NatNetServer::definitions() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->definitions;
}

int64_t NatNetServer::frames_sent() const { return state_->frames_sent; }
int64_t NatNetServer::connects() const { return state_->connects; }
int64_t NatNetServer::keep_alives() const { return state_->keep_alives; }

}  // namespace efase::sim
