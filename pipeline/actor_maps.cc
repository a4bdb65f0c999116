#include "pipeline/actor_maps.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "database/map_image.h"

#include "pipeline/rebuild_internal.h"

namespace efase::pipeline {

uint64_t FrameKey(const std::string& take, int32_t frame) {
  // FNV-1a of the take's id, 31 bits (a captured key's top bit is clear).
  uint32_t h = 2166136261u;
  for (const char c : take) h = (h ^ static_cast<uint8_t>(c)) * 16777619u;
  return internal::CapturedKey(h & 0x7fffffffu, static_cast<uint32_t>(frame));
}

Result<store::PhonemeMap> ActorMap(store::Store& store,
                                   const std::string& phone,
                                   const std::string& actor,
                                   const RebuildOptions& options,
                                   const store::PhonemeMap* previous,
                                   const std::vector<uint64_t>& previous_keys) {
  EFASE_RETURN_IF_ERROR(options.Check());
  Result<store::ModelState> model = store.LoadModel();
  if (!model.ok()) return model.status();
  if (!model->pca || !model->pca->basis) {
    return Status::Error("the motion database has no model yet; run `efase db rebuild` first");
  }
  const int dims = model->pca->basis->dims();
  Result<std::vector<store::TakeSummary>> takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  std::set<std::string> theirs;
  for (const store::TakeSummary& t : *takes) {
    if (t.meta.actor == actor) theirs.insert(t.meta.id);
  }
  Result<std::vector<database::MotionNode>> nodes = store.ListNodes(phone);
  if (!nodes.ok()) return nodes.status();
  std::vector<const database::MotionNode*> kept;
  for (const database::MotionNode& n : *nodes) {
    if (!n.deleted && n.origin == database::NodeOrigin::kCapture && theirs.count(n.take)) {
      kept.push_back(&n);
    }
  }
  if (kept.empty()) {
    return Status::Error("/" + phone + "/ has no phoneme-Isomap for " + actor +
                         ": the actor has no node of it");
  }
  // Captured frames by take and frame, as the rebuild orders a cluster.
  std::sort(kept.begin(), kept.end(), [](const database::MotionNode* a, const auto* b) {
    return a->take != b->take ? a->take < b->take : a->first_frame < b->first_frame;
  });
  MapFrames points;
  std::map<std::string, std::vector<float>> coefficients;
  std::vector<const float*> rows;
  for (const database::MotionNode* n : kept) {
    auto c = coefficients.find(n->take);
    if (c == coefficients.end()) {
      Result<std::vector<float>> loaded = store.LoadCoefficients(n->take);
      if (!loaded.ok()) return loaded.status();
      c = coefficients.emplace(n->take, std::move(loaded).value()).first;
    }
    const auto take = static_cast<int>(std::distance(coefficients.begin(), c));
    for (int64_t j = 0; j < n->frames; ++j) {
      const int64_t frame = n->first_frame + j;
      if ((frame + 1) * dims > static_cast<int64_t>(c->second.size())) break;
      const float* row = c->second.data() + frame * dims;
      if (!std::isfinite(row[0])) continue;  // a frame with a missing sample
      points.keys.push_back(FrameKey(n->take, static_cast<int32_t>(frame)));
      points.nodes.push_back(n->id);
      points.frames.push_back(static_cast<int32_t>(frame));
      points.emotions.push_back(database::EmotionIndex(n->emotion));
      points.takes.push_back(take);
      rows.push_back(row);
    }
  }
  points.coefficients.resize(static_cast<Eigen::Index>(rows.size()), dims);
  for (size_t i = 0; i < rows.size(); ++i) {
    points.coefficients.row(static_cast<Eigen::Index>(i)) =
        Eigen::Map<const Eigen::RowVectorXf>(rows[i], dims);
  }
  Result<store::PhonemeMap> map = EmbedFrames(phone,
                                              points,
                                              model->pca->basis->version,
                                              model->generation,
                                              options,
                                              previous,
                                              previous_keys);
  if (!map.ok()) return map.status().WithContext("for " + actor);
  return map;
}

Result<store::PhonemeMap> EmbedFrames(const std::string& phone,
                                      const MapFrames& frames,
                                      int64_t basis_version,
                                      int64_t version,
                                      const RebuildOptions& options,
                                      const store::PhonemeMap* previous,
                                      const std::vector<uint64_t>& previous_keys) {
  EFASE_RETURN_IF_ERROR(options.Check());
  internal::ClusterPoints cluster;
  cluster.phone = phone;
  const size_t n = frames.nodes.size();
  if (frames.keys.size() != n) return Status::Error("map frames: a key for every point");
  cluster.keys = frames.keys;
  // In the basis of the map it replaces, a point it shares stays where it was.
  if (previous != nullptr && previous_keys.size() != static_cast<size_t>(previous->points())) {
    previous = nullptr;
  }
  const bool basis_changed = previous == nullptr || previous->basis_version != basis_version;
  cluster.nodes = frames.nodes;
  cluster.frames = frames.frames;
  cluster.emotions = frames.emotions;
  cluster.groups = frames.takes;
  cluster.changed.assign(n, basis_changed);
  cluster.has_position.assign(n, false);
  cluster.coefficients = frames.coefficients;
  cluster.positions = database::Embedding::Zero(static_cast<Eigen::Index>(n), 2);
  database::IsomapWorkspace workspace;
  Result<internal::MapUpdate> update = internal::UpdateMap(
      cluster, previous, previous_keys, basis_changed, basis_version, options, workspace);
  if (!update.ok()) return update.status();
  if (update->outcome == internal::MapOutcome::kUnchanged && previous != nullptr) {
    store::PhonemeMap same = *previous;  // nothing moved: the same map, of the model now
    same.version = version;
    return same;
  }
  if (!update->map) {
    return Status::Error("/" + phone + "/ has no phoneme-Isomap: " + update->warning);
  }
  store::PhonemeMap map = std::move(*update->map);
  map.version = version;
  return map;
}

}  // namespace efase::pipeline
