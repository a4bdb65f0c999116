// Copying a whole database into an empty one of either engine, table by table and row by row
// through the same columns the schema gives both, then checking the copy: every table's row
// count and a digest of its rows (a sum of each row's SHA-256, so the engines' row orders do not
// matter) must agree.

#include <chrono>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "base/sha256.h"

#include "store/sql_connection.h"
#include "store/store_impl.h"
#include "store/store_schema.h"

namespace efase::store::internal {
namespace {

// The columns of `t` as a SELECT list.
std::string ColumnList(const SchemaTable& t) {
  std::string s;
  for (const SchemaColumn& c : t.columns) s += (s.empty() ? "" : ", ") + c.name;
  return s;
}

// The column `k` of the current row into `q` (parameter k + 1), by its declared type.
void BindColumn(Query& to, const Query& from, const SchemaColumn& c, int k) {
  if (from.IsNull(k)) {
    to.BindNull(k + 1);
  } else if (c.type == "INTEGER") {
    to.BindInt(k + 1, from.Int(k));
  } else if (c.type == "REAL") {
    to.BindDouble(k + 1, from.Double(k));
  } else if (c.type == "BLOB") {
    const std::span<const uint8_t> b = from.Blob(k);
    to.BindBlob(k + 1, b.data(), b.size());
  } else {
    to.BindText(k + 1, from.Text(k));
  }
}

// A row's digest (the first 8 bytes of the SHA-256 of its columns, each with its kind).
uint64_t RowDigest(const Query& q, const SchemaTable& t) {
  Sha256 h;
  for (size_t k = 0; k < t.columns.size(); ++k) {
    const int i = static_cast<int>(k);
    const SchemaColumn& c = t.columns[k];
    if (q.IsNull(i)) {
      h.Update("N", 1);
    } else if (c.type == "INTEGER") {
      const int64_t v = q.Int(i);
      h.Update("I", 1);
      h.Update(&v, sizeof v);
    } else if (c.type == "REAL") {
      const double v = q.Double(i);
      h.Update("R", 1);
      h.Update(&v, sizeof v);
    } else if (c.type == "BLOB") {
      const std::span<const uint8_t> b = q.Blob(i);
      const uint64_t n = b.size();
      h.Update("B", 1);
      h.Update(&n, sizeof n);
      h.Update(b.data(), b.size());
    } else {
      const std::string s = q.Text(i);
      const uint64_t n = s.size();
      h.Update("T", 1);
      h.Update(&n, sizeof n);
      h.Update(s.data(), s.size());
    }
  }
  const std::string hex = h.HexDigest();
  return std::stoull(hex.substr(0, 16), nullptr, 16);
}

// Rows are read a parent at a time where a table hangs off takes or recordings (frames are
// large), else the whole table at once.
std::string KeyColumn(const SchemaTable& t) {
  for (const SchemaColumn& c : t.columns) {
    if ((c.name == "take_id" && t.name != "takes") || c.name == "recording_id") return c.name;
  }
  return "";
}

Result<std::vector<std::string>> Keys(Connection& db, const std::string& column) {
  Query q = db.Prepare(column == "take_id" ? "SELECT id FROM takes ORDER BY id"
                                           : "SELECT id FROM recordings ORDER BY id");
  std::vector<std::string> keys;
  while (q.Next()) keys.push_back(q.Text(0));
  EFASE_RETURN_IF_ERROR(q.status());
  return keys;
}

// Runs `each(query)` over every row of `t` in `db`, a parent at a time.
template <typename Each>
Status ForEachRow(Connection& db, const SchemaTable& t, Each each) {
  const std::string key = KeyColumn(t);
  const std::string select = "SELECT " + ColumnList(t) + " FROM " + t.name;
  // Insertion order where the tables keep one (a take's attachments are listed in it).
  const std::string order = t.rowid ? " ORDER BY rowid" : "";
  std::vector<std::string> keys = {""};
  if (!key.empty()) {
    Result<std::vector<std::string>> k = Keys(db, key);
    if (!k.ok()) return k.status();
    keys = std::move(*k);
    // model_retired keeps rows of takes that are gone: those come with the last pass.
    keys.push_back("");
  }
  for (size_t i = 0; i < keys.size(); ++i) {
    std::string sql = select;
    if (!key.empty()) {
      sql += i + 1 < keys.size() ? " WHERE " + key + " = ?1"
                                 : " WHERE " + key + " NOT IN (SELECT id FROM " +
                                       (key == "take_id" ? "takes" : "recordings") + ")";
    }
    Query q = db.Prepare(sql + order);
    if (!key.empty() && i + 1 < keys.size()) {
      if (key == "take_id") {
        q.BindText(1, keys[i]);
      } else {
        q.BindInt(1, std::stoll(keys[i]));
      }
    }
    while (q.Next()) EFASE_RETURN_IF_ERROR(each(q));
    EFASE_RETURN_IF_ERROR(q.status());
  }
  return Status::Ok();
}

struct TableSum {
  int64_t rows = 0;
  uint64_t digest = 0;
};

Result<TableSum> Summarize(Connection& db, const SchemaTable& t) {
  TableSum s;
  EFASE_RETURN_IF_ERROR(ForEachRow(db, t, [&](const Query& q) {
    ++s.rows;
    s.digest += RowDigest(q, t);
    return Status::Ok();
  }));
  return s;
}

}  // namespace

Result<CopyReport> SqlStore::CopyTo(Store& destination, const CopyProgress& progress) {
  auto* to_store = dynamic_cast<SqlStore*>(&destination);
  if (to_store == nullptr || to_store == this) {
    return Status::Error("copy: the destination must be another efase database");
  }
  const auto start = std::chrono::steady_clock::now();
  std::scoped_lock lock(mutex_, to_store->mutex_);
  Connection& from = *db_;
  Connection& to = *to_store->db_;
  {
    Query q = to.Prepare("SELECT count(*) FROM takes");
    if (!q.Next()) return q.status();
    if (q.Int(0) != 0) {
      return Status::Error("copy: " + to.path() +
                           " already has takes; copy into an empty database");
    }
  }
  const std::vector<SchemaTable> tables = SchemaTables();
  Transaction read(from);
  EFASE_RETURN_IF_ERROR(read.Begin(Transaction::Mode::kRead));
  Transaction write(to);
  EFASE_RETURN_IF_ERROR(write.Begin(Transaction::Mode::kWrite));
  // The rows a fresh schema starts with (the node counter, the model's row) are replaced.
  for (auto t = tables.rbegin(); t != tables.rend(); ++t) {
    EFASE_RETURN_IF_ERROR(to.Exec("DELETE FROM " + t->name));
  }
  CopyReport report;
  for (const SchemaTable& t : tables) {
    std::string insert = "INSERT INTO " + t.name + " (" + ColumnList(t) + ") VALUES (";
    for (size_t k = 0; k < t.columns.size(); ++k) {
      insert += (k ? ", ?" : "?") + std::to_string(k + 1);
    }
    insert += ")";
    int64_t rows = 0;
    EFASE_RETURN_IF_ERROR(ForEachRow(from, t, [&](const Query& row) {
      Query q = to.Prepare(insert);
      for (size_t k = 0; k < t.columns.size(); ++k) {
        BindColumn(q, row, t.columns[k], static_cast<int>(k));
      }
      EFASE_RETURN_IF_ERROR(q.Run().WithContext("copying " + t.name));
      if (++rows % 1000 == 0 && progress) progress(t.name, rows);
      return Status::Ok();
    }));
    if (progress) progress(t.name, rows);
    report.tables.push_back({t.name, rows, 0});
    report.rows += rows;
  }
  // Generated ids go on after the copied ones.
  if (to.engine() == Engine::kPostgres) {
    for (const SchemaTable& t : tables) {
      for (const std::string& column : t.identity) {
        EFASE_RETURN_IF_ERROR(to.Exec("SELECT setval(pg_get_serial_sequence('" + t.name + "', '" +
                                      column + "'), (SELECT coalesce(max(" + column +
                                      "), 0) + 1 FROM " + t.name + "), false)"));
      }
    }
  }
  // The check, inside the transaction: what was written reads back as what was read.
  for (size_t i = 0; i < tables.size(); ++i) {
    Result<TableSum> a = Summarize(from, tables[i]);
    if (!a.ok()) return a.status();
    Result<TableSum> b = Summarize(to, tables[i]);
    if (!b.ok()) return b.status();
    if (a->rows != b->rows || a->digest != b->digest) {
      return Status::Error("copy: table " + tables[i].name + " does not read back the same (" +
                           std::to_string(a->rows) + " rows read, " + std::to_string(b->rows) +
                           " in the copy); nothing was copied");
    }
    report.tables[i].digest = a->digest;
  }
  EFASE_RETURN_IF_ERROR(write.Commit());
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace efase::store::internal
