// efase devices: what the stage has attached (cameras, network streams) and the watch folders
// of a database, with their state.

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <signal.h>
#include <unistd.h>

#include "app/commands.h"
#include "base/clock.h"
#include "devices/camera.h"
#include "devices/marker_source.h"
#include "devices/trigger.h"

#include "store/store.h"

namespace efase::app {
namespace {

using nlohmann::json;

// Seconds since an ISO 8601 UTC time ("2026-12-18T06:00:00Z"); -1 when it does not parse.
double SecondsSince(const std::string& iso) {
  std::tm tm{};
  if (strptime(iso.c_str(), "%Y-%m-%dT%H:%M:%SZ", &tm) == nullptr) return -1;
  return std::difftime(std::time(nullptr), timegm(&tm));
}

json CameraJson(const devices::CameraInfo& c) {
  json formats = json::array();
  for (const devices::CameraFormat& f : c.formats) {
    formats.push_back(
        {{"fourcc", f.fourcc}, {"width", f.width}, {"height", f.height}, {"fps", f.fps}});
  }
  return {{"path", c.path},
          {"name", c.name},
          {"driver", c.driver},
          {"bus", c.bus},
          {"capture", c.capture},
          {"formats", formats}};
}

// A watch folder's state: watching (its process alive, its heartbeat fresh), stopped, or gone
// silent (the process was killed).
std::string WatchState(const store::WatchFolderRecord& f) {
  if (!f.stopped.empty()) return "stopped";
  const double quiet = SecondsSince(f.heartbeat);
  if (f.host == HostName() && f.pid > 0 && kill(static_cast<pid_t>(f.pid), 0) != 0 &&
      errno == ESRCH) {
    return "not running (its process is gone)";
  }
  if (quiet < 0 || quiet > 30) return "not responding";
  return "watching";
}

json StreamJson(const std::string& address) {
  json out = {{"address", address}};
  Result<devices::MarkerSourceOptions> o = devices::SourceOptionsFor(address);
  if (o.ok()) o->connect_timeout_s = 1.0;
  Result<std::unique_ptr<devices::MarkerSource>> source =
      o.ok() ? devices::CreateMarkerSource(*o)
             : Result<std::unique_ptr<devices::MarkerSource>>(o.status());
  if (!source.ok()) {
    out["connected"] = false;
    out["error"] = source.message();
    return out;
  }
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (std::chrono::steady_clock::now() < end) {
    Result<std::optional<devices::StreamFrame>> frame = (*source)->Next(0.1);
    if (!frame.ok() || frame->has_value()) break;
  }
  const devices::SourceStatus st = (*source)->status();
  out["connected"] = st.connected;
  out["markers"] = (*source)->layout().size();
  out["rate_hz"] = st.nominal_rate_hz;
  out["frames_received"] = st.frames_received;
  out["error"] = st.last_error;
  out["protocol"] = st.protocol;
  out["server"] = st.server;
  out["models"] = st.models;
  out["round_trip_ms"] = st.round_trip_ms;
  return out;
}

struct DevicesArgs {
  std::string db;
  std::vector<std::string> streams;
  bool json = false;
};

// The watch folders of a database, with what came of their files.
json WatchFoldersJson(const std::string& db) {
  json folders = json::array();
  std::unique_ptr<store::Store> store = OrFail(store::Store::Open(db));
  for (const store::WatchFolderRecord& f : OrFail(store->ListWatchFolders())) {
    json counts = {{"ingested", 0}, {"skipped", 0}, {"failed", 0}};
    for (const store::WatchedFile& w : OrFail(store->ListWatchedFiles(f.folder))) {
      const std::string name(store::WatchOutcomeName(w.outcome));
      counts[name] = counts[name].get<int>() + 1;
    }
    folders.push_back({{"folder", f.folder},
                       {"host", f.host},
                       {"pid", f.pid},
                       {"started", f.started},
                       {"heartbeat", f.heartbeat},
                       {"stopped", f.stopped},
                       {"state", WatchState(f)},
                       {"files", counts}});
  }
  return folders;
}

// USB HID devices: the pedals and button boxes a record trigger can be (--trigger usb:VID:PID).
// `error`: why they could not be listed.
json TriggersJson(std::string& error) {
  json triggers = json::array();
  Result<std::vector<devices::UsbDeviceInfo>> usb = devices::ListUsbDevices();
  if (!usb.ok()) {
    error = usb.message();
    return triggers;
  }
  for (const devices::UsbDeviceInfo& d : *usb) {
    if (!d.hid) continue;
    char ids[16];
    std::snprintf(ids, sizeof ids, "%04x:%04x", d.vendor_id, d.product_id);
    triggers.push_back({{"usb", ids},
                        {"bus", d.bus},
                        {"address", d.address},
                        {"manufacturer", d.manufacturer},
                        {"product", d.product}});
  }
  return triggers;
}

void PrintCameras(const json& cameras) {
  std::cout << "cameras (V4L2):";
  if (cameras.empty()) std::cout << " none (no /dev/videoN answers)";
  std::cout << "\n";
  for (const json& c : cameras) {
    std::cout << "  " << c["path"].get<std::string>() << "  " << c["name"].get<std::string>()
              << " (" << c["driver"].get<std::string>() << ", " << c["bus"].get<std::string>()
              << ")" << (c["capture"].get<bool>() ? "" : "  not a capture device") << "\n";
    for (const json& f : c["formats"]) {
      std::printf(
          "      %s %dx%d%s\n",
          f["fourcc"].get<std::string>().c_str(),
          f["width"].get<int>(),
          f["height"].get<int>(),
          f["fps"].get<double>() > 0
              ? (" up to " + std::to_string(std::lround(f["fps"].get<double>())) + " fps").c_str()
              : "");
    }
  }
}

void PrintTriggers(const json& triggers, const std::string& usb_error) {
  std::cout << "USB HID devices (record triggers):"
            << (!usb_error.empty() ? " unknown (" + usb_error + ")"
                : triggers.empty() ? " none"
                                   : "")
            << "\n";
  for (const json& t : triggers) {
    std::cout << "  usb:" << t["usb"].get<std::string>() << "  bus " << t["bus"] << " address "
              << t["address"] << "  " << t["manufacturer"].get<std::string>() << " "
              << t["product"].get<std::string>() << "\n";
  }
}

void PrintWatchFolders(const std::string& db, const json& folders) {
  std::cout << "watch folders of " << store::Store::Redacted(db) << ":"
            << (folders.empty() ? " none" : "") << "\n";
  for (const json& f : folders) {
    std::cout << "  " << f["folder"].get<std::string>() << "  " << f["state"].get<std::string>()
              << " (process " << f["pid"] << " on " << f["host"].get<std::string>() << ", since "
              << f["started"].get<std::string>() << "); files: " << f["files"]["ingested"]
              << " ingested, " << f["files"]["skipped"] << " skipped, " << f["files"]["failed"]
              << " failed\n";
  }
}

void PrintStreams(const json& streams) {
  for (const json& s : streams) {
    std::cout << "stream " << s["address"].get<std::string>() << ": ";
    if (s["connected"].get<bool>()) {
      std::cout << "streaming " << s["protocol"].get<std::string>()
                << (s["server"].get<std::string>().empty()
                        ? ""
                        : " from " + s["server"].get<std::string>())
                << ", " << s["markers"] << " markers at " << s["rate_hz"] << " Hz\n";
      for (const json& m : s["models"]) std::cout << "  model " << m.get<std::string>() << "\n";
    } else {
      std::cout << "not connected"
                << (s["error"].get<std::string>().empty() ? ""
                                                          : ": " + s["error"].get<std::string>())
                << "\n";
    }
  }
}

int RunDevices(const DevicesArgs& a) {
  json cameras = json::array();
  for (const devices::CameraInfo& c : devices::ListV4l2Cameras()) cameras.push_back(CameraJson(c));
  const json folders = a.db.empty() ? json::array() : WatchFoldersJson(a.db);
  json streams = json::array();
  for (const std::string& s : a.streams) streams.push_back(StreamJson(s));
  std::string usb_error;
  const json triggers = TriggersJson(usb_error);
  if (a.json) {
    std::cout << json({{"cameras", cameras},
                       {"triggers", triggers},
                       {"usb_error", usb_error},
                       {"watch_folders", folders},
                       {"streams", streams}})
                     .dump(2)
              << "\n";
    return 0;
  }
  PrintCameras(cameras);
  PrintTriggers(triggers, usb_error);
  if (!a.db.empty()) PrintWatchFolders(a.db, folders);
  PrintStreams(streams);
  return 0;
}

}  // namespace

CommandSpec DevicesCommand() {
  return {
      "devices",
      "list the stage's devices: cameras, USB triggers, watch folders, streams, and their state",
      "usage: efase devices [--db DB] [--stream SOURCE ...] [--json]\n"
      "  Cameras: every /dev/videoN that answers, with its formats (pixel format, size,\n"
      "  largest rate). USB HID devices: what --trigger usb:VID:PID can name. --db: the\n"
      "  database's watch folders (efase ingest --watch): watching, stopped or not\n"
      "  responding, and what came of their files. --stream: connects to a marker stream\n"
      "  (tcp://HOST:PORT, natnet://HOST[:PORT], replay:FILE.pcapng) for up to 2 s and says\n"
      "  what it sends: protocol, server, models, markers, rate.\n"
      "  JSON: {cameras: [{path, name, driver, bus, capture, formats: [{fourcc, width,\n"
      "  height, fps}]}], triggers: [{usb, bus, address, manufacturer, product}],\n"
      "  usb_error, watch_folders: [{folder, host, pid, started, heartbeat, stopped,\n"
      "  state, files: {ingested, skipped, failed}}], streams: [{address, connected,\n"
      "  markers, rate_hz, frames_received, error, protocol, server, models,\n"
      "  round_trip_ms}]}\n",
      [](CLI::App& cmd) -> std::function<int()> {
        auto a = std::make_shared<DevicesArgs>();
        cmd.add_option("--db", a->db);
        cmd.add_option("--stream", a->streams);
        cmd.add_flag("--json", a->json);
        return [a] { return RunDevices(*a); };
      }};
}

}  // namespace efase::app
