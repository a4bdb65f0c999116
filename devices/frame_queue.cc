#include "devices/frame_queue.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <system_error>

#include <fcntl.h>
#include <unistd.h>

namespace efase::devices::internal {

void FrameQueue::Push(StreamFrame frame, int64_t lost) {
  std::lock_guard<std::mutex> lock(mutex_);
  status_.frames_lost += lost;
  ++status_.frames_received;
  if (static_cast<int>(queue_.size()) >= capacity_) {
    queue_.pop_front();
    ++status_.frames_overflowed;
  }
  arrivals_.Add(frame.received_s);
  queue_.push_back(std::move(frame));
  cv_.notify_one();
}

Result<std::optional<StreamFrame>> FrameQueue::Pop(double timeout_s) {
  using Clock = std::chrono::steady_clock;
  const auto deadline =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                         timeout_s > 0 ? std::min(timeout_s, 3600.0) : 0.0));
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait_until(lock, deadline, [&] { return !queue_.empty() || fatal_.has_value(); });
  if (!queue_.empty()) {
    StreamFrame frame = std::move(queue_.front());
    queue_.pop_front();
    return std::optional<StreamFrame>(std::move(frame));
  }
  if (fatal_) return *fatal_;
  return std::optional<StreamFrame>();
}

void FrameQueue::Fail(const Status& error) {
  std::lock_guard<std::mutex> lock(mutex_);
  fatal_ = error;
  status_.last_error = error.message();
  status_.connected = false;
  cv_.notify_all();
}

void FrameQueue::Update(const std::function<void(SourceStatus&)>& change) {
  std::lock_guard<std::mutex> lock(mutex_);
  change(status_);
}

SourceStatus FrameQueue::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  SourceStatus s = status_;
  s.rate_hz = arrivals_.PerSecond(MonotonicSeconds());
  return s;
}

Result<std::unique_ptr<WakePipe>> WakePipe::Create() {
  int fds[2];
  if (pipe2(fds, O_CLOEXEC | O_NONBLOCK) != 0) {
    return Status::Error("cannot create the receiver's wake pipe: " +
                         std::system_category().message(errno));
  }
  return std::unique_ptr<WakePipe>(new WakePipe(fds[0], fds[1]));
}

WakePipe::~WakePipe() {
  close(read_);
  close(write_);
}

void WakePipe::Wake() {
  const char byte = 1;
  [[maybe_unused]] const ssize_t n = write(write_, &byte, 1);
}

}  // namespace efase::devices::internal
