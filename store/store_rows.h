#pragma once

// Private to efase_store: how the store's structs become rows and blobs, shared by the take
// and recording code.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "base/status.h"
#include "devices/take.h"

#include "store/sqlite_connection.h"

namespace efase::store::internal {

// Frames per row of take_frames, take_poses and recording_frames.
inline constexpr int64_t kChunkFrames = 1200;
// Bytes of one frame of `markers` markers in a frames blob (float32 x y z).
inline constexpr size_t FrameBytes(int64_t markers) {
  return static_cast<size_t>(markers) * 3 * sizeof(float);
}
// float64 values per frame in a poses blob: qw qx qy qz tx ty tz.
inline constexpr int kPoseValues = 7;

// `j` as one line of JSON; bytes that are not UTF-8 (a Latin-1 file name in a take id, say)
// become U+FFFD instead of an exception.
std::string JsonText(const nlohmann::json& j);

// The current time, ISO 8601 UTC to the second: "2026-12-13T10:15:00Z".
std::string NowUtc();

// "unknown", "face", "rigid", "unreliable" back to the role; an error names the text otherwise.
Result<devices::MarkerRole> ParseMarkerRole(std::string_view name);

// The TakeMetadata columns but id, in the order of kMetadataColumns (takes and recordings have
// them alike).
inline constexpr const char* kMetadataColumns =
    "sentence_id, text, emotion, actor, session, rate_hz, start_time, source_path";
inline constexpr int kMetadataColumnCount = 8;
// Binds them to parameters first .. first + 7.
void BindMetadata(Query& q, int first, const devices::TakeMetadata& meta);
// Reads them from columns first .. first + 7 into `meta` (id untouched); `what` names the row
// in errors (an unknown emotion).
Status ReadMetadata(const Query& q,
                    int first,
                    const std::string& what,
                    devices::TakeMetadata& meta);

// Names non-empty and unique, roles empty or one per marker; `what` starts the message.
Status CheckLayout(const devices::MarkerLayout& layout, const std::string& what);

// Rows inserted in multi-row statements (INSERT INTO t (a, b) VALUES (?1, ?2), (?3, ?4), ...):
// one round trip to a server for many rows. Values are given in column order, row after row;
// the rows go in statements of up to kRows rows (and fewer at the end) as they fill, and what is
// left at Finish().
class BatchInsert {
 public:
  static constexpr int kRows = 64;
  // `into`: "table (column, ...)" with `columns` columns; `what` names the rows in errors.
  BatchInsert(Connection& db, std::string into, int columns, std::string what);
  BatchInsert& Int(int64_t v);
  BatchInsert& Double(double v);
  BatchInsert& Text(std::string_view v);
  BatchInsert& TextOrNull(std::string_view v);  // NULL when empty
  BatchInsert& Null();
  // Writes the rows not written yet; the first error of any write.
  Status Finish();

 private:
  struct Value {
    enum class Kind { kInt, kDouble, kText, kNull } kind;
    int64_t i = 0;
    double d = 0;
    std::string text;
  };
  void Add(Value v);
  Status Write(size_t first_row, size_t rows);

  Connection& db_;
  const std::string into_;
  const int columns_;
  const std::string what_;
  std::vector<Value> values_;
  Status status_;
};

// Inserts the markers of `layout` into `into` ("table (owner..., idx, name, role)"), each row
// starting with what `owner(rows)` adds (the owner's key), then idx, name and role (NULL when
// the layout has no roles).
template <typename Owner>
Status InsertMarkers(Connection& db,
                     const devices::MarkerLayout& layout,
                     const std::string& into,
                     int owner_columns,
                     Owner owner) {
  BatchInsert rows(db, into, owner_columns + 3, "markers");
  for (int i = 0; i < layout.size(); ++i) {
    owner(rows);
    rows.Int(i).Text(layout.names[i]);
    if (layout.roles.empty()) {
      rows.Null();
    } else {
      rows.Text(devices::MarkerRoleName(layout.roles[i]));
    }
  }
  return rows.Finish();
}

// Reads a layout from `q`, whose rows are (idx, name, role) ordered by idx. `what` names the
// owner in errors (gaps in idx, a role for some markers only, an unknown role).
Result<devices::MarkerLayout> ReadMarkers(Query& q, const std::string& what);

// Copies chunk rows into `out` (frames × bytes_per_frame bytes): `q`'s rows are (chunk,
// first_frame, frames, data) ordered by chunk, and must tile frames 0 .. frames - 1 exactly, each
// blob frames × bytes_per_frame bytes. `what` names the rows in errors ("take \"x\" raw frames").
Status ReadChunks(
    Query& q, int64_t frames, size_t bytes_per_frame, void* out, const std::string& what);

// `take "s001_happy"`, for messages.
std::string TakeName(const std::string& id);
// `no take "s001_happy" in the database`.
Status NoSuchTake(const std::string& id);

}  // namespace efase::store::internal

namespace efase::store::internal {

// Values of a blob of `T`s (float, double, int32_t, int64_t: little-endian, as this machine
// writes them). Errors: a size that is not a whole number of values, or not `expected` values
// when expected ≥ 0; `what` names the blob.
template <typename T>
Status BlobValues(std::span<const uint8_t> blob,
                  int64_t expected,
                  const std::string& what,
                  std::vector<T>& out) {
  if (blob.size() % sizeof(T) != 0 ||
      (expected >= 0 && blob.size() != static_cast<size_t>(expected) * sizeof(T))) {
    return Status::Error(
        what + ": a blob of " + std::to_string(blob.size()) + " bytes where " +
        (expected >= 0 ? std::to_string(expected) + " values of " : std::string("values of ")) +
        std::to_string(sizeof(T)) + " bytes were expected");
  }
  out.resize(blob.size() / sizeof(T));
  if (!blob.empty()) std::memcpy(out.data(), blob.data(), blob.size());
  return Status::Ok();
}

// "INSERT INTO `table` (`columns`) VALUES (?1, ..., ?N) ON CONFLICT (`key`) DO UPDATE SET" every
// other column to its new value: an insert that replaces the row of the same key, on SQLite
// and PostgreSQL alike. `columns` and `key` are comma-separated column names.
std::string UpsertSql(const std::string& table, const std::string& columns, const std::string& key);

}  // namespace efase::store::internal
