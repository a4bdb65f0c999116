#include "ingest/take_video.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include <nlohmann/json.hpp>

#include "devices/video_codec.h"

namespace efase::ingest {
namespace {

double Monotonic() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

struct TakeVideoRecorder::State {
  CameraOpener open;
  std::thread thread;
  std::atomic<bool> quit{false};

  // The recorder's thread only.
  std::unique_ptr<devices::Camera> camera;
  devices::CameraFrame frame;
  std::vector<uint8_t> bgr;
  double next_open_s = 0;

  mutable std::mutex mu;  // everything below
  devices::CameraInfo info;
  devices::CameraFormat format;
  devices::CameraStatus status;
  std::optional<devices::CameraFrame> latest;
  std::unique_ptr<devices::VideoFileWriter> writer;
  std::optional<TakeVideo> take;  // while recording
  int64_t dropped_at_start = 0;
  int64_t dropped_before = 0;  // frames dropped by the cameras opened before this one
  Status write_error;

  void Run() {
    while (!quit) {
      if (!camera) {
        if (Monotonic() < next_open_s) {
          std::this_thread::sleep_for(std::chrono::milliseconds(50));
          continue;
        }
        Result<std::unique_ptr<devices::Camera>> opened = open();
        next_open_s = Monotonic() + 1.0;
        if (!opened.ok()) {
          std::lock_guard lock(mu);
          status.streaming = false;
          status.last_error = opened.message();
          continue;
        }
        camera = std::move(opened).value();
        std::lock_guard lock(mu);
        info = camera->info();
        format = camera->format();
        status = camera->status();
        status.dropped += dropped_before;
      }
      Result<bool> got = camera->Next(0.05, frame);
      if (!got.ok()) {
        std::lock_guard lock(mu);
        status = camera->status();
        dropped_before += status.dropped;  // a camera opened again counts from 0
        status.dropped = dropped_before;
        status.streaming = false;
        status.last_error = got.message();
        if (take && take->ended.empty()) {
          take->ended = got.message();
          take->ended_s = Monotonic();
        }
        camera.reset();
        next_open_s = Monotonic() + 1.0;
        continue;
      }
      if (!*got) continue;
      Deliver();
    }
  }

  // The frame into the take's video: a camera's JPEG as it came, YUYV pixels made a JPEG.
  void Record() {
    int w = frame.width, h = frame.height;
    if (frame.fourcc == "MJPG") {
      // A corrupt JPEG from the device is skipped; the video goes on with the next frame.
      if (!devices::JpegSize(frame.data, w, h).ok()) return;
      if (w == take->width && h == take->height &&
          devices::JpegHasHuffmanTables(frame.data.data(), frame.data.size())) {
        write_error = writer->AddJpeg(frame.data, w, h);  // stored as it came
      } else {
        if (!devices::DecodeJpeg(frame.data, bgr, w, h).ok()) return;
        write_error = writer->Add(bgr.data(), w, h);
      }
    } else if (frame.data.size() >= static_cast<size_t>(frame.width) * frame.height * 2) {
      devices::YuyvToBgr(frame.data.data(), frame.width, frame.height, bgr);
      write_error = writer->Add(bgr.data(), w, h);
    } else {
      return;  // a short YUYV frame
    }
    if (write_error.ok()) {
      take->times_s.push_back(frame.time_s);
    } else if (writer->full()) {  // the file can hold no more: the video ends, the take goes on
      take->ended = write_error.message();
      take->ended_s = Monotonic();
      write_error = Status::Ok();
    }
  }

