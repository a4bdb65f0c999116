// The motion model's PCA state, the takes it holds, retired frames and the rebuild's commit.

#include <algorithm>
#include <cstring>
#include <mutex>

#include "store/store_impl.h"
#include "store/store_rows.h"

namespace efase::store::internal {
namespace {

template <typename T>
std::span<const uint8_t> Bytes(const T* data, size_t count) {
  return {reinterpret_cast<const uint8_t*>(data), count * sizeof(T)};
}

// Binds an Eigen vector or matrix (row after row) as a float64 blob; `keep` holds the bytes
// until the query runs.
template <typename Matrix>
void BindMatrix(Query& q, int index, const Matrix& m, std::vector<double>& keep) {
  keep.resize(static_cast<size_t>(m.size()));
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    for (Eigen::Index c = 0; c < m.cols(); ++c) keep[r * m.cols() + c] = m(r, c);
  }
  q.BindBlob(index, keep.data(), keep.size() * sizeof(double));
}

Status ReadMatrix(const Query& q,
                  int column,
                  Eigen::Index rows,
                  Eigen::Index cols,
                  const std::string& what,
                  Eigen::MatrixXd& m) {
  std::vector<double> values;
  EFASE_RETURN_IF_ERROR(BlobValues(q.Blob(column), rows * cols, what, values));
  m.resize(rows, cols);
  for (Eigen::Index r = 0; r < rows; ++r) {
    for (Eigen::Index c = 0; c < cols; ++c) m(r, c) = values[r * cols + c];
  }
  return Status::Ok();
}

Status ReadVector(
    const Query& q, int column, Eigen::Index size, const std::string& what, Eigen::VectorXd& v) {
  Eigen::MatrixXd m;
  EFASE_RETURN_IF_ERROR(ReadMatrix(q, column, size, 1, what, m));
  v = m.col(0);
  return Status::Ok();
}

Status ReadPca(const Query& q, const std::string& path, PcaState& pca) {
  const std::string what = path + ": the PCA model";
  const int64_t dims = static_cast<int64_t>(q.Blob(2).size() / sizeof(double));
  pca.sums.count = q.Int(1);
  EFASE_RETURN_IF_ERROR(ReadVector(q, 2, dims, what + " reference", pca.sums.reference));
  EFASE_RETURN_IF_ERROR(ReadVector(q, 3, dims, what + " sum", pca.sums.sum));
  EFASE_RETURN_IF_ERROR(ReadMatrix(q, 4, dims, dims, what + " scatter", pca.sums.scatter));
  pca.options.variance = q.Double(11);
  pca.options.fixed_dims = static_cast<int>(q.Int(12));
  if (q.IsNull(5)) return Status::Ok();
  database::PcaBasis& basis = pca.basis.emplace();
  basis.version = q.Int(5);
  const int64_t keep = q.Int(8);
  EFASE_RETURN_IF_ERROR(ReadVector(q, 6, dims, what + " mean", basis.mean));
  EFASE_RETURN_IF_ERROR(ReadMatrix(q, 7, keep, dims, what + " components", basis.components));
  EFASE_RETURN_IF_ERROR(ReadVector(q, 9, dims, what + " eigenvalues", basis.eigenvalues));
  basis.variance_kept = q.Double(10);
  return Status::Ok();
}

}  // namespace

Result<ModelState> SqlStore::LoadModel() {
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kRead));
  ModelState state;
  {
    Query q = db_->Prepare(
        "SELECT generation, pca_count, pca_reference, pca_sum, pca_scatter, basis_version, "
        "basis_mean, basis_components, basis_dims, basis_eigenvalues, basis_variance_kept, "
        "option_variance, option_fixed_dims, last_report FROM model_state WHERE id = 1");
    if (!q.Next()) {
      return q.status().ok() ? Status::Error(db_->path() + ": the model_state row is missing")
                             : q.status();
    }
    state.generation = q.Int(0);
    state.last_report = q.Text(13);
    if (!q.IsNull(1)) EFASE_RETURN_IF_ERROR(ReadPca(q, db_->path(), state.pca.emplace()));
  }
  {
    Query q = db_->Prepare(
        "SELECT take_id, clean_revision, frames, frames_summed, basis_version, "
        "alignment_revision FROM model_takes ORDER BY take_id");
    while (q.Next()) {
      ModelTake& t = state.takes.emplace_back();
      t.take = q.Text(0);
      t.clean_revision = q.Int(1);
      t.frames = q.Int(2);
      t.frames_summed = q.Int(3);
      t.basis_version = q.Int(4);
      t.alignment_revision = q.Int(5);
    }
    EFASE_RETURN_IF_ERROR(q.status());
  }
  Query q = db_->Prepare("SELECT DISTINCT take_id FROM model_retired ORDER BY take_id");
  while (q.Next()) state.retired.push_back(q.Text(0));
  EFASE_RETURN_IF_ERROR(q.status());
  return state;
}

