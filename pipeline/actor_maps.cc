#include "pipeline/actor_maps.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "database/map_image.h"

#include "pipeline/rebuild_internal.h"

namespace efase::pipeline {

void MapFrames::Add(const database::MotionNode& node, int64_t frame, const float* row) {
  if (!std::isfinite(row[0])) return;  // a frame with a missing sample
  keys.push_back(FrameKey(node.take, static_cast<int32_t>(frame)));
  nodes.push_back(node.id);
  frames.push_back(static_cast<int32_t>(frame));
  emotions.push_back(database::EmotionIndex(node.emotion));
  rows.push_back(row);
}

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
  internal::SortForCluster(kept);  // by take and frame, as the rebuild orders a cluster
  MapFrames points(dims);
  std::map<std::string, std::vector<float>> coefficients;
  for (const database::MotionNode* n : kept) {
    auto c = coefficients.find(n->take);
    if (c == coefficients.end()) {
      Result<std::vector<float>> loaded = store.LoadCoefficients(n->take);
      if (!loaded.ok()) return loaded.status();
      c = coefficients.emplace(n->take, std::move(loaded).value()).first;
    }
    for (int64_t frame = n->first_frame; frame < n->first_frame + n->frames; ++frame) {
      if ((frame + 1) * dims > static_cast<int64_t>(c->second.size())) break;
      points.Add(*n, frame, c->second.data() + frame * dims);
    }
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
  cluster.keys = frames.keys;
  // In the basis of the map it replaces, a point it shares stays where it was.
  if (previous != nullptr && previous_keys.size() != static_cast<size_t>(previous->points())) {
    previous = nullptr;
  }
  const bool basis_changed = previous == nullptr || previous->basis_version != basis_version;
  cluster.nodes = frames.nodes;
  cluster.frames = frames.frames;
  cluster.emotions = frames.emotions;
  // A point's take, for the maps' leave-one-take-out accuracies: its key's upper half.
  cluster.groups.reserve(n);
  for (const uint64_t key : frames.keys) cluster.groups.push_back(static_cast<int>(key >> 32));
  cluster.changed.assign(n, basis_changed);
  cluster.has_position.assign(n, false);
  cluster.coefficients.resize(static_cast<Eigen::Index>(n), frames.dims);
  for (size_t i = 0; i < n; ++i) {
    cluster.coefficients.row(static_cast<Eigen::Index>(i)) =
        Eigen::Map<const Eigen::RowVectorXf>(frames.rows[i], frames.dims);
  }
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
