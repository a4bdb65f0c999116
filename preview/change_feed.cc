#include "preview/change_feed.h"

#include <chrono>
#include <memory>
#include <vector>

namespace efase::preview {
namespace {

using nlohmann::json;

constexpr double kWaitSeconds = 0.25;  // how soon a stop is seen

}  // namespace

std::pair<std::string, json> ChangeEvent(const store::StoreChange& c) {
  json detail = json::parse(c.detail, nullptr, false);
  if (!detail.is_object()) detail = json::object();
  json data;
  std::string name;
  if (c.kind == store::ChangeKind::kTake || c.kind == store::ChangeKind::kTakeDeleted) {
    name = "takes";
    data = {{"take", c.subject},
            {"state", c.kind == store::ChangeKind::kTake ? "in_database" : "deleted"}};
    if (detail.contains("frames")) data["frames"] = detail["frames"];
  } else if (c.kind == store::ChangeKind::kAlignment) {
    name = "alignment";
    data = {{"take", c.subject},
            {"revision", detail.value("revision", 0)},
            {"author", detail.value("author", "")},
            {"description", detail.value("description", "")}};
  } else if (c.kind == store::ChangeKind::kModel) {
    name = "model";
    data = detail;
  } else if (c.kind == store::ChangeKind::kNodes) {
    name = "nodes";
    data = {{"kind", detail.value("kind", "")},
            {"node", detail.value("node", 0)},
            {"phone", c.subject}};
  } else {
    return {"", json()};
  }
  data["from"] = c.origin;
  return {name, data};
}

ChangeFeed::ChangeFeed(std::string db,
                       EventHub& hub,
                       std::function<void(const std::string&)> on_nodes)
    : db_(std::move(db)), hub_(hub), on_nodes_(std::move(on_nodes)) {
  // Where the log is now, before the server answers anyone: a change made from then on is
  // published. (When the database cannot be read now, the thread starts from where it is once
  // it can.)
  if (auto opened = store::Store::Open(db_); opened.ok()) {
    if (const Result<int64_t> newest = (*opened)->LastChange(); newest.ok()) {
      store_ = std::move(*opened);
      last_ = *newest;
    }
  }
  thread_ = std::thread([this] { Run(); });
}

ChangeFeed::~ChangeFeed() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void ChangeFeed::Run() {
  // A change the feed cannot make into an event (out of memory, say) must not end the server:
  // it goes on after that change.
  while (!stop_) {
    try {
      Follow();
    } catch (const std::exception&) {
      std::this_thread::sleep_for(std::chrono::duration<double>(kWaitSeconds));
    }
  }
}

void ChangeFeed::Follow() {
  const std::string self = store::Store::Origin();
  std::unique_ptr<store::Store> store = std::move(store_);
  int64_t& last = last_;  // kept across an exception: the change that threw is not met again
  const auto pause = [this] {
    for (int i = 0; i < 4 && !stop_; ++i) {
      std::this_thread::sleep_for(std::chrono::duration<double>(kWaitSeconds));
    }
  };
  while (!stop_) {
    if (!store) {
      auto opened = store::Store::Open(db_);
      if (!opened.ok()) {
        pause();
        continue;
      }
      store = std::move(*opened);
    }
    if (last < 0) {
      const Result<int64_t> newest = store->LastChange();
      if (!newest.ok()) {
        store.reset();
        pause();
        continue;
      }
      last = *newest;
    }
    const Result<bool> changed = store->WaitForChange(last, kWaitSeconds);
    if (!changed.ok()) {
      store.reset();  // the server went away, say: connect again
      pause();
      continue;
    }
    if (!*changed) continue;
    const Result<std::vector<store::StoreChange>> changes = store->ChangesSince(last);
    if (!changes.ok()) {
      store.reset();
      pause();
      continue;
    }
    for (const store::StoreChange& c : *changes) {
      last = c.id;
      if (c.origin == self) continue;
      const auto [name, data] = ChangeEvent(c);
      if (name.empty()) continue;
      if (name == "nodes" && on_nodes_) on_nodes_(c.subject);
      hub_.Publish(name, data.dump(-1, ' ', false, json::error_handler_t::replace));
    }
  }
}

}  // namespace efase::preview
