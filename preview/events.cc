#include "preview/events.h"

#include <algorithm>
#include <chrono>

namespace efase::preview {

std::string SseEvent(std::string_view name, int64_t id, std::string_view data) {
  std::string s;
  s.reserve(name.size() + data.size() + 40);
  s += "event: ";
  s += name;
  s += "\nid: ";
  s += std::to_string(id);
  s += "\ndata: ";
  s += data;
  s += "\n\n";
  return s;
}

Subscription::Subscription(EventHub* hub,
                           std::vector<std::string> names,
                           size_t limit_bytes,
                           std::shared_ptr<std::atomic<int64_t>> total,
                           int64_t total_limit)
    : hub_(hub),
      names_(std::move(names)),
      limit_bytes_(limit_bytes),
      total_(std::move(total)),
      total_limit_(total_limit) {}

void Subscription::Forget(size_t bytes) {
  bytes_ -= bytes;
  *total_ -= static_cast<int64_t>(bytes);
}

Subscription::~Subscription() { Close(); }

void Subscription::Push(const std::shared_ptr<const std::string>& event, std::string_view name) {
  if (!names_.empty() && std::find(names_.begin(), names_.end(), name) == names_.end()) return;
  std::function<void()> notify;
  {
    std::lock_guard lock(mu_);
    if (closed_) return;
    notify = notify_;
    queue_.push_back(event);
    bytes_ += event->size();
    *total_ += static_cast<int64_t>(event->size());
    while (queue_.size() > 1 && (bytes_ > limit_bytes_ || *total_ > total_limit_)) {
      Forget(queue_.front()->size());
      queue_.pop_front();
      ++dropped_;
    }
  }
  ready_.notify_one();
  if (notify) notify();
}

void Subscription::SetNotify(std::function<void()> notify) {
  std::lock_guard lock(mu_);
  notify_ = std::move(notify);
}

bool Subscription::Take(std::string& out, double timeout_s, size_t max_bytes) {
  std::unique_lock lock(mu_);
  ready_.wait_for(lock, std::chrono::duration<double>(std::max(0.0, timeout_s)), [&] {
    return closed_ || !queue_.empty();
  });
  if (closed_) return false;
  size_t taken = 0;
  while (!queue_.empty() && (taken == 0 || taken + queue_.front()->size() <= max_bytes)) {
    out += *queue_.front();
    taken += queue_.front()->size();
    Forget(queue_.front()->size());
    queue_.pop_front();
  }
  return true;
}

int64_t Subscription::dropped() const {
  std::lock_guard lock(mu_);
  return dropped_;
}

void Subscription::Close() {
  EventHub* hub = nullptr;
  {
    std::lock_guard lock(mu_);
    if (closed_ && hub_ == nullptr) return;
    closed_ = true;
    queue_.clear();
    Forget(bytes_);
    hub = hub_;
    hub_ = nullptr;
  }
  ready_.notify_all();
  if (hub != nullptr) hub->Remove(this);
}

EventHub::EventHub(size_t queue_limit_bytes, size_t total_limit_bytes)
    : limit_bytes_(queue_limit_bytes), total_limit_bytes_(total_limit_bytes) {}

EventHub::~EventHub() { Close(); }

std::shared_ptr<Subscription> EventHub::Subscribe(std::vector<std::string> names) {
  std::shared_ptr<Subscription> s(new Subscription(
      this, std::move(names), limit_bytes_, total_, static_cast<int64_t>(total_limit_bytes_)));
  std::lock_guard lock(mu_);
  if (closed_) {
    s->hub_ = nullptr;
    s->closed_ = true;
  } else {
    subscribers_.push_back(s.get());
  }
  return s;
}

void EventHub::Publish(std::string_view name, std::string_view data) {
  std::lock_guard lock(mu_);
  if (closed_) return;
  const auto event = std::make_shared<const std::string>(SseEvent(name, next_id_++, data));
  ++published_;
  for (Subscription* s : subscribers_) s->Push(event, name);
}

void EventHub::Remove(Subscription* s) {
  std::lock_guard lock(mu_);
  auto it = std::find(subscribers_.begin(), subscribers_.end(), s);
  if (it != subscribers_.end()) {
    dropped_gone_ += s->dropped_;  // s's own mutex is not needed: it is closed
    subscribers_.erase(it);
  }
}

void EventHub::Close() {
  std::vector<Subscription*> all;
  std::vector<std::function<void()>> notifies;
  {
    std::lock_guard lock(mu_);
    closed_ = true;
    all.swap(subscribers_);
    for (Subscription* s : all) {
      std::lock_guard sl(s->mu_);
      dropped_gone_ += s->dropped_;
      s->closed_ = true;
      s->hub_ = nullptr;
      s->queue_.clear();
      s->Forget(s->bytes_);
      if (s->notify_) notifies.push_back(s->notify_);
      // Under its lock: once released, the subscription may be destroyed by its owner.
      s->ready_.notify_all();
    }
  }
  for (auto& notify : notifies) notify();
}

EventHubStats EventHub::stats() const {
  std::lock_guard lock(mu_);
  EventHubStats st;
  st.subscribers = static_cast<int>(subscribers_.size());
  st.published = published_;
  st.dropped = dropped_gone_;
  for (Subscription* s : subscribers_) {
    std::lock_guard sl(s->mu_);
    st.dropped += s->dropped_;
    st.queued_bytes += static_cast<int64_t>(s->bytes_);
  }
  return st;
}

}  // namespace efase::preview
