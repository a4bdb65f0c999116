// Face models in the SQLite store.

#include <cstring>
#include <string>
#include <vector>

#include "base/sha256.h"
#include "base/text.h"

#include "store/sqlite_connection.h"
#include "store/store_impl.h"
#include "store/store_rows.h"

namespace efase::store {

Status CheckFaceModelName(const std::string& name) {
  const bool ok = !name.empty() && name.size() <= 64 &&
                  name.find_first_not_of(
                      "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                      "0123456789_-.") == std::string::npos;
  if (!ok) {
    return Status::Error("face model name \"" + Printable(name) +
                         "\": use 1 to 64 letters, digits, '_', '-' or '.'");
  }
  return Status::Ok();
}

namespace internal {
namespace {

constexpr const char* kSummaryColumns =
    "name, source, correspondence, fit_rms_mm, vertices, blendshapes, created, version";

// The digest a model's version is: of its mesh, correspondence and neutral positions.
std::string ModelVersion(const FaceModelRecord& m) {
  Sha256 h;
  h.Update(m.glb.data(), m.glb.size());
  h.Update(m.correspondence.data(), m.correspondence.size());
  h.Update(m.neutral.data(), m.neutral.size() * sizeof(float));
  return h.HexDigest().substr(0, 16);
}

FaceModelRecord ReadSummary(Query& q) {
  FaceModelRecord m;
  m.name = q.Text(0);
  m.source = q.Text(1);
  m.correspondence = q.Text(2);
  if (!q.IsNull(3)) m.fit_rms_mm = q.Double(3);
  m.vertices = static_cast<int>(q.Int(4));
  m.blendshapes = static_cast<int>(q.Int(5));
  m.created = q.Text(6);
  m.version = q.Text(7);
  return m;
}

}  // namespace

Status SqlStore::PutFaceModel(const FaceModelRecord& model) {
  EFASE_RETURN_IF_ERROR(CheckFaceModelName(model.name));
  if (model.glb.empty()) return Status::Error("face model " + model.name + " has no mesh");
  if (model.vertices <= 0 || model.blendshapes < 0) {
    return Status::Error("face model " + model.name + ": vertex and blendshape counts are needed");
  }
  if (model.neutral.empty() || model.neutral.size() % 3 != 0) {
    return Status::Error("face model " + model.name + ": the neutral positions are not x, y, z");
  }
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(
      "INSERT INTO face_models (name, source, glb, correspondence, neutral, "
      "fit_rms_mm, vertices, blendshapes, created, version) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, "
      "?8, ?9, ?10) ON CONFLICT (name) DO UPDATE SET source = excluded.source, glb = "
      "excluded.glb, correspondence = excluded.correspondence, neutral = excluded.neutral, "
      "fit_rms_mm = excluded.fit_rms_mm, vertices = excluded.vertices, blendshapes = "
      "excluded.blendshapes, created = excluded.created, version = excluded.version");
  q.BindText(1, model.name)
      .BindText(2, model.source)
      .BindBlob(3, model.glb.data(), model.glb.size())
      .BindText(4, model.correspondence)
      .BindBlob(5, model.neutral.data(), model.neutral.size() * sizeof(float))
      .BindNull(6)
      .BindInt(7, model.vertices)
      .BindInt(8, model.blendshapes)
      .BindText(9, NowUtc())
      .BindText(10, ModelVersion(model));
  if (model.fit_rms_mm) q.BindDouble(6, *model.fit_rms_mm);
  return q.Run().WithContext("saving face model " + model.name);
}

Result<std::vector<FaceModelRecord>> SqlStore::ListFaceModels() {
  std::lock_guard lock(mutex_);
  Query q =
      db_->Prepare(std::string("SELECT ") + kSummaryColumns + " FROM face_models ORDER BY name");
  std::vector<FaceModelRecord> models;
  while (q.Next()) models.push_back(ReadSummary(q));
  EFASE_RETURN_IF_ERROR(q.status());
  return models;
}

Result<std::optional<FaceModelRecord>> SqlStore::LoadFaceModel(const std::string& name) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(std::string("SELECT ") + kSummaryColumns +
                         ", glb, neutral FROM face_models WHERE name = ?1");
  q.BindText(1, name);
  if (!q.Next()) {
    EFASE_RETURN_IF_ERROR(q.status());
    return std::optional<FaceModelRecord>();
  }
  FaceModelRecord m = ReadSummary(q);
  const std::span<const uint8_t> glb = q.Blob(8);
  m.glb.assign(glb.begin(), glb.end());
  const std::span<const uint8_t> neutral = q.Blob(9);
  m.neutral.resize(neutral.size() / sizeof(float));
  if (!neutral.empty())
    std::memcpy(m.neutral.data(), neutral.data(), m.neutral.size() * sizeof(float));
  return std::optional<FaceModelRecord>(std::move(m));
}

Status SqlStore::DeleteFaceModel(const std::string& name) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare("DELETE FROM face_models WHERE name = ?1");
  q.BindText(1, name);
  EFASE_RETURN_IF_ERROR(q.Run().WithContext("deleting face model " + name));
  if (db_->Changes() == 0)
    return Status::Error("there is no face model \"" + Printable(name) + "\"");
  return Status::Ok();
}

}  // namespace internal
}  // namespace efase::store
