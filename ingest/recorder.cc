#include "ingest/recorder.h"

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <vector>

namespace efase::ingest {

struct Recorder::State {
  devices::MarkerSource* source = nullptr;
  RecorderOptions options;
  std::thread worker;
  std::atomic<bool> quit{false};

  mutable std::mutex mu;
  mutable std::condition_variable changed;
  devices::MarkerLayout layout;                // under mu
  double rate_hz = 0;                          // under mu
  std::optional<devices::StreamFrame> latest;  // under mu
  RecordingSink* sink = nullptr;               // under mu; non-null while recording
  bool sink_failed = false;                    // under mu: the sink refused a write this take
  bool source_failed = false;                  // under mu: the source failed for good
  RecorderStatus status;                       // under mu
  double started_s = 0;                        // under mu: when Start came (steady clock)

  // Worker-only while recording.
  std::vector<float> pending;  // frames not yet handed to the sink
  int64_t pending_frames = 0;
  double last_flush_s = 0;
  std::optional<int64_t> last_index;
  double last_received_s = 0;

  void Run();
  // Appends a frame (or `gap` missing frames) to the pending buffer. Under mu.
  void AddFrame(const float* xyz, int markers);
  void AddGap(int64_t frames, const std::string& reason);
  // Hands the pending frames to the sink. Under mu.
  void Flush();
};

void Recorder::State::AddFrame(const float* xyz, int markers) {
  if (sink_failed) return;  // nothing more reaches the sink this take
  pending.insert(pending.end(), xyz, xyz + 3 * markers);
  ++pending_frames;
  ++status.frames;
}

void Recorder::State::AddGap(int64_t frames, const std::string& reason) {
  if (frames <= 0) return;
  // Frames before the gap go first, so the gap sits at the right place.
  Flush();
  if (sink == nullptr || sink_failed) return;
  const Status s = sink->AppendGap(frames, reason);
  if (!s.ok()) {
    sink_failed = true;
    status.last_error = s.message();
    return;
  }
  status.frames += frames;
  status.gap_frames += frames;
  status.frames_flushed += frames;
  ++status.gaps;
}

void Recorder::State::Flush() {
  if (sink != nullptr && pending_frames > 0 && !sink_failed) {
    const Status s = sink->Append(pending.data(), pending_frames);
    if (s.ok()) {
      status.frames_flushed += pending_frames;
    } else {
      sink_failed = true;
      status.last_error = s.message();
    }
  }
  pending.clear();
  pending_frames = 0;
  last_flush_s = devices::internal::MonotonicSeconds();
}

void Recorder::State::Run() {
  while (!quit.load()) {
    Result<std::optional<devices::StreamFrame>> next = source->Next(options.poll_s);
    if (options.on_frame && next.ok() && next->has_value()) options.on_frame(**next);
    std::unique_lock<std::mutex> lock(mu);
    if (!next.ok()) {
      // A permanent error (the sender's layout changed): what came before is kept, no more
      // frames are taken, and the recorder keeps answering.
      Flush();
      source_failed = true;
      if (status.last_error.empty()) status.last_error = next.message();
      lock.unlock();
      std::this_thread::sleep_for(std::chrono::duration<double>(options.poll_s));
      continue;
    }
    if (layout.names.empty() && !source->layout().names.empty()) {
      layout = source->layout();
      rate_hz = source->status().nominal_rate_hz;
      changed.notify_all();
    }
    if (next->has_value()) {
      devices::StreamFrame& frame = **next;
      const int markers = layout.size();
      if (sink != nullptr && frame.received_s >= started_s &&
          static_cast<int>(frame.xyz.size()) == 3 * markers) {
        if (last_index) {
          const int64_t jump = frame.index - *last_index;
          // Frames missing by the arrival times, with a second's slack for bursts.
          const auto by_time = static_cast<int64_t>(
              std::llround((frame.received_s - last_received_s) * rate_hz) - 1);
          if (jump > 1 && jump - 1 <= std::max<int64_t>(by_time, 0) + std::llround(rate_hz)) {
            AddGap(jump - 1,
                   "the sender's frames " + std::to_string(*last_index + 1) + " to " +
                       std::to_string(frame.index - 1) + " did not arrive");
          } else if (jump > 1 || jump <= 0) {
            // The sender restarted (or its count jumped beyond what the time allows): the gap
            // is the time nothing came.
            AddGap(by_time,
                   "the sender's frame count went from " + std::to_string(*last_index) + " to " +
                       std::to_string(frame.index) + "; gap taken from arrival times");
          }
        }
        if (!last_index) status.first_index = frame.index;
        AddFrame(frame.xyz.data(), markers);
        last_index = frame.index;
        last_received_s = frame.received_s;
      }
      latest = std::move(frame);
    }
    if (sink != nullptr &&
        devices::internal::MonotonicSeconds() - last_flush_s >= options.flush_interval_s) {
      Flush();
    }
    if (sink != nullptr && rate_hz > 0)
      status.seconds = static_cast<double>(status.frames) / rate_hz;
  }
}

Status RecorderOptions::Check() const {
  if (!(flush_interval_s > 0 && flush_interval_s <= 1)) {
    return Status::Error("RecorderOptions.flush_interval_s must be in (0, 1] s, got " +
                         std::to_string(flush_interval_s));
  }
  if (!(poll_s > 0 && poll_s <= flush_interval_s)) {
    return Status::Error("RecorderOptions.poll_s must be in (0, flush_interval_s], got " +
                         std::to_string(poll_s));
  }
  if (!(trailing_gap_s >= 0)) return Status::Error("RecorderOptions.trailing_gap_s must be >= 0");
  return Status::Ok();
}

Result<std::unique_ptr<Recorder>> Recorder::Create(devices::MarkerSource& source,
                                                   const RecorderOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  auto state = std::make_unique<State>();
  state->source = &source;
  state->options = options;
  State* s = state.get();
  state->worker = std::thread([s] { s->Run(); });
  return std::unique_ptr<Recorder>(new Recorder(std::move(state)));
}

Recorder::Recorder(std::unique_ptr<State> state) : state_(std::move(state)) {}

Recorder::~Recorder() {
  if (status().recording) (void)Stop();
  state_->quit = true;
  state_->worker.join();
}

devices::MarkerLayout Recorder::layout() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->layout;
}

