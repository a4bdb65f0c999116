// efase stream decode: a vendor stream's packets as text or JSON: one packet, or every UDP
// datagram of a packet capture.

#include <cmath>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/commands.h"
#include "base/text.h"
#include "devices/natnet.h"
#include "devices/natnet_receiver.h"
#include "devices/packet_capture.h"

namespace efase::app {
namespace {

using nlohmann::json;
namespace natnet = devices::natnet;

struct DecodeArgs {
  std::string protocol;
  std::string version;
  std::string file;
  bool json = false;
};

json Xyz(const std::array<float, 3>& m) {
  json out = json::array();
  for (float v : m) out.push_back(std::isfinite(v) ? json(v * 1000.0) : json(nullptr));
  return out;
}

json ServerJson(const natnet::ServerInfo& s) {
  return {{"app", s.app_name},
          {"app_version", s.app_version.ToString()},
          {"natnet_version", s.natnet_version.ToString()}};
}

json FrameJson(const natnet::FrameOfData& f, const devices::NatNetReceiver& names) {
  json labelled = json::array();
  for (const natnet::LabeledMarker& m : f.labeled_markers) {
    labelled.push_back({{"id", m.id},
                        {"model", m.model_id()},
                        {"marker", m.marker_id()},
                        {"name", names.LabelledName(m.id)},
                        {"xyz", Xyz(m.position_m)},
                        {"occluded", m.occluded},
                        {"point_cloud_solved", m.point_cloud_solved},
                        {"model_solved", m.model_solved}});
  }
  json unlabelled = json::array();
  for (const auto& p : f.other_markers_m) unlabelled.push_back(Xyz(p));
  json rigid = json::array();
  for (const natnet::RigidBodyData& r : f.rigid_bodies) {
    rigid.push_back({{"id", r.id},
                     {"xyz", Xyz(r.position_m)},
                     {"orientation", r.orientation},
                     {"mean_error_mm", r.mean_error_m * 1000.0},
                     {"tracked", r.tracking_valid}});
  }
  json sets = json::array();
  for (const natnet::MarkerSetData& s : f.marker_sets) {
    sets.push_back({{"name", s.name}, {"markers", s.positions_m.size()}});
  }
  json out = {{"frame", f.frame_number},
              {"timestamp", f.timestamp_s ? json(*f.timestamp_s) : json(nullptr)},
              {"timecode", natnet::FormatTimecode(f.timecode, f.timecode_subframe)},
              {"marker_sets", sets},
              {"labelled", labelled},
              {"unlabelled", unlabelled},
              {"rigid_bodies", rigid},
              {"skeletons", f.skeletons.size()},
              {"recording", f.recording},
              {"tracked_models_changed", f.tracked_models_changed}};
  return out;
}

// The datagrams of FILE: a capture's (by its extension), or the whole file as one packet.
std::vector<std::vector<uint8_t>> Datagrams(const std::string& file, json& problems) {
  std::vector<std::vector<uint8_t>> out;
  const std::string lower = Lower(file);
  if (lower.ends_with(".pcap") || lower.ends_with(".pcapng")) {
    devices::PacketCapture capture = devices::ReadPacketCaptureFile(file);
    for (const std::string& p : capture.problems) problems.push_back(p);
    if (!capture.status.ok()) {
      if (capture.datagrams.empty()) throw UsageError{capture.status.message()};
      problems.push_back(capture.status.message());
    }
    for (devices::UdpDatagram& d : capture.datagrams) out.push_back(std::move(d.payload));
    return out;
  }
  std::ifstream in(file, std::ios::binary);
  if (!in) throw UsageError{file + ": cannot open"};
  out.emplace_back(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return out;
}

std::optional<natnet::Version> VersionArg(const std::string& text) {
  if (text.empty()) return std::nullopt;
  Result<natnet::Version> v = natnet::ParseVersion(text);
  if (!v.ok()) throw UsageError{"--version: " + v.message()};
  return *v;
}

struct Decoded {
  json frames = json::array();
  json server = nullptr;
  json models = json::array();
  json problems = json::array();
  std::map<std::string, int> messages;  // message name → count
  std::string version;
};

Decoded DecodeAll(const DecodeArgs& a) {
  Decoded out;
  const std::optional<natnet::Version> forced = VersionArg(a.version);
  const std::vector<std::vector<uint8_t>> datagrams = Datagrams(a.file, out.problems);
  devices::NatNetReceiver names(forced);
  for (size_t i = 0; i < datagrams.size(); ++i) {
    const std::vector<uint8_t>& d = datagrams[i];
    names.Accept(d, 0);
    const std::optional<natnet::Version> version = names.version();
    Result<natnet::PacketHeader> header = natnet::DecodeHeader(d);
    const auto id = header.ok() ? static_cast<natnet::MessageId>(header->message_id)
                                : natnet::MessageId::kUnrecognizedRequest;
    if (header.ok() && !version &&
        (id == natnet::MessageId::kFrameOfData || id == natnet::MessageId::kModelDef)) {
      out.problems.push_back("packet " + std::to_string(i) + ": a " +
                             std::string(natnet::MessageName(id)) +
                             " before the server's info; give --version");
      continue;
    }
    Result<natnet::Packet> p =
        natnet::DecodePacket(d, version.value_or(natnet::kNewestKnownVersion));
    if (!p.ok()) {
      out.problems.push_back("packet " + std::to_string(i) + ": " + p.message());
      continue;
    }
    ++out.messages[std::string(natnet::MessageName(p->id))];
    if (const auto* s = std::get_if<natnet::ServerInfo>(&p->message)) out.server = ServerJson(*s);
    if (std::holds_alternative<natnet::ModelDefinitions>(p->message)) out.models = names.models();
    if (const auto* f = std::get_if<natnet::FrameOfData>(&p->message)) {
      out.frames.push_back(FrameJson(*f, names));
    }
    if (version) out.version = version->ToString();
  }
  out.messages["datagrams"] = static_cast<int>(datagrams.size());
  return out;
}

void PrintText(const DecodeArgs& a, const Decoded& d) {
  std::cout << a.file << ": " << d.messages.at("datagrams") << " packets";
  if (!d.server.is_null()) {
    std::cout << "; server " << d.server["app"].get<std::string>() << " "
              << d.server["app_version"].get<std::string>() << ", NatNet "
              << d.server["natnet_version"].get<std::string>();
  }
  std::cout << "\n";
  for (const auto& [name, count] : d.messages) {
    if (name != "datagrams") std::cout << "  " << count << " × " << name << "\n";
  }
  for (const json& m : d.models) std::cout << "  model " << m.get<std::string>() << "\n";
  if (!d.frames.empty()) {
    const int64_t first = d.frames.front()["frame"], last = d.frames.back()["frame"];
    int64_t gaps = 0;
    for (size_t i = 1; i < d.frames.size(); ++i) {
      const int64_t step =
          d.frames[i]["frame"].get<int64_t>() - d.frames[i - 1]["frame"].get<int64_t>();
      if (step > 1) gaps += step - 1;
    }
    std::cout << "  frames " << first << " to " << last << ", " << gaps
              << " missing; the first: " << d.frames.front()["labelled"].size() << " labelled, "
              << d.frames.front()["unlabelled"].size() << " unlabelled markers\n";
  }
  for (const json& p : d.problems) std::cout << "  problem: " << p.get<std::string>() << "\n";
}

int RunDecode(const DecodeArgs& a) {
  if (a.protocol != "natnet") {
    throw UsageError{"--protocol " + a.protocol + ": the protocol decoded is natnet"};
  }
  const Decoded d = DecodeAll(a);
  if (a.json) {
    std::cout << json({{"protocol", "natnet"},
                       {"version", d.version},
                       {"packets", d.messages.at("datagrams")},
                       {"frames", d.frames},
                       {"models", d.models},
                       {"server", d.server},
                       {"problems", d.problems}})
                     .dump(2)
              << "\n";
  } else {
    PrintText(a, d);
  }
  return d.problems.empty() ? 0 : 1;
}

}  // namespace

CommandSpec StreamCommand() {
  return {"stream",
          "decode a vendor's marker stream: one packet or a packet capture",
          "usage: efase stream decode --protocol natnet [--version X.Y] FILE [--json]\n"
          "  FILE: one packet (.bin) or a capture (.pcap / .pcapng; its UDP datagrams in order).\n"
          "  --version: the NatNet version to read frames with until the capture's server info\n"
          "  says its own (needed for a single frame). Prints what came: the server, the models,\n"
          "  the frames and every problem; exit 1 when a packet could not be decoded.\n"
          "  JSON: {protocol, version, packets, frames: [{frame, timestamp, timecode,\n"
          "  marker_sets, labelled: [{id, model, marker, name, xyz (mm), occluded,\n"
          "  point_cloud_solved, model_solved}], unlabelled: [[x, y, z] (mm)], rigid_bodies,\n"
          "  skeletons, recording, tracked_models_changed}], models, server {app, app_version,\n"
          "  natnet_version}, problems: [\"packet N: byte B: ...\"]}\n",
          [](CLI::App& cmd) -> std::function<int()> {
            cmd.require_subcommand(1);
            CLI::App* decode = cmd.add_subcommand("decode", "decode packets to text or JSON");
            auto a = std::make_shared<DecodeArgs>();
            decode->add_option("--protocol", a->protocol, "natnet")->required();
            decode->add_option("--version", a->version, "NatNet version X.Y");
            decode->add_option("file", a->file, "a packet or a capture")->required();
            decode->add_flag("--json", a->json);
            return RunGiven({{decode, [a] { return RunDecode(*a); }}});
          }};
}

}  // namespace efase::app