  // A frame arrived: the latest for the live view and, while recording, into the video.
  void Deliver() {
    std::lock_guard lock(mu);
    status = camera->status();
    status.dropped += dropped_before;
    // After the camera was lost mid-take the video stays ended: the take's gap runs to its end.
    if (take && take->ended.empty() && writer && write_error.ok()) Record();
    if (!latest) latest.emplace();
    std::swap(*latest, frame);
  }
};

TakeVideoRecorder::TakeVideoRecorder(std::unique_ptr<State> state) : state_(std::move(state)) {}

TakeVideoRecorder::~TakeVideoRecorder() {
  state_->quit = true;
  if (state_->thread.joinable()) state_->thread.join();
  std::lock_guard lock(state_->mu);
  if (state_->writer) (void)state_->writer->Close();
}

Result<std::unique_ptr<TakeVideoRecorder>> TakeVideoRecorder::Create(CameraOpener open) {
  auto state = std::make_unique<State>();
  Result<std::unique_ptr<devices::Camera>> camera = open();
  if (!camera.ok()) return camera.status();
  state->camera = std::move(camera).value();
  state->info = state->camera->info();
  state->format = state->camera->format();
  state->status = state->camera->status();
  state->open = std::move(open);
  std::unique_ptr<TakeVideoRecorder> recorder(new TakeVideoRecorder(std::move(state)));
  State* s = recorder->state_.get();
  s->thread = std::thread([s] { s->Run(); });
  return recorder;
}

Status TakeVideoRecorder::Start(const std::string& path) {
  State& s = *state_;
  std::lock_guard lock(s.mu);
  if (s.take) return Status::Error("the camera is recording already");
  // The size of what the camera sends now; a camera that is away gets the size it had.
  const int width = s.latest ? s.latest->width : s.format.width;
  const int height = s.latest ? s.latest->height : s.format.height;
  const double fps = s.format.fps > 0 ? s.format.fps : 30;
  Result<std::unique_ptr<devices::VideoFileWriter>> writer =
      devices::VideoFileWriter::Create(path, width, height, fps);
  if (!writer.ok()) return writer.status();
  s.writer = std::move(writer).value();
  s.write_error = Status::Ok();
  TakeVideo take;
  take.path = path;
  take.width = width;
  take.height = height;
  take.fps = fps;
  take.camera = s.info.name;
  take.started_s = Monotonic();
  if (!s.status.streaming) {  // away already: an empty video that says why
    take.ended = s.status.last_error.empty() ? "the camera is not streaming" : s.status.last_error;
    take.ended_s = take.started_s;
  }
  s.dropped_at_start = s.status.dropped;
  s.take = std::move(take);
  return Status::Ok();
}

Result<TakeVideo> TakeVideoRecorder::Stop() {
  State& s = *state_;
  std::lock_guard lock(s.mu);
  if (!s.take) return Status::Error("the camera is not recording");
  TakeVideo take = std::move(*s.take);
  s.take.reset();
  take.stopped_s = Monotonic();
  take.dropped = s.status.dropped - s.dropped_at_start;
  const Status closed = s.writer->Close();
  s.writer.reset();
  if (!s.write_error.ok()) return s.write_error.WithContext("writing " + take.path);
  if (!closed.ok()) return closed;
  return take;
}

bool TakeVideoRecorder::recording() const {
  std::lock_guard lock(state_->mu);
  return state_->take.has_value();
}

std::optional<std::vector<uint8_t>> TakeVideoRecorder::LatestJpeg() const {
  std::lock_guard lock(state_->mu);
  if (!state_->latest) return std::nullopt;
  const devices::CameraFrame& f = *state_->latest;
  if (f.fourcc == "MJPG") return f.data;
  if (f.data.size() < static_cast<size_t>(f.width) * f.height * 2) return std::nullopt;
  std::vector<uint8_t> bgr;
  devices::YuyvToBgr(f.data.data(), f.width, f.height, bgr);
  Result<std::vector<uint8_t>> jpeg = devices::EncodeJpeg(bgr.data(), f.width, f.height, 80);
  if (!jpeg.ok()) return std::nullopt;
  return std::move(jpeg).value();
}

devices::CameraInfo TakeVideoRecorder::info() const {
  std::lock_guard lock(state_->mu);
  return state_->info;
}

devices::CameraFormat TakeVideoRecorder::format() const {
  std::lock_guard lock(state_->mu);
  return state_->format;
}

devices::CameraStatus TakeVideoRecorder::camera_status() const {
  std::lock_guard lock(state_->mu);
  return state_->status;
}

std::string VideoTimesJson(const TakeVideo& video, double take_start_s, double rate_hz) {
  nlohmann::json times = nlohmann::json::array();
  for (double t : video.times_s) times.push_back(std::round((t - take_start_s) * 1e6) / 1e6);
  return nlohmann::json({{"version", 1},
                         {"fps", video.fps},
                         {"width", video.width},
                         {"height", video.height},
                         {"frames", video.frames()},
                         {"time_s", times},
                         {"dropped", video.dropped},
                         {"ended", video.ended},
                         {"ended_at_s", video.ended.empty() ? 0.0 : video.ended_s - take_start_s},
                         {"camera", video.camera},
                         {"rate", rate_hz}})
      .dump();
}

void TakeClock::Add(int64_t frame, double received_s, double rate_hz) {
  if (!(rate_hz > 0)) return;
  const double start = received_s - static_cast<double>(frame) / rate_hz;
  if (!known_ || start < start_s_) start_s_ = start;
  known_ = true;
}

}  // namespace efase::ingest