double Recorder::rate_hz() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->rate_hz;
}

bool Recorder::WaitForLayout(double timeout_s) const {
  std::unique_lock<std::mutex> lock(state_->mu);
  return state_->changed.wait_for(lock,
                                  std::chrono::duration<double>(std::max(0.0, timeout_s)),
                                  [&] { return !state_->layout.names.empty(); });
}

Status Recorder::Start(RecordingSink& sink) {
  std::lock_guard<std::mutex> lock(state_->mu);
  State& s = *state_;
  if (s.sink != nullptr) return Status::Error("already recording");
  if (s.source_failed) return Status::Error("the source failed: " + s.status.last_error);
  if (s.layout.names.empty() || !(s.rate_hz > 0)) {
    return Status::Error("the source has not announced its markers and rate yet");
  }
  s.sink = &sink;
  s.sink_failed = false;
  s.status = {};
  s.status.recording = true;
  s.started_s = devices::internal::MonotonicSeconds();
  s.pending.clear();
  s.pending_frames = 0;
  s.last_flush_s = s.started_s;
  s.last_index.reset();
  s.last_received_s = s.started_s;
  return Status::Ok();
}

Result<RecorderStatus> Recorder::Stop() {
  std::lock_guard<std::mutex> lock(state_->mu);
  State& s = *state_;
  if (s.sink == nullptr) return Status::Error("not recording");
  // Nothing has come for a while (the connection is down): the take still lasts until now.
  const double now = devices::internal::MonotonicSeconds();
  if (s.last_index && !s.source_failed && !s.source->status().ended &&
      now - s.last_received_s > s.options.trailing_gap_s) {
    const auto lost = static_cast<int64_t>(std::floor((now - s.last_received_s) * s.rate_hz)) - 1;
    s.AddGap(lost,
             "no frames came in the last " + std::to_string(now - s.last_received_s) +
                 " s before the stop");
  }
  s.Flush();
  s.sink = nullptr;
  s.status.recording = false;
  s.status.seconds = static_cast<double>(s.status.frames) / s.rate_hz;
  if (!s.status.last_error.empty()) return Status::Error(s.status.last_error);
  return s.status;
}

RecorderStatus Recorder::status() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->status;
}

std::optional<devices::StreamFrame> Recorder::latest() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->latest;
}

}  // namespace efase::ingest
