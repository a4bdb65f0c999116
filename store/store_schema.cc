#include "store/store_schema.h"

#include <cctype>
#include <cstdint>
#include <cstring>
#include <span>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "base/text.h"

namespace efase::store::internal {
namespace {

// PRAGMA application_id of an efase database: "EFAS" in ASCII. The file header keeps it (offset
// 68), so other tools (`file`, the sqlite3 shell) can tell our files from other SQLite files.
constexpr int64_t kApplicationId = 0x45464153;

// Version 1, the initial schema. Conventions:
// - Frames are float32 little-endian blobs, frame after frame, x y z of marker 0, then marker 1,
//   ...; a missing sample is NaN. They are split into chunks of at most 1200 frames (about
//   1.5 MB for 100 markers): a long take stays far below SQLite's blob limit, and no row holds a
//   single sample.
// - Poses are float64 little-endian blobs, 7 per frame: qw qx qy qz (unit quaternion,
//   world_from_head) and tx ty tz (mm), in chunks like the frames.
// - first_frame of a chunk, an edit or a gap is a 0-based frame index in its take or recording;
//   takes.first_frame is the source's own number of frame 0.
// - Empty strings are stored as they are, except the optional ones: NULL for a take without a
//   content hash (so that UNIQUE ignores it), a take without emotion, and a layout without roles.
// - Timestamps are ISO 8601 UTC text ("2026-12-13T10:15:00Z").
constexpr const char* kSchemaV1 = R"sql(
CREATE TABLE takes (
  id TEXT PRIMARY KEY NOT NULL,
  sentence_id TEXT NOT NULL,
  text TEXT NOT NULL,
  emotion TEXT,
  actor TEXT NOT NULL,
  session TEXT NOT NULL,
  rate_hz REAL NOT NULL,
  start_time TEXT NOT NULL,
  source_path TEXT NOT NULL,
  content_hash TEXT UNIQUE,
  state TEXT NOT NULL CHECK (state IN ('raw', 'clean')),
  first_frame INTEGER NOT NULL,
  frames INTEGER NOT NULL CHECK (frames >= 0),
  raw_markers INTEGER NOT NULL CHECK (raw_markers >= 0),
  created TEXT NOT NULL
) STRICT;
CREATE INDEX takes_by_created ON takes (created, id);

CREATE TABLE take_markers (
  take_id TEXT NOT NULL REFERENCES takes (id) ON DELETE CASCADE,
  idx INTEGER NOT NULL,
  name TEXT NOT NULL,
  role TEXT,
  PRIMARY KEY (take_id, idx),
  UNIQUE (take_id, name)
) STRICT, WITHOUT ROWID;

CREATE TABLE take_frames (
  take_id TEXT NOT NULL REFERENCES takes (id) ON DELETE CASCADE,
  stage TEXT NOT NULL CHECK (stage IN ('raw', 'clean')),
  chunk INTEGER NOT NULL,
  first_frame INTEGER NOT NULL,
  frames INTEGER NOT NULL CHECK (frames > 0),
  data BLOB NOT NULL,
  PRIMARY KEY (take_id, stage, chunk)
) STRICT;

CREATE TABLE take_poses (
  take_id TEXT NOT NULL REFERENCES takes (id) ON DELETE CASCADE,
  chunk INTEGER NOT NULL,
  first_frame INTEGER NOT NULL,
  frames INTEGER NOT NULL CHECK (frames > 0),
  data BLOB NOT NULL,
  PRIMARY KEY (take_id, chunk)
) STRICT;

CREATE TABLE take_edits (
  take_id TEXT NOT NULL REFERENCES takes (id) ON DELETE CASCADE,
  idx INTEGER NOT NULL,
  kind TEXT NOT NULL,
  marker INTEGER NOT NULL,
  other_marker INTEGER NOT NULL,
  first_frame INTEGER NOT NULL,
  last_frame INTEGER NOT NULL,
  PRIMARY KEY (take_id, idx)
) STRICT, WITHOUT ROWID;

CREATE TABLE take_attachments (
  take_id TEXT NOT NULL REFERENCES takes (id) ON DELETE CASCADE,
  kind TEXT NOT NULL,
  name TEXT NOT NULL,
  data BLOB NOT NULL,
  UNIQUE (take_id, kind)
) STRICT;

CREATE TABLE take_log (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  take_id TEXT NOT NULL REFERENCES takes (id) ON DELETE CASCADE,
  time TEXT NOT NULL,
  step TEXT NOT NULL,
  message TEXT NOT NULL
) STRICT;
CREATE INDEX take_log_by_take ON take_log (take_id, id);

CREATE TABLE database_layout (
  idx INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE,
  role TEXT
) STRICT;

CREATE TABLE settings (
  key TEXT PRIMARY KEY NOT NULL,
  value TEXT NOT NULL
) STRICT, WITHOUT ROWID;

CREATE TABLE recordings (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  take_id TEXT NOT NULL,
  sentence_id TEXT NOT NULL,
  text TEXT NOT NULL,
  emotion TEXT,
  actor TEXT NOT NULL,
  session TEXT NOT NULL,
  rate_hz REAL NOT NULL,
  start_time TEXT NOT NULL,
  source_path TEXT NOT NULL,
  markers INTEGER NOT NULL CHECK (markers > 0),
  state TEXT NOT NULL,
  frames INTEGER NOT NULL CHECK (frames >= 0),
  gaps INTEGER NOT NULL CHECK (gaps >= 0),
  started TEXT NOT NULL
) STRICT;

CREATE TABLE recording_markers (
  recording_id INTEGER NOT NULL REFERENCES recordings (id) ON DELETE CASCADE,
  idx INTEGER NOT NULL,
  name TEXT NOT NULL,
  role TEXT,
  PRIMARY KEY (recording_id, idx),
  UNIQUE (recording_id, name)
) STRICT, WITHOUT ROWID;

-- A gap has a row here and no frames: LoadRecording fills its frames with NaN, so a lost
-- connection of a minute costs one row, not megabytes of NaN.
CREATE TABLE recording_frames (
  recording_id INTEGER NOT NULL REFERENCES recordings (id) ON DELETE CASCADE,
  first_frame INTEGER NOT NULL,
  frames INTEGER NOT NULL CHECK (frames > 0),
  data BLOB NOT NULL,
  PRIMARY KEY (recording_id, first_frame)
) STRICT;

CREATE TABLE recording_gaps (
  recording_id INTEGER NOT NULL REFERENCES recordings (id) ON DELETE CASCADE,
  first_frame INTEGER NOT NULL,
  frames INTEGER NOT NULL CHECK (frames > 0),
  reason TEXT NOT NULL,
  PRIMARY KEY (recording_id, first_frame)
) STRICT, WITHOUT ROWID;
)sql";

// Version 2: alignment revisions. A take's phoneme alignment, as linguists correct it, is kept
// whole at every save: revision 1, 2, 3, ... per take, each naming the revision it was based on
// (parent, NULL for the first), its author, its time and a one-line description. The alignment
// is JSON text the store does not read. takes.nodes_stale = 1 says the take's motion nodes must
// be rebuilt from its latest alignment; every take starts stale.
constexpr const char* kSchemaV2 = R"sql(
CREATE TABLE alignment_revisions (
  take_id TEXT NOT NULL REFERENCES takes (id) ON DELETE CASCADE,
  revision INTEGER NOT NULL CHECK (revision > 0),
  parent INTEGER CHECK (parent > 0 AND parent < revision),
  author TEXT NOT NULL,
  created TEXT NOT NULL,
  description TEXT NOT NULL,
  alignment TEXT NOT NULL,
  PRIMARY KEY (take_id, revision)
) STRICT;

ALTER TABLE takes ADD COLUMN nodes_stale INTEGER NOT NULL DEFAULT 1;
)sql";

