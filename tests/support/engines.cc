#include "tests/support/engines.h"

#include <cstdint>
#include <filesystem>

#include "store/postgres_connection.h"
#include "store/sqlite_connection.h"
#include "tests/support/model_fixture.h"
#include "tests/support/postgres.h"
#include "tests/support/test_support.h"

namespace efase::store {

std::string EngineName(const ::testing::TestParamInfo<TestEngine>& info) {
  return info.param == TestEngine::kSqlite ? "sqlite" : "postgres";
}

std::string OnEachEngine::NewDatabase(const std::string& file) {
  if (OnPostgres()) return testing::FreshPostgresDatabase();
  return (NewFolder() / file).string();
}

std::filesystem::path OnEachEngine::NewFolder() {
  const std::filesystem::path dir = testing::CreateTestDir() / std::to_string(++folders_);
  std::filesystem::create_directories(dir);
  return dir;
}

std::string OnEachEngine::IngestedDatabase(const std::vector<std::string>& leave_out) {
  const std::string copy = pipeline::IngestedCopy(NewFolder(), leave_out);
  return OnPostgres() ? CopiedToServer(copy) : copy;
}

std::string OnEachEngine::CopyDatabase(const std::string& location) {
  if (OnPostgres()) return CopiedToServer(location);
  const std::filesystem::path copy = NewFolder() / std::filesystem::path(location).filename();
  std::filesystem::copy_file(location, copy);
  return copy.string();
}

std::string OnEachEngine::CopiedToServer(const std::string& location) {
  const std::string url = testing::FreshPostgresDatabase();
  auto from = store::OpenOrDie(location);
  auto to = store::OpenOrDie(url);
  if (from && to) {
    const auto copied = from->CopyTo(*to);
    EXPECT_TRUE(copied.ok()) << copied.message();
  }
  return url;
}

void OnEachEngine::ExpectFullRebuildAgrees(std::unique_ptr<Store>& store,
                                           const std::string& location) {
  store.reset();
  const std::string copy = CopyDatabase(location);
  store = store::OpenOrDie(location);
  auto full = store::OpenOrDie(copy);
  ASSERT_TRUE(store && full);
  pipeline::RebuildOptions options;
  options.full = true;
  pipeline::RebuildOrDie(*full, options);
  pipeline::ExpectSameModel(*store, *full, 1e-6);
}

std::string OnEachEngine::BlobLiteral(const std::vector<uint8_t>& bytes) const {
  static const char* hex = "0123456789abcdef";
  std::string digits;
  for (uint8_t b : bytes) {
    digits += hex[b >> 4];
    digits += hex[b & 15];
  }
  return OnPostgres() ? "'\\x" + digits + "'::bytea" : "x'" + digits + "'";
}

struct RawDb::Impl {
  std::unique_ptr<internal::Connection> db;
};

RawDb::RawDb(const std::string& location) : impl_(std::make_unique<Impl>()) {
  if (Store::IsServer(location)) {
    auto db = internal::PostgresConnection::Open(location);
    EXPECT_TRUE(db.ok()) << db.message();
    if (db.ok()) impl_->db = std::move(*db);
  } else {
    auto db = internal::SqliteConnection::Open(location, 5000);
    EXPECT_TRUE(db.ok()) << db.message();
    if (db.ok()) impl_->db = std::move(*db);
  }
}

RawDb::~RawDb() = default;

void RawDb::Exec(const std::string& sql) {
  ASSERT_TRUE(impl_->db) << sql;
  const Status s = impl_->db->Exec(sql);
  EXPECT_TRUE(s.ok()) << sql << ": " << s.message();
}

bool RawDb::TryExec(const std::string& sql) { return impl_->db && impl_->db->Exec(sql).ok(); }

std::vector<std::string> RawDb::FirstColumn(const std::string& sql, size_t most) {
  std::vector<std::string> values;
  if (!impl_->db) {
    ADD_FAILURE() << sql;
    return values;
  }
  internal::Query q = impl_->db->Prepare(sql);
  while (values.size() < most && q.Next()) values.push_back(q.IsNull(0) ? "" : q.Text(0));
  EXPECT_TRUE(q.status().ok()) << sql << ": " << q.status().message();
  return values;
}

std::string RawDb::Text(const std::string& sql) {
  const std::vector<std::string> first = FirstColumn(sql, 1);
  return first.empty() ? "" : first[0];
}

std::string RawDb::Column(const std::string& sql) {
  const std::vector<std::string> values = FirstColumn(sql, SIZE_MAX);
  std::string column;
  for (size_t i = 0; i < values.size(); ++i) column += (i == 0 ? "" : ",") + values[i];
  return column;
}

int64_t RawDb::Int(const std::string& sql) {
  const std::string text = Text(sql);
  return text.empty() ? -1 : std::stoll(text);
}

}  // namespace efase::store
