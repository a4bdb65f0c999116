// The reading half of the SQLite store's takes: list, load, log.

#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "store/sqlite_connection.h"
#include "store/store_impl.h"
#include "store/store_rows.h"

namespace efase::store::internal {
namespace {

Result<TakeState> ParseTakeState(const std::string& text, const std::string& what) {
  for (TakeState state : {TakeState::kRaw, TakeState::kClean}) {
    if (text == TakeStateName(state)) return state;
  }
  return Status::Error(what + ": unknown state \"" + text + "\" (expected raw or clean)");
}

}  // namespace

Result<std::vector<TakeSummary>> SqlStore::ListTakes() {
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kRead));
  std::unordered_map<std::string, std::vector<AttachmentKind>> attachments;
  {
    Query q = db_->Prepare("SELECT take_id, kind FROM take_attachments ORDER BY take_id, rowid");
    while (q.Next()) {
      const Result<AttachmentKind> kind = ParseAttachmentKind(q.Text(1));
      if (!kind.ok()) return kind.status().WithContext(db_->path() + ": take " + q.Text(0));
      attachments[q.Text(0)].push_back(*kind);
    }
    EFASE_RETURN_IF_ERROR(q.status());
  }
  // Edits that leave a sample missing (kExcluded) or touch the pose only do not count.
  Query q =
      db_->Prepare(std::string("SELECT id, ") + kMetadataColumns +
                   ", content_hash, state, frames, raw_markers, created, "
                   "(SELECT CAST(coalesce(sum(e.last_frame - e.first_frame + 1), 0) AS BIGINT) "
                   "FROM take_edits e WHERE e.take_id = takes.id AND e.kind NOT IN (?1, ?2)), "
                   "nodes_stale, (SELECT coalesce(max(a.revision), 0) "
                   "FROM alignment_revisions a WHERE a.take_id = takes.id), clean_revision "
                   "FROM takes ORDER BY created, id");
  q.BindText(1, ingest::EditKindName(EditKind::kExcluded))
      .BindText(2, ingest::EditKindName(EditKind::kPoseInterpolated));
  std::vector<TakeSummary> takes;
  while (q.Next()) {
    TakeSummary& t = takes.emplace_back();
    t.meta.id = q.Text(0);
    const std::string what = db_->path() + ": " + TakeName(t.meta.id);
    EFASE_RETURN_IF_ERROR(ReadMetadata(q, 1, what, t.meta));
    t.content_hash = q.Text(9);
    const Result<TakeState> state = ParseTakeState(q.Text(10), what);
    if (!state.ok()) return state.status();
    t.state = *state;
    t.frames = q.Int(11);
    t.raw_markers = static_cast<int>(q.Int(12));
    t.created = q.Text(13);
    t.edited_samples = q.Int(14);
    t.nodes_stale = q.Int(15) != 0;
    t.alignment_revision = q.Int(16);
    t.clean_revision = q.Int(17);
    if (auto it = attachments.find(t.meta.id); it != attachments.end()) {
      t.attachments = std::move(it->second);
    }
  }
  EFASE_RETURN_IF_ERROR(q.status());
  return takes;
}

Status SqlStore::LoadTakeBodyLocked(const LoadParts& parts,
                                    int64_t frames,
                                    int raw_markers,
                                    TakeRecord& take) {
  const std::string& id = take.meta.id;
  const std::string what = db_->path() + ": " + TakeName(id);
  {
    Query q =
        db_->Prepare("SELECT idx, name, role FROM take_markers WHERE take_id = ?1 ORDER BY idx");
    q.BindText(1, id);
    Result<devices::MarkerLayout> layout = ReadMarkers(q, what + " markers");
    if (!layout.ok()) return layout.status();
    if (layout->size() != raw_markers) {
      return Status::Error(what + ": " + std::to_string(layout->size()) + " markers stored, " +
                           std::to_string(raw_markers) + " expected");
    }
    take.raw_layout = std::move(*layout);
  }
  if (parts.raw) {
    take.raw.resize(static_cast<size_t>(frames) * 3 * raw_markers);
    EFASE_RETURN_IF_ERROR(ReadFramesLocked(id, "raw", frames, raw_markers, take.raw));
  }
  if (take.state == TakeState::kClean && (parts.clean || parts.poses)) {
    if (parts.clean) {
      const Result<std::optional<devices::MarkerLayout>> layout = LayoutLocked();
      if (!layout.ok()) return layout.status();
      if (!layout->has_value()) {
        return Status::Error(what + " is clean but the database has no marker layout");
      }
      take.clean.resize(static_cast<size_t>(frames) * 3 * (*layout)->size());
      EFASE_RETURN_IF_ERROR(ReadFramesLocked(id, "clean", frames, (*layout)->size(), take.clean));
    }
    if (parts.poses) EFASE_RETURN_IF_ERROR(ReadPosesLocked(id, frames, take.poses));
  }
  EFASE_RETURN_IF_ERROR(LoadEditsLocked(take));
  if (parts.attachments) EFASE_RETURN_IF_ERROR(LoadAttachmentsLocked(take));
  return Status::Ok();
}

