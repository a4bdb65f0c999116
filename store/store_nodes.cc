// Motion nodes, drawn nodes and node edits.

#include <mutex>

#include <nlohmann/json.hpp>

#include "base/text.h"

#include "store/store_impl.h"
#include "store/store_rows.h"

namespace efase::store::internal {
namespace {

constexpr const char* kNodeColumns =
    "id, origin, take_id, sentence_id, phone, prev_phone, next_phone, emotion, first_frame, "
    "frames, start_s, end_s, sub_sentence, position, pred, succ, deleted, alignment_revision";

database::MotionNode ReadNode(const Query& q) {
  database::MotionNode n;
  n.id = q.Int(0);
  n.origin = q.Text(1) == "drawn" ? database::NodeOrigin::kDrawn : database::NodeOrigin::kCapture;
  n.take = q.IsNull(2) ? "" : q.Text(2);
  n.sentence = q.Text(3);
  n.phone = q.Text(4);
  n.prev_phone = q.Text(5);
  n.next_phone = q.Text(6);
  n.emotion = q.Text(7);
  n.first_frame = q.Int(8);
  n.frames = q.Int(9);
  n.start_s = q.Double(10);
  n.end_s = q.Double(11);
  n.sub_sentence = static_cast<int>(q.Int(12));
  n.position = static_cast<int>(q.Int(13));
  n.pred = q.Int(14);
  n.succ = q.Int(15);
  n.deleted = q.Int(16) != 0;
  n.alignment_revision = q.Int(17);
  return n;
}

Status CheckAuthor(const std::string& author, const std::string& note) {
  if (author.empty() || author.find('\n') != std::string::npos) {
    return Status::Error("an edit needs its author on one line, not \"" + author + "\"");
  }
  if (note.find('\n') != std::string::npos) {
    return Status::Error("an edit's note must be one line");
  }
  return Status::Ok();
}

Status NoSuchNode(int64_t id) {
  return Status::Error("no motion node " + std::to_string(id) + " in the database");
}

}  // namespace

namespace {

constexpr int kNodeColumnCount = 18;

void AddNode(BatchInsert& rows, const database::MotionNode& n) {
  rows.Int(n.id)
      .Text(database::NodeOriginName(n.origin))
      .TextOrNull(n.take)
      .Text(n.sentence)
      .Text(n.phone)
      .Text(n.prev_phone)
      .Text(n.next_phone)
      .Text(n.emotion)
      .Int(n.first_frame)
      .Int(n.frames)
      .Double(n.start_s)
      .Double(n.end_s)
      .Int(n.sub_sentence)
      .Int(n.position)
      .Int(n.pred)
      .Int(n.succ)
      .Int(n.deleted ? 1 : 0)
      .Int(n.alignment_revision);
}

}  // namespace

Status SqlStore::InsertNodeLocked(const database::MotionNode& n) {
  BatchInsert row(*db_,
                  std::string("motion_nodes (") + kNodeColumns + ")",
                  kNodeColumnCount,
                  "motion node " + std::to_string(n.id));
  AddNode(row, n);
  return row.Finish();
}

Status SqlStore::WriteTakeNodesLocked(const TakeNodes& nodes) {
  {
    Query q = db_->Prepare("DELETE FROM motion_nodes WHERE take_id = ?1 AND origin = 'capture'");
    q.BindText(1, nodes.take);
    EFASE_RETURN_IF_ERROR(q.Run());
  }
  BatchInsert rows(*db_,
                   std::string("motion_nodes (") + kNodeColumns + ")",
                   kNodeColumnCount,
                   "motion nodes of " + TakeName(nodes.take));
  for (const database::MotionNode& n : nodes.nodes) {
    EFASE_CHECK(n.take == nodes.take && n.origin == database::NodeOrigin::kCapture && n.id > 0)
        << "node " << n.id << " of take " << n.take << " filed under " << nodes.take;
    AddNode(rows, n);
  }
  EFASE_RETURN_IF_ERROR(rows.Finish());
  // The take's nodes are fresh when they come from its latest alignment.
  Query q = db_->Prepare(
      "UPDATE takes SET nodes_stale = CASE WHEN ?2 IS DISTINCT FROM (SELECT max(revision) FROM "
      "alignment_revisions WHERE take_id = ?1) THEN 1 ELSE 0 END WHERE id = ?1");
  q.BindText(1, nodes.take);
  if (nodes.alignment_revision > 0) {
    q.BindInt(2, nodes.alignment_revision);
  } else {
    q.BindNull(2);
  }
  return q.Run();
}

Result<std::vector<database::MotionNode>> SqlStore::ListNodes(const std::string& phone) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(std::string("SELECT ") + kNodeColumns + " FROM motion_nodes" +
                         (phone.empty() ? "" : " WHERE phone = ?1") + " ORDER BY id");
  if (!phone.empty()) q.BindText(1, phone);
  std::vector<database::MotionNode> nodes;
  if (phone.empty()) {
    // Counted first, so that 70,000 nodes are not copied into ever larger fresh memory.
    Query count = db_->Prepare("SELECT count(*) FROM motion_nodes");
    if (count.Next()) nodes.reserve(static_cast<size_t>(count.Int(0)));
    EFASE_RETURN_IF_ERROR(count.status());
  }
  while (q.Next()) nodes.push_back(ReadNode(q));
  EFASE_RETURN_IF_ERROR(q.status());
  return nodes;
}

