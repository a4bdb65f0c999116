// The PostgreSQL connection on the test run's private server: values of every kind through
// prepared statements, rows changed, transactions and the write lock, and clear errors for a
// server that cannot be reached, a role or a database that does not exist, and bad SQL.

#include "store/postgres_connection.h"

#include <cmath>
#include <cstring>
#include <limits>

#include <gtest/gtest.h>

#include "tests/support/matchers.h"
#include "tests/support/postgres.h"

namespace efase::store::internal {
namespace {

std::unique_ptr<PostgresConnection> OpenOrDie(const std::string& url) {
  auto db = PostgresConnection::Open(url);
  EXPECT_TRUE(db.ok()) << db.message();
  return db.ok() ? std::move(*db) : nullptr;
}

TEST(PostgresConnection, PlaceholdersAndRedaction) {
  EXPECT_EQ(PostgresConnection::Placeholders("SELECT ?1, '?2', \"?3\", ?12 FROM t WHERE a = ?2"),
            "SELECT $1, '?2', \"?3\", $12 FROM t WHERE a = $2");
  EXPECT_EQ(PostgresConnection::Redacted("postgresql://ana:secret@db.studio:5432/efase"),
            "postgresql://ana@db.studio:5432/efase");
  EXPECT_EQ(PostgresConnection::Redacted("postgresql:///efase?host=/tmp/x"),
            "postgresql:///efase?host=/tmp/x");
  EXPECT_EQ(PostgresConnection::Redacted(
                "postgresql:///efase?password=a&host=/tmp/x&sslpassword=b&pass%77ord=c&user=ana"),
            "postgresql:///efase?host=/tmp/x&user=ana");
  EXPECT_EQ(PostgresConnection::Redacted("postgresql://ana:x@h/db?password=y"),
            "postgresql://ana@h/db");
}

TEST(PostgresConnection, ValuesOfEveryKindRoundTrip) {
  auto db = OpenOrDie(testing::FreshPostgresDatabase());
  ASSERT_TRUE(db);
  ASSERT_TRUE(db->Exec("CREATE TABLE t (id BIGINT PRIMARY KEY, x DOUBLE PRECISION, s TEXT, "
                       "b BYTEA, n BIGINT)")
                  .ok());
  const float frame[3] = {1.5f, std::nanf(""), -2.25f};
  {
    Query q = db->Prepare("INSERT INTO t (id, x, s, b, n) VALUES (?1, ?2, ?3, ?4, ?5)");
    q.BindInt(1, std::numeric_limits<int64_t>::min())
        .BindDouble(2, 0.1)
        .BindText(3, "naïve ' quote")
        .BindBlob(4, frame, sizeof frame)
        .BindNull(5);
    ASSERT_TRUE(q.Run().ok()) << q.status().message();
    EXPECT_EQ(db->Changes(), 1);
  }
  {
    Query q = db->Prepare("INSERT INTO t (id, x, s, b, n) VALUES (?1, ?2, ?3, ?4, ?5)");
    q.BindInt(1, 7).BindDouble(2, -1e300).BindText(3, "").BindBlob(4, nullptr, 0).BindInt(5, 3);
    ASSERT_TRUE(q.Run().ok()) << q.status().message();
  }
  Query q = db->Prepare("SELECT id, x, s, b, n FROM t ORDER BY id");
  ASSERT_TRUE(q.Next()) << q.status().message();
  EXPECT_EQ(q.Int(0), std::numeric_limits<int64_t>::min());
  EXPECT_EQ(q.Double(1), 0.1);
  EXPECT_EQ(q.Text(2), "naïve ' quote");
  ASSERT_EQ(q.Blob(3).size(), sizeof frame);
  float back[3];
  std::memcpy(back, q.Blob(3).data(), sizeof back);
  EXPECT_EQ(back[0], 1.5f);
  EXPECT_TRUE(std::isnan(back[1]));
  EXPECT_EQ(back[2], -2.25f);
  EXPECT_TRUE(q.IsNull(4));
  ASSERT_TRUE(q.Next());
  EXPECT_EQ(q.Int(0), 7);
  EXPECT_EQ(q.Double(1), -1e300);
  EXPECT_EQ(q.Text(2), "");
  EXPECT_FALSE(q.IsNull(2));
  EXPECT_TRUE(q.Blob(3).empty());
  EXPECT_FALSE(q.IsNull(3));
  EXPECT_EQ(q.Int(4), 3);
  EXPECT_FALSE(q.Next());
  EXPECT_TRUE(q.status().ok());
  {
    Query u = db->Prepare("UPDATE t SET n = ?1 WHERE id > ?2");
    u.BindInt(1, 5).BindInt(2, std::numeric_limits<int64_t>::min());
    ASSERT_TRUE(u.Run().ok());
    EXPECT_EQ(db->Changes(), 1);
  }
  // The same statement again: prepared once, bound afresh.
  Query again = db->Prepare("SELECT count(*) FROM t WHERE n = ?1");
  again.BindInt(1, 5);
  ASSERT_TRUE(again.Next());
  EXPECT_EQ(again.Int(0), 1);
}

TEST(PostgresConnection, TransactionsRollBackAndWritersQueue) {
  const std::string url = testing::FreshPostgresDatabase();
  auto a = OpenOrDie(url);
  auto b = OpenOrDie(url);
  ASSERT_TRUE(a && b);
  ASSERT_TRUE(a->Exec("CREATE TABLE t (id BIGINT PRIMARY KEY)").ok());
  {
    Transaction txn(*a);
    ASSERT_TRUE(txn.Begin(Transaction::Mode::kWrite).ok());
    EXPECT_FALSE(a->AutoCommit());
    ASSERT_TRUE(a->Exec("INSERT INTO t VALUES (1)").ok());
    // Another connection cannot take the write lock meanwhile.
    Query probe = b->Prepare("SELECT pg_try_advisory_xact_lock(?1)");
    probe.BindInt(1, kWriteLockKey);
    ASSERT_TRUE(probe.Next()) << probe.status().message();
    EXPECT_EQ(probe.Int(0), 0);
  }  // not committed: rolled back
  EXPECT_TRUE(a->AutoCommit());
  Query count = b->Prepare("SELECT count(*) FROM t");
  ASSERT_TRUE(count.Next());
  EXPECT_EQ(count.Int(0), 0);
}

TEST(PostgresConnection, ClearErrors) {
  const std::string server = testing::PostgresServerUrl();
  auto unreachable =
      PostgresConnection::Open("postgresql:///efase?host=/nonexistent/socket&connect_timeout=2");
  ASSERT_FALSE(unreachable.ok());
  EXPECT_THAT(unreachable.message(), HasSubstr("cannot connect to postgresql:///efase"))
      << unreachable.message();
  EXPECT_EQ(unreachable.message().find('\n'), std::string::npos);
  auto no_db = PostgresConnection::Open(testing::WithDatabase(server, "no_such_database"));
  ASSERT_FALSE(no_db.ok());
  EXPECT_THAT(no_db.message(), HasSubstr("no_such_database")) << no_db.message();
  const std::string stranger = server.substr(0, server.find("user=")) + "user=nobody_here";
  auto no_role = PostgresConnection::Open(stranger);
  ASSERT_FALSE(no_role.ok());
  EXPECT_THAT(no_role.message(), HasSubstr("nobody_here")) << no_role.message();
  auto secret = PostgresConnection::Open("postgresql://ana:hunter2@/efase?host=/nonexistent");
  ASSERT_FALSE(secret.ok());
  EXPECT_EQ(secret.message().find("hunter2"), std::string::npos) << "no password in messages";

  auto db = OpenOrDie(testing::FreshPostgresDatabase());
  ASSERT_TRUE(db);
  Query bad = db->Prepare("SELEKT 1");
  EXPECT_FALSE(bad.Next());
  EXPECT_THAT(bad.status().message(), HasSubstr("syntax error")) << bad.status().message();
  Query missing = db->Prepare("SELECT x FROM no_table WHERE y = ?1");
  EXPECT_FALSE(missing.status().ok());
  EXPECT_THAT(missing.status().message(), HasSubstr("no_table"));
}

}  // namespace
}  // namespace efase::store::internal
