// The SQLite store's alignment revisions: save with a conflict check, history, load, restore,
// and the takes' nodes_stale flag.

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "store/sqlite_connection.h"
#include "store/store_impl.h"
#include "store/store_rows.h"

namespace efase::store::internal {
namespace {

constexpr const char* kRevisionColumns =
    "revision, parent, author, created, description, alignment";

AlignmentRevision ReadRevision(const Query& q) {
  AlignmentRevision r;
  r.revision = q.Int(0);
  if (!q.IsNull(1)) r.parent = q.Int(1);
  r.author = q.Text(2);
  r.created = q.Text(3);
  r.description = q.Text(4);
  r.alignment = q.Text(5);
  return r;
}

// An author or a description: one line, not empty.
Status CheckLine(const std::string& take, const char* field, const std::string& text) {
  if (text.empty()) {
    return Status::Error(TakeName(take) + ": the " + field +
                         " of an alignment revision must not be empty");
  }
  const size_t at = text.find_first_of("\r\n");
  if (at != std::string::npos) {
    return Status::Error(TakeName(take) + ": the " + field + " of an alignment revision must be " +
                         "one line, found a line break at byte " + std::to_string(at));
  }
  return Status::Ok();
}

// What a save and a restore share: the revision it started from and its author.
Status CheckBaseAndAuthor(const std::string& take, int64_t base, const std::string& author) {
  if (base < 0) {
    return Status::Error(TakeName(take) + ": an alignment save must start from revision 0 (none) " +
                         "or a revision number, found " + std::to_string(base));
  }
  return CheckLine(take, "author", author);
}

// Why a save from `base` cannot go on top of `latest` (nullopt: the take has no revision).
Status Conflict(const std::string& take,
                int64_t base,
                const std::optional<AlignmentRevision>& latest) {
  const int64_t latest_revision = latest ? latest->revision : 0;
  if (base > latest_revision) {
    const std::string found = latest ? "its latest is revision " + std::to_string(latest_revision)
                                     : "it has no alignment revision yet";
    return Status::Error(TakeName(take) + ": this save started from alignment revision " +
                         std::to_string(base) + ", but " + found +
                         "; reload it or save again on top of it");
  }
  const std::string started =
      base == 0 ? "while this save started from no revision"
                : "after revision " + std::to_string(base) + " this save started from";
  return Status::Error(TakeName(take) + ": the alignment was saved as revision " +
                       std::to_string(latest_revision) + " by \"" + latest->author + "\" at " +
                       latest->created + " " + started + "; reload it or save again on top of it");
}

Status NoSuchRevision(const std::string& take, int64_t revision, int64_t latest) {
  const std::string found = latest == 0 ? "it has none" : "its latest is " + std::to_string(latest);
  return Status::Error(TakeName(take) + " has no alignment revision " + std::to_string(revision) +
                       " (" + found + ")");
}

}  // namespace

Result<std::optional<AlignmentRevision>> SqlStore::FindAlignmentLocked(const std::string& take,
                                                                       int64_t revision) {
  Query q = db_->Prepare(
      revision == 0 ? std::string("SELECT ") + kRevisionColumns +
                          " FROM alignment_revisions WHERE take_id = ?1 ORDER BY revision DESC "
                          "LIMIT 1"
                    : std::string("SELECT ") + kRevisionColumns +
                          " FROM alignment_revisions WHERE take_id = ?1 AND revision = ?2");
  q.BindText(1, take);
  if (revision != 0) q.BindInt(2, revision);
  if (q.Next()) return std::optional<AlignmentRevision>(ReadRevision(q));
  EFASE_RETURN_IF_ERROR(q.status());
  return std::optional<AlignmentRevision>();
}

Result<int64_t> SqlStore::SaveAlignmentLocked(const std::string& take,
                                              int64_t base,
                                              const std::string& author,
                                              const std::string& description,
                                              const std::string& alignment) {
  EFASE_RETURN_IF_ERROR(CheckBaseAndAuthor(take, base, author));
  EFASE_RETURN_IF_ERROR(CheckLine(take, "description", description));
  if (alignment.empty()) return Status::Error(TakeName(take) + ": empty alignment text");
  const Result<std::optional<AlignmentRevision>> latest = FindAlignmentLocked(take, 0);
  if (!latest.ok()) return latest.status();
  const int64_t latest_revision = latest->has_value() ? (*latest)->revision : 0;
  if (base != latest_revision) return Conflict(take, base, *latest);
  const int64_t revision = latest_revision + 1;
  {
    Query q = db_->Prepare(std::string("INSERT INTO alignment_revisions (take_id, ") +
                           kRevisionColumns + ") VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)");
    q.BindText(1, take).BindInt(2, revision);
    if (base == 0) {
      q.BindNull(3);
    } else {
      q.BindInt(3, base);
    }
    q.BindText(4, author).BindText(5, NowUtc()).BindText(6, description).BindText(7, alignment);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext("revision " + std::to_string(revision)));
  }
  {
    Query q = db_->Prepare("UPDATE takes SET nodes_stale = 1 WHERE id = ?1");
    q.BindText(1, take);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext("nodes_stale"));
  }
  EFASE_RETURN_IF_ERROR(RecordChangeLocked(
      ChangeKind::kAlignment,
      take,
      JsonText(nlohmann::json{
          {"revision", revision}, {"author", author}, {"description", description}})));
  return revision;
}

