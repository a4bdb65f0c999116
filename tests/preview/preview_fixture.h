#pragma once

// What the preview tests share: the rebuilt simulated database, servers on loopback, and
// checks of JSON and error answers.

#include <chrono>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <httplib.h>
// <resolv.h>, which httplib.h includes, defines _res: a name Eigen's headers use.
#undef _res
#include <nlohmann/json.hpp>

#include "preview/server.h"

namespace efase::preview {

// The ingested, rebuilt six-sentence session, once per test process (tests copy it when they
// write).
const std::string& RebuiltDatabase();

// A copy of RebuiltDatabase() in `dir`; returns its path.
std::string CopyOfDatabase(const std::filesystem::path& dir);

// A server on any free port with `o`; null (and a test failure) when it does not start.
std::unique_ptr<Server> StartOrDie(ServerOptions o);
// A server on the database `db` without a stage device.
std::unique_ptr<Server> StartOn(const std::string& db);

// Posts `body` as JSON.
httplib::Result PostJson(httplib::Client& c, const std::string& path, const nlohmann::json& body);

// Copies take `from` of the database `db` as take `to`, with `audio` as its only attachment
// (none when empty) and no content hash; fails the test on an error.
void CopyTake(const std::string& db,
              const std::string& from,
              const std::string& to,
              const std::vector<uint8_t>& audio);

// The JSON body of an answer (checking its Content-Type); discarded JSON when there is none.
nlohmann::json Json(const httplib::Result& r);

// An error answer: the status and a JSON message that mentions `what`.
void ExpectError(const httplib::Result& r, int status, const std::string& what);

// Waits until `done` holds, polling; false after `timeout_s`.
template <typename F>
bool WaitFor(F done, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return done();
}

// Reads the event stream on a thread of its own until an event named `name` arrives (for up
// to 60 s).
class EventReader {
 public:
  EventReader(int port, const std::string& name);
  ~EventReader();
  // The event's data, once it came (waits for the stream to end); discarded JSON when none.
  nlohmann::json Data();
  // When it came (after Data()).
  std::chrono::steady_clock::time_point arrived() const { return arrived_; }

 private:
  std::string name_;
  std::mutex mu_;
  std::string received_, event_;
  bool opened_ = false;
  std::chrono::steady_clock::time_point arrived_;
  std::thread thread_;
};

// Waits until every job of the server is done or failed; false after `timeout_s`.
bool JobsFinish(httplib::Client& c, double timeout_s);

}  // namespace efase::preview