Result<int64_t> SqlStore::ModelGeneration() {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare("SELECT generation FROM model_state WHERE id = 1");
  if (!q.Next()) {
    return q.status().ok() ? Status::Error(db_->path() + ": the model_state row is missing")
                           : q.status();
  }
  return q.Int(0);
}

Result<RetiredFrames> SqlStore::LoadRetired(const std::string& take) {
  std::lock_guard lock(mutex_);
  const Result<std::optional<devices::MarkerLayout>> layout = LayoutLocked();
  if (!layout.ok()) return layout.status();
  RetiredFrames retired;
  retired.take = take;
  if (!layout->has_value()) return retired;
  const size_t frame_bytes = FrameBytes((*layout)->size());
  Query q = db_->Prepare(
      "SELECT first_frame, frames, data FROM model_retired WHERE take_id = ?1 ORDER BY chunk");
  q.BindText(1, take);
  while (q.Next()) {
    const auto blob = q.Blob(2);
    const int64_t frames = q.Int(1);
    if (blob.size() != static_cast<size_t>(frames) * frame_bytes) {
      return Status::Error(db_->path() + ": retired frames of " + TakeName(take) +
                           " have the wrong size");
    }
    const size_t at = retired.clean.size();
    retired.clean.resize(at + blob.size() / sizeof(float));
    std::memcpy(retired.clean.data() + at, blob.data(), blob.size());
    retired.frames += frames;
  }
  EFASE_RETURN_IF_ERROR(q.status());
  return retired;
}

Result<std::vector<float>> SqlStore::LoadCoefficients(const std::string& take) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare("SELECT coefficients FROM model_takes WHERE take_id = ?1");
  q.BindText(1, take);
  std::vector<float> values;
  if (!q.Next()) {
    EFASE_RETURN_IF_ERROR(q.status());
    return values;
  }
  EFASE_RETURN_IF_ERROR(
      BlobValues(q.Blob(0), -1, db_->path() + ": coefficients of " + TakeName(take), values));
  return values;
}

Result<int64_t> SqlStore::ReserveNodeIds(int64_t count) {
  EFASE_CHECK(count >= 0) << "reserving " << count << " node ids";
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  int64_t first = 0;
  {
    Query q = db_->Prepare("SELECT value FROM counters WHERE name = 'node'");
    if (!q.Next())
      return q.status().ok() ? Status::Error("the node counter is missing") : q.status();
    first = q.Int(0) + 1;
  }
  Query q = db_->Prepare("UPDATE counters SET value = value + ?1 WHERE name = 'node'");
  q.BindInt(1, count);
  EFASE_RETURN_IF_ERROR(q.Run());
  EFASE_RETURN_IF_ERROR(txn.Commit());
  return first;
}

Status SqlStore::CheckGenerationLocked(int64_t base) {
  Query q = db_->Prepare("SELECT generation FROM model_state WHERE id = 1");
  if (!q.Next())
    return q.status().ok() ? Status::Error("the model_state row is missing") : q.status();
  if (q.Int(0) != base) {
    return Status::Error("the motion model changed during the rebuild (generation " +
                         std::to_string(q.Int(0)) + ", the rebuild started from " +
                         std::to_string(base) + "); rebuild again");
  }
  return Status::Ok();
}

Status SqlStore::BumpGenerationLocked() {
  return db_->Exec("UPDATE model_state SET generation = generation + 1 WHERE id = 1");
}

Status SqlStore::WritePcaLocked(const PcaState& pca) {
  Query q = db_->Prepare(
      "UPDATE model_state SET pca_count = ?1, pca_reference = ?2, pca_sum = ?3, "
      "pca_scatter = ?4, basis_version = ?5, basis_mean = ?6, basis_components = ?7, "
      "basis_dims = ?8, basis_eigenvalues = ?9, basis_variance_kept = ?10, "
      "option_variance = ?11, option_fixed_dims = ?12 WHERE id = 1");
  std::vector<double> reference, sum, scatter, mean, components, eigenvalues;
  q.BindInt(1, pca.sums.count);
  BindMatrix(q, 2, pca.sums.reference, reference);
  BindMatrix(q, 3, pca.sums.sum, sum);
  BindMatrix(q, 4, pca.sums.scatter, scatter);
  if (pca.basis) {
    q.BindInt(5, pca.basis->version);
    BindMatrix(q, 6, pca.basis->mean, mean);
    BindMatrix(q, 7, pca.basis->components, components);
    q.BindInt(8, pca.basis->dims());
    BindMatrix(q, 9, pca.basis->eigenvalues, eigenvalues);
    q.BindDouble(10, pca.basis->variance_kept);
  } else {
    for (int i = 5; i <= 10; ++i) q.BindNull(i);
  }
  q.BindDouble(11, pca.options.variance).BindInt(12, pca.options.fixed_dims);
  return q.Run();
}

