#include "tests/preview/preview_fixture.h"

#include <unistd.h>

#include "pipeline/rebuild.h"
#include "store/store.h"
#include "tests/support/matchers.h"
#include "tests/support/model_fixture.h"
#include "tests/support/test_support.h"

namespace efase::preview {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string& RebuiltDatabase() {
  static const std::string path = [] {
    static const fs::path dir = [] {
      const fs::path d =
          fs::temp_directory_path() / ("efase_preview_test_" + std::to_string(::getpid()));
      fs::remove_all(d);
      fs::create_directories(d);
      testing::RemoveWhenAllPassed(d);
      return d;
    }();
    const std::string db = pipeline::IngestedCopy(dir);
    auto store = store::OpenOrDie(db);
    pipeline::RebuildOrDie(*store);
    return db;
  }();
  return path;
}

std::string CopyOfDatabase(const fs::path& dir) {
  const fs::path copy = dir / "stage.sqlite";
  fs::copy_file(RebuiltDatabase(), copy, fs::copy_options::overwrite_existing);
  return copy.string();
}

std::unique_ptr<Server> StartOrDie(ServerOptions o) {
  o.port = 0;
  auto server = Server::Start(o);
  EXPECT_TRUE(server.ok()) << server.message();
  return server.ok() ? std::move(server).value() : nullptr;
}

std::unique_ptr<Server> StartOn(const std::string& db) {
  ServerOptions o;
  o.db = db;
  o.device = "none";
  return StartOrDie(o);
}

httplib::Result PostJson(httplib::Client& c, const std::string& path, const json& body) {
  return c.Post(path.c_str(), body.dump(), "application/json");
}

void CopyTake(const std::string& db,
              const std::string& from,
              const std::string& to,
              const std::vector<uint8_t>& audio) {
  auto store = store::OpenOrDie(db);
  Result<store::TakeRecord> take = store->LoadTake(from);
  ASSERT_TRUE(take.ok()) << take.message();
  take->meta.id = to;
  take->content_hash.clear();
  take->attachments.clear();
  if (!audio.empty())
    take->attachments.push_back({store::AttachmentKind::kAudio, to + ".wav", audio});
  const Status inserted = store->InsertTake(*take);
  ASSERT_TRUE(inserted.ok()) << inserted.message();
}

json Json(const httplib::Result& r) {
  EXPECT_TRUE(r) << "no answer";
  if (!r) return json();
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json") << r->body;
  return json::parse(r->body, nullptr, false);
}

void ExpectError(const httplib::Result& r, int status, const std::string& what) {
  ASSERT_TRUE(r) << "no answer (" << httplib::to_string(r.error()) << "), expected " << status
                 << " about \"" << what << "\"";
  EXPECT_EQ(r->status, status) << r->body;
  const json body = json::parse(r->body, nullptr, false);
  ASSERT_TRUE(body.is_object()) << r->body;
  ASSERT_TRUE(body.contains("error")) << r->body;
  EXPECT_THAT(body["error"].get<std::string>(), HasSubstr(what)) << r->body;
}

EventReader::EventReader(int port, const std::string& name) : name_(name) {
  thread_ = std::thread([this, port] {
    httplib::Client c("127.0.0.1", port);
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    c.Get("/api/events?names=" + name_, [&](const char* data, size_t n) {
      std::lock_guard lock(mu_);
      received_.append(data, n);
      opened_ = true;
      const size_t at = received_.find("event: " + name_ + "\n");
      if (at != std::string::npos && received_.find("\n\n", at) != std::string::npos) {
        event_ = received_.substr(at, received_.find("\n\n", at) - at);
        arrived_ = std::chrono::steady_clock::now();
        return false;
      }
      return std::chrono::steady_clock::now() < end;
    });
  });
  EXPECT_TRUE(WaitFor(
      [this] {
        std::lock_guard lock(mu_);
        return opened_;
      },
      10));
}

EventReader::~EventReader() {
  if (thread_.joinable()) thread_.join();
}

json EventReader::Data() {
  if (thread_.joinable()) thread_.join();
  const size_t d = event_.find("data: ");
  return d == std::string::npos ? json() : json::parse(event_.substr(d + 6), nullptr, false);
}

bool JobsFinish(httplib::Client& c, double timeout_s) {
  return WaitFor(
      [&] {
        for (const json& j : Json(c.Get("/api/jobs"))) {
          if (j["state"] == "queued" || j["state"] == "running") return false;
        }
        return true;
      },
      timeout_s);
}

}  // namespace efase::preview
