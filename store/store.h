#pragma once

// The motion database's store: one SQLite file (WAL mode, foreign keys on) or a PostgreSQL
// database shared by a studio, with the same versioned schema, migrated on open. Takes keep their
// metadata, raw frames as captured (capture layout, mm), clean frames (the database layout, head
// motion removed, mm), the head pose of every frame, attached files (audio, the stage's alignment)
// and a log of what was done to them.
//
// Every write is one transaction: a process killed at any moment leaves the database as it was
// before the write or with all of it. SQLite and libpq are private to the store's .cc files.
//
// A Store is thread-safe (its calls are serialized), and several Stores, in one process or in
// several, may open the same file: writers wait for each other up to 5 s, readers never wait.

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "devices/take.h"
#include "ingest/edits.h"

#include "store/model_types.h"

namespace efase::store {

using ingest::EditKind;
using ingest::HeadPose;
using ingest::SampleEdit;

// One line of a take's log: what was done, when, by which step.
struct LogEntry {
  std::string time;     // ISO 8601 UTC, set by the store when empty
  std::string step;     // "import", "clean", "head_motion", "record", ...
  std::string message;  // one line for a person
};

// What a file kept with a take is: "audio" (WAV bytes), "alignment" (the stage's label file),
// "video" (the reference camera's MJPEG AVI), "video_times" (its frames' times, JSON).
enum class AttachmentKind { kAudio, kAlignment, kVideo, kVideoTimes };
std::string_view AttachmentKindName(AttachmentKind kind);
Result<AttachmentKind> ParseAttachmentKind(std::string_view name);

// A file kept with a take.
struct Attachment {
  AttachmentKind kind = AttachmentKind::kAudio;
  std::string name;  // the file's name where it came from ("s001_happy.wav")
  std::vector<uint8_t> bytes;
};

// Where a take stands in the pipeline.
enum class TakeState { kRaw, kClean };
std::string_view TakeStateName(TakeState state);  // "raw", "clean"

// Everything stored for a take.
struct TakeRecord {
  devices::TakeMetadata meta;  // id (unique), sentence, text, emotion, actor, session, rate, source
  std::string content_hash;    // SHA-256 hex of the source content; unique when not empty
  TakeState state = TakeState::kRaw;
  int64_t first_frame = 1;           // the source's number of frame 0
  devices::MarkerLayout raw_layout;  // the capture layout
  FloatBuffer raw;                   // frames × raw markers × 3, mm, NaN = missing
  // kClean: frames × database-layout markers × 3, mm, head motion removed; empty when kRaw.
  FloatBuffer clean;
  std::vector<HeadPose> poses;    // kClean: one per frame; empty when kRaw
  std::vector<SampleEdit> edits;  // marker indices in raw_layout
  std::vector<Attachment> attachments;
  std::vector<LogEntry> log;
  // Saved as the take's alignment revision 1 in the same transaction as the take, when set.
  struct FirstAlignment {
    std::string author, description, alignment;
  };
  std::optional<FirstAlignment> first_alignment;

