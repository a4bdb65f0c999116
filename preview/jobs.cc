#include "preview/jobs.h"

#include <chrono>

#include <nlohmann/json.hpp>

namespace efase::preview {

using nlohmann::json;

struct Jobs::Job {
  int64_t id = 0;
  std::string kind, what;
  std::function<Result<std::string>(JobContext&)> run;
  std::string state = "queued";
  JobProgress progress;
  std::string message;
  double seconds = 0;
};

namespace {

json JobJson(const Jobs::Job& j);

}  // namespace

Jobs::Jobs(EventHub& hub) : hub_(hub), worker_([this] { Run(); }) {}

Jobs::~Jobs() {
  {
    std::lock_guard lock(mu_);
    quit_ = true;
  }
  changed_.notify_all();
  worker_.join();
}

int64_t Jobs::SubmitUnlessQueued(std::string kind,
                                 std::string what,
                                 std::function<Result<std::string>(JobContext&)> run) {
  std::unique_lock lock(mu_);
  for (const Job& j : jobs_) {
    if (j.kind == kind && j.state == "queued") return j.id;
  }
  return Add(lock, std::move(kind), std::move(what), std::move(run));
}

int64_t Jobs::Submit(std::string kind,
                     std::string what,
                     std::function<Result<std::string>(JobContext&)> run) {
  std::unique_lock lock(mu_);
  return Add(lock, std::move(kind), std::move(what), std::move(run));
}

int64_t Jobs::Add(std::unique_lock<std::mutex>& lock,
                  std::string kind,
                  std::string what,
                  std::function<Result<std::string>(JobContext&)> run) {
  Job job;
  job.id = next_id_++;
  job.kind = std::move(kind);
  job.what = std::move(what);
  job.run = std::move(run);
  jobs_.push_back(std::move(job));
  // Keep the 50 most recent that are finished, and every one still to run.
  while (jobs_.size() > 50 && (jobs_.front().state == "done" || jobs_.front().state == "failed")) {
    jobs_.pop_front();
  }
  const int64_t id = jobs_.back().id;
  Publish(jobs_.back());
  lock.unlock();
  changed_.notify_all();
  return id;
}

bool Jobs::Pending(const std::string& kind) const {
  std::lock_guard lock(mu_);
  for (const Job& j : jobs_) {
    if (j.kind == kind && (j.state == "queued" || j.state == "running")) return true;
  }
  return false;
}

json Jobs::List() const {
  std::lock_guard lock(mu_);
  json out = json::array();
  for (const Job& j : jobs_) out.push_back(JobJson(j));
  return out;
}

bool Jobs::WaitIdle(double timeout_s) const {
  std::unique_lock lock(mu_);
  return changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] {
    for (const Job& j : jobs_) {
      if (j.state == "queued" || j.state == "running") return false;
    }
    return true;
  });
}

void Jobs::Publish(const Job& job) { hub_.Publish("job", JobJson(job).dump()); }

void Jobs::Run() {
  std::unique_lock lock(mu_);
  while (true) {
    Job* next = nullptr;
    changed_.wait(lock, [&] {
      if (quit_) return true;
      for (Job& j : jobs_) {
        if (j.state == "queued") {
          next = &j;
          return true;
        }
      }
      return false;
    });
    if (quit_) return;
    const int64_t id = next->id;
    next->state = "running";
    Publish(*next);
    auto run = next->run;
    lock.unlock();
    auto find = [&]() -> Job* {
      for (Job& j : jobs_) {
        if (j.id == id) return &j;
      }
      return nullptr;
    };
    const auto start = std::chrono::steady_clock::now();
    auto last = start - std::chrono::seconds(1);
    JobContext context;
    context.hub = &hub_;
    context.progress = [&](const JobProgress& p) {
      const auto now = std::chrono::steady_clock::now();
      // At most ten events a second, and always the end of a stage.
      if (now - last < std::chrono::milliseconds(100) && p.done != p.total) return;
      last = now;
      std::lock_guard relock(mu_);
      if (Job* j = find()) {
        j->progress = p;
        Publish(*j);
      }
    };
    Result<std::string> result = Status::Error("the job did not run");
    try {
      result = run(context);
    } catch (const std::exception& e) {
      result = Status::Error(std::string("internal error: ") + e.what());
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    lock.lock();
    if (Job* j = find()) {
      j->state = result.ok() ? "done" : "failed";
      j->message = result.ok() ? result.value() : result.message();
      j->seconds = seconds;
      j->run = nullptr;
      Publish(*j);
    }
    changed_.notify_all();
  }
}

namespace {

json JobJson(const Jobs::Job& j) {
  return {{"id", j.id},
          {"kind", j.kind},
          {"what", j.what},
          {"state", j.state},
          {"progress",
           {{"stage", j.progress.stage},
            {"done", j.progress.done},
            {"total", j.progress.total},
            {"item", j.progress.item}}},
          {"message", j.message},
          {"seconds", j.seconds}};
}

}  // namespace

}  // namespace efase::preview
