// The writing half of the SQLite store's takes: insert, re-clean, delete, log.

#include <algorithm>
#include <cmath>
#include <locale>
#include <set>
#include <sstream>
#include <string>
#include <unordered_set>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "store/sqlite_connection.h"
#include "store/store_impl.h"
#include "store/store_rows.h"

namespace efase::store::internal {
namespace {

// Edits name markers of the raw layout (or -1, the whole frame) and frames of the take.
Status CheckEdits(const std::string& id,
                  const std::vector<SampleEdit>& edits,
                  int raw_markers,
                  int64_t frames) {
  for (size_t i = 0; i < edits.size(); ++i) {
    const SampleEdit& e = edits[i];
    const std::string where = TakeName(id) + ": edit " + std::to_string(i) + " (" +
                              std::string(ingest::EditKindName(e.kind)) + ")";
    for (int marker : {e.marker, e.other_marker}) {
      if (marker < -1 || marker >= raw_markers) {
        return Status::Error(where + " names marker " + std::to_string(marker) + ", the take has " +
                             std::to_string(raw_markers) + " markers");
      }
    }
    if (e.first < 0 || e.last < e.first || e.last >= frames) {
      return Status::Error(where + " covers frames " + std::to_string(e.first) + " to " +
                           std::to_string(e.last) + ", outside the take's 0 to " +
                           std::to_string(frames - 1));
    }
  }
  return Status::Ok();
}

// The clean frames and poses of a take of `frames` frames against a database layout of
// `database_markers` markers.
Status CheckCleanSizes(const std::string& id,
                       const FloatBuffer& clean,
                       const std::vector<HeadPose>& poses,
                       int64_t frames,
                       int database_markers) {
  const size_t expected = static_cast<size_t>(frames) * 3 * database_markers;
  if (clean.size() != expected) {
    return Status::Error(TakeName(id) + ": clean frames hold " + std::to_string(clean.size()) +
                         " values, expected " + std::to_string(frames) + " frames x " +
                         std::to_string(database_markers) +
                         " database markers x 3 = " + std::to_string(expected));
  }
  if (static_cast<int64_t>(poses.size()) != frames) {
    return Status::Error(TakeName(id) + ": " + std::to_string(poses.size()) + " head poses for " +
                         std::to_string(frames) + " frames");
  }
  return Status::Ok();
}

// What InsertTake can check without the database.
Status CheckTakeRecord(const TakeRecord& take) {
  const std::string& id = take.meta.id;
  if (id.empty()) return Status::Error("a take needs an id");
  const std::string name = TakeName(id);
  if (!std::isfinite(take.meta.rate_hz) || take.meta.rate_hz <= 0) {
    std::ostringstream found;
    found.imbue(std::locale::classic());
    found << take.meta.rate_hz;
    return Status::Error(name + ": the frame rate must be a positive number of Hz, found " +
                         found.str());
  }
  EFASE_RETURN_IF_ERROR(CheckLayout(take.raw_layout, name));
  const int markers = take.raw_layout.size();
  if (markers == 0 && !take.raw.empty())
    return Status::Error(name + ": raw frames without markers");
  if (markers > 0 && take.raw.size() % (3 * static_cast<size_t>(markers)) != 0) {
    return Status::Error(name + ": raw frames hold " + std::to_string(take.raw.size()) +
                         " values, not a multiple of 3 x " + std::to_string(markers) + " markers");
  }
  if (take.state == TakeState::kRaw && (!take.clean.empty() || !take.poses.empty())) {
    return Status::Error(name + " is raw but has clean frames or head poses");
  }
  EFASE_RETURN_IF_ERROR(CheckEdits(id, take.edits, markers, take.frames()));
  std::set<AttachmentKind> kinds;
  for (const Attachment& a : take.attachments) {
    if (!kinds.insert(a.kind).second) {
      return Status::Error(name + ": two attachments of kind \"" +
                           std::string(AttachmentKindName(a.kind)) + "\"");
    }
  }
  return Status::Ok();
}

}  // namespace

Status SqlStore::InsertTake(const TakeRecord& take) {
  EFASE_RETURN_IF_ERROR(CheckTakeRecord(take));
  const std::string& id = take.meta.id;
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  const Result<bool> exists = HasTakeLocked(id);
  if (!exists.ok()) return exists.status();
  if (*exists) return Status::Error(TakeName(id) + " is already in the database");
  const Result<std::optional<std::string>> same = FindByHashLocked(take.content_hash);
  if (!same.ok()) return same.status();
  if (same->has_value()) {
    return Status::Error("content already in the database as take \"" + **same + "\"");
  }
  int database_markers = 0;
  if (take.state == TakeState::kClean) {
    const Result<std::optional<devices::MarkerLayout>> layout = LayoutLocked();
    if (!layout.ok()) return layout.status();
    if (!layout->has_value()) {
      return Status::Error(TakeName(id) +
                           " is clean but the database has no marker layout yet; set the "
                           "layout first");
    }
    database_markers = (*layout)->size();
    EFASE_RETURN_IF_ERROR(
        CheckCleanSizes(id, take.clean, take.poses, take.frames(), database_markers));
  }
  const std::string context = "inserting " + TakeName(id);
  EFASE_RETURN_IF_ERROR(InsertTakeRowsLocked(take, database_markers).WithContext(context));
  EFASE_RETURN_IF_ERROR(RecordChangeLocked(
      ChangeKind::kTake,
      id,
      JsonText(nlohmann::json{{"state", TakeStateName(take.state)}, {"frames", take.frames()}})));
  if (take.first_alignment) {
    const TakeRecord::FirstAlignment& a = *take.first_alignment;
    const Result<int64_t> revision =
        SaveAlignmentLocked(id, 0, a.author, a.description, a.alignment);
    if (!revision.ok()) return revision.status().WithContext(context);
  }
  return txn.Commit().WithContext(context);
}

Status SqlStore::InsertTakeRowsLocked(const TakeRecord& take, int database_markers) {
  const std::string& id = take.meta.id;
  {
    Query q = db_->Prepare(std::string("INSERT INTO takes (id, ") + kMetadataColumns +
                           ", content_hash, state, first_frame, frames, raw_markers, created) "
                           "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, "
                           "?15)");
    q.BindText(1, id);
    BindMetadata(q, 2, take.meta);
    q.BindTextOrNull(10, take.content_hash)
        .BindText(11, TakeStateName(take.state))
        .BindInt(12, take.first_frame)
        .BindInt(13, take.frames())
        .BindInt(14, take.raw_layout.size())
        .BindText(15, NowUtc());
    EFASE_RETURN_IF_ERROR(q.Run());
  }
  EFASE_RETURN_IF_ERROR(InsertMarkers(
      *db_, take.raw_layout, "take_markers (take_id, idx, name, role)", 1, [&](BatchInsert& row) {
        row.Text(id);
      }));
  EFASE_RETURN_IF_ERROR(
      WriteTakeFramesLocked(id, "raw", take.raw.data(), take.frames(), take.raw_layout.size()));
  if (take.state == TakeState::kClean) {
    EFASE_RETURN_IF_ERROR(
        WriteTakeFramesLocked(id, "clean", take.clean.data(), take.frames(), database_markers));
    EFASE_RETURN_IF_ERROR(WritePosesLocked(id, take.poses));
  }
  EFASE_RETURN_IF_ERROR(WriteEditsLocked(id, take.edits));
  for (const Attachment& a : take.attachments) {
    Query q = db_->Prepare(
        "INSERT INTO take_attachments (take_id, kind, name, data) VALUES (?1, ?2, ?3, ?4)");
    q.BindText(1, id)
        .BindText(2, std::string(AttachmentKindName(a.kind)))
        .BindText(3, a.name)
        .BindBlob(4, a.bytes.data(), a.bytes.size());
    EFASE_RETURN_IF_ERROR(
        q.Run().WithContext("attachment \"" + std::string(AttachmentKindName(a.kind)) + "\""));
  }
  return WriteLogLocked(id, take.log);
}

Status SqlStore::WriteTakeFramesLocked(
    const std::string& id, const char* stage, const float* xyz, int64_t frames, int markers) {
  const size_t frame_bytes = FrameBytes(markers);
  for (int64_t first = 0, chunk = 0; first < frames; first += kChunkFrames, ++chunk) {
    const int64_t count = std::min(kChunkFrames, frames - first);
    Query q = db_->Prepare(
        "INSERT INTO take_frames (take_id, stage, chunk, first_frame, frames, data) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6)");
    q.BindText(1, id)
        .BindText(2, stage)
        .BindInt(3, chunk)
        .BindInt(4, first)
        .BindInt(5, count)
        .BindBlob(6,
                  reinterpret_cast<const uint8_t*>(xyz) + static_cast<size_t>(first) * frame_bytes,
                  static_cast<size_t>(count) * frame_bytes);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext(std::string(stage) + " frames"));
  }
  return Status::Ok();
}

