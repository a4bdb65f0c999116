// The recording half of the SQLite store: frames appended as they arrive, one transaction per
// call, and read back as a take.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "store/sqlite_connection.h"
#include "store/store_impl.h"
#include "store/store_rows.h"

namespace efase::store::internal {
namespace {

std::string RecordingName(int64_t id) { return "recording " + std::to_string(id); }

Status NoSuchRecording(int64_t id) {
  return Status::Error("no " + RecordingName(id) + " in the database");
}

// The row of a recording that an append needs.
struct RecordingEnd {
  int markers = 0;
  int64_t frames = 0;
};

// Reads the recording's marker count and current end, and checks it takes more frames.
Result<RecordingEnd> ReadEnd(Connection& db, int64_t recording) {
  Query q = db.Prepare("SELECT markers, frames, state FROM recordings WHERE id = ?1");
  q.BindInt(1, recording);
  if (!q.Next()) return q.status().ok() ? NoSuchRecording(recording) : q.status();
  const std::string state = q.Text(2);
  if (state != RecordingStateName(RecordingState::kRecording)) {
    return Status::Error(RecordingName(recording) + " is " + state +
                         "; frames can only be appended while it is recording");
  }
  return RecordingEnd{static_cast<int>(q.Int(0)), q.Int(1)};
}

// Moves the recording's end by `frames` (and its gap count by `gaps`).
Status AdvanceEnd(Connection& db, int64_t recording, int64_t frames, int64_t gaps) {
  Query q =
      db.Prepare("UPDATE recordings SET frames = frames + ?2, gaps = gaps + ?3 WHERE id = ?1");
  q.BindInt(1, recording).BindInt(2, frames).BindInt(3, gaps);
  return q.Run();
}

// Checks that frame runs (first, count), sorted, tile 0 .. frames - 1: every frame of a
// recording is either in a chunk or in a gap, exactly once.
Status CheckTiling(std::vector<std::pair<int64_t, int64_t>> runs,
                   int64_t frames,
                   const std::string& what) {
  std::sort(runs.begin(), runs.end());
  int64_t next = 0;
  for (const auto& run : runs) {
    if (run.first != next) {
      return Status::Error(what + ": frames " + std::to_string(std::min(next, run.first)) +
                           " onwards are " + (run.first > next ? "missing" : "stored twice"));
    }
    next += run.second;
  }
  if (next != frames) {
    return Status::Error(what + ": chunks and gaps cover " + std::to_string(next) +
                         " frames, expected " + std::to_string(frames));
  }
  return Status::Ok();
}

}  // namespace

Result<int64_t> SqlStore::BeginRecording(const devices::TakeMetadata& meta,
                                         const devices::MarkerLayout& layout) {
  if (layout.names.empty()) return Status::Error("a recording needs at least one marker");
  EFASE_RETURN_IF_ERROR(CheckLayout(layout, "recording layout"));
  if (!std::isfinite(meta.rate_hz) || meta.rate_hz < 0) {
    return Status::Error("recording: the frame rate must be a non-negative number of Hz, found " +
                         std::to_string(meta.rate_hz));
  }
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  int64_t id = 0;
  {
    Query q = db_->Prepare(std::string("INSERT INTO recordings (take_id, ") + kMetadataColumns +
                           ", markers, state, frames, gaps, started) "
                           "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, 'recording', 0, 0, "
                           "?11) RETURNING id");
    q.BindText(1, meta.id);
    BindMetadata(q, 2, meta);
    q.BindInt(10, layout.size()).BindText(11, NowUtc());
    if (q.Next()) id = q.Int(0);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext("beginning a recording"));
  }
  EFASE_RETURN_IF_ERROR(InsertMarkers(
      *db_, layout, "recording_markers (recording_id, idx, name, role)", 1, [&](BatchInsert& row) {
        row.Int(id);
      }));
  EFASE_RETURN_IF_ERROR(txn.Commit().WithContext("beginning a recording"));
  return id;
}

