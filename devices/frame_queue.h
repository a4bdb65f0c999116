#pragma once

// What every network marker source shares between its receiver thread and its consumer: the
// queue of frames, the status, the arrival rate, and a permanent error. Internal to devices/.

#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>

#include "base/status.h"
#include "devices/marker_source.h"

namespace efase::devices::internal {

class FrameQueue {
 public:
  explicit FrameQueue(int capacity) : capacity_(capacity) {}

  // Queues a frame that `lost` frames of the sender's never preceded; beyond the capacity the
  // oldest is dropped (SourceStatus::frames_overflowed).
  void Push(StreamFrame frame, int64_t lost);

  // The oldest frame, waiting at most `timeout_s` (<= 0: not at all); the permanent error once
  // the queue is empty and one was set.
  Result<std::optional<StreamFrame>> Pop(double timeout_s);

  // Sets a permanent error: the source cannot go on (Next() returns it once the queue is empty).
  void Fail(const Status& error);

  // Changes the status under the queue's lock.
  void Update(const std::function<void(SourceStatus&)>& change);

  // The status, with the arrival rate of the last second.
  SourceStatus status() const;

 private:
  const int capacity_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;  // a frame was queued, or fatal_ was set
  std::deque<StreamFrame> queue_;
  ArrivalCounter arrivals_;
  SourceStatus status_;
  std::optional<Status> fatal_;
};

// A pipe a receiver thread polls beside its sockets, so that the destructor stops it at once.
class WakePipe {
 public:
  // Errors: the pipe cannot be made.
  static Result<std::unique_ptr<WakePipe>> Create();
  ~WakePipe();
  WakePipe(const WakePipe&) = delete;
  WakePipe& operator=(const WakePipe&) = delete;

  int fd() const { return read_; }  // readable once Wake() was called
  void Wake();

 private:
  WakePipe(int read, int write) : read_(read), write_(write) {}
  const int read_, write_;
};

}  // namespace efase::devices::internal
