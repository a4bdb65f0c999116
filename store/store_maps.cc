// The phoneme-Isomaps: points, coordinates, triangulation, picture and build summary.

#include <cmath>
#include <mutex>

#include <nlohmann/json.hpp>

#include "store/store_impl.h"
#include "store/store_rows.h"

namespace efase::store::internal {
namespace {

using nlohmann::json;

// NaN is not JSON: a figure that could not be measured is null.
json Figure(double value) { return std::isfinite(value) ? json(value) : json(nullptr); }
double FigureOf(const json& j) { return j.is_number() ? j.get<double>() : std::nan(""); }

std::string SummaryJson(const PhonemeMap& map) {
  const database::IsomapSummary& s = map.isomap;
  return json{{"method", database::IsomapMethodName(s.method)},
              {"points", s.points},
              {"landmarks", s.landmarks},
              {"components", s.components},
              {"joined_edges", s.joined_edges},
              {"eigenvalues", {s.eigenvalues[0], s.eigenvalues[1]}},
              {"seconds", s.seconds},
              {"full_points", map.full_points},
              {"placed_since_full", map.placed_since_full},
              {"removed_since_full", map.removed_since_full},
              {"isomap_emotion_accuracy", Figure(map.isomap_emotion_accuracy)},
              {"pca_emotion_accuracy", Figure(map.pca_emotion_accuracy)}}
      .dump();
}

Status ReadSummary(const std::string& text, const std::string& what, PhonemeMap& map) {
  const json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return Status::Error(what + ": a broken summary");
  try {
    database::IsomapSummary& s = map.isomap;
    const Result<database::IsomapMethod> method =
        database::ParseIsomapMethod(j.at("method").get<std::string>());
    if (!method.ok()) return method.status().WithContext(what);
    s.method = *method;
    s.points = j.at("points").get<int>();
    s.landmarks = j.at("landmarks").get<int>();
    s.components = j.at("components").get<int>();
    s.joined_edges = j.at("joined_edges").get<int>();
    s.eigenvalues[0] = j.at("eigenvalues").at(0).get<double>();
    s.eigenvalues[1] = j.at("eigenvalues").at(1).get<double>();
    s.seconds = j.at("seconds").get<double>();
    map.full_points = j.at("full_points").get<int64_t>();
    map.placed_since_full = j.at("placed_since_full").get<int64_t>();
    map.removed_since_full = j.at("removed_since_full").get<int64_t>();
    map.isomap_emotion_accuracy = FigureOf(j.at("isomap_emotion_accuracy"));
    map.pca_emotion_accuracy = FigureOf(j.at("pca_emotion_accuracy"));
  } catch (const json::exception& e) {
    return Status::Error(what + ": a broken summary (" + e.what() + ")");
  }
  return Status::Ok();
}

std::string ViewJson(const database::MapView& v) {
  return json{{"x0", v.x0},
              {"y0", v.y0},
              {"x1", v.x1},
              {"y1", v.y1},
              {"width", v.width},
              {"height", v.height}}
      .dump();
}

Status ReadView(const std::string& text, const std::string& what, database::MapView& v) {
  const json j = json::parse(text, nullptr, false);
  try {
    v.x0 = j.at("x0").get<double>();
    v.y0 = j.at("y0").get<double>();
    v.x1 = j.at("x1").get<double>();
    v.y1 = j.at("y1").get<double>();
    v.width = j.at("width").get<int>();
    v.height = j.at("height").get<int>();
  } catch (const json::exception& e) {
    return Status::Error(what + ": a broken view (" + e.what() + ")");
  }
  return Status::Ok();
}

}  // namespace

Status SqlStore::WriteMapLocked(const PhonemeMap& map) {
  const int64_t n = map.points();
  EFASE_CHECK(static_cast<int64_t>(map.frames.size()) == n && map.coordinates.rows() == n)
      << "map of " << map.phone << ": " << n << " nodes, " << map.frames.size() << " frames, "
      << map.coordinates.rows() << " coordinates";
  for (Eigen::Index i = 0; i < map.coordinates.size(); ++i) {
    EFASE_CHECK(std::isfinite(map.coordinates.data()[i])) << "a NaN in the map of " << map.phone;
  }
  Query q = db_->Prepare(UpsertSql("phoneme_maps",
                                   "phone, version, basis_version, points, nodes, frames, "
                                   "coordinates, triangles, view, png, summary, built",
                                   "phone"));
  q.BindText(1, map.phone)
      .BindInt(2, map.version)
      .BindInt(3, map.basis_version)
      .BindInt(4, n)
      .BindBlob(5, map.nodes.data(), map.nodes.size() * sizeof(int64_t))
      .BindBlob(6, map.frames.data(), map.frames.size() * sizeof(int32_t))
      .BindBlob(7, map.coordinates.data(), map.coordinates.size() * sizeof(double))
      .BindBlob(8, map.triangles.data(), map.triangles.size() * 3 * sizeof(int32_t))
      .BindText(9, ViewJson(map.view))
      .BindBlob(10, map.png.data(), map.png.size())
      .BindText(11, SummaryJson(map))
      .BindText(12, map.built.empty() ? NowUtc() : map.built);
  return q.Run();
}

Result<std::vector<PhonemeMapSummary>> SqlStore::ListMaps() {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(
      "SELECT phone, version, points, summary, built FROM phoneme_maps ORDER BY phone");
  std::vector<PhonemeMapSummary> maps;
  while (q.Next()) {
    PhonemeMap map;
    map.phone = q.Text(0);
    EFASE_RETURN_IF_ERROR(ReadSummary(q.Text(3), db_->path() + ": map of " + map.phone, map));
    PhonemeMapSummary& s = maps.emplace_back();
    s.phone = map.phone;
    s.version = q.Int(1);
    s.points = q.Int(2);
    s.method = map.isomap.method;
    s.isomap_emotion_accuracy = map.isomap_emotion_accuracy;
    s.pca_emotion_accuracy = map.pca_emotion_accuracy;
    s.built = q.Text(4);
  }
  EFASE_RETURN_IF_ERROR(q.status());
  return maps;
}

Result<std::optional<PhonemeMap>> SqlStore::LoadMap(const std::string& phone, bool with_png) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(std::string("SELECT version, basis_version, points, nodes, frames, "
                                     "coordinates, triangles, view, summary, built") +
                         (with_png ? ", png" : "") + " FROM phoneme_maps WHERE phone = ?1");
  q.BindText(1, phone);
  if (!q.Next()) {
    EFASE_RETURN_IF_ERROR(q.status());
    return std::optional<PhonemeMap>();
  }
  PhonemeMap map;
  map.phone = phone;
  map.version = q.Int(0);
  map.basis_version = q.Int(1);
  const int64_t n = q.Int(2);
  const std::string what = db_->path() + ": map of " + phone;
  EFASE_RETURN_IF_ERROR(BlobValues(q.Blob(3), n, what + " nodes", map.nodes));
  EFASE_RETURN_IF_ERROR(BlobValues(q.Blob(4), n, what + " frames", map.frames));
  std::vector<double> xy;
  EFASE_RETURN_IF_ERROR(BlobValues(q.Blob(5), 2 * n, what + " coordinates", xy));
  map.coordinates = Eigen::Map<const database::Embedding>(xy.data(), n, 2);
  std::vector<int32_t> triangles;
  EFASE_RETURN_IF_ERROR(BlobValues(q.Blob(6), -1, what + " triangles", triangles));
  if (triangles.size() % 3 != 0) return Status::Error(what + ": a broken triangle list");
  map.triangles.resize(triangles.size() / 3);
  for (size_t t = 0; t < map.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const int32_t v = triangles[3 * t + k];
      if (v < 0 || v >= n) return Status::Error(what + ": a triangle refers to no point");
      map.triangles[t][k] = v;
    }
  }
  EFASE_RETURN_IF_ERROR(ReadView(q.Text(7), what, map.view));
  EFASE_RETURN_IF_ERROR(ReadSummary(q.Text(8), what, map));
  map.built = q.Text(9);
  if (with_png) {
    const auto png = q.Blob(10);
    map.png.assign(png.begin(), png.end());
  }
  return std::optional<PhonemeMap>(std::move(map));
}

}  // namespace efase::store::internal