// Version 3: the motion model. model_state has one row: the generation (grows with every
// change to the model, so a rebuild can tell that someone changed it meanwhile), the PCA's
// running sums and basis (float64 blobs: vectors, and matrices row after row) and the last
// rebuild's report. model_takes: which takes' clean frames the sums hold (the takes'
// clean_revision then; no foreign key, so a deleted take's row stays until a rebuild takes its
// frames out) and their coefficients (float32, frames × dims). Whenever clean frames of a take
// the model holds are deleted (the take deleted, or cleaned again), the triggers copy them to
// model_retired first, so the next rebuild can subtract exactly those frames from the sums.
// motion_nodes: ids come from counters ('node'), never reused; pred/succ are node ids (0 = none).
// phoneme_maps: one row per phone, points as blobs (int64 nodes, int32 frames, float64 x y,
// int32 triangles), the picture as PNG, the build summary as JSON.
constexpr const char* kSchemaV3 = R"sql(
ALTER TABLE takes ADD COLUMN clean_revision INTEGER NOT NULL DEFAULT 1;

CREATE TABLE counters (
  name TEXT PRIMARY KEY NOT NULL,
  value INTEGER NOT NULL
) STRICT, WITHOUT ROWID;
INSERT INTO counters (name, value) VALUES ('node', 0);

