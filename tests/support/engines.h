#pragma once

// The store's tests run on both engines: TEST_P suites over an OnEachEngine fixture, instantiated
// with EFASE_ON_EACH_ENGINE(Suite) as Suite.Test/sqlite and Suite.Test/postgres. A PostgreSQL
// database is a fresh one on the test run's private server (tests/support/postgres.h).

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "store/store.h"

namespace efase::store {

enum class TestEngine { kSqlite, kPostgres };

std::string EngineName(const ::testing::TestParamInfo<TestEngine>& info);

class OnEachEngine : public ::testing::TestWithParam<TestEngine> {
 public:
  bool OnPostgres() const { return GetParam() == TestEngine::kPostgres; }
  // A new, empty database for this test: `file` in a fresh folder, or a fresh database on the
  // server. Each call gives another one.
  std::string NewDatabase(const std::string& file = "efase.db");
  // The model fixture's ingested session (IngestedCopy) on this test's engine.
  std::string IngestedDatabase(const std::vector<std::string>& leave_out = {});
  // A new folder in this test's temporary folder.
  std::filesystem::path NewFolder();
  // A copy of the database at `location` (an SQLite file must be closed), as a new database.
  std::string CopyDatabase(const std::string& location);
  // Copies the database at `location` (closing `store` meanwhile and opening it again),
  // rebuilds the copy in full and expects the same model as `store` has.
  void ExpectFullRebuildAgrees(std::unique_ptr<Store>& store, const std::string& location);
  // An SQL literal of `bytes` as a blob, in this engine's spelling.
  std::string BlobLiteral(const std::vector<uint8_t>& bytes) const;

 private:
  // A fresh server database holding a copy of the one at `location`.
  std::string CopiedToServer(const std::string& location);
  int folders_ = 0;
};

#define EFASE_ON_EACH_ENGINE(Suite)                                                  \
  INSTANTIATE_TEST_SUITE_P(,                                                         \
                           Suite,                                                    \
                           ::testing::Values(::efase::store::TestEngine::kSqlite,    \
                                             ::efase::store::TestEngine::kPostgres), \
                           ::efase::store::EngineName)

// A second connection to a store's database, outside the Store, to look at and tamper with
// rows: SQL the engine runs as written.
class RawDb {
 public:
  explicit RawDb(const std::string& location);
  ~RawDb();
  RawDb(const RawDb&) = delete;
  RawDb& operator=(const RawDb&) = delete;

  void Exec(const std::string& sql);
  // Exec that may fail: true when it went through.
  bool TryExec(const std::string& sql);
  // The first column of the first row as text ("" without a row or for NULL).
  std::string Text(const std::string& sql);
  // The first column of every row as text, joined by commas.
  std::string Column(const std::string& sql);
  // The first column of the first `most` rows as text ("" for NULL).
  std::vector<std::string> FirstColumn(const std::string& sql, size_t most);
  // Text as an integer (-1 without a row).
  int64_t Int(const std::string& sql);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace efase::store