Status SqlStore::AppendRecordingFrames(int64_t recording, const float* xyz, int64_t frames) {
  if (frames <= 0) {
    return Status::Error(RecordingName(recording) + ": cannot append " + std::to_string(frames) +
                         " frames");
  }
  if (xyz == nullptr) return Status::Error(RecordingName(recording) + ": no frames to append");
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  const Result<RecordingEnd> end = ReadEnd(*db_, recording);
  if (!end.ok()) return end.status();
  const std::string context = "appending frames to " + RecordingName(recording);
  const size_t frame_bytes = FrameBytes(end->markers);
  // A long batch becomes several chunks, like a take's frames.
  for (int64_t done = 0; done < frames; done += kChunkFrames) {
    const int64_t count = std::min(kChunkFrames, frames - done);
    Query q = db_->Prepare(
        "INSERT INTO recording_frames (recording_id, first_frame, frames, data) "
        "VALUES (?1, ?2, ?3, ?4)");
    q.BindInt(1, recording)
        .BindInt(2, end->frames + done)
        .BindInt(3, count)
        .BindBlob(4,
                  reinterpret_cast<const uint8_t*>(xyz) + static_cast<size_t>(done) * frame_bytes,
                  static_cast<size_t>(count) * frame_bytes);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext(context));
  }
  EFASE_RETURN_IF_ERROR(AdvanceEnd(*db_, recording, frames, 0).WithContext(context));
  return txn.Commit().WithContext(context);
}

Status SqlStore::AppendRecordingGap(int64_t recording, const RecordingGap& gap) {
  if (gap.frames <= 0) {
    return Status::Error(RecordingName(recording) + ": a gap of " + std::to_string(gap.frames) +
                         " frames");
  }
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  const Result<RecordingEnd> end = ReadEnd(*db_, recording);
  if (!end.ok()) return end.status();
  if (gap.first != end->frames) {
    return Status::Error(RecordingName(recording) + ": a gap must start at the end of the " +
                         "recording, frame " + std::to_string(end->frames) + ", not frame " +
                         std::to_string(gap.first));
  }
  const std::string context = "marking a gap in " + RecordingName(recording);
  Query q = db_->Prepare(
      "INSERT INTO recording_gaps (recording_id, first_frame, frames, reason) "
      "VALUES (?1, ?2, ?3, ?4)");
  q.BindInt(1, recording).BindInt(2, gap.first).BindInt(3, gap.frames).BindText(4, gap.reason);
  EFASE_RETURN_IF_ERROR(q.Run().WithContext(context));
  EFASE_RETURN_IF_ERROR(AdvanceEnd(*db_, recording, gap.frames, 1).WithContext(context));
  return txn.Commit().WithContext(context);
}

Status SqlStore::SetRecordingState(int64_t recording, RecordingState state) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare("UPDATE recordings SET state = ?2 WHERE id = ?1");
  q.BindInt(1, recording).BindText(2, std::string(RecordingStateName(state)));
  EFASE_RETURN_IF_ERROR(q.Run().WithContext("setting the state of " + RecordingName(recording)));
  return db_->Changes() == 0 ? NoSuchRecording(recording) : Status::Ok();
}

Result<std::vector<RecordingSummary>> SqlStore::ListRecordings() {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(std::string("SELECT id, take_id, ") + kMetadataColumns +
                         ", state, frames, gaps, started FROM recordings ORDER BY id");
  std::vector<RecordingSummary> recordings;
  while (q.Next()) {
    RecordingSummary& r = recordings.emplace_back();
    r.id = q.Int(0);
    r.meta.id = q.Text(1);
    EFASE_RETURN_IF_ERROR(ReadMetadata(q, 2, db_->path() + ": " + RecordingName(r.id), r.meta));
    const Result<RecordingState> state = ParseRecordingState(q.Text(10));
    if (!state.ok()) return state.status().WithContext(db_->path() + ": " + RecordingName(r.id));
    r.state = *state;
    r.frames = q.Int(11);
    r.gaps = q.Int(12);
    r.started = q.Text(13);
  }
  EFASE_RETURN_IF_ERROR(q.status());
  return recordings;
}