CREATE TABLE model_state (
  id INTEGER PRIMARY KEY CHECK (id = 1),
  generation INTEGER NOT NULL,
  pca_count INTEGER,
  pca_reference BLOB,
  pca_sum BLOB,
  pca_scatter BLOB,
  basis_version INTEGER,
  basis_mean BLOB,
  basis_components BLOB,
  basis_dims INTEGER,
  basis_eigenvalues BLOB,
  basis_variance_kept REAL,
  option_variance REAL,
  option_fixed_dims INTEGER,
  last_report TEXT NOT NULL
) STRICT;
INSERT INTO model_state (id, generation, last_report) VALUES (1, 0, '');

CREATE TABLE model_takes (
  take_id TEXT PRIMARY KEY NOT NULL,
  clean_revision INTEGER NOT NULL,
  frames INTEGER NOT NULL CHECK (frames >= 0),
  frames_summed INTEGER NOT NULL CHECK (frames_summed >= 0),
  basis_version INTEGER NOT NULL,
  alignment_revision INTEGER NOT NULL,
  coefficients BLOB NOT NULL
) STRICT;

CREATE TABLE model_retired (
  take_id TEXT NOT NULL,
  chunk INTEGER NOT NULL,
  first_frame INTEGER NOT NULL,
  frames INTEGER NOT NULL CHECK (frames > 0),
  data BLOB NOT NULL,
  PRIMARY KEY (take_id, chunk)
) STRICT;

CREATE TRIGGER retire_clean_frames BEFORE DELETE ON take_frames
WHEN OLD.stage = 'clean' AND EXISTS (
  SELECT 1 FROM model_takes m JOIN takes t ON t.id = m.take_id
  WHERE m.take_id = OLD.take_id AND m.clean_revision = t.clean_revision)
BEGIN
  INSERT INTO model_retired (take_id, chunk, first_frame, frames, data)
  VALUES (OLD.take_id, OLD.chunk, OLD.first_frame, OLD.frames, OLD.data);
END;

CREATE TRIGGER retire_deleted_take BEFORE DELETE ON takes
BEGIN
  DELETE FROM take_frames WHERE take_id = OLD.id AND stage = 'clean';
  UPDATE model_takes SET clean_revision = -1 WHERE take_id = OLD.id;
END;

CREATE TABLE motion_nodes (
  id INTEGER PRIMARY KEY,
  origin TEXT NOT NULL CHECK (origin IN ('capture', 'drawn')),
  take_id TEXT REFERENCES takes (id) ON DELETE CASCADE,
  sentence_id TEXT NOT NULL,
  phone TEXT NOT NULL,
  prev_phone TEXT NOT NULL,
  next_phone TEXT NOT NULL,
  emotion TEXT NOT NULL,
  first_frame INTEGER NOT NULL CHECK (first_frame >= 0),
  frames INTEGER NOT NULL CHECK (frames > 0),
  start_s REAL NOT NULL,
  end_s REAL NOT NULL,
  sub_sentence INTEGER NOT NULL,
  position INTEGER NOT NULL,
  pred INTEGER NOT NULL,
  succ INTEGER NOT NULL,
  deleted INTEGER NOT NULL CHECK (deleted IN (0, 1)),
  alignment_revision INTEGER NOT NULL
) STRICT;
CREATE INDEX motion_nodes_by_phone ON motion_nodes (phone, id);
CREATE INDEX motion_nodes_by_take ON motion_nodes (take_id, first_frame);

CREATE TABLE drawn_nodes (
  node_id INTEGER PRIMARY KEY REFERENCES motion_nodes (id) ON DELETE CASCADE,
  rate_hz REAL NOT NULL,
  markers BLOB NOT NULL,
  trajectory BLOB NOT NULL,
  coefficients BLOB NOT NULL,
  basis_version INTEGER NOT NULL
) STRICT;