Status SqlStore::ReadFramesLocked(
    const std::string& id, const char* stage, int64_t frames, int markers, FloatBuffer& xyz) {
  Query q = db_->Prepare(
      "SELECT chunk, first_frame, frames, data FROM take_frames "
      "WHERE take_id = ?1 AND stage = ?2 ORDER BY chunk");
  q.BindText(1, id).BindText(2, stage);
  return ReadChunks(q,
                    frames,
                    FrameBytes(markers),
                    xyz.data(),
                    db_->path() + ": " + TakeName(id) + " " + stage + " frames");
}

Status SqlStore::ReadPosesLocked(const std::string& id,
                                 int64_t frames,
                                 std::vector<HeadPose>& poses) {
  std::vector<double> values(static_cast<size_t>(frames) * kPoseValues);
  Query q = db_->Prepare(
      "SELECT chunk, first_frame, frames, data FROM take_poses WHERE take_id = ?1 ORDER BY chunk");
  q.BindText(1, id);
  EFASE_RETURN_IF_ERROR(ReadChunks(q,
                                   frames,
                                   kPoseValues * sizeof(double),
                                   values.data(),
                                   db_->path() + ": " + TakeName(id) + " head poses"));
  poses.resize(static_cast<size_t>(frames));
  for (size_t f = 0; f < poses.size(); ++f) {
    const double* v = values.data() + f * kPoseValues;
    poses[f].q = {v[0], v[1], v[2], v[3]};
    poses[f].t = {v[4], v[5], v[6]};
  }
  return Status::Ok();
}

Status SqlStore::LoadEditsLocked(TakeRecord& take) {
  Query q = db_->Prepare(
      "SELECT kind, marker, other_marker, first_frame, last_frame FROM take_edits "
      "WHERE take_id = ?1 ORDER BY idx");
  q.BindText(1, take.meta.id);
  while (q.Next()) {
    const Result<EditKind> kind = ingest::ParseEditKind(q.Text(0));
    if (!kind.ok()) {
      return kind.status().WithContext(db_->path() + ": " + TakeName(take.meta.id) + " edits");
    }
    SampleEdit& e = take.edits.emplace_back();
    e.kind = *kind;
    e.marker = static_cast<int>(q.Int(1));
    e.other_marker = static_cast<int>(q.Int(2));
    e.first = q.Int(3);
    e.last = q.Int(4);
  }
  return q.status();
}

Status SqlStore::LoadAttachmentsLocked(TakeRecord& take) {
  Query q = db_->Prepare(
      "SELECT kind, name, data FROM take_attachments WHERE take_id = ?1 ORDER BY rowid");
  q.BindText(1, take.meta.id);
  while (q.Next()) {
    Attachment& a = take.attachments.emplace_back();
    const Result<AttachmentKind> kind = ParseAttachmentKind(q.Text(0));
    if (!kind.ok()) return kind.status().WithContext(db_->path() + ": take " + take.meta.id);
    a.kind = *kind;
    a.name = q.Text(1);
    const std::span<const uint8_t> bytes = q.Blob(2);
    a.bytes.assign(bytes.begin(), bytes.end());
  }
  return q.status();
}

Result<std::vector<LogEntry>> SqlStore::TakeLogLocked(const std::string& id) {
  Query q = db_->Prepare("SELECT time, step, message FROM take_log WHERE take_id = ?1 ORDER BY id");
  q.BindText(1, id);
  std::vector<LogEntry> log;
  while (q.Next()) log.push_back({q.Text(0), q.Text(1), q.Text(2)});
  EFASE_RETURN_IF_ERROR(q.status());
  return log;
}

Result<std::vector<LogEntry>> SqlStore::TakeLog(const std::string& id) {
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kRead));
  EFASE_RETURN_IF_ERROR(RequireTakeLocked(id));
  Result<std::vector<LogEntry>> log = TakeLogLocked(id);
  if (!log.ok()) return log.status();
  EFASE_RETURN_IF_ERROR(txn.Commit());
  return log;
}

Result<TakeRecord> SqlStore::LoadTake(const std::string& id, const LoadParts& parts) {
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kRead));
  const std::string what = db_->path() + ": " + TakeName(id);
  TakeRecord take;
  take.meta.id = id;
  int64_t frames = 0;
  int raw_markers = 0;
  {
    Query q = db_->Prepare(std::string("SELECT ") + kMetadataColumns +
                           ", content_hash, state, first_frame, frames, raw_markers "
                           "FROM takes WHERE id = ?1");
    q.BindText(1, id);
    if (!q.Next()) return q.status().ok() ? NoSuchTake(id) : q.status();
    EFASE_RETURN_IF_ERROR(ReadMetadata(q, 0, what, take.meta));
    take.content_hash = q.Text(8);
    const Result<TakeState> state = ParseTakeState(q.Text(9), what);
    if (!state.ok()) return state.status();
    take.state = *state;
    take.first_frame = q.Int(10);
    frames = q.Int(11);
    raw_markers = static_cast<int>(q.Int(12));
  }
  EFASE_RETURN_IF_ERROR(LoadTakeBodyLocked(parts, frames, raw_markers, take));
  Result<std::vector<LogEntry>> log = TakeLogLocked(id);
  if (!log.ok()) return log.status();
  take.log = std::move(*log);
  EFASE_RETURN_IF_ERROR(txn.Commit());
  return take;
}

}  // namespace efase::store::internal
