#include "preview/stage.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>
#include <optional>
#include <thread>

#include <nlohmann/json.hpp>

#include "align/audio.h"
#include "base/clock.h"
#include "base/text.h"
#include "devices/marker_source.h"
#include "ingest/recorder.h"
#include "ingest/take_video.h"
#include "sim/session.h"
#include "sim/stream_server.h"

#include "pipeline/importer.h"
#include "pipeline/rebuild.h"
#include "store/store.h"
#include "store/store_recording_sink.h"

namespace efase::preview {
namespace {

using nlohmann::json;

double WallMs() {
  return std::chrono::duration<double, std::milli>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// The wall-clock time of a steady-clock instant (seconds).
double WallMsOf(double steady_s) {
  return WallMs() - (devices::internal::MonotonicSeconds() - steady_s) * 1000.0;
}

}  // namespace

std::string FrameEventJson(int64_t index, double wall_ms, const float* xyz, int markers) {
  std::string s;
  s.reserve(64 + static_cast<size_t>(markers) * 24);
  char buf[48];
  std::snprintf(
      buf, sizeof buf, "{\"i\":%lld,\"t\":%.3f,\"m\":[", static_cast<long long>(index), wall_ms);
  s += buf;
  for (int k = 0; k < 3 * markers; ++k) {
    if (k > 0) s += ',';
    if (std::isfinite(xyz[k])) {
      std::snprintf(buf, sizeof buf, "%.2f", static_cast<double>(xyz[k]));
      s += buf;
    } else {
      s += "null";
    }
  }
  s += "]}";
  return s;
}

struct Stage::State {
  StageOptions options;
  EventHub* hub = nullptr;
  Jobs* jobs = nullptr;
  std::unique_ptr<sim::StreamServer> sim_server;
  // The simulated stage's microphone: its speech on the stream's clock (stream frame i is
  // program frame i mod program_frames).
  std::vector<float> audio;
  int audio_rate_hz = 0;
  int64_t program_frames = 0;
  double rate_hz = 0;
  devices::Take program;  // what the simulated stage performs, for the simulated camera

  // The microphone's recording of the stream frames first .. first + frames - 1, as a WAV.
  std::vector<uint8_t> AudioOf(int64_t first, int64_t frames) const;
  std::unique_ptr<devices::MarkerSource> source;
  std::unique_ptr<ingest::Recorder> recorder;
  std::string address;

  mutable std::mutex mu;  // the recording below
  std::unique_ptr<store::Store> store;
  std::unique_ptr<store::StoreRecordingSink> sink;
  std::optional<RecordRequest> recording;
  int64_t recording_id = 0;

  // The reference camera, and the marker arrivals of the take being recorded (to time its video).
  std::unique_ptr<ingest::TakeVideoRecorder> video;
  std::string video_path;  // the take's AVI while recording
  std::mutex arrivals_mu;
  bool keep_arrivals = false;
  std::vector<std::pair<int64_t, double>> arrivals;  // (stream index, received_s)

  // The record trigger, its thread, the armed take's tags and the marks of the take recorded.
  std::unique_ptr<devices::Trigger> trigger;
  devices::SimulatedTrigger* sim_trigger = nullptr;
  std::thread trigger_thread;
  std::atomic<bool> trigger_quit{false};
  std::optional<RecordRequest> armed;  // guarded by mu
  std::vector<double> marks;           // CLOCK_MONOTONIC seconds of the take's marks; by mu

  std::thread status_thread;
  std::mutex status_mu;
  std::condition_variable status_cv;
  bool quit = false;