Status SqlStore::WriteModelTakesLocked(const ModelCommit& commit) {
  EFASE_CHECK(commit.coefficients.size() == commit.takes.size())
      << commit.coefficients.size() << " coefficient blocks for " << commit.takes.size()
      << " takes";
  for (size_t i = 0; i < commit.takes.size(); ++i) {
    const ModelTake& t = commit.takes[i];
    {
      Query q = db_->Prepare("SELECT clean_revision, frames FROM takes WHERE id = ?1");
      q.BindText(1, t.take);
      if (!q.Next()) {
        EFASE_RETURN_IF_ERROR(q.status());
        return Status::Error(TakeName(t.take) + " was deleted during the rebuild; rebuild again");
      }
      if (q.Int(0) != t.clean_revision || q.Int(1) != t.frames) {
        return Status::Error(TakeName(t.take) +
                             " was cleaned again during the rebuild; rebuild again");
      }
    }
    const std::vector<float>& c = commit.coefficients[i];
    Query q = db_->Prepare(
        c.empty() ? "UPDATE model_takes SET clean_revision = ?2, frames = ?3, frames_summed = ?4, "
                    "basis_version = ?5, alignment_revision = ?6 WHERE take_id = ?1"
                  : UpsertSql("model_takes",
                              "take_id, clean_revision, frames, frames_summed, basis_version, "
                              "alignment_revision, coefficients",
                              "take_id"));
    q.BindText(1, t.take)
        .BindInt(2, t.clean_revision)
        .BindInt(3, t.frames)
        .BindInt(4, t.frames_summed)
        .BindInt(5, t.basis_version)
        .BindInt(6, t.alignment_revision);
    if (!c.empty()) q.BindBlob(7, c.data(), c.size() * sizeof(float));
    EFASE_RETURN_IF_ERROR(q.Run());
  }
  for (const std::string& take : commit.takes_dropped) {
    Query q = db_->Prepare("DELETE FROM model_takes WHERE take_id = ?1");
    q.BindText(1, take);
    EFASE_RETURN_IF_ERROR(q.Run());
  }
  for (const std::string& take : commit.retired_consumed) {
    Query q = db_->Prepare("DELETE FROM model_retired WHERE take_id = ?1");
    q.BindText(1, take);
    EFASE_RETURN_IF_ERROR(q.Run());
  }
  return Status::Ok();
}

Status SqlStore::CommitModel(const ModelCommit& commit) {
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  EFASE_RETURN_IF_ERROR(CheckGenerationLocked(commit.base_generation));
  const std::string context = "saving the motion model";
  EFASE_RETURN_IF_ERROR(WritePcaLocked(commit.pca).WithContext(context));
  EFASE_RETURN_IF_ERROR(WriteModelTakesLocked(commit));
  for (const TakeNodes& nodes : commit.nodes) {
    EFASE_RETURN_IF_ERROR(WriteTakeNodesLocked(nodes).WithContext(context));
  }
  for (const auto& [node, coefficients] : commit.drawn_coefficients) {
    Query q = db_->Prepare(
        "UPDATE drawn_nodes SET coefficients = ?2, basis_version = ?3 WHERE node_id = ?1");
    q.BindInt(1, node)
        .BindBlob(2, coefficients.data(), coefficients.size() * sizeof(float))
        .BindInt(3, commit.pca.basis ? commit.pca.basis->version : 0);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext(context));
  }
  for (const PhonemeMap& map : commit.maps) {
    EFASE_RETURN_IF_ERROR(WriteMapLocked(map).WithContext(context + " (map of " + map.phone + ")"));
  }
  for (const std::string& phone : commit.maps_dropped) {
    Query q = db_->Prepare("DELETE FROM phoneme_maps WHERE phone = ?1");
    q.BindText(1, phone);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext(context));
  }
  {
    Query q = db_->Prepare("UPDATE model_state SET last_report = ?1 WHERE id = 1");
    q.BindText(1, commit.report);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext(context));
  }
  EFASE_RETURN_IF_ERROR(BumpGenerationLocked().WithContext(context));
  const bool json_report = !commit.report.empty() && commit.report.front() == '{';
  EFASE_RETURN_IF_ERROR(
      RecordChangeLocked(ChangeKind::kModel, "", json_report ? commit.report : "{}"));
  return txn.Commit().WithContext(context);
}

}  // namespace efase::store::internal
