#pragma once

// Private to efase_store: the Store over one SQL connection (sql_connection.h), the same
// code for SQLite and PostgreSQL. Its methods are spread over store.cc (opening, layout,
// settings, lookups), store_takes.cc, store_take_reads.cc, store_alignments.cc,
// store_recordings.cc, store_watch.cc, store_model.cc, store_nodes.cc, store_maps.cc,
// store_faces.cc, store_changes.cc, store_locks.cc and store_copy.cc.

#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "store/sqlite_connection.h"
#include "store/store.h"

namespace efase::store::internal {

// Thread-safe: every public call holds mutex_, so a recorder thread may append frames while
// another thread lists takes. Methods named ...Locked expect the caller to hold it.
class SqlStore final : public Store {
 public:
  SqlStore(std::unique_ptr<Connection> db, int schema_version)
      : db_(std::move(db)), schema_version_(schema_version) {}

  int schema_version() const override { return schema_version_; }
  const std::string& path() const override { return db_->path(); }
  Result<std::string> IntegrityCheck() override;
  // PostgreSQL's part of IntegrityCheck. Holds mutex_.
  Result<std::string> PostgresIntegrityLocked();

  Result<std::optional<devices::MarkerLayout>> Layout() override;
  Status SetLayout(const devices::MarkerLayout& layout) override;
  Result<std::optional<std::string>> GetSetting(const std::string& key) override;
  Status PutSetting(const std::string& key, const std::string& value) override;
  Result<std::optional<std::string>> FindByHash(const std::string& content_hash) override;
  Result<bool> HasTake(const std::string& id) override;

  Status InsertTake(const TakeRecord& take) override;
  Status UpdateClean(const std::string& id,
                     const FloatBuffer& clean,
                     const std::vector<HeadPose>& poses,
                     const std::vector<SampleEdit>& edits,
                     const std::vector<LogEntry>& log) override;
  Status DeleteTake(const std::string& id) override;
  Result<std::vector<TakeSummary>> ListTakes() override;
  Result<TakeRecord> LoadTake(const std::string& id, const LoadParts& parts) override;
  Result<std::vector<LogEntry>> TakeLog(const std::string& id) override;
  Status AppendLog(const std::string& id, const LogEntry& entry) override;

  Result<int64_t> SaveAlignment(const std::string& take,
                                int64_t base,
                                const std::string& author,
                                const std::string& description,
                                const std::string& alignment) override;
  Result<std::vector<AlignmentRevision>> AlignmentHistory(const std::string& take) override;
  Result<std::optional<AlignmentRevision>> LoadAlignment(const std::string& take,
                                                         int64_t revision) override;
  Result<int64_t> RestoreAlignment(const std::string& take,
                                   int64_t revision,
                                   int64_t base,
                                   const std::string& author) override;
  Status SetNodesStale(const std::string& take, bool stale) override;

  Result<ModelState> LoadModel() override;
  Result<int64_t> ModelGeneration() override;
  Result<RetiredFrames> LoadRetired(const std::string& take) override;
  Result<std::vector<float>> LoadCoefficients(const std::string& take) override;
  Status CommitModel(const ModelCommit& commit) override;
  Result<int64_t> ReserveNodeIds(int64_t count) override;
  Result<std::vector<database::MotionNode>> ListNodes(const std::string& phone) override;
  Result<std::optional<database::MotionNode>> FindNode(int64_t id) override;
  Result<NodeEdit> SetNodeDeleted(int64_t node,
                                  bool deleted,
                                  const std::string& author,
                                  const std::string& note) override;
  Status InsertDrawnNode(const database::MotionNode& node,
                         const DrawnFrames& frames,
                         const std::string& author,
                         const std::string& note) override;
  Result<DrawnFrames> LoadDrawnFrames(int64_t node) override;
  Result<std::vector<NodeEdit>> NodeEdits() override;
  Result<std::vector<PhonemeMapSummary>> ListMaps() override;
  Result<std::optional<PhonemeMap>> LoadMap(const std::string& phone, bool with_png) override;

  Result<int64_t> BeginRecording(const devices::TakeMetadata& meta,
                                 const devices::MarkerLayout& layout) override;
  Status AppendRecordingFrames(int64_t recording, const float* xyz, int64_t frames) override;
  Status AppendRecordingGap(int64_t recording, const RecordingGap& gap) override;
  Status SetRecordingState(int64_t recording, RecordingState state) override;
  Result<std::vector<RecordingSummary>> ListRecordings() override;
  Result<devices::Take> LoadRecording(int64_t recording, std::vector<RecordingGap>* gaps) override;