  int64_t frames() const;  // raw.size() / (3 · raw markers); 0 without markers
};

// A take as listed (no frames).
struct TakeSummary {
  devices::TakeMetadata meta;
  std::string content_hash;
  TakeState state = TakeState::kRaw;
  int64_t frames = 0;
  int raw_markers = 0;
  int64_t edited_samples = 0;  // samples covered by fill, spike and swap edits
  std::vector<AttachmentKind> attachments;
  std::string created;             // ISO 8601 UTC
  bool nodes_stale = true;         // the take's motion nodes must be rebuilt
  int64_t alignment_revision = 0;  // the latest alignment revision; 0 when none
  int64_t clean_revision = 1;      // grows whenever the clean frames are replaced
};

// One saved version of a take's phoneme alignment. Revisions of a take are numbered 1, 2, 3, ...
// in the order they were saved, and never change once written.
struct AlignmentRevision {
  int64_t revision = 0;
  std::optional<int64_t> parent;  // the revision the save was based on; nullopt for the first
  std::string author;             // who saved it (one line, not empty)
  std::string created;            // ISO 8601 UTC, set by the store
  std::string description;        // one line for a person, not empty
  std::string alignment;          // the whole alignment, JSON text (the store does not parse it)
};

// What a committed write changed: "take" (ingested or cleaned again), "take_deleted",
// "alignment" (a revision saved), "model" (a rebuild committed), "nodes" (a node deleted,
// restored or drawn).
enum class ChangeKind { kTake, kTakeDeleted, kAlignment, kModel, kNodes };
std::string_view ChangeKindName(ChangeKind kind);
Result<ChangeKind> ParseChangeKind(std::string_view name);

// A committed write, as the change log has it (Store::ChangesSince), for the other processes on
// the database: a preview server shows takes another stage ingested, revisions another linguist
// saved, models another machine rebuilt.
struct StoreChange {
  int64_t id = 0;  // grows with every change
  ChangeKind kind = ChangeKind::kTake;
  std::string subject;  // the take's id; the phone for "nodes"; "" for "model"
  // A JSON object: {"revision", "author", "description"} for "alignment", the rebuild's report
  // for "model", {"kind", "node"} for "nodes", {"state", "frames"} for "take".
  std::string detail;
  std::string origin;  // the writing process, as Store::Origin() names it
  std::string time;    // ISO 8601 UTC
};

// What a folder watcher did with a file: "ingested", "skipped" (its content was there already),
// "failed".
enum class WatchOutcome { kIngested, kSkipped, kFailed };
std::string_view WatchOutcomeName(WatchOutcome outcome);
Result<WatchOutcome> ParseWatchOutcome(std::string_view name);

// A motion file a folder watcher dealt with: the version it saw and what came of it.
struct WatchedFile {
  std::string path;      // absolute
  std::string folder;    // the watched folder it was found in, absolute
  int64_t size = 0;      // bytes
  int64_t mtime_ns = 0;  // modification time, ns since the epoch
  WatchOutcome outcome = WatchOutcome::kFailed;
  std::string take;     // the take it became or already was; empty when it failed
  std::string message;  // one line: why it was skipped or failed
  std::string seen;     // ISO 8601 UTC, set by the store
};

// A folder being watched, or watched last, and by whom.
struct WatchFolderRecord {
  std::string folder;     // absolute
  std::string host;       // the watcher's host name
  int64_t pid = 0;        // the watcher's process
  std::string started;    // ISO 8601 UTC
  std::string heartbeat;  // ISO 8601 UTC, renewed while watching (set by the store)
  std::string stopped;    // ISO 8601 UTC; empty while watching
};

// A face model for the preview and for export: a mesh (with its blendshapes when it has them)
// kept as binary glTF, the correspondence of the database's markers to it (JSON text,
// face/correspondence.h) and the database's neutral marker positions the correspondence was
// made from.
struct FaceModelRecord {
  std::string name;                  // letters, digits, '_', '-', '.'; 1..64 characters
  std::string source;                // the mesh file it was made from (for people)
  std::vector<uint8_t> glb;          // the mesh
  std::string correspondence;        // JSON text
  std::vector<float> neutral;        // correspondence markers × 3, mm, head frame, in its order
  std::optional<double> fit_rms_mm;  // markers to the surface after the fit; none when given
  int vertices = 0;
  int blendshapes = 0;
  std::string created;  // ISO 8601 UTC, set by the store
  std::string version;  // set by the store: a digest of the mesh, correspondence and neutral
};

// Errors: a face model name that is not 1 to 64 letters, digits, '_', '-' or '.'.
Status CheckFaceModelName(const std::string& name);

// Which parts LoadTake reads (frames are large). Metadata, the raw layout, edits and the log are
// always read. A record read without `raw` has frames() == 0; TakeSummary::frames has the count.
struct LoadParts {
  bool raw = true;
  bool clean = true;
  bool poses = true;
  bool attachments = true;
};

// Where a recording stands: "recording" (frames may be appended), "stopped" (ended or
// interrupted, not yet a take), "ingested" (a take now).
enum class RecordingState { kRecording, kStopped, kIngested };
std::string_view RecordingStateName(RecordingState state);
Result<RecordingState> ParseRecordingState(std::string_view name);

// A recording in progress or interrupted: frames appended while the take is being recorded.
struct RecordingSummary {
  int64_t id = 0;
  devices::TakeMetadata meta;
  RecordingState state = RecordingState::kRecording;
  int64_t frames = 0;   // frames stored so far (including the missing ones of gaps)
  int64_t gaps = 0;     // gaps marked
  std::string started;  // ISO 8601 UTC
};

// A run of frames a recording lost (a dropped connection, frames the sender skipped).
struct RecordingGap {
  int64_t first = 0;  // first missing frame, 0-based in the recording
  int64_t frames = 0;
  std::string reason;
};

// A lock one process holds at a time among all that use a database (held until destroyed; it
// must not outlive the Store that gave it).
class StoreLock {
 public:
  virtual ~StoreLock() = default;
};

// What a copy of a whole database did: the rows of each table, and a digest of them that the
// copy read back equal.
struct CopyReport {
  struct Table {
    std::string name;
    int64_t rows = 0;
    uint64_t digest = 0;
  };
  std::vector<Table> tables;
  int64_t rows = 0;
  double seconds = 0;
};
// Called as a copy goes: the table and its rows so far.
using CopyProgress = std::function<void(const std::string& table, int64_t rows)>;

// The store's parts, one interface each; Store is all of them (a job that needs one part takes
// that part). Each is implemented by SqlStore (store/store_impl.h) for both engines.
//
// Takes: their rows, frames, poses, edits, attachments and logs.
class TakeStore {
 public:
  // The id of the take with this content hash, if any.
  virtual Result<std::optional<std::string>> FindByHash(const std::string& content_hash) = 0;
  virtual Result<bool> HasTake(const std::string& id) = 0;