  // The threads that call back into this state stop first, whatever the members' order (Open
  // may fail after the recorder started).
  ~State() {
    trigger_quit = true;
    if (trigger_thread.joinable()) trigger_thread.join();
    video.reset();
    recorder.reset();
    source.reset();
    sim_server.reset();
  }
};

std::vector<uint8_t> Stage::State::AudioOf(int64_t first, int64_t frames) const {
  align::Audio a;
  a.rate_hz = audio_rate_hz;
  a.channels = 1;
  const auto at = [&](int64_t frame) {
    return static_cast<int64_t>(std::llround(static_cast<double>(frame) / rate_hz * audio_rate_hz));
  };
  const int64_t start = at(first % program_frames);
  const int64_t count = at(frames);
  const auto n = static_cast<int64_t>(audio.size());
  a.samples.resize(static_cast<size_t>(count));
  for (int64_t k = 0; k < count; ++k)
    a.samples[static_cast<size_t>(k)] = audio[static_cast<size_t>((start + k) % n)];
  return align::EncodeWav(a);
}

namespace {

// The simulated camera's picture of the simulated stage: the program frame performed when the
// picture is exposed, its markers from the front as dots, and that stream frame's number as a
// frame code in the top rows.
devices::SimulatedScene FilmStage(const sim::StreamServer* server, const devices::Take* program) {
  // The front view: the two axes along which the face spreads most, from the first frame.
  int ax = 0, ay = 1;
  float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
  for (int m = 0; m < program->markers(); ++m) {
    for (int k = 0; k < 3; ++k) {
      const float v = program->frame(0)[3 * m + k];
      if (std::isfinite(v)) lo[k] = std::min(lo[k], v), hi[k] = std::max(hi[k], v);
    }
  }
  int order[3] = {0, 1, 2};
  std::sort(order, order + 3, [&](int a, int b) { return hi[a] - lo[a] > hi[b] - lo[b]; });
  ax = std::min(order[0], order[1]);
  ay = std::max(order[0], order[1]);
  const float cx = (lo[ax] + hi[ax]) / 2, cy = (lo[ay] + hi[ay]) / 2;
  const float span = std::max(hi[ax] - lo[ax], hi[ay] - lo[ay]) * 1.3f + 1e-3f;
  return [server, program, ax, ay, cx, cy, span](
             int64_t, double time_s, int width, int height, uint8_t* bgr) {
    std::fill(bgr, bgr + static_cast<size_t>(width) * height * 3, 28);
    const double rate = program->meta.rate_hz;
    const auto performed =
        static_cast<int64_t>(std::max(0.0, std::floor((time_s - server->start_s()) * rate)));
    const float* xyz = program->frame(performed % program->frames());
    const float scale = static_cast<float>(std::min(width, height - 16)) / span;
    for (int m = 0; m < program->markers(); ++m) {
      const float x = xyz[3 * m + ax], y = xyz[3 * m + ay];
      if (!std::isfinite(x) || !std::isfinite(y)) continue;
      const int px = static_cast<int>(width / 2.0f + (x - cx) * scale);
      const int py = static_cast<int>(16 + (height - 16) / 2.0f - (y - cy) * scale);
      for (int dy = -2; dy <= 2; ++dy) {
        for (int dx = -2; dx <= 2; ++dx) {
          const int qx = px + dx, qy = py + dy;
          if (qx < 0 || qy < 16 || qx >= width || qy >= height) continue;
          uint8_t* p = bgr + 3 * (static_cast<size_t>(qy) * width + qx);
          p[0] = 120, p[1] = 220, p[2] = 250;
        }
      }
    }
    devices::DrawFrameCode(static_cast<uint32_t>(performed), width, height, bgr);
  };
}

}  // namespace

Status Stage::OpenCamera(State& s) {
  const StageOptions& o = s.options;
  if (o.camera == "none" || o.camera.empty()) return Status::Ok();
  ingest::CameraOpener open;
  if (o.camera == "sim" || o.camera.rfind("sim:", 0) == 0) {
    if (!s.sim_server) {
      return Status::Error("--camera sim films the simulated stage: it needs --device sim");
    }
    devices::SimulatedCameraOptions co;
    co.width = 320;
    co.height = 240;
    co.fps = o.camera_fps;
    if (o.camera != "sim") {
      // sim:unplug=N: each time it is plugged in, the camera is lost after N frames (and the
      // stage opens it again a second later), as a loose USB cable does.
      const std::string fault = o.camera.substr(4);
      const std::optional<long long> n =
          fault.rfind("unplug=", 0) == 0 ? ParseInt(fault.substr(7)) : std::nullopt;
      if (!n || *n < 1) {
        return Status::Error("--camera " + o.camera + ": expected sim or sim:unplug=FRAMES");
      }
      co.unplug_after_frames = *n;
    }
    co.scene = FilmStage(s.sim_server.get(), &s.program);
    open = [co] { return devices::OpenSimulatedCamera(co); };
  } else {
    devices::CameraOptions co;
    co.device = o.camera;
    co.fourcc = o.camera_format;
    co.width = o.camera_width;
    co.height = o.camera_height;
    co.fps = o.camera_fps;
    EFASE_RETURN_IF_ERROR(co.Check().WithContext("--camera " + o.camera));
    open = [co] { return devices::OpenV4l2Camera(co); };
  }
  auto video = ingest::TakeVideoRecorder::Create(std::move(open));
  if (!video.ok()) return Status::Error("--camera " + o.camera + ": " + video.message());
  s.video = std::move(video).value();
  return Status::Ok();
}

Stage::Stage(std::unique_ptr<State> state) : state_(std::move(state)) {}

Stage::~Stage() {
  State& s = *state_;
  {
    std::lock_guard lock(s.status_mu);
    s.quit = true;
  }
  s.status_cv.notify_all();
  if (s.status_thread.joinable()) s.status_thread.join();
  s.trigger_quit = true;
  if (s.trigger_thread.joinable()) s.trigger_thread.join();
  {
    std::lock_guard lock(s.mu);
    if (s.recording && s.recorder) {
      (void)s.recorder->Stop();
      if (s.store)
        (void)s.store->SetRecordingState(s.recording_id, store::RecordingState::kStopped);
    }
    if (s.video && !s.video_path.empty()) {
      (void)s.video->Stop();
      std::error_code ec;
      std::filesystem::remove(s.video_path, ec);
    }
  }
  s.video.reset();
  s.recorder.reset();  // before the source it drains
  s.source.reset();
  s.sim_server.reset();
}

namespace {

// What a --device names: the simulated stage ("sim"), a marker stream ("tcp://A.B.C.D:PORT",
// "natnet://A.B.C.D[:PORT]", "replay:FILE.pcapng"; checked when it is opened), or nothing
// ("none").
enum class DeviceKind { kSimulated, kStream, kNone };

Result<DeviceKind> DeviceKindOf(const std::string& spec) {
  if (spec == "sim") return DeviceKind::kSimulated;
  if (spec.rfind("tcp://", 0) == 0 || spec.rfind("natnet://", 0) == 0 ||
      spec.rfind("replay:", 0) == 0) {
    return DeviceKind::kStream;
  }
  if (spec == "none") return DeviceKind::kNone;
  return Status::Error("--device " + spec +
                       ": expected sim, tcp://A.B.C.D:PORT, natnet://A.B.C.D[:PORT], "
                       "replay:FILE.pcapng or none");
}

}  // namespace

Result<std::unique_ptr<Stage>> Stage::Open(const StageOptions& options, EventHub& hub, Jobs& jobs) {
  auto state = std::make_unique<State>();
  State& s = *state;
  s.options = options;
  s.hub = &hub;
  s.jobs = &jobs;
  const Result<DeviceKind> kind = DeviceKindOf(options.device);
  if (!kind.ok()) return kind.status();
  if (*kind == DeviceKind::kSimulated) {
    Result<sim::LiveStage> program = sim::LiveStageTake(options.seed);
    if (!program.ok()) return Status::Error("the simulated stage: " + program.message());
    sim::StreamServerOptions so;
    so.seed = options.seed;
    auto server = sim::StreamServer::Start(so, program->take);
    s.audio = std::move(program->audio);
    s.audio_rate_hz = program->audio_rate_hz;
    s.program = program->take;
    s.program_frames = program->take.frames();
    s.rate_hz = program->take.meta.rate_hz;
    if (!server.ok()) return Status::Error("the simulated stage: " + server.message());
    s.sim_server = std::move(server).value();
    s.address = "tcp://127.0.0.1:" + std::to_string(s.sim_server->port());
  } else if (*kind == DeviceKind::kStream) {
    s.address = options.device;
  }
  if (!s.address.empty()) {
    Result<devices::MarkerSourceOptions> mo = devices::SourceOptionsFor(s.address);
    if (!mo.ok()) return Status::Error("--device " + options.device + ": " + mo.message());
    // A replayed capture plays again and again, as a stage would stream on.
    if (mo->kind == devices::MarkerSourceKind::kReplay) mo->loop = true;
    auto source = devices::CreateMarkerSource(*mo);
    if (!source.ok()) return Status::Error("--device " + options.device + ": " + source.message());
    s.source = std::move(source).value();
    ingest::RecorderOptions ro;
    EventHub* h = &hub;
    State* st = &s;
    ro.on_frame = [h, st](const devices::StreamFrame& f) {
      const int markers = static_cast<int>(f.xyz.size() / 3);
      h->Publish("frame", FrameEventJson(f.index, WallMsOf(f.received_s), f.xyz.data(), markers));
      std::lock_guard lock(st->arrivals_mu);
      if (st->keep_arrivals) st->arrivals.emplace_back(f.index, f.received_s);
    };
    auto recorder = ingest::Recorder::Create(*s.source, ro);
    if (!recorder.ok()) return recorder.status();
    s.recorder = std::move(recorder).value();
  }
  EFASE_RETURN_IF_ERROR(OpenCamera(s));
  if (options.trigger == "sim") {
    auto sim = std::make_unique<devices::SimulatedTrigger>();
    s.sim_trigger = sim.get();
    s.trigger = std::move(sim);
  } else if (options.trigger != "none" && !options.trigger.empty()) {
    Result<devices::UsbTriggerOptions> usb = devices::ParseUsbTrigger(options.trigger);
    if (!usb.ok()) return Status::Error("--trigger: " + usb.message());
    auto trigger = devices::OpenUsbTrigger(*usb);
    if (!trigger.ok())
      return Status::Error("--trigger " + options.trigger + ": " + trigger.message());
    s.trigger = std::move(trigger).value();
  }
  std::unique_ptr<Stage> stage(new Stage(std::move(state)));
  Stage* self = stage.get();
  if (self->state_->trigger) {
    self->state_->trigger_thread = std::thread([self] { self->RunTrigger(); });
  }
  self->state_->status_thread = std::thread([self] {
    State& st = *self->state_;
    std::unique_lock lock(st.status_mu);
    while (!st.quit) {
      st.status_cv.wait_for(lock, std::chrono::duration<double>(st.options.status_interval_s));
      if (st.quit) break;
      lock.unlock();
      st.hub->Publish("status", self->Report().dump());
      lock.lock();
    }
  });
  return stage;
}

json Stage::Report() const {
  const State& s = *state_;
  json device = {{"kind", s.options.device}, {"address", s.address}};
  if (s.source) {
    const devices::SourceStatus ss = s.source->status();
    int missing = 0, markers = 0;
    if (auto latest = s.recorder->latest()) {
      markers = static_cast<int>(latest->xyz.size() / 3);
      for (int k = 0; k < markers; ++k) missing += std::isnan(latest->xyz[3 * k]) ? 1 : 0;
    }
    device.update({{"connected", ss.connected},
                   {"rate_hz", ss.rate_hz},
                   {"nominal_rate_hz", ss.nominal_rate_hz},
                   {"frames_received", ss.frames_received},
                   {"frames_lost", ss.frames_lost},
                   {"frames_dropped", ss.frames_overflowed},
                   {"reconnects", ss.reconnects},
                   {"markers", markers},
                   {"missing_markers", missing},
                   {"last_error", ss.last_error},
                   {"protocol", ss.protocol},
                   {"server", ss.server},
                   {"models", ss.models}});
  } else {
    device.update({{"connected", false}, {"markers", 0}});
  }
  json recording = {{"active", false}};
  {
    std::lock_guard lock(s.mu);
    if (s.recording && s.recorder) {
      const ingest::RecorderStatus rs = s.recorder->status();
      recording = {{"active", true},
                   {"take", s.recording->meta.id},
                   {"recording", s.recording_id},
                   {"frames", rs.frames},
                   {"seconds", rs.seconds},
                   {"gaps", rs.gaps},
                   {"gap_frames", rs.gap_frames},
                   {"marks", s.marks.size()}};
    }
  }
  json camera = {{"kind", s.options.camera}};
  if (s.video) {
    const devices::CameraInfo info = s.video->info();
    const devices::CameraFormat format = s.video->format();
    const devices::CameraStatus cs = s.video->camera_status();
    camera.update({{"name", info.name},
                   {"streaming", cs.streaming},
                   {"format", format.fourcc},
                   {"width", format.width},
                   {"height", format.height},
                   {"fps", format.fps},
                   {"frames", cs.frames},
                   {"dropped", cs.dropped},
                   {"last_error", cs.last_error}});
  }
  json trigger = {{"kind", s.options.trigger}};
  if (s.trigger) {
    const devices::TriggerStatus ts = s.trigger->status();
    trigger.update({{"name", ts.name},
                    {"attached", ts.attached},
                    {"presses", ts.presses},
                    {"attaches", ts.attaches},
                    {"detaches", ts.detaches},
                    {"last_error", ts.last_error}});
    std::lock_guard lock(s.mu);
    trigger["armed"] = s.armed ? json(s.armed->meta.id) : json(nullptr);
  }
  const EventHubStats hs = s.hub->stats();
  return {{"device", device},
          {"camera", camera},
          {"trigger", trigger},
          {"recording", recording},
          {"events",
           {{"clients", hs.subscribers}, {"published", hs.published}, {"dropped", hs.dropped}}}};
}

json Stage::Layout() const {
  const State& s = *state_;
  json out = {{"markers", json::array()}, {"frame", json::array()}};
  if (!s.recorder) return out;
  const devices::MarkerLayout layout = s.recorder->layout();
  out["markers"] = layout.names;
  if (auto latest = s.recorder->latest()) {
    json frame = json::array();
    for (float v : latest->xyz) frame.push_back(std::isfinite(v) ? json(v) : json(nullptr));
    out["frame"] = std::move(frame);
  }
  out["rate"] = s.recorder->rate_hz();
  return out;
}

void Stage::Arm(const RecordRequest& request) {
  std::lock_guard lock(state_->mu);
  state_->armed = request;
}

devices::SimulatedTrigger* Stage::simulated_trigger() const { return state_->sim_trigger; }

// What the trigger's buttons do: start and stop recording the armed take, mark moments.
void Stage::RunTrigger() {
  State& s = *state_;
  bool was_attached = s.trigger->status().attached;
  while (!s.trigger_quit) {
    const std::optional<devices::TriggerEvent> e = s.trigger->Next(0.1);
    const bool attached = s.trigger->status().attached;
    if (attached != was_attached) {
      was_attached = attached;
      s.hub->Publish("trigger", json{{"attached", attached}}.dump());
    }
    if (!e) continue;
    bool recording = false;
    std::optional<RecordRequest> armed;
    {
      std::lock_guard lock(s.mu);
      recording = s.recording.has_value();
      armed = s.armed;
      if (recording && e->action == devices::TriggerAction::kMark) s.marks.push_back(e->time_s);
    }
    json event = {{"button", e->button}, {"action", devices::TriggerActionName(e->action)}};
    const bool start = !recording && (e->action == devices::TriggerAction::kToggle ||
                                      e->action == devices::TriggerAction::kStart);
    const bool stop = recording && (e->action == devices::TriggerAction::kToggle ||
                                    e->action == devices::TriggerAction::kStop);
    if (start) {
      RecordRequest r = armed.value_or(RecordRequest{});
      const std::string base = r.meta.id.empty() ? "take_" + UtcNow("%Y%m%d_%H%M%S") : r.meta.id;
      Result<json> started = Status::Error("no free take id");
      for (int n = 1; n < 1000; ++n) {
        r.meta.id = n == 1 ? base : base + "_" + std::to_string(n);
        started = StartRecording(r);
        // Only an id in use sends it to the next one; any other refusal ends the search.
        const std::string& why = started.message();
        const bool taken = why.find("is already in the database") != std::string::npos ||
                           why.find("is already a recording") != std::string::npos;
        if (started.ok() || !taken) break;
      }
      event["result"] = started.ok() ? "recording " + r.meta.id : started.message();
    } else if (stop) {
      Result<json> stopped = StopRecording();
      event["result"] = stopped.ok() ? "stopped" : stopped.message();
    } else if (e->action == devices::TriggerAction::kMark) {
      event["result"] = recording ? "marked" : "not recording: nothing to mark";
    } else {
      event["result"] = recording ? "recording already" : "not recording";
    }
    s.hub->Publish("trigger", event.dump());
  }
}

std::optional<std::vector<uint8_t>> Stage::CameraJpeg() const {
  if (!state_->video) return std::nullopt;
  return state_->video->LatestJpeg();
}

Result<json> Stage::StartRecording(const RecordRequest& request) {
  State& s = *state_;
  if (!s.recorder)
    return Status::Error("there is no stage device (the server runs with --device none)");
  if (request.meta.id.empty()) return Status::Error("id: a take needs an id");
  std::lock_guard lock(s.mu);
  if (s.recording) return Status::Error("already recording take \"" + s.recording->meta.id + "\"");
  if (!s.recorder->WaitForLayout(2.0)) {
    return Status::Error("the stage device " + s.address + " is not streaming");
  }
  if (!s.store) {
    auto store = store::Store::Open(s.options.db);
    if (!store.ok()) return store.status();
    s.store = std::move(store).value();
  }
  auto has = s.store->HasTake(request.meta.id);
  if (!has.ok()) return has.status();
  if (has.value())
    return Status::Error("take \"" + request.meta.id + "\" is already in the database");
  auto recordings = s.store->ListRecordings();
  if (!recordings.ok()) return recordings.status();
  for (const store::RecordingSummary& r : recordings.value()) {
    if (r.meta.id == request.meta.id && r.state != store::RecordingState::kIngested) {
      return Status::Error("take \"" + request.meta.id + "\" is already a recording (" +
                           std::string(store::RecordingStateName(r.state)) + ")");
    }
  }
  devices::TakeMetadata meta = request.meta;
  meta.rate_hz = s.recorder->rate_hz();
  auto id = s.store->BeginRecording(meta, s.recorder->layout());
  if (!id.ok()) return id.status();
  s.sink = std::make_unique<store::StoreRecordingSink>(s.store.get(), id.value());
  {
    std::lock_guard arrivals_lock(s.arrivals_mu);
    s.arrivals.clear();
    s.keep_arrivals = true;
  }
  if (efase::Status st = s.recorder->Start(*s.sink); !st.ok()) {
    (void)s.store->SetRecordingState(id.value(), store::RecordingState::kStopped);
    s.sink.reset();
    std::lock_guard arrivals_lock(s.arrivals_mu);
    s.keep_arrivals = false;
    return st;
  }
  if (s.video) {
    // Beside the database while recording; kept with the take once it is ingested.
    s.video_path = s.options.db + ".recording-" + std::to_string(id.value()) + ".avi";
    if (efase::Status st = s.video->Start(s.video_path); !st.ok()) {
      s.video_path.clear();
      s.hub->Publish("log", json{{"message", "no video for this take: " + st.message()}}.dump());
    }
  }
  s.recording = request;
  s.recording->meta = meta;
  s.recording_id = id.value();
  s.marks.clear();
  s.hub->Publish("recording",
                 json{{"state", "recording"}, {"take", meta.id}, {"recording", id.value()}}.dump());
  return json{{"take", meta.id}, {"recording", id.value()}, {"rate", meta.rate_hz}};
}

namespace {

// The take's clock from the arrival times of its frames (program frame index, seconds received):
// frame 0 of the take is program frame `first_index`.
ingest::TakeClock ClockOf(const std::vector<std::pair<int64_t, double>>& arrivals,
                          int64_t first_index,
                          int64_t frames,
                          double rate_hz) {
  ingest::TakeClock clock;
  for (const auto& [index, received] : arrivals) {
    const int64_t k = index - first_index;
    if (k >= 0 && k < frames) clock.Add(k, received, rate_hz);
  }
  return clock;
}

// The reference video of a take as attachments (the AVI at `path` and its frame times against
// the take's frame 0), and the line the take's log gets about it.
std::string AttachVideo(const Result<ingest::TakeVideo>& video,
                        const std::string& path,
                        const ingest::TakeClock& clock,
                        const std::string& take,
                        double rate_hz,
                        std::vector<store::Attachment>& attachments) {
  if (!video.ok()) return "video: not kept: " + video.message();
  const ingest::TakeVideo& v = video.value();
  std::ifstream in(path, std::ios::binary);
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                             std::istreambuf_iterator<char>());
  if (!clock.known() || v.frames() == 0 || bytes.empty()) {
    return "video: no frames were recorded" + (v.ended.empty() ? "" : " (" + v.ended + ")");
  }
  attachments.push_back({store::AttachmentKind::kVideo, take + ".avi", std::move(bytes)});
  const std::string times = ingest::VideoTimesJson(v, clock.start_s(), rate_hz);
  attachments.push_back({store::AttachmentKind::kVideoTimes,
                         take + ".video.json",
                         std::vector<uint8_t>(times.begin(), times.end())});
  char line[256];
  std::snprintf(line,
                sizeof line,
                "video: %lld frames of %dx%d from %s, %lld dropped",
                static_cast<long long>(v.frames()),
                v.width,
                v.height,
                v.camera.c_str(),
                static_cast<long long>(v.dropped));
  std::string note = line;
  if (!v.ended.empty()) {
    std::snprintf(
        line, sizeof line, "; the video ends at %.2f s of the take: ", v.ended_s - clock.start_s());
    note += line + v.ended;
  }
  return note;
}

// The trigger's marks (seconds on the stage's clock) as lines for the take's log, in seconds of
// the take.
std::vector<std::string> MarkNotes(const std::vector<double>& marks,
                                   const ingest::TakeClock& clock) {
  std::vector<std::string> notes;
  for (double m : marks) {
    char line[96];
    std::snprintf(line,
                  sizeof line,
                  "marked at %.2f s (the record trigger)",
                  clock.known() ? m - clock.start_s() : 0.0);
    notes.push_back(line);
  }
  return notes;
}

// What a stopped recording's job does: the recording becomes a clean take with its attachments
// and notes, and the database is rebuilt.
struct StoppedTake {
  std::string db;
  int64_t recording = 0;
  RecordRequest request;
  std::string video_note;
  std::vector<std::string> mark_notes;
  std::vector<store::Attachment> attachments;
};

Result<std::string> IngestStopped(const StoppedTake& t, JobContext& c) {
  auto store = store::Store::Open(t.db);
  if (!store.ok()) return store.status();
  const std::string& take = t.request.meta.id;
  c.progress({"clean", 0, 1, take});
  auto outcome = pipeline::ImportRecording(*store.value(), t.recording, {}, t.attachments);
  if (!outcome.ok()) return outcome.status();
  if (outcome->what != pipeline::ImportOutcome::What::kIngested) {
    return Status::Error("take \"" + take + "\": " + outcome->message);
  }
  if (!t.request.notes.empty()) {
    (void)store.value()->AppendLog(outcome->id, {"", "notes", t.request.notes});
  }
  if (!t.video_note.empty()) {
    (void)store.value()->AppendLog(outcome->id, {"", "video", t.video_note});
  }
  for (const std::string& m : t.mark_notes) {
    (void)store.value()->AppendLog(outcome->id, {"", "mark", m});
  }
  c.progress({"clean", 1, 1, take});
  c.hub->Publish("takes", json{{"take", outcome->id}, {"state", "clean"}}.dump());
  auto report = pipeline::Rebuild(*store.value(), {}, [&](const pipeline::RebuildProgress& p) {
    c.progress({p.stage, p.done, p.total, p.item});
  });
  if (!report.ok()) {
    return std::string("take " + outcome->id +
                       " cleaned and added; the database was not rebuilt: " + report.message());
  }
  c.hub->Publish("model", report->ToJson());
  c.hub->Publish("takes", json{{"take", outcome->id}, {"state", "in_database"}}.dump());
  return "take " + outcome->id + " cleaned and added (" + std::to_string(outcome->stats.frames) +
         " frames); the database is up to date (" + std::to_string(report->nodes) + " nodes)";
}

}  // namespace

Result<json> Stage::StopRecording() {
  State& s = *state_;
  std::lock_guard lock(s.mu);
  if (!s.recording) return Status::Error("not recording");
  Result<ingest::RecorderStatus> done = s.recorder->Stop();
  std::optional<Result<ingest::TakeVideo>> video;
  if (s.video && !s.video_path.empty()) video = s.video->Stop();
  std::vector<std::pair<int64_t, double>> arrivals;
  {
    std::lock_guard arrivals_lock(s.arrivals_mu);
    s.keep_arrivals = false;
    arrivals.swap(s.arrivals);
  }
  const std::string video_path = s.video_path;
  s.video_path.clear();
  // The AVI beside the database goes however this ends: its bytes are read into the take.
  struct RemoveFile {
    const std::string& path;
    ~RemoveFile() {
      std::error_code ec;
      if (!path.empty()) std::filesystem::remove(path, ec);
    }
  } remove_video{video_path};
  StoppedTake t;
  t.db = s.options.db;
  t.request = *s.recording;
  t.recording = s.recording_id;
  const int64_t id = t.recording;
  s.recording.reset();
  s.sink.reset();
  const efase::Status state = s.store->SetRecordingState(id, store::RecordingState::kStopped);
  if (!done.ok()) {
    return Status::Error(done.message() + " (frames up to the failure are kept in recording " +
                         std::to_string(id) + ")");
  }
  if (!state.ok()) return state;
  const std::string take = t.request.meta.id;  // t moves into the job
  if (!s.audio.empty() && s.audio_rate_hz > 0 && s.program_frames > 0 && done->first_index >= 0) {
    t.attachments.push_back(
        {store::AttachmentKind::kAudio, take + ".wav", s.AudioOf(done->first_index, done->frames)});
  }
  // The video and the trigger's marks, timed against the take's frame 0 (estimated from the
  // frames' arrivals).
  const double rate = s.recorder->rate_hz();
  const ingest::TakeClock clock = ClockOf(arrivals, done->first_index, done->frames, rate);
  if (video) t.video_note = AttachVideo(*video, video_path, clock, take, rate, t.attachments);
  t.mark_notes = MarkNotes(s.marks, clock);
  s.marks.clear();
  const std::string video_note = t.video_note;
  const int64_t job = s.jobs->Submit(
      "ingest", take, [t = std::move(t)](JobContext& c) { return IngestStopped(t, c); });
  s.hub->Publish("recording", json{{"state", "stopped"}, {"take", take}, {"recording", id}}.dump());
  return json{{"take", take},
              {"recording", id},
              {"frames", done->frames},
              {"seconds", done->seconds},
              {"gaps", done->gaps},
              {"video", video_note},
              {"job", job}};
}

}  // namespace efase::preview