  Result<std::optional<WatchedFile>> FindWatchedFile(const std::string& path) override;
  Status RecordWatchedFile(const WatchedFile& file) override;
  Result<std::vector<WatchedFile>> ListWatchedFiles(const std::string& folder) override;
  Status RecordWatchFolder(const WatchFolderRecord& folder) override;
  Result<std::vector<WatchFolderRecord>> ListWatchFolders() override;

  Result<std::unique_ptr<StoreLock>> Lock(const std::string& name, bool wait) override;
  Result<CopyReport> CopyTo(Store& destination, const CopyProgress& progress) override;

  Result<int64_t> LastChange() override;
  Result<std::vector<StoreChange>> ChangesSince(int64_t after, int limit) override;
  Result<bool> WaitForChange(int64_t after, double timeout_s) override;

  Status PutFaceModel(const FaceModelRecord& model) override;
  Result<std::vector<FaceModelRecord>> ListFaceModels() override;
  Result<std::optional<FaceModelRecord>> LoadFaceModel(const std::string& name) override;
  Status DeleteFaceModel(const std::string& name) override;

 private:
  // Shared by the public calls, which hold mutex_ (and a transaction where they write).
  Result<std::optional<devices::MarkerLayout>> LayoutLocked();
  Result<std::optional<std::string>> FindByHashLocked(const std::string& content_hash);
  Result<bool> HasTakeLocked(const std::string& id);
  // Ok when the take exists; otherwise NoSuchTake (or the query's error).
  Status RequireTakeLocked(const std::string& id);
  Status InsertTakeRowsLocked(const TakeRecord& take, int database_markers);
  Status WriteTakeFramesLocked(
      const std::string& id, const char* stage, const float* xyz, int64_t frames, int markers);
  Status WritePosesLocked(const std::string& id, const std::vector<HeadPose>& poses);
  Status WriteEditsLocked(const std::string& id, const std::vector<SampleEdit>& edits);
  Status WriteLogLocked(const std::string& id, const std::vector<LogEntry>& log);
  // Everything of a take but its takes row and log, into `take` (meta.id and state set).
  Status LoadTakeBodyLocked(const LoadParts& parts,
                            int64_t frames,
                            int raw_markers,
                            TakeRecord& take);
  Status ReadFramesLocked(
      const std::string& id, const char* stage, int64_t frames, int markers, FloatBuffer& xyz);
  Status ReadPosesLocked(const std::string& id, int64_t frames, std::vector<HeadPose>& poses);
  Status LoadEditsLocked(TakeRecord& take);
  Status LoadAttachmentsLocked(TakeRecord& take);
  Result<std::vector<LogEntry>> TakeLogLocked(const std::string& id);
  // Inside a write transaction: the conflict check, the insert of the next revision and the
  // take's nodes_stale; the arguments are checked already.
  Result<int64_t> SaveAlignmentLocked(const std::string& take,
                                      int64_t base,
                                      const std::string& author,
                                      const std::string& description,
                                      const std::string& alignment);
  // Revision `revision` (> 0) of the take, or its latest with 0; nullopt when absent.
  Result<std::optional<AlignmentRevision>> FindAlignmentLocked(const std::string& take,
                                                               int64_t revision);
  // Copies the recording's chunks into take.xyz (sized already) and adds their (first frame,
  // frames) runs to `runs`.
  Status ReadRecordingChunksLocked(int64_t recording,
                                   int64_t frames,
                                   devices::Take& take,
                                   std::vector<std::pair<int64_t, int64_t>>& runs);

  // The motion model (store_model.cc, store_nodes.cc, store_maps.cc).
  Status CheckGenerationLocked(int64_t base);
  Status BumpGenerationLocked();
  Status WritePcaLocked(const PcaState& pca);
  Status WriteModelTakesLocked(const ModelCommit& commit);
  Status WriteTakeNodesLocked(const TakeNodes& nodes);
  Status InsertNodeLocked(const database::MotionNode& node);
  Status WriteMapLocked(const PhonemeMap& map);
  Result<int64_t> InsertNodeEditLocked(const NodeEdit& edit);  // the edit's id
  // Adds a change to the log, in the current write transaction.
  Status RecordChangeLocked(ChangeKind kind, const std::string& subject, const std::string& detail);

  std::mutex mutex_;
  std::unique_ptr<Connection> db_;
  const int schema_version_;
  std::mutex wait_mutex_;                 // one WaitForChange at a time
  std::unique_ptr<Connection> listener_;  // WaitForChange's, where the engine notifies
};

}  // namespace efase::store::internal