  // Writes a whole take in one transaction (with its first alignment revision when it has one).
  // Errors: the id or the hash is already there, clean frames that do not match the database
  // layout, sizes that do not fit (poses per frame, ...), a bad first alignment.
  virtual Status InsertTake(const TakeRecord& take) = 0;
  // Replaces the clean frames, poses and edits of a stored take and appends `log`, in one
  // transaction (a re-clean).
  virtual Status UpdateClean(const std::string& id,
                             const FloatBuffer& clean,
                             const std::vector<HeadPose>& poses,
                             const std::vector<SampleEdit>& edits,
                             const std::vector<LogEntry>& log) = 0;
  virtual Status DeleteTake(const std::string& id) = 0;

  virtual Result<std::vector<TakeSummary>> ListTakes() = 0;
  virtual Result<TakeRecord> LoadTake(const std::string& id, const LoadParts& parts = {}) = 0;
  virtual Result<std::vector<LogEntry>> TakeLog(const std::string& id) = 0;
  virtual Status AppendLog(const std::string& id, const LogEntry& entry) = 0;

 protected:
  ~TakeStore() = default;
};

// Alignment revisions of takes.
class AlignmentStore {
 public:
  // Alignment revisions: a take's alignment with its whole history. An editor loads the latest
  // revision, remembers its number as `base` and saves on top of it; a save whose base is no
  // longer the latest (someone else saved in between, from another Store or process) is refused,
  // so no correction is lost silently.
  //
  // Saves `alignment` (JSON text, not empty) as the take's next revision, based on `base` (the
  // revision the editor started from; 0 when the take had none), and marks the take's nodes
  // stale, in one transaction that holds the write lock from the check to the insert. Returns
  // the new revision's number. A conflict (`base` is not the take's latest revision) writes
  // nothing and says who saved what since: `take "s001_happy": the alignment was saved as
  // revision 4 by "ana" at 2026-12-13T10:15:00Z after revision 3 this save started from; reload
  // it or save again on top of it`. Other errors: no such take, an empty or multi-line author or
  // description, an empty alignment.
  virtual Result<int64_t> SaveAlignment(const std::string& take,
                                        int64_t base,
                                        const std::string& author,
                                        const std::string& description,
                                        const std::string& alignment) = 0;
  // Every revision of the take, oldest first, with all fields. Error: no such take.
  virtual Result<std::vector<AlignmentRevision>> AlignmentHistory(const std::string& take) = 0;
  // Revision `revision` of the take, or its latest with 0; nullopt when the take has no revision
  // yet (and `revision` is 0). Errors: no such take, no such revision.
  virtual Result<std::optional<AlignmentRevision>> LoadAlignment(const std::string& take,
                                                                 int64_t revision = 0) = 0;
  // Restores an old revision: saves a copy of its alignment as a new revision by `author`,
  // described "restored revision N: <its description>", based on `base` under the same conflict
  // rule as SaveAlignment. Returns the new revision's number. Errors: as SaveAlignment, and no
  // such revision.
  virtual Result<int64_t> RestoreAlignment(const std::string& take,
                                           int64_t revision,
                                           int64_t base,
                                           const std::string& author) = 0;
  // Marks the take's motion nodes stale (to rebuild) or fresh (rebuilt from the latest
  // alignment). Error: no such take.
  virtual Status SetNodesStale(const std::string& take, bool stale) = 0;

