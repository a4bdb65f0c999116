#include "store/store_rows.h"

#include <algorithm>
#include <cstring>
#include <ctime>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "base/clock.h"
#include "base/text.h"

namespace efase::store::internal {

std::string NowUtc() { return UtcNow(); }

Result<devices::MarkerRole> ParseMarkerRole(std::string_view name) {
  using devices::MarkerRole;
  for (MarkerRole role :
       {MarkerRole::kUnknown, MarkerRole::kFace, MarkerRole::kRigid, MarkerRole::kUnreliable}) {
    if (name == devices::MarkerRoleName(role)) return role;
  }
  return Status::Error("unknown marker role \"" + std::string(name) +
                       "\" (expected unknown, face, rigid or unreliable)");
}

void BindMetadata(Query& q, int first, const devices::TakeMetadata& meta) {
  q.BindText(first, meta.sentence_id).BindText(first + 1, meta.text);
  if (meta.emotion) {
    q.BindText(first + 2, devices::EmotionName(*meta.emotion));
  } else {
    q.BindNull(first + 2);
  }
  q.BindText(first + 3, meta.actor)
      .BindText(first + 4, meta.session)
      .BindDouble(first + 5, meta.rate_hz)
      .BindText(first + 6, meta.start_time)
      .BindText(first + 7, meta.source_path);
}

Status ReadMetadata(const Query& q,
                    int first,
                    const std::string& what,
                    devices::TakeMetadata& meta) {
  meta.sentence_id = q.Text(first);
  meta.text = q.Text(first + 1);
  meta.emotion.reset();
  if (!q.IsNull(first + 2)) {
    const Result<devices::Emotion> emotion = devices::ParseEmotion(q.Text(first + 2));
    if (!emotion.ok()) return emotion.status().WithContext(what);
    meta.emotion = *emotion;
  }
  meta.actor = q.Text(first + 3);
  meta.session = q.Text(first + 4);
  meta.rate_hz = q.Double(first + 5);
  meta.start_time = q.Text(first + 6);
  meta.source_path = q.Text(first + 7);
  return Status::Ok();
}

Status CheckLayout(const devices::MarkerLayout& layout, const std::string& what) {
  if (!layout.roles.empty() && layout.roles.size() != layout.names.size()) {
    return Status::Error(what + ": " + std::to_string(layout.roles.size()) + " roles for " +
                         std::to_string(layout.names.size()) + " markers");
  }
  std::unordered_map<std::string_view, int> seen;
  for (int i = 0; i < layout.size(); ++i) {
    const std::string& name = layout.names[i];
    if (name.empty()) return Status::Error(what + ": marker " + std::to_string(i) + " has no name");
    const auto [it, inserted] = seen.emplace(name, i);
    if (!inserted) {
      return Status::Error(what + ": marker name \"" + name + "\" appears twice (markers " +
                           std::to_string(it->second) + " and " + std::to_string(i) + ")");
    }
  }
  return Status::Ok();
}

Result<devices::MarkerLayout> ReadMarkers(Query& q, const std::string& what) {
  devices::MarkerLayout layout;
  int with_role = 0;
  while (q.Next()) {
    const int64_t idx = q.Int(0);
    if (idx != layout.size()) {
      return Status::Error(what + ": marker " + std::to_string(layout.size()) +
                           " is missing (found marker " + std::to_string(idx) + ")");
    }
    layout.names.push_back(q.Text(1));
    if (q.IsNull(2)) {
      layout.roles.push_back(devices::MarkerRole::kUnknown);
      continue;
    }
    const Result<devices::MarkerRole> role = ParseMarkerRole(q.Text(2));
    if (!role.ok()) return role.status().WithContext(what);
    layout.roles.push_back(*role);
    ++with_role;
  }
  EFASE_RETURN_IF_ERROR(q.status());
  if (with_role == 0) {
    layout.roles.clear();
  } else if (with_role != layout.size()) {
    return Status::Error(what + ": " + std::to_string(with_role) + " of " +
                         std::to_string(layout.size()) + " markers have a role");
  }
  return layout;
}

Status ReadChunks(
    Query& q, int64_t frames, size_t bytes_per_frame, void* out, const std::string& what) {
  int64_t chunk = 0;
  int64_t next_frame = 0;
  while (q.Next()) {
    const std::string where = what + ", chunk " + std::to_string(chunk);
    if (q.Int(0) != chunk) {
      return Status::Error(where + " is missing (found chunk " + std::to_string(q.Int(0)) + ")");
    }
    const int64_t first = q.Int(1);
    const int64_t count = q.Int(2);
    if (first != next_frame || count <= 0 || count > frames - next_frame) {
      return Status::Error(where + " holds frames " + std::to_string(first) + " to " +
                           std::to_string(first + count - 1) + ", expected a run from frame " +
                           std::to_string(next_frame) + " within " + std::to_string(frames) +
                           " frames");
    }
    const std::span<const uint8_t> blob = q.Blob(3);
    const size_t expected = static_cast<size_t>(count) * bytes_per_frame;
    if (blob.size() != expected) {
      return Status::Error(where + " has " + std::to_string(blob.size()) + " bytes, expected " +
                           std::to_string(expected) + " (" + std::to_string(count) + " frames)");
    }
    if (expected > 0) {
      std::memcpy(static_cast<uint8_t*>(out) + static_cast<size_t>(first) * bytes_per_frame,
                  blob.data(),
                  expected);
    }
    next_frame += count;
    ++chunk;
  }
  EFASE_RETURN_IF_ERROR(q.status());
  if (next_frame != frames) {
    return Status::Error(what + ": chunks hold " + std::to_string(next_frame) +
                         " frames, expected " + std::to_string(frames));
  }
  return Status::Ok();
}

std::string TakeName(const std::string& id) { return "take \"" + id + "\""; }

Status NoSuchTake(const std::string& id) {
  return Status::Error("no take \"" + id + "\" in the database");
}

std::string UpsertSql(const std::string& table,
                      const std::string& columns,
                      const std::string& key) {
  std::vector<std::string> names;
  for (size_t at = 0; at <= columns.size();) {
    size_t end = columns.find(',', at);
    if (end == std::string::npos) end = columns.size();
    std::string name(Trim(std::string_view(columns).substr(at, end - at)));
    if (!name.empty()) names.push_back(std::move(name));
    at = end + 1;
  }
  std::vector<std::string> keys;
  for (size_t at = 0; at <= key.size();) {
    size_t end = key.find(',', at);
    if (end == std::string::npos) end = key.size();
    keys.emplace_back(Trim(std::string_view(key).substr(at, end - at)));
    at = end + 1;
  }
  std::string sql = "INSERT INTO " + table + " (" + columns + ") VALUES (";
  for (size_t i = 0; i < names.size(); ++i) sql += (i ? ", ?" : "?") + std::to_string(i + 1);
  sql += ") ON CONFLICT (" + key + ") DO UPDATE SET ";
  bool first = true;
  for (const std::string& n : names) {
    if (std::find(keys.begin(), keys.end(), n) != keys.end()) continue;
    sql += (first ? "" : ", ") + n + " = excluded." + n;
    first = false;
  }
  return sql;
}

std::string JsonText(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

BatchInsert::BatchInsert(Connection& db, std::string into, int columns, std::string what)
    : db_(db), into_(std::move(into)), columns_(columns), what_(std::move(what)) {
  values_.reserve(static_cast<size_t>(kRows * columns_));
}

void BatchInsert::Add(Value v) {
  values_.push_back(std::move(v));
  if (values_.size() == static_cast<size_t>(kRows * columns_)) {
    if (status_.ok()) status_ = Write(0, kRows);
    values_.clear();
  }
}

BatchInsert& BatchInsert::Int(int64_t v) {
  Add({Value::Kind::kInt, v, 0, {}});
  return *this;
}

BatchInsert& BatchInsert::Double(double v) {
  Add({Value::Kind::kDouble, 0, v, {}});
  return *this;
}

BatchInsert& BatchInsert::Text(std::string_view v) {
  Add({Value::Kind::kText, 0, 0, std::string(v)});
  return *this;
}

BatchInsert& BatchInsert::TextOrNull(std::string_view v) { return v.empty() ? Null() : Text(v); }

BatchInsert& BatchInsert::Null() {
  Add({Value::Kind::kNull, 0, 0, {}});
  return *this;
}

Status BatchInsert::Finish() {
  EFASE_CHECK(values_.size() % static_cast<size_t>(columns_) == 0)
      << what_ << ": a row of " << values_.size() % columns_ << " values of " << columns_;
  // What is left goes in statements of 32, 16, ... 1 rows: few statement texts to prepare.
  size_t row = 0;
  size_t left = values_.size() / static_cast<size_t>(columns_);
  for (size_t rows = kRows / 2; rows > 0 && status_.ok(); rows /= 2) {
    if (left >= rows) {
      status_ = Write(row, rows);
      row += rows;
      left -= rows;
    }
  }
  values_.clear();
  return status_;
}

Status BatchInsert::Write(size_t first_row, size_t rows) {
  std::string sql = "INSERT INTO " + into_ + " VALUES ";
  int param = 1;
  for (size_t r = 0; r < rows; ++r) {
    sql += r == 0 ? "(" : ", (";
    for (int c = 0; c < columns_; ++c) sql += (c == 0 ? "?" : ", ?") + std::to_string(param++);
    sql += ")";
  }
  Query q = db_.Prepare(sql);
  const size_t first = first_row * static_cast<size_t>(columns_);
  for (size_t k = 0; k < rows * static_cast<size_t>(columns_); ++k) {
    const Value& v = values_[first + k];
    const int index = static_cast<int>(k + 1);
    switch (v.kind) {
      case Value::Kind::kInt:
        q.BindInt(index, v.i);
        break;
      case Value::Kind::kDouble:
        q.BindDouble(index, v.d);
        break;
      case Value::Kind::kText:
        q.BindText(index, v.text);
        break;
      case Value::Kind::kNull:
        q.BindNull(index);
        break;
    }
  }
  return q.Run().WithContext(what_);
}

}  // namespace efase::store::internal
