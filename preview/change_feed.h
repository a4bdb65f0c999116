#pragma once

// Other processes' writes to the server's database — another stage's takes, another linguist's
// revisions, a rebuild on another machine — read from the store's change log and published to
// the pages as the events the server's own writes publish: "takes", "alignment", "model" and
// "nodes", each with "from" naming the process. The server's own changes are left out (it
// published them as it made them).

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <utility>

#include <nlohmann/json.hpp>

#include "preview/events.h"

#include "store/store.h"

namespace efase::preview {

// The event the pages get for `change`: its name ("" for none) and data.
std::pair<std::string, nlohmann::json> ChangeEvent(const store::StoreChange& change);

class ChangeFeed {
 public:
  // Follows the database `db` from its newest change on, on a thread of its own, publishing to
  // `hub`; `on_nodes(phone)` runs before a "nodes" event goes out (the server forgets that map).
  // A database it cannot reach is tried again every second.
  ChangeFeed(std::string db, EventHub& hub, std::function<void(const std::string&)> on_nodes);
  ~ChangeFeed();  // stops within a quarter of a second (or a connect attempt's timeout)
  ChangeFeed(const ChangeFeed&) = delete;
  ChangeFeed& operator=(const ChangeFeed&) = delete;

 private:
  void Run();
  void Follow();

  const std::string db_;
  EventHub& hub_;
  const std::function<void(const std::string&)> on_nodes_;
  std::unique_ptr<store::Store> store_;  // opened by the constructor, handed to the thread
  int64_t last_ = -1;                    // the newest change then (-1: not read yet)
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace efase::preview
