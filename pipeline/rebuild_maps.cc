// The phoneme-Isomap of one cluster: embedded afresh or updated from the stored one, then
// triangulated and pictured.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <unordered_map>

#include <Eigen/Eigenvalues>

#include "database/map_image.h"
#include "database/triangulation.h"

#include "pipeline/rebuild_internal.h"

namespace efase::pipeline::internal {
namespace {

constexpr uint64_t kGoneKey = ~uint64_t{0};

// Rows `rows` of `m`.
database::PointMatrix Rows(const database::PointMatrix& m, const std::vector<int>& rows) {
  database::PointMatrix out(static_cast<Eigen::Index>(rows.size()), m.cols());
  for (size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = m.row(rows[i]);
  return out;
}

// Turns `fresh` onto `previous` on the points they share (rigid, reflection allowed), so a
// re-embedded map keeps its orientation. With fewer than three shared points it stays as is.
void KeepOrientation(const ClusterPoints& cluster,
                     const store::PhonemeMap* previous,
                     const std::unordered_map<uint64_t, int>& previous_rows,
                     database::Embedding& fresh) {
  if (!previous) return;
  std::vector<int> mine, theirs;
  for (size_t i = 0; i < cluster.keys.size(); ++i) {
    auto it = previous_rows.find(cluster.keys[i]);
    if (it == previous_rows.end()) continue;
    mine.push_back(static_cast<int>(i));
    theirs.push_back(it->second);
  }
  if (mine.size() < 3) return;
  database::Embedding a(static_cast<Eigen::Index>(mine.size()), 2), b(a.rows(), 2);
  for (size_t i = 0; i < mine.size(); ++i) {
    a.row(static_cast<Eigen::Index>(i)) = fresh.row(mine[i]);
    b.row(static_cast<Eigen::Index>(i)) = previous->coordinates.row(theirs[i]);
  }
  fresh = database::ProcrustesAlign(a, b, /*with_scale=*/false).transform.Apply(fresh);
}

bool WantsFullEmbedding(const ClusterPoints& cluster,
                        const store::PhonemeMap* previous,
                        bool basis_changed,
                        int64_t kept,
                        int64_t added,
                        int64_t removed,
                        const RebuildOptions& options) {
  if (!previous || basis_changed) return true;
  if (static_cast<int64_t>(cluster.keys.size()) <= options.always_full_below) return true;
  if (kept < options.isomap.neighbours + 1) return true;
  const int64_t drift =
      previous->placed_since_full + previous->removed_since_full + added + removed;
  return static_cast<double>(drift) >
         options.incremental_share * static_cast<double>(previous->full_points);
}

Status Picture(const ClusterPoints& cluster,
               const RebuildOptions& options,
               store::PhonemeMap& map) {
  map.triangles = database::DelaunayTriangles(map.coordinates);
  map.view = database::FitView(map.coordinates, options.image_size, options.image_size);
  database::MapPoints points;
  points.coordinates = map.coordinates;
  points.emotion = cluster.emotions;
  points.node = cluster.nodes;
  Result<std::vector<uint8_t>> png = database::RenderMapPng(points, map.view, options.image);
  if (!png.ok()) return png.status().WithContext("the picture of /" + cluster.phone + "/");
  map.png = std::move(*png);
  map.isomap_emotion_accuracy = database::NeighbourAccuracy(
      map.coordinates, cluster.emotions, cluster.groups, 5, options.accuracy_voters);
  map.pca_emotion_accuracy = PcaEmotionAccuracy(cluster, options.accuracy_voters);
  return Status::Ok();
}

}  // namespace

double PcaEmotionAccuracy(const ClusterPoints& cluster, int max_voters) {
  const Eigen::Index n = cluster.coefficients.rows();
  if (n < 3) return std::nan("");
  const Eigen::MatrixXd x = cluster.coefficients.cast<double>();
  const Eigen::MatrixXd centred = x.rowwise() - x.colwise().mean();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(centred.transpose() * centred);
  const Eigen::Index d = x.cols();
  database::Embedding pca2(n, 2);
  pca2.col(0) = centred * solver.eigenvectors().col(d - 1);
  pca2.col(1) = d > 1 ? Eigen::VectorXd(centred * solver.eigenvectors().col(d - 2))
                      : Eigen::VectorXd::Zero(n);
  return database::NeighbourAccuracy(pca2, cluster.emotions, cluster.groups, 5, max_voters);
}

namespace {

// The cluster's points against the stored map's: the stored rows by point key, the points that
// keep their stored coordinates (unchanged since) and those that are new or changed.
struct Matched {
  std::unordered_map<uint64_t, int> previous_rows;
  std::vector<int> kept_rows, kept_previous, added_rows;
};

Matched MatchPoints(const ClusterPoints& cluster,
                    const store::PhonemeMap* previous,
                    const std::vector<uint64_t>& previous_keys) {
  Matched m;
  const int64_t n = static_cast<int64_t>(cluster.keys.size());
  if (previous) {
    for (size_t i = 0; i < previous_keys.size(); ++i) {
      if (previous_keys[i] != kGoneKey)
        m.previous_rows.emplace(previous_keys[i], static_cast<int>(i));
    }
  }
  // Which points keep their stored coordinates.
  for (int64_t i = 0; i < n; ++i) {
    auto it = m.previous_rows.find(cluster.keys[i]);
    if (it != m.previous_rows.end() && !cluster.changed[i]) {
      m.kept_rows.push_back(static_cast<int>(i));
      m.kept_previous.push_back(it->second);
    } else {
      m.added_rows.push_back(static_cast<int>(i));
    }
  }
  return m;
}

// The stored map updated in place: kept points where they were, new ones placed among their
// neighbours (no new embedding).
void PlaceIncrementally(const ClusterPoints& cluster,
                        const store::PhonemeMap& previous,
                        const Matched& m,
                        int64_t removed,
                        const RebuildOptions& options,
                        store::PhonemeMap& map) {
  const int64_t n = static_cast<int64_t>(cluster.keys.size());
  const int64_t kept = static_cast<int64_t>(m.kept_rows.size());
  const int64_t added = static_cast<int64_t>(m.added_rows.size());
  map.coordinates.resize(n, 2);
  database::Embedding known(kept, 2);
  for (int64_t i = 0; i < kept; ++i) {
    known.row(i) = previous.coordinates.row(m.kept_previous[i]);
    map.coordinates.row(m.kept_rows[i]) = known.row(i);
  }
  if (added > 0) {
    const database::Embedding placed =
        database::PlaceByNeighbours(Rows(cluster.coefficients, m.kept_rows),
                                    known,
                                    Rows(cluster.coefficients, m.added_rows),
                                    options.isomap.neighbours);
    for (int64_t i = 0; i < added; ++i) map.coordinates.row(m.added_rows[i]) = placed.row(i);
  }
  map.isomap = previous.isomap;
  map.full_points = previous.full_points;
  map.placed_since_full = previous.placed_since_full + added;
  map.removed_since_full = previous.removed_since_full + removed;
}

}  // namespace

// The order of a cluster's nodes (rebuild_internal.h): captured ones by take and first frame, then
// drawn ones by id.
void SortForCluster(std::vector<const database::MotionNode*>& nodes) {
  std::sort(
      nodes.begin(), nodes.end(), [](const database::MotionNode* a, const database::MotionNode* b) {
        if ((a->origin == database::NodeOrigin::kDrawn) !=
            (b->origin == database::NodeOrigin::kDrawn)) {
          return b->origin == database::NodeOrigin::kDrawn;
        }
        if (a->take != b->take) return a->take < b->take;
        return a->origin == database::NodeOrigin::kDrawn ? a->id < b->id
                                                         : a->first_frame < b->first_frame;
      });
}

Result<MapUpdate> UpdateMap(const ClusterPoints& cluster,
                            const store::PhonemeMap* previous,
                            const std::vector<uint64_t>& previous_keys,
                            bool basis_changed,
                            int64_t basis_version,
                            const RebuildOptions& options,
                            database::IsomapWorkspace& workspace) {
  MapUpdate update;
  const int64_t n = static_cast<int64_t>(cluster.keys.size());
  if (n < options.isomap.neighbours + 1) {
    update.outcome = MapOutcome::kDropped;
    update.warning =
        "/" + cluster.phone + "/ has " + std::to_string(n) +
        " frames, too few for an Isomap with k = " + std::to_string(options.isomap.neighbours) +
        " (it needs at least " + std::to_string(options.isomap.neighbours + 1) + "): no map";
    return update;
  }
  const Matched matched = MatchPoints(cluster, previous, previous_keys);
  const std::vector<int>& kept_rows = matched.kept_rows;
  const std::vector<int>& added_rows = matched.added_rows;
  const int64_t kept = static_cast<int64_t>(kept_rows.size());
  const int64_t added = static_cast<int64_t>(added_rows.size());
  const int64_t removed = previous ? previous->points() - kept : 0;
  if (previous && added == 0 && removed == 0 && !basis_changed) {
    if (previous->nodes == cluster.nodes && previous->frames == cluster.frames) return update;
    update.outcome = MapOutcome::kRelabelled;
  }

  store::PhonemeMap map;
  map.phone = cluster.phone;
  map.version = previous ? previous->version + 1 : 1;
  map.basis_version = basis_version;
  map.nodes = cluster.nodes;
  map.frames = cluster.frames;
  const auto start = std::chrono::steady_clock::now();
  if (update.outcome == MapOutcome::kRelabelled) {
    map.coordinates = previous->coordinates;
    map.isomap = previous->isomap;
    map.full_points = previous->full_points;
    map.placed_since_full = previous->placed_since_full;
    map.removed_since_full = previous->removed_since_full;
  } else if (WantsFullEmbedding(cluster, previous, basis_changed, kept, added, removed, options)) {
    Result<database::IsomapResult> isomap =
        database::Isomap(cluster.coefficients, options.isomap, &workspace);
    if (!isomap.ok()) return isomap.status().WithContext("the Isomap of /" + cluster.phone + "/");
    map.coordinates = std::move(isomap->coordinates);
    map.isomap = isomap->summary;
    KeepOrientation(cluster, previous, matched.previous_rows, map.coordinates);
    map.full_points = n;
    update.outcome = MapOutcome::kEmbedded;
  } else {
    PlaceIncrementally(cluster, *previous, matched, removed, options, map);
    update.outcome = MapOutcome::kUpdated;
  }
  if (update.outcome != MapOutcome::kEmbedded) {
    map.isomap.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  EFASE_RETURN_IF_ERROR(Picture(cluster, options, map));
  update.map = std::move(map);
  return update;
}

}  // namespace efase::pipeline::internal