CREATE TABLE node_edits (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  time TEXT NOT NULL,
  kind TEXT NOT NULL CHECK (kind IN ('delete', 'restore', 'draw')),
  node_id INTEGER NOT NULL,
  phone TEXT NOT NULL,
  take_id TEXT,
  first_frame INTEGER NOT NULL,
  frames INTEGER NOT NULL,
  author TEXT NOT NULL,
  note TEXT NOT NULL
) STRICT;

CREATE TABLE phoneme_maps (
  phone TEXT PRIMARY KEY NOT NULL,
  version INTEGER NOT NULL,
  basis_version INTEGER NOT NULL,
  points INTEGER NOT NULL CHECK (points >= 0),
  nodes BLOB NOT NULL,
  frames BLOB NOT NULL,
  coordinates BLOB NOT NULL,
  triangles BLOB NOT NULL,
  view TEXT NOT NULL,
  png BLOB NOT NULL,
  summary TEXT NOT NULL,
  built TEXT NOT NULL
) STRICT;
)sql";

// Version 4: the folder watcher's ledger. watched_files: one row per motion file a watcher
// dealt with (its absolute path), the version of it dealt with (size, modification time) and
// what came of it, so a watcher started again leaves alone what it did. watch_folders: the
// folders being watched or watched last, by which process on which host, with a heartbeat the
// watcher renews; stopped is '' while it runs.
constexpr const char* kSchemaV4 = R"sql(
CREATE TABLE watched_files (
  path TEXT PRIMARY KEY NOT NULL,
  folder TEXT NOT NULL,
  size INTEGER NOT NULL CHECK (size >= 0),
  mtime_ns INTEGER NOT NULL,
  outcome TEXT NOT NULL CHECK (outcome IN ('ingested', 'skipped', 'failed')),
  take_id TEXT NOT NULL,
  message TEXT NOT NULL,
  seen TEXT NOT NULL
) STRICT;
CREATE INDEX watched_files_by_folder ON watched_files (folder);

CREATE TABLE watch_folders (
  folder TEXT PRIMARY KEY NOT NULL,
  host TEXT NOT NULL,
  pid INTEGER NOT NULL,
  started TEXT NOT NULL,
  heartbeat TEXT NOT NULL,
  stopped TEXT NOT NULL
) STRICT;
)sql";

// Version 5: face models. Each a mesh as binary glTF (with its blendshapes as morph targets),
// the markers' correspondence to it (JSON) and the neutral marker positions it was made from
// (float32 × 3 per correspondence marker, little-endian); fit_rms_mm is NULL when the
// correspondence was given, not fitted; version is a SHA-256 of the mesh, correspondence and
// neutral positions, so a viewer can tell a model put again under its name.
constexpr const char* kSchemaV5 = R"sql(
CREATE TABLE face_models (
  name TEXT PRIMARY KEY NOT NULL,
  source TEXT NOT NULL,
  glb BLOB NOT NULL,
  correspondence TEXT NOT NULL,
  neutral BLOB NOT NULL,
  fit_rms_mm REAL,
  vertices INTEGER NOT NULL CHECK (vertices > 0),
  blendshapes INTEGER NOT NULL CHECK (blendshapes >= 0),
  created TEXT NOT NULL,
  version TEXT NOT NULL
) STRICT;
)sql";

// Version 6: the change log. One row per committed write another process may want to know of
// (efase serve shows other stages' takes, other linguists' revisions, other machines' rebuilds):
// what changed, its subject (a take id, a phone, '' for the model), details as JSON, and which
// process wrote it. Old rows are pruned as new ones come; ids only grow.
constexpr const char* kSchemaV6 = R"sql(
CREATE TABLE changes (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  kind TEXT NOT NULL CHECK (kind IN ('take', 'take_deleted', 'alignment', 'model', 'nodes')),
  subject TEXT NOT NULL,
  detail TEXT NOT NULL,
  origin TEXT NOT NULL,
  time TEXT NOT NULL
) STRICT;
)sql";

// The migrations, in order: entry i takes a database from version i to version i + 1.
//
// How to add one:
//   1. Write the SQL that takes the newest schema one step further (ALTER TABLE, CREATE TABLE,
//      data moves); it runs inside a transaction, so no BEGIN/COMMIT and no PRAGMA that cannot
//      run in one (journal_mode, foreign_keys).
//   2. Append it here; SchemaVersion() grows by one and Store::Open migrates older files.
//   3. Add a test that opens a file of the previous version, with rows, and reads them back.
constexpr const char* kMigrations[] = {
    kSchemaV1,
    kSchemaV2,
    kSchemaV3,
    kSchemaV4,
    kSchemaV5,
    kSchemaV6,
};