Result<devices::Take> SqlStore::LoadRecording(int64_t recording, std::vector<RecordingGap>* gaps) {
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kRead));
  const std::string what = db_->path() + ": " + RecordingName(recording);
  devices::Take take;
  take.units = "mm";
  take.first_frame = 0;
  int64_t frames = 0;
  int markers = 0;
  {
    Query q = db_->Prepare(std::string("SELECT take_id, ") + kMetadataColumns +
                           ", markers, frames FROM recordings WHERE id = ?1");
    q.BindInt(1, recording);
    if (!q.Next()) return q.status().ok() ? NoSuchRecording(recording) : q.status();
    take.meta.id = q.Text(0);
    EFASE_RETURN_IF_ERROR(ReadMetadata(q, 1, what, take.meta));
    markers = static_cast<int>(q.Int(9));
    frames = q.Int(10);
  }
  {
    Query q = db_->Prepare(
        "SELECT idx, name, role FROM recording_markers WHERE recording_id = ?1 ORDER BY idx");
    q.BindInt(1, recording);
    Result<devices::MarkerLayout> layout = ReadMarkers(q, what + " markers");
    if (!layout.ok()) return layout.status();
    if (layout->size() != markers) {
      return Status::Error(what + ": " + std::to_string(layout->size()) + " markers stored, " +
                           std::to_string(markers) + " expected");
    }
    take.layout = std::move(*layout);
  }
  // Gap frames have no rows: they stay NaN.
  take.xyz.assign(static_cast<size_t>(frames) * 3 * markers,
                  std::numeric_limits<float>::quiet_NaN());
  std::vector<std::pair<int64_t, int64_t>> runs;
  EFASE_RETURN_IF_ERROR(ReadRecordingChunksLocked(recording, frames, take, runs));
  std::vector<RecordingGap> found;
  {
    Query q = db_->Prepare(
        "SELECT first_frame, frames, reason FROM recording_gaps WHERE recording_id = ?1 "
        "ORDER BY first_frame");
    q.BindInt(1, recording);
    while (q.Next()) {
      found.push_back({q.Int(0), q.Int(1), q.Text(2)});
      runs.emplace_back(found.back().first, found.back().frames);
    }
    EFASE_RETURN_IF_ERROR(q.status());
  }
  EFASE_RETURN_IF_ERROR(CheckTiling(std::move(runs), frames, what));
  EFASE_RETURN_IF_ERROR(txn.Commit());
  if (gaps != nullptr) *gaps = std::move(found);
  return take;
}

Status SqlStore::ReadRecordingChunksLocked(int64_t recording,
                                           int64_t frames,
                                           devices::Take& take,
                                           std::vector<std::pair<int64_t, int64_t>>& runs) {
  const size_t frame_bytes = FrameBytes(take.markers());
  Query q = db_->Prepare(
      "SELECT first_frame, frames, data FROM recording_frames WHERE recording_id = ?1 "
      "ORDER BY first_frame");
  q.BindInt(1, recording);
  while (q.Next()) {
    const int64_t first = q.Int(0);
    const int64_t count = q.Int(1);
    const std::span<const uint8_t> blob = q.Blob(2);
    const std::string where =
        db_->path() + ": " + RecordingName(recording) + " frames " + std::to_string(first);
    if (first < 0 || count <= 0 || count > frames - first) {
      return Status::Error(where + " to " + std::to_string(first + count - 1) +
                           " lie outside its " + std::to_string(frames) + " frames");
    }
    if (blob.size() != static_cast<size_t>(count) * frame_bytes) {
      return Status::Error(where + ": " + std::to_string(blob.size()) + " bytes for " +
                           std::to_string(count) + " frames, expected " +
                           std::to_string(static_cast<size_t>(count) * frame_bytes));
    }
    std::memcpy(take.frame(first), blob.data(), blob.size());
    runs.emplace_back(first, count);
  }
  return q.status();
}

}  // namespace efase::store::internal
