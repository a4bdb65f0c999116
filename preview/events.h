#pragma once

// The live event stream of the stage server: named events (marker frames from the stage
// device, device status, database changes, job progress) published once and fanned out to every
// subscriber as Server-Sent Events text. Each subscriber has its own bounded queue: a client that
// stops reading loses its own oldest events (counted) once its queue is full, and never slows
// the publisher or the other clients. Memory is bounded by the queue limit per subscriber and by
// a limit over all of them: past that, a subscriber that receives an event loses its own oldest
// ones.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

namespace efase::preview {

struct EventHubStats {
  int subscribers = 0;
  int64_t published = 0;  // events published
  int64_t dropped = 0;    // events dropped from full queues, over all subscribers
  int64_t queued_bytes = 0;
};

class EventHub;

// One client's queue. Thread-safe.
class Subscription {
 public:
  // Waits up to `timeout_s` for events and appends every queued one to `out` as SSE text (at
  // most `max_bytes` of it; the rest stays queued). False when the hub closed or the
  // subscription was closed, with nothing appended.
  bool Take(std::string& out, double timeout_s, size_t max_bytes = size_t{1} << 20);
  // Calls `notify` (on the publishing thread, without this subscription's lock) whenever an event
  // is queued and when the subscription ends, so an event-driven writer knows to Take; null: none.
  void SetNotify(std::function<void()> notify);
  // Events this subscriber lost because its queue was full.
  int64_t dropped() const;
  void Close();
  ~Subscription();

 private:
  friend class EventHub;
  Subscription(EventHub* hub,
               std::vector<std::string> names,
               size_t limit_bytes,
               std::shared_ptr<std::atomic<int64_t>> total,
               int64_t total_limit);
  void Forget(size_t bytes);  // `bytes` leave the queue (holds mu_)
  void Push(const std::shared_ptr<const std::string>& event, std::string_view name);

  EventHub* hub_;
  std::vector<std::string> names_;  // the events it wants; empty: all
  size_t limit_bytes_;
  std::shared_ptr<std::atomic<int64_t>> total_;  // queued over all subscribers
  int64_t total_limit_;
  mutable std::mutex mu_;
  std::condition_variable ready_;
  std::deque<std::shared_ptr<const std::string>> queue_;
  std::function<void()> notify_;
  size_t bytes_ = 0;
  int64_t dropped_ = 0;
  bool closed_ = false;
};

class EventHub {
 public:
  // `queue_limit_bytes`: each subscriber's queue bound; `total_limit_bytes`: all of them.
  explicit EventHub(size_t queue_limit_bytes = size_t{4} << 20,
                    size_t total_limit_bytes = size_t{256} << 20);
  ~EventHub();
  EventHub(const EventHub&) = delete;
  EventHub& operator=(const EventHub&) = delete;

  // A new subscriber to the events named in `names` (all when empty). It receives what is
  // published from now on.
  std::shared_ptr<Subscription> Subscribe(std::vector<std::string> names = {});
  // Publishes one event: `name` and its data (JSON, one line). Thread-safe; never blocks on a
  // subscriber.
  void Publish(std::string_view name, std::string_view data);
  // Ends every subscription (their Take returns false) and refuses new ones.
  void Close();
  EventHubStats stats() const;

 private:
  friend class Subscription;
  void Remove(Subscription* s);

  size_t limit_bytes_;
  size_t total_limit_bytes_;
  std::shared_ptr<std::atomic<int64_t>> total_ = std::make_shared<std::atomic<int64_t>>(0);
  mutable std::mutex mu_;
  std::vector<Subscription*> subscribers_;
  int64_t published_ = 0;
  int64_t next_id_ = 1;
  int64_t dropped_gone_ = 0;  // drops of subscribers that are gone
  bool closed_ = false;
};

// `event: NAME\nid: ID\ndata: DATA\n\n`, the SSE framing of one event (DATA must be one line).
std::string SseEvent(std::string_view name, int64_t id, std::string_view data);

}  // namespace efase::preview