Result<int64_t> ReadPragma(Connection& db, const std::string& name);

Result<int64_t> PostgresVersion(Connection& db) {
  Query exists = db.Prepare(
      "SELECT count(*) FROM information_schema.tables WHERE table_schema = current_schema() AND "
      "table_name = 'efase_schema'");
  if (!exists.Next()) return exists.status();
  if (exists.Int(0) == 0) return int64_t{0};
  Query q = db.Prepare("SELECT application, version FROM efase_schema");
  if (!q.Next()) {
    EFASE_RETURN_IF_ERROR(q.status());
    return Status::Error(db.path() + ": efase_schema has no row");
  }
  if (q.Text(0) != "efase") {
    return Status::Error(db.path() + " is not an efase database (efase_schema names \"" +
                         q.Text(0) + "\")");
  }
  return q.Int(1);
}

Result<int64_t> ReadVersion(Connection& db) {
  if (db.engine() == Engine::kPostgres) return PostgresVersion(db);
  return ReadPragma(db, "user_version");
}

Result<int64_t> ReadPragma(Connection& db, const std::string& name) {
  Query q = db.Prepare("PRAGMA " + name);
  if (!q.Next()) {
    if (!q.status().ok()) return q.status();
    return Status::Error(db.path() + ": PRAGMA " + name + " returned no value");
  }
  return q.Int(0);
}

Status CheckIsOurs(Connection& db, int64_t version) {
  if (db.engine() == Engine::kPostgres) {
    if (version > SchemaVersion()) {
      return Status::Error(db.path() + " has schema version " + std::to_string(version) +
                           ", newer than this program's version " +
                           std::to_string(SchemaVersion()) + "; use a newer efase");
    }
    if (version == 0) {
      Query q = db.Prepare(
          "SELECT count(*) FROM information_schema.tables WHERE table_schema = current_schema()");
      if (!q.Next()) return q.status();
      if (q.Int(0) != 0) {
        return Status::Error(db.path() +
                             " is not an efase database (it has tables but no efase schema)");
      }
    }
    return Status::Ok();
  }
  const Result<int64_t> application_id = ReadPragma(db, "application_id");
  if (!application_id.ok()) return application_id.status();
  if (*application_id != 0 && *application_id != kApplicationId) {
    return Status::Error(db.path() + " is not an efase database (it belongs to another program: " +
                         "application id " + std::to_string(*application_id) + ")");
  }
  if (version > SchemaVersion()) {
    return Status::Error(db.path() + " has schema version " + std::to_string(version) +
                         ", newer than this program's version " + std::to_string(SchemaVersion()) +
                         "; open it with a newer efase");
  }
  if (version == 0) {
    // A fresh file has no schema objects; an SQLite file of another program has some.
    Query q = db.Prepare("SELECT count(*) FROM sqlite_schema");
    if (!q.Next()) return q.status();
    if (q.Int(0) != 0) {
      return Status::Error(db.path() +
                           " is not an efase database (an SQLite file with tables but no efase "
                           "schema version)");
    }
  }
  return Status::Ok();
}

// Applies migration `index` unless another connection did it while we waited for the lock.
Status ApplyMigration(Connection& db, int index) {
  Transaction txn(db);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  const Result<int64_t> version = ReadVersion(db);
  if (!version.ok()) return version.status();
  if (*version > index) return Status::Ok();
  if (db.engine() == Engine::kPostgres) {
    EFASE_RETURN_IF_ERROR(db.Exec(PostgresMigrationSql(index)));
    if (index == 0) {
      EFASE_RETURN_IF_ERROR(
          db.Exec("CREATE TABLE efase_schema (application TEXT NOT NULL, version BIGINT NOT NULL); "
                  "INSERT INTO efase_schema VALUES ('efase', 0)"));
    }
    EFASE_RETURN_IF_ERROR(
        db.Exec("UPDATE efase_schema SET version = " + std::to_string(index + 1)));
    return txn.Commit();
  }
  EFASE_RETURN_IF_ERROR(db.Exec(kMigrations[index]));
  if (index == 0) {
    EFASE_RETURN_IF_ERROR(db.Exec("PRAGMA application_id = " + std::to_string(kApplicationId)));
  }
  EFASE_RETURN_IF_ERROR(db.Exec("PRAGMA user_version = " + std::to_string(index + 1)));
  return txn.Commit();
}

}  // namespace