Status SqlStore::WritePosesLocked(const std::string& id, const std::vector<HeadPose>& poses) {
  const int64_t frames = static_cast<int64_t>(poses.size());
  std::vector<double> values;
  for (int64_t first = 0, chunk = 0; first < frames; first += kChunkFrames, ++chunk) {
    const int64_t count = std::min(kChunkFrames, frames - first);
    values.clear();
    for (int64_t f = first; f < first + count; ++f) {
      const HeadPose& p = poses[f];
      values.insert(values.end(), p.q.begin(), p.q.end());
      values.insert(values.end(), p.t.begin(), p.t.end());
    }
    Query q = db_->Prepare(
        "INSERT INTO take_poses (take_id, chunk, first_frame, frames, data) "
        "VALUES (?1, ?2, ?3, ?4, ?5)");
    q.BindText(1, id).BindInt(2, chunk).BindInt(3, first).BindInt(4, count).BindBlob(
        5, values.data(), values.size() * sizeof(double));
    EFASE_RETURN_IF_ERROR(q.Run().WithContext("head poses"));
  }
  return Status::Ok();
}

Status SqlStore::WriteEditsLocked(const std::string& id, const std::vector<SampleEdit>& edits) {
  BatchInsert rows(*db_,
                   "take_edits (take_id, idx, kind, marker, other_marker, first_frame, last_frame)",
                   7,
                   "edits");
  for (size_t i = 0; i < edits.size(); ++i) {
    const SampleEdit& e = edits[i];
    rows.Text(id)
        .Int(static_cast<int64_t>(i))
        .Text(ingest::EditKindName(e.kind))
        .Int(e.marker)
        .Int(e.other_marker)
        .Int(e.first)
        .Int(e.last);
  }
  return rows.Finish();
}