 protected:
  ~AlignmentStore() = default;
};

// The motion model: PCA, nodes, node edits, drawn nodes and the phoneme-Isomaps.
class ModelStore {
 public:
  // The motion model (store/model_types.h): the rebuild (pipeline/rebuild.h) computes it,
  // the store keeps it. LoadModel reads its small parts; the large ones have calls of their own.
  virtual Result<ModelState> LoadModel() = 0;
  // ModelState::generation alone (one small read), for callers that keep what they built from
  // the model until it changes.
  virtual Result<int64_t> ModelGeneration() = 0;
  // The retired clean frames of a take (deleted or cleaned again since the model summed them),
  // in frame order as one block; empty when there are none.
  virtual Result<RetiredFrames> LoadRetired(const std::string& take) = 0;
  // The coefficients of a take's clean frames in the basis of ModelTake::basis_version: frames
  // × dims floats; empty when the model does not hold the take.
  virtual Result<std::vector<float>> LoadCoefficients(const std::string& take) = 0;
  // Writes a rebuild's results in one transaction and moves the generation on. Refused,
  // writing nothing, when the generation is no longer commit.base_generation ("the motion
  // model changed during the rebuild (...); rebuild again"), or when a take it adds changed
  // or vanished meanwhile.
  virtual Status CommitModel(const ModelCommit& commit) = 0;
  // Reserves `count` node ids that are never handed out again; returns the first of them.
  virtual Result<int64_t> ReserveNodeIds(int64_t count) = 0;

  // Motion nodes, by id: every node, or those of one phone; deleted nodes included.
  virtual Result<std::vector<database::MotionNode>> ListNodes(const std::string& phone = "") = 0;
  virtual Result<std::optional<database::MotionNode>> FindNode(int64_t id) = 0;
  // Deletes (a contaminated node: out of synthesis and the maps) or restores a node, records
  // the edit and moves the generation, in one transaction. Errors: no such node, a node that
  // is already in that state, an empty or multi-line author.
  virtual Result<NodeEdit> SetNodeDeleted(int64_t node,
                                          bool deleted,
                                          const std::string& author,
                                          const std::string& note) = 0;
  // Stores a node drawn on a map (origin kDrawn, its id reserved already) with its frames,
  // records the edit and moves the generation. Errors: frames that do not match the database
  // layout or the node, an id in use.
  virtual Status InsertDrawnNode(const database::MotionNode& node,
                                 const DrawnFrames& frames,
                                 const std::string& author,
                                 const std::string& note) = 0;
  virtual Result<DrawnFrames> LoadDrawnFrames(int64_t node) = 0;
  // Every node edit, oldest first.
  virtual Result<std::vector<NodeEdit>> NodeEdits() = 0;

  // The phoneme-Isomaps: listed, or one whole (with its picture when `with_png`); nullopt when
  // the phone has no map.
  virtual Result<std::vector<PhonemeMapSummary>> ListMaps() = 0;
  virtual Result<std::optional<PhonemeMap>> LoadMap(const std::string& phone, bool with_png) = 0;

 protected:
  ~ModelStore() = default;
};

// Takes being recorded, frame by frame.
class RecordingStore {
 public:
  // Recording: frames are appended as they arrive, each call its own transaction, so a crash
  // loses only what was not yet appended.
  virtual Result<int64_t> BeginRecording(const devices::TakeMetadata& meta,
                                         const devices::MarkerLayout& layout) = 0;
  // Appends `frames` frames (frames × layout markers × 3 floats, mm) at the end of the recording.
  virtual Status AppendRecordingFrames(int64_t recording, const float* xyz, int64_t frames) = 0;
  // Appends `gap.frames` missing frames (NaN) and records the gap; gap.first must be the current
  // end of the recording.
  virtual Status AppendRecordingGap(int64_t recording, const RecordingGap& gap) = 0;
  virtual Status SetRecordingState(int64_t recording, RecordingState state) = 0;
  virtual Result<std::vector<RecordingSummary>> ListRecordings() = 0;
  // The recording's frames as a take (meta, layout, xyz in mm, first_frame 0) and its gaps.
  virtual Result<devices::Take> LoadRecording(int64_t recording,
                                              std::vector<RecordingGap>* gaps = nullptr) = 0;

 protected:
  ~RecordingStore() = default;
};

// What the folder watchers did.
class WatchLedger {
 public:
  // The folder watcher's ledger: what it did with each file (one row per path: recording a file
  // again replaces its row), and the folders watched. nullopt: the file is not in the ledger.
  virtual Result<std::optional<WatchedFile>> FindWatchedFile(const std::string& path) = 0;
  virtual Status RecordWatchedFile(const WatchedFile& file) = 0;
  // The files of `folder` (all when empty), by path.
  virtual Result<std::vector<WatchedFile>> ListWatchedFiles(const std::string& folder = "") = 0;
  // Inserts or replaces the folder's row; the heartbeat is set to now.
  virtual Status RecordWatchFolder(const WatchFolderRecord& folder) = 0;
  virtual Result<std::vector<WatchFolderRecord>> ListWatchFolders() = 0;