int SchemaVersion() { return static_cast<int>(std::size(kMigrations)); }

const char* MigrationSql(int index) {
  EFASE_CHECK(index >= 0 && index < SchemaVersion())
      << "no migration " << index << " (there are " << SchemaVersion() << ")";
  return kMigrations[index];
}

int64_t ApplicationId() { return kApplicationId; }

Result<int> CheckSchema(Connection& db) {
  // The first read of the file: an SQLite error here (SQLITE_NOTADB) means the file is not an
  // SQLite database at all.
  const Result<int64_t> version = ReadVersion(db);
  if (!version.ok()) {
    if (db.engine() == Engine::kPostgres) return version.status();
    const std::string prefix = db.path() + ": ";
    std::string sqlite_message = version.message();
    if (sqlite_message.rfind(prefix, 0) == 0) sqlite_message.erase(0, prefix.size());
    return Status::Error(db.path() + " is not an efase database: " + sqlite_message);
  }
  EFASE_RETURN_IF_ERROR(CheckIsOurs(db, *version));
  return static_cast<int>(*version);
}

Result<int> MigrateSchema(Connection& db, int up_to) {
  EFASE_CHECK(up_to >= 1 && up_to <= SchemaVersion()) << "migrating to version " << up_to;
  Result<int> version = CheckSchema(db);
  if (!version.ok()) return version.status();
  for (int index = *version; index < up_to; ++index) {
    EFASE_RETURN_IF_ERROR(ApplyMigration(db, index).WithContext("migrating to schema version " +
                                                                std::to_string(index + 1)));
  }
  // Another program may have migrated the file further while we waited for the lock.
  return CheckSchema(db);
}

std::vector<SchemaTable> SchemaTables() {
  std::vector<SchemaTable> tables;
  for (int index = 0; index < SchemaVersion(); ++index) {
    const std::string sql = kMigrations[index];
    for (size_t at = sql.find("CREATE TABLE "); at != std::string::npos;
         at = sql.find("CREATE TABLE ", at + 1)) {
      SchemaTable t;
      const size_t name = at + std::strlen("CREATE TABLE ");
      const size_t open = sql.find('(', name);
      t.name = std::string(Trim(std::string_view(sql).substr(name, open - name)));
      const size_t close = sql.find("\n)", open);
      const std::string tail = sql.substr(close, sql.find(';', close) - close);
      const std::string body = sql.substr(open + 1, close - open - 1);
      t.rowid = tail.find("WITHOUT ROWID") == std::string::npos &&
                body.find("INTEGER PRIMARY KEY") == std::string::npos;
      for (size_t line = 0; line < body.size();) {
        size_t end = body.find('\n', line);
        if (end == std::string::npos) end = body.size();
        const std::vector<std::string_view> words =
            SplitWhitespace(std::string_view(body).substr(line, end - line));
        line = end + 1;
        if (words.size() < 2) continue;
        const std::string first(words[0]);
        if (first == "PRIMARY" || first == "UNIQUE" || first == "CHECK" || first == "FOREIGN" ||
            first.rfind("--", 0) == 0) {
          continue;
        }
        std::string type(words[1]);
        while (!type.empty() && (type.back() == ',' || type.back() == ')')) type.pop_back();
        t.columns.push_back({first, type});
        if (body.find(first + " INTEGER PRIMARY KEY AUTOINCREMENT") != std::string::npos) {
          t.identity.push_back(first);
        }
      }
      tables.push_back(std::move(t));
    }
    // Columns added later.
    for (size_t at = sql.find("ALTER TABLE "); at != std::string::npos;
         at = sql.find("ALTER TABLE ", at + 1)) {
      const std::vector<std::string_view> words =
          SplitWhitespace(std::string_view(sql).substr(at, sql.find(';', at) - at));
      // ALTER TABLE <table> ADD COLUMN <name> <type> ...
      if (words.size() < 7 || words[3] != "ADD" || words[4] != "COLUMN") continue;
      for (SchemaTable& t : tables) {
        if (t.name == words[2]) t.columns.push_back({std::string(words[5]), std::string(words[6])});
      }
    }
  }
  return tables;
}

}  // namespace efase::store::internal