Status SqlStore::WriteLogLocked(const std::string& id, const std::vector<LogEntry>& log) {
  std::string now;
  BatchInsert rows(*db_, "take_log (take_id, time, step, message)", 4, "log");
  for (const LogEntry& entry : log) {
    if (entry.time.empty() && now.empty()) now = NowUtc();
    rows.Text(id).Text(entry.time.empty() ? now : entry.time).Text(entry.step).Text(entry.message);
  }
  return rows.Finish();
}

Status SqlStore::UpdateClean(const std::string& id,
                             const FloatBuffer& clean,
                             const std::vector<HeadPose>& poses,
                             const std::vector<SampleEdit>& edits,
                             const std::vector<LogEntry>& log) {
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  int64_t frames = 0;
  int raw_markers = 0;
  {
    Query q = db_->Prepare("SELECT frames, raw_markers FROM takes WHERE id = ?1");
    q.BindText(1, id);
    if (!q.Next()) return q.status().ok() ? NoSuchTake(id) : q.status();
    frames = q.Int(0);
    raw_markers = static_cast<int>(q.Int(1));
  }
  const Result<std::optional<devices::MarkerLayout>> layout = LayoutLocked();
  if (!layout.ok()) return layout.status();
  if (!layout->has_value()) {
    return Status::Error("cannot store clean frames of " + TakeName(id) +
                         ": the database has no marker layout yet; set the layout first");
  }
  const int database_markers = (*layout)->size();
  EFASE_RETURN_IF_ERROR(CheckCleanSizes(id, clean, poses, frames, database_markers));
  EFASE_RETURN_IF_ERROR(CheckEdits(id, edits, raw_markers, frames));

  const std::string context = "re-cleaning " + TakeName(id);
  for (const char* sql :
       {"DELETE FROM take_frames WHERE take_id = ?1 AND stage = 'clean'",
        "DELETE FROM take_poses WHERE take_id = ?1",
        "DELETE FROM take_edits WHERE take_id = ?1",
        "UPDATE takes SET state = 'clean', clean_revision = clean_revision + 1 WHERE id = ?1"}) {
    Query q = db_->Prepare(sql);
    q.BindText(1, id);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext(context));
  }
  EFASE_RETURN_IF_ERROR(WriteTakeFramesLocked(id, "clean", clean.data(), frames, database_markers)
                            .WithContext(context));
  EFASE_RETURN_IF_ERROR(WritePosesLocked(id, poses).WithContext(context));
  EFASE_RETURN_IF_ERROR(WriteEditsLocked(id, edits).WithContext(context));
  EFASE_RETURN_IF_ERROR(WriteLogLocked(id, log).WithContext(context));
  EFASE_RETURN_IF_ERROR(RecordChangeLocked(
      ChangeKind::kTake,
      id,
      JsonText(nlohmann::json{{"state", "clean"}, {"frames", frames}, {"cleaned_again", true}})));
  return txn.Commit().WithContext(context);
}

Status SqlStore::DeleteTake(const std::string& id) {
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  const std::string context = "deleting " + TakeName(id);
  {
    // The foreign keys delete the take's rows with it.
    Query q = db_->Prepare("DELETE FROM takes WHERE id = ?1");
    q.BindText(1, id);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext(context));
  }
  if (db_->Changes() == 0) return NoSuchTake(id);
  EFASE_RETURN_IF_ERROR(
      RecordChangeLocked(ChangeKind::kTakeDeleted, id, "{}").WithContext(context));
  return txn.Commit().WithContext(context);
}

Status SqlStore::AppendLog(const std::string& id, const LogEntry& entry) {
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  EFASE_RETURN_IF_ERROR(RequireTakeLocked(id));
  const std::string context = "logging to " + TakeName(id);
  EFASE_RETURN_IF_ERROR(WriteLogLocked(id, {entry}).WithContext(context));
  return txn.Commit().WithContext(context);
}

}  // namespace efase::store::internal