 protected:
  ~WatchLedger() = default;
};

// The committed writes, for the other processes on the database.
class ChangeLog {
 public:
  // The change log (StoreChange). Every write of a take, an alignment revision, the model or a
  // node adds its change in its own transaction; the log keeps the last 10,000.
  // LastChange: the newest change's id (0 when none). ChangesSince: those after `after`, oldest
  // first, at most `limit`. WaitForChange: until a change after `after` is committed or
  // `timeout_s` passed; true when there is one. PostgreSQL tells a waiter at once (NOTIFY and
  // LISTEN on a connection of its own), an SQLite file is looked at every 100 ms. One waiter at
  // a time per Store; the other calls go on meanwhile.
  virtual Result<int64_t> LastChange() = 0;
  // (A change of a kind this program does not know, from a newer efase, is left out.)
  virtual Result<std::vector<StoreChange>> ChangesSince(int64_t after, int limit = 1000) = 0;
  virtual Result<bool> WaitForChange(int64_t after, double timeout_s) = 0;

 protected:
  ~ChangeLog() = default;
};

// Face models for the preview and for export.
class FaceModelStore {
 public:
  // Face models, by name. Putting one under a name that is taken replaces it.
  virtual Status PutFaceModel(const FaceModelRecord& model) = 0;
  // Every model without its glb and neutral (the rest filled in), by name.
  virtual Result<std::vector<FaceModelRecord>> ListFaceModels() = 0;
  virtual Result<std::optional<FaceModelRecord>> LoadFaceModel(const std::string& name) = 0;
  // Errors: no model of that name.
  virtual Status DeleteFaceModel(const std::string& name) = 0;

 protected:
  ~FaceModelStore() = default;
};

// The database: its engine, schema, layout and settings, locks and copies, and every part above.
class Store : public TakeStore,
              public AlignmentStore,
              public ModelStore,
              public RecordingStore,
              public WatchLedger,
              public ChangeLog,
              public FaceModelStore {
 public:
  // Opens the database at `location` and migrates it to the current schema: an SQLite file
  // (`PATH` or `sqlite:PATH`, created when absent) or a PostgreSQL database
  // (`postgresql://user@host:port/db?...`, libpq's URI; the database must exist, its tables are
  // made on first use). Errors: not an SQLite file, a schema newer than this program, an
  // unwritable place, a server that cannot be reached or refuses the credentials.
  static Result<std::unique_ptr<Store>> Open(const std::string& location);
  // True for a location Open takes as a database server (not a file).
  static bool IsServer(const std::string& location);
  // `location` as messages show it: a server's URL without its password.
  static std::string Redacted(const std::string& location);
  virtual ~Store() = default;

  // The schema version this program writes, and the one the file has.
  static int CurrentSchemaVersion();
  virtual int schema_version() const = 0;
  // The path the store was opened with.
  virtual const std::string& path() const = 0;
  // "ok", or the problems found, one per line. SQLite: PRAGMA integrity_check, then PRAGMA
  // foreign_key_check. PostgreSQL (which checks its pages and constraints as it writes): the
  // schema version, every table and column of the schema, and no constraint left unchecked
  // (NOT VALID).
  virtual Result<std::string> IntegrityCheck() = 0;

  // The database layout: the markers every clean take has, in order; nullopt until set. Set
  // once (by the first ingest); setting a different one later is an error.
  virtual Result<std::optional<devices::MarkerLayout>> Layout() = 0;
  virtual Status SetLayout(const devices::MarkerLayout& layout) = 0;

  // A small key-value table for models the ingest keeps (the head-motion reference shape, as
  // JSON text). Empty optional when absent.
  virtual Result<std::optional<std::string>> GetSetting(const std::string& key) = 0;
  virtual Status PutSetting(const std::string& key, const std::string& value) = 0;

  // Takes lock `name` (letters and '_'; "rebuild": the motion model's rebuild) for this process:
  // on SQLite a lock on the file `<path>.<name>.lock`, on PostgreSQL a session advisory lock.
  // `wait`: until the holder lets go; else, when another process holds it, an error that says
  // who (host, process, since when).
  virtual Result<std::unique_ptr<StoreLock>> Lock(const std::string& name, bool wait) = 0;

  // Copies everything into `destination` (of either engine; it must have no takes) in one
  // transaction of it, and checks that every table reads back with the same rows and digest
  // before committing. Errors: a destination with takes, a difference found (nothing written).
  virtual Result<CopyReport> CopyTo(Store& destination, const CopyProgress& progress = {}) = 0;

  // This process as changes name it: "HOST process PID (RANDOM)".
  static std::string Origin();
};

}  // namespace efase::store
