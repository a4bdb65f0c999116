#pragma once

// The test run's private PostgreSQL server (tests/CMakeLists.txt's `postgres` fixture, or one
// started by hand with scripts/pg-test-server and its URL in EFASE_TEST_POSTGRES).

#include <string>

namespace efase::testing {

// The URL of the server's maintenance database, from EFASE_TEST_POSTGRES; fails the test when
// it is not set.
std::string PostgresServerUrl();

// A fresh, empty database on that server for the running test (created now; its name made of
// the process and a counter): its URL. Fails the test and returns "" on an error. The databases
// of earlier tests are dropped then, and the rest when the process ends.
std::string FreshPostgresDatabase();

// `url` (a URL of the test server) with database `name` instead of its own.
std::string WithDatabase(const std::string& url, const std::string& name);

}  // namespace efase::testing