Result<std::optional<database::MotionNode>> SqlStore::FindNode(int64_t id) {
  std::lock_guard lock(mutex_);
  Query q =
      db_->Prepare(std::string("SELECT ") + kNodeColumns + " FROM motion_nodes WHERE id = ?1");
  q.BindInt(1, id);
  if (!q.Next()) {
    EFASE_RETURN_IF_ERROR(q.status());
    return std::optional<database::MotionNode>();
  }
  return std::optional<database::MotionNode>(ReadNode(q));
}

Result<int64_t> SqlStore::InsertNodeEditLocked(const NodeEdit& e) {
  Query q = db_->Prepare(
      "INSERT INTO node_edits (time, kind, node_id, phone, take_id, first_frame, frames, "
      "author, note) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9) RETURNING id");
  q.BindText(1, e.time.empty() ? NowUtc() : e.time)
      .BindText(2, std::string(NodeEditKindName(e.kind)))
      .BindInt(3, e.node)
      .BindText(4, e.phone)
      .BindTextOrNull(5, e.take)
      .BindInt(6, e.first_frame)
      .BindInt(7, e.frames)
      .BindText(8, e.author)
      .BindText(9, e.note);
  if (!q.Next()) {
    EFASE_RETURN_IF_ERROR(q.status());
    return Status::Error(db_->path() + ": a node edit got no id");
  }
  const int64_t id = q.Int(0);
  EFASE_RETURN_IF_ERROR(q.Run());
  EFASE_RETURN_IF_ERROR(RecordChangeLocked(
      ChangeKind::kNodes,
      e.phone,
      JsonText(nlohmann::json{{"kind", NodeEditKindName(e.kind)}, {"node", e.node}})));
  return id;
}

Result<NodeEdit> SqlStore::SetNodeDeleted(int64_t node,
                                          bool deleted,
                                          const std::string& author,
                                          const std::string& note) {
  EFASE_RETURN_IF_ERROR(CheckAuthor(author, note));
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  database::MotionNode n;
  {
    Query q =
        db_->Prepare(std::string("SELECT ") + kNodeColumns + " FROM motion_nodes WHERE id = ?1");
    q.BindInt(1, node);
    if (!q.Next()) return q.status().ok() ? NoSuchNode(node) : q.status();
    n = ReadNode(q);
  }
  if (n.deleted == deleted) {
    return Status::Error("motion node " + std::to_string(node) + " (/" + n.phone + "/) is " +
                         (deleted ? "deleted already" : "not deleted"));
  }
  {
    Query q = db_->Prepare("UPDATE motion_nodes SET deleted = ?2 WHERE id = ?1");
    q.BindInt(1, node).BindInt(2, deleted ? 1 : 0);
    EFASE_RETURN_IF_ERROR(q.Run());
  }
  NodeEdit edit;
  edit.time = NowUtc();
  edit.kind = deleted ? NodeEditKind::kDelete : NodeEditKind::kRestore;
  edit.node = node;
  edit.phone = n.phone;
  edit.take = n.take;
  edit.first_frame = n.first_frame;
  edit.frames = n.frames;
  edit.author = author;
  edit.note = note;
  Result<int64_t> id = InsertNodeEditLocked(edit);
  if (!id.ok()) return id.status();
  edit.id = *id;
  EFASE_RETURN_IF_ERROR(BumpGenerationLocked());
  EFASE_RETURN_IF_ERROR(txn.Commit());
  return edit;
}

