#pragma once

// Background jobs of the stage server (ingesting a recorded take, rebuilding the motion
// database): run one at a time on a worker thread, so requests return at once and the API and
// the UI stay responsive. Every change of a job's state or progress is published on the event
// hub as a "job" event; the list of recent jobs is there for GET /api/jobs.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include <nlohmann/json_fwd.hpp>

#include "base/status.h"
#include "preview/events.h"

namespace efase::preview {

struct JobProgress {
  std::string stage;  // what the job is doing ("maps", "clean", ...)
  int64_t done = 0;
  int64_t total = 0;
  std::string item;  // the current item ("aa", a take id)
};

// What a job's function gets: report progress (rate-limited here) and publish other events.
struct JobContext {
  std::function<void(const JobProgress&)> progress;
  EventHub* hub = nullptr;
};

class Jobs {
 public:
  struct Job;  // one job's record (jobs.cc)

  explicit Jobs(EventHub& hub);
  ~Jobs();  // waits for the running job; queued ones are dropped
  Jobs(const Jobs&) = delete;
  Jobs& operator=(const Jobs&) = delete;

  // Queues `run` under `kind` ("ingest", "rebuild"); returns its id. `run` returns what it did
  // as a one-line message, or an error.
  int64_t Submit(std::string kind,
                 std::string what,
                 std::function<Result<std::string>(JobContext&)> run);
  // The id of a job of `kind` that is queued and has not started, if there is one (it will see
  // every change made before this call); otherwise queues `run` as Submit does. One step, so
  // two callers at once queue one job.
  int64_t SubmitUnlessQueued(std::string kind,
                             std::string what,
                             std::function<Result<std::string>(JobContext&)> run);
  // Whether a job of `kind` is queued or running.
  bool Pending(const std::string& kind) const;
  // The recent jobs (at most 50), newest last: id, kind, what, state (queued, running, done,
  // failed), progress {stage, done, total, item}, message, seconds.
  nlohmann::json List() const;
  // Waits until no job is queued or running, up to `timeout_s`; false on timeout.
  bool WaitIdle(double timeout_s) const;

 private:
  void Run();
  void Publish(const Job& job);
  // Queues a job with `lock` (on mu_) held, releases it, and wakes the worker.
  int64_t Add(std::unique_lock<std::mutex>& lock,
              std::string kind,
              std::string what,
              std::function<Result<std::string>(JobContext&)> run);

  EventHub& hub_;
  mutable std::mutex mu_;
  mutable std::condition_variable changed_;
  std::deque<Job> jobs_;  // recent, in submission order
  int64_t next_id_ = 1;
  bool quit_ = false;
  std::thread worker_;
};

}  // namespace efase::preview