Result<int64_t> SqlStore::SaveAlignment(const std::string& take,
                                        int64_t base,
                                        const std::string& author,
                                        const std::string& description,
                                        const std::string& alignment) {
  std::lock_guard lock(mutex_);
  // BEGIN IMMEDIATE: no other connection can commit a revision between the check and the insert.
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  EFASE_RETURN_IF_ERROR(RequireTakeLocked(take));
  const Result<int64_t> revision = SaveAlignmentLocked(take, base, author, description, alignment);
  if (!revision.ok()) return revision.status();
  EFASE_RETURN_IF_ERROR(txn.Commit().WithContext("saving the alignment of " + TakeName(take)));
  return revision;
}

Result<int64_t> SqlStore::RestoreAlignment(const std::string& take,
                                           int64_t revision,
                                           int64_t base,
                                           const std::string& author) {
  if (revision <= 0) {
    return Status::Error(TakeName(take) + ": cannot restore alignment revision " +
                         std::to_string(revision) + ", revisions start at 1");
  }
  EFASE_RETURN_IF_ERROR(CheckBaseAndAuthor(take, base, author));
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  EFASE_RETURN_IF_ERROR(RequireTakeLocked(take));
  const Result<std::optional<AlignmentRevision>> old = FindAlignmentLocked(take, revision);
  if (!old.ok()) return old.status();
  if (!old->has_value()) {
    const Result<std::optional<AlignmentRevision>> latest = FindAlignmentLocked(take, 0);
    if (!latest.ok()) return latest.status();
    return NoSuchRevision(take, revision, latest->has_value() ? (*latest)->revision : 0);
  }
  const std::string description =
      "restored revision " + std::to_string(revision) + ": " + (*old)->description;
  const Result<int64_t> saved =
      SaveAlignmentLocked(take, base, author, description, (*old)->alignment);
  if (!saved.ok()) return saved.status();
  EFASE_RETURN_IF_ERROR(txn.Commit().WithContext("restoring the alignment of " + TakeName(take)));
  return saved;
}

Result<std::vector<AlignmentRevision>> SqlStore::AlignmentHistory(const std::string& take) {
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kRead));
  EFASE_RETURN_IF_ERROR(RequireTakeLocked(take));
  std::vector<AlignmentRevision> history;
  {
    Query q = db_->Prepare(std::string("SELECT ") + kRevisionColumns +
                           " FROM alignment_revisions WHERE take_id = ?1 ORDER BY revision");
    q.BindText(1, take);
    while (q.Next()) history.push_back(ReadRevision(q));
    EFASE_RETURN_IF_ERROR(q.status());
  }
  EFASE_RETURN_IF_ERROR(txn.Commit());
  return history;
}

Result<std::optional<AlignmentRevision>> SqlStore::LoadAlignment(const std::string& take,
                                                                 int64_t revision) {
  if (revision < 0) {
    return Status::Error(TakeName(take) + ": alignment revision " + std::to_string(revision) +
                         ": expected 0 (the latest) or a revision number");
  }
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kRead));
  EFASE_RETURN_IF_ERROR(RequireTakeLocked(take));
  Result<std::optional<AlignmentRevision>> found = FindAlignmentLocked(take, revision);
  if (!found.ok()) return found.status();
  if (revision != 0 && !found->has_value()) {
    const Result<std::optional<AlignmentRevision>> latest = FindAlignmentLocked(take, 0);
    if (!latest.ok()) return latest.status();
    return NoSuchRevision(take, revision, latest->has_value() ? (*latest)->revision : 0);
  }
  EFASE_RETURN_IF_ERROR(txn.Commit());
  return found;
}

Status SqlStore::SetNodesStale(const std::string& take, bool stale) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare("UPDATE takes SET nodes_stale = ?2 WHERE id = ?1");
  q.BindText(1, take).BindInt(2, stale ? 1 : 0);
  EFASE_RETURN_IF_ERROR(q.Run().WithContext("marking the nodes of " + TakeName(take)));
  return db_->Changes() == 0 ? NoSuchTake(take) : Status::Ok();
}

}  // namespace efase::store::internal
