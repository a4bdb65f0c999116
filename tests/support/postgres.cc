#include "tests/support/postgres.h"

#include <atomic>
#include <cstdlib>
#include <mutex>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "store/postgres_connection.h"

namespace efase::testing {

std::string PostgresServerUrl() {
  const char* url = std::getenv("EFASE_TEST_POSTGRES");
  if (url == nullptr || *url == 0) {
    ADD_FAILURE() << "EFASE_TEST_POSTGRES is not set: run the test through ctest (which starts "
                     "the private server), or start one with scripts/pg-test-server";
    return "";
  }
  return url;
}

std::string WithDatabase(const std::string& url, const std::string& name) {
  // postgresql:///postgres?host=... -> postgresql:///<name>?host=...
  const size_t scheme = url.find("://");
  const size_t slash = url.find('/', scheme == std::string::npos ? 0 : scheme + 3);
  if (slash == std::string::npos) return url + "/" + name;
  const size_t end = url.find('?', slash);
  return url.substr(0, slash + 1) + name + (end == std::string::npos ? "" : url.substr(end));
}

namespace {

// The databases this process made, by the test that made them. A test's databases are dropped
// when a later test asks for one (its own connections are closed by then) or when the process
// ends, so a whole run does not fill the disk.
class Made {
 public:
  ~Made() { DropAllBut(""); }

  void Add(const std::string& server, const std::string& test, const std::string& name) {
    std::lock_guard lock(mutex_);
    server_ = server;
    made_.push_back({test, name});
  }

  void DropAllBut(const std::string& test) {
    std::lock_guard lock(mutex_);
    if (made_.empty()) return;
    auto admin = store::internal::PostgresConnection::Open(server_);
    if (!admin.ok()) return;
    std::vector<std::pair<std::string, std::string>> kept;
    for (const auto& [owner, name] : made_) {
      if (owner == test && !test.empty()) {
        kept.push_back({owner, name});
      } else {
        (void)(*admin)->Exec("DROP DATABASE IF EXISTS " + name + " WITH (FORCE)");
      }
    }
    made_ = std::move(kept);
  }

 private:
  std::mutex mutex_;
  std::string server_;
  std::vector<std::pair<std::string, std::string>> made_;  // (test, database)
};

Made& MadeDatabases() {
  static Made made;
  return made;
}

std::string CurrentTest() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return info ? std::string(info->test_suite_name()) + "." + info->name() : "(no test)";
}

}  // namespace

std::string FreshPostgresDatabase() {
  static std::atomic<int> counter{0};
  const std::string server = PostgresServerUrl();
  if (server.empty()) return "";
  const std::string test = CurrentTest();
  MadeDatabases().DropAllBut(test);
  const std::string name = "efase_t" + std::to_string(::getpid()) + "_" + std::to_string(++counter);
  auto admin = store::internal::PostgresConnection::Open(server);
  if (!admin.ok()) {
    ADD_FAILURE() << admin.message();
    return "";
  }
  // CREATE DATABASE cannot run in a multi-statement string (an implicit transaction).
  for (const std::string& sql : {"DROP DATABASE IF EXISTS " + name, "CREATE DATABASE " + name}) {
    const Status s = (*admin)->Exec(sql);
    if (!s.ok()) {
      ADD_FAILURE() << s.message();
      return "";
    }
  }
  MadeDatabases().Add(server, test, name);
  return WithDatabase(server, name);
}

}  // namespace efase::testing
