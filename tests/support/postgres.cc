#include "tests/support/postgres.h"

#include <atomic>
#include <cstdlib>

#include <gtest/gtest.h>
#include <unistd.h>

#include "database/postgres_connection.h"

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

std::string FreshPostgresDatabase() {
  static std::atomic<int> counter{0};
  const std::string server = PostgresServerUrl();
  if (server.empty()) return "";
  const std::string name = "efase_t" + std::to_string(::getpid()) + "_" + std::to_string(++counter);
  auto admin = database::internal::PostgresConnection::Open(server);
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
  return WithDatabase(server, name);
}

}  // namespace efase::testing