Status SqlStore::InsertDrawnNode(const database::MotionNode& node,
                                 const DrawnFrames& frames,
                                 const std::string& author,
                                 const std::string& note) {
  EFASE_RETURN_IF_ERROR(CheckAuthor(author, note));
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  const Result<std::optional<devices::MarkerLayout>> layout = LayoutLocked();
  if (!layout.ok()) return layout.status();
  if (!layout->has_value()) return Status::Error("the database has no marker layout yet");
  const int64_t values = node.frames * (*layout)->size() * 3;
  if (node.origin != database::NodeOrigin::kDrawn || node.frames <= 0 || frames.node != node.id ||
      static_cast<int64_t>(frames.markers.size()) != values ||
      frames.trajectory.rows() != node.frames || !(frames.rate_hz > 0)) {
    return Status::Error("drawn node " + std::to_string(node.id) +
                         ": its frames do not match it (" + std::to_string(node.frames) +
                         " frames of " + std::to_string((*layout)->size()) + " markers expected)");
  }
  EFASE_RETURN_IF_ERROR(InsertNodeLocked(node));
  Query q = db_->Prepare(
      "INSERT INTO drawn_nodes (node_id, rate_hz, markers, trajectory, coefficients, "
      "basis_version) VALUES (?1, ?2, ?3, ?4, ?5, ?6)");
  q.BindInt(1, node.id)
      .BindDouble(2, frames.rate_hz)
      .BindBlob(3, frames.markers.data(), frames.markers.size() * sizeof(float))
      .BindBlob(4, frames.trajectory.data(), frames.trajectory.size() * sizeof(double))
      .BindBlob(5, frames.coefficients.data(), frames.coefficients.size() * sizeof(float))
      .BindInt(6, frames.basis_version);
  EFASE_RETURN_IF_ERROR(q.Run());
  NodeEdit edit;
  edit.kind = NodeEditKind::kDraw;
  edit.node = node.id;
  edit.phone = node.phone;
  edit.frames = node.frames;
  edit.author = author;
  edit.note = note;
  EFASE_RETURN_IF_ERROR(InsertNodeEditLocked(edit).status());
  EFASE_RETURN_IF_ERROR(BumpGenerationLocked());
  return txn.Commit();
}

Result<DrawnFrames> SqlStore::LoadDrawnFrames(int64_t node) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(
      "SELECT d.rate_hz, d.markers, d.trajectory, d.coefficients, d.basis_version, n.frames "
      "FROM drawn_nodes d JOIN motion_nodes n ON n.id = d.node_id WHERE d.node_id = ?1");
  q.BindInt(1, node);
  if (!q.Next()) {
    EFASE_RETURN_IF_ERROR(q.status());
    return Status::Error("motion node " + std::to_string(node) + " is not a drawn node");
  }
  DrawnFrames d;
  d.node = node;
  d.rate_hz = q.Double(0);
  const std::string what = db_->path() + ": drawn node " + std::to_string(node);
  std::vector<float> markers;
  EFASE_RETURN_IF_ERROR(BlobValues(q.Blob(1), -1, what + " markers", markers));
  d.markers.assign(markers.begin(), markers.end());
  std::vector<double> trajectory;
  const int64_t frames = q.Int(5);
  EFASE_RETURN_IF_ERROR(BlobValues(q.Blob(2), 2 * frames, what + " trajectory", trajectory));
  d.trajectory = Eigen::Map<const database::Embedding>(trajectory.data(), frames, 2);
  EFASE_RETURN_IF_ERROR(BlobValues(q.Blob(3), -1, what + " coefficients", d.coefficients));
  d.basis_version = q.Int(4);
  return d;
}

Result<std::vector<NodeEdit>> SqlStore::NodeEdits() {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(
      "SELECT id, time, kind, node_id, phone, take_id, first_frame, frames, author, note "
      "FROM node_edits ORDER BY id");
  std::vector<NodeEdit> edits;
  while (q.Next()) {
    NodeEdit& e = edits.emplace_back();
    e.id = q.Int(0);
    e.time = q.Text(1);
    const Result<NodeEditKind> kind = ParseNodeEditKind(q.Text(2));
    if (!kind.ok())
      return kind.status().WithContext(db_->path() + ": node edit " + std::to_string(e.id));
    e.kind = *kind;
    e.node = q.Int(3);
    e.phone = q.Text(4);
    e.take = q.IsNull(5) ? "" : q.Text(5);
    e.first_frame = q.Int(6);
    e.frames = q.Int(7);
    e.author = q.Text(8);
    e.note = q.Text(9);
  }
  EFASE_RETURN_IF_ERROR(q.status());
  return edits;
}

}  // namespace efase::store::internal
