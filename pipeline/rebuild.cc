#include "pipeline/rebuild.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <thread>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "align/formats.h"
#include "base/clock.h"

#include "pipeline/rebuild_internal.h"

namespace efase::pipeline {
namespace {

using internal::ClusterPoints;
using internal::MapOutcome;
using internal::SortForCluster;

class Stopwatch {
 public:
  double Lap() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

// Everything the rebuild knows about one clean take.
struct TakeWork {
  const store::TakeSummary* summary = nullptr;
  const store::ModelTake* stored = nullptr;  // its model row when the model holds this version
  bool add = false;                          // its frames go into the sums now
  bool project = false;                      // its coefficients are computed now
  bool chop = false;                         // chopped into nodes now
  FloatBuffer clean;                         // loaded when needed
  std::vector<float> coefficients;           // current basis; loaded or computed
  int64_t frames_summed = 0;
  int64_t alignment_revision = 0;
};

// Maps computed on threads of their own while the next cluster is read, and counted (by
// `count`) in the order they were added.
class MapQueue {
 public:
  using Count = std::function<void(const std::string&, bool, internal::MapUpdate&)>;
  using Work = std::function<Result<internal::MapUpdate>(database::IsomapWorkspace&)>;
  MapQueue(int threads, Count count) : workspaces_(threads), count_(std::move(count)) {
    for (int i = 0; i < threads; ++i) free_.push_back(i);
  }
  // An unchanged map, counted in its turn.
  void AddUnchanged(const std::string& phone) {
    Pending& p = pending_.emplace_back();
    p.phone = phone;
    p.had_map = true;
    p.ready.emplace();
  }
  // A map `work` computes, once a workspace is free (the oldest maps still running hold them).
  Status Add(const std::string& phone, bool had_map, Work work) {
    while (free_.empty()) EFASE_RETURN_IF_ERROR(FinishOldest());
    Pending p;
    p.phone = phone;
    p.had_map = had_map;
    p.workspace = free_.back();
    database::IsomapWorkspace* workspace = &workspaces_[p.workspace];
    p.update = std::async(std::launch::async,
                          [work = std::move(work), workspace] { return work(*workspace); });
    free_.pop_back();  // once its map is running
    pending_.push_back(std::move(p));
    return Status::Ok();
  }
  Status Finish() {
    while (!pending_.empty()) EFASE_RETURN_IF_ERROR(FinishOldest());
    return Status::Ok();
  }

 private:
  struct Pending {
    std::string phone;
    bool had_map = false;
    std::optional<internal::MapUpdate> ready;  // an unchanged map
    std::future<Result<internal::MapUpdate>> update;
    int workspace = -1;
  };
  Status FinishOldest() {
    Pending p = std::move(pending_.front());
    pending_.pop_front();
    if (!p.ready) {
      Result<internal::MapUpdate> update = p.update.get();
      free_.push_back(p.workspace);
      if (!update.ok()) return update.status();
      p.ready = std::move(*update);
    }
    count_(p.phone, p.had_map, *p.ready);
    return Status::Ok();
  }

  std::vector<database::IsomapWorkspace> workspaces_;
  std::vector<int> free_;
  Count count_;
  std::deque<Pending> pending_;  // last: its maps still running are waited for first
};

class Rebuilder {
 public:
  Rebuilder(store::Store& store, const RebuildOptions& options, const RebuildProgressFn& progress)
      : store_(store), options_(options), progress_(progress) {}
  Result<RebuildReport> Run();

 private:
  void Progress(const std::string& stage, int64_t done, int64_t total, const std::string& item) {
    if (progress_) progress_({stage, done, total, item});
  }
  void Time(const std::string& stage) { report_.timings.push_back({stage, lap_.Lap()}); }
  Status Load();
  Status UpdateSums();
  Status ChooseBasis();
  Status Project();
  Status Chop();
  Status ChopOne(TakeWork& work, std::vector<database::MotionNode>& fresh);
  Status AssignIds();
  Status Maps();
  // Indices the maps' point keys are made of (internal::CapturedKey, DrawnKey).
  struct MapIndex {
    std::map<std::string, uint32_t> take_index;  // every take an old or a new node names
    std::unordered_map<int64_t, const database::MotionNode*> old_by_id;
    std::unordered_map<int64_t, const store::DrawnFrames*> drawn_by_id;
  };
  MapIndex MakeMapIndex() const;
  // The points of one phone's cluster: every frame of its nodes (captured ones by take and
  // frame, drawn ones last), with the coefficients and what changed since the last rebuild.
  Result<internal::ClusterPoints> Cluster(const std::string& phone,
                                          std::vector<const database::MotionNode*>& nodes,
                                          const MapIndex& index);
  // Whether a stored map is what its phone's `nodes` (sorted as Cluster sorts them) would make
  // of it again: the same basis, no take of theirs projected again, and its points exactly
  // every frame of those nodes in order. (A node with a frame missing a sample never passes:
  // the map lacks that frame.) Then the map is unchanged without reading any coefficient.
  bool StillCurrent(const store::PhonemeMap& map,
                    const std::vector<const database::MotionNode*>& nodes) const;
  // The point keys of a stored map (~0 for a point whose node is gone).
  std::vector<uint64_t> PreviousKeys(const store::PhonemeMap& map, const MapIndex& index) const;
  // Counts what came of one phone's map in the report and the commit.
  void CountMap(const std::string& phone, bool had_map, internal::MapUpdate& update);
  Result<const std::vector<float>*> Coefficients(const std::string& take);

  store::Store& store_;
  const RebuildOptions& options_;
  const RebuildProgressFn& progress_;
  RebuildReport report_;
  Stopwatch lap_;
  store::ModelState state_;
  int frame_dims_ = 0;
  std::vector<store::TakeSummary> summaries_;
  std::map<std::string, TakeWork> takes_;  // the clean takes, by id
  std::vector<database::MotionNode> old_nodes_;
  store::PcaState pca_;
  store::ModelCommit commit_;
  // Nodes after the rebuild: those of takes not chopped again, then the fresh ones.
  std::vector<database::MotionNode> nodes_;
  std::vector<store::TakeNodes*> chopped_;
  std::vector<store::DrawnFrames> drawn_;
  // Phones whose neighbour graph was disconnected, with component counts.
  std::string disconnected_phones_;
  int disconnected_ = 0;
};

Status Rebuilder::Load() {
  Result<store::ModelState> state = store_.LoadModel();
  if (!state.ok()) return state.status();
  state_ = std::move(*state);
  commit_.base_generation = state_.generation;
  Result<std::optional<devices::MarkerLayout>> layout = store_.Layout();
  if (!layout.ok()) return layout.status();
  Result<std::vector<store::TakeSummary>> takes = store_.ListTakes();
  if (!takes.ok()) return takes.status();
  summaries_ = std::move(*takes);
  std::unordered_map<std::string, const store::ModelTake*> stored;
  for (const store::ModelTake& t : state_.takes) stored.emplace(t.take, &t);
  for (const store::TakeSummary& s : summaries_) {
    if (s.state != store::TakeState::kClean) continue;
    TakeWork& w = takes_[s.meta.id];
    w.summary = &s;
    auto it = stored.find(s.meta.id);
    if (!options_.full && it != stored.end() && it->second->clean_revision == s.clean_revision) {
      w.stored = it->second;
      w.frames_summed = it->second->frames_summed;
      w.alignment_revision = it->second->alignment_revision;
    }
    w.add = w.stored == nullptr;
  }
  if (!layout->has_value() || takes_.empty()) {
    return Status::Error(store_.path() +
                         ": the database has no clean takes yet; ingest some first (efase ingest)");
  }
  frame_dims_ = 3 * (*layout)->size();
  Result<std::vector<database::MotionNode>> nodes = store_.ListNodes();
  if (!nodes.ok()) return nodes.status();
  old_nodes_ = std::move(*nodes);
  Time("load");
  return Status::Ok();
}

Status Rebuilder::UpdateSums() {
  const bool fresh = options_.full || !state_.pca || state_.pca->sums.dims() != frame_dims_;
  pca_.sums = fresh ? database::EmptySums(frame_dims_) : state_.pca->sums;
  pca_.options = options_.pca;
  // Out: model rows of takes deleted or cleaned again. Their retired frames leave the sums.
  for (const store::ModelTake& t : state_.takes) {
    auto it = takes_.find(t.take);
    const bool current = it != takes_.end() && it->second.stored == &t;
    if (current) continue;
    if (it == takes_.end()) commit_.takes_dropped.push_back(t.take);
    if (!options_.full) ++report_.takes_removed;
    if (fresh) continue;
    Result<store::RetiredFrames> retired = store_.LoadRetired(t.take);
    if (!retired.ok()) return retired.status();
    if (retired->frames != t.frames) {
      return Status::Error("the model holds " + std::to_string(t.frames) + " frames of take \"" +
                           t.take + "\" but " + std::to_string(retired->frames) +
                           " were kept when it changed; run a full rebuild (--full)");
    }
    const int64_t used =
        database::AccumulateFrames(pca_.sums, retired->clean.data(), retired->frames, -1);
    if (used != t.frames_summed) {
      return Status::Error("take \"" + t.take + "\": " + std::to_string(used) +
                           " retired frames without missing samples, the model summed " +
                           std::to_string(t.frames_summed) + "; run a full rebuild (--full)");
    }
  }
  commit_.retired_consumed = state_.retired;
  // In: takes the model does not hold in their current version.
  int64_t done = 0;
  const int64_t total =
      std::count_if(takes_.begin(), takes_.end(), [](const auto& t) { return t.second.add; });
  for (auto& [id, w] : takes_) {
    if (!w.add) continue;
    store::LoadParts parts;
    parts.raw = parts.poses = parts.attachments = false;
    Result<store::TakeRecord> take = store_.LoadTake(id, parts);
    if (!take.ok()) return take.status();
    w.clean = std::move(take->clean);
    const int64_t frames = static_cast<int64_t>(w.clean.size()) / frame_dims_;
    w.frames_summed = database::AccumulateFrames(pca_.sums, w.clean.data(), frames, +1);
    w.project = w.chop = true;
    ++report_.takes_added;
    Progress("frames", ++done, total, id);
  }
  report_.takes = static_cast<int>(takes_.size());
  report_.frames = pca_.sums.count;
  Time("frames");
  return Status::Ok();
}

Status Rebuilder::ChooseBasis() {
  Result<database::PcaBasis> fresh = database::ComputeBasis(pca_.sums, options_.pca);
  if (!fresh.ok()) return fresh.status();
  const std::optional<database::PcaBasis>& old = state_.pca ? state_.pca->basis : std::nullopt;
  const bool same_options = state_.pca && state_.pca->options.variance == options_.pca.variance &&
                            state_.pca->options.fixed_dims == options_.pca.fixed_dims;
  bool adopt = !old || !same_options || old->dims() != fresh->dims() ||
               old->frame_dims() != fresh->frame_dims();
  if (old && old->frame_dims() == fresh->frame_dims()) {
    report_.basis_change_mm = database::ReconstructionChangeMm(*old, *fresh, pca_.sums);
    adopt = adopt || report_.basis_change_mm > options_.basis_tolerance_mm;
  }
  if (adopt) {
    fresh->version = old ? old->version + 1 : 1;
    pca_.basis = std::move(*fresh);
    for (auto& [id, w] : takes_) w.project = true;
  } else {
    pca_.basis = *old;
  }
  report_.basis_changed = adopt;
  report_.basis_version = pca_.basis->version;
  report_.pca_dims = pca_.basis->dims();
  report_.pca_variance = pca_.basis->variance_kept;
  commit_.pca = pca_;
  Time("basis");
  return Status::Ok();
}

Status Rebuilder::Project() {
  const int64_t total =
      std::count_if(takes_.begin(), takes_.end(), [](const auto& t) { return t.second.project; });
  int64_t done = 0;
  for (auto& [id, w] : takes_) {
    if (!w.project) continue;
    if (w.clean.empty()) {
      store::LoadParts parts;
      parts.raw = parts.poses = parts.attachments = false;
      Result<store::TakeRecord> take = store_.LoadTake(id, parts);
      if (!take.ok()) return take.status();
      w.clean = std::move(take->clean);
    }
    const int64_t frames = static_cast<int64_t>(w.clean.size()) / frame_dims_;
    database::Project(*pca_.basis, w.clean.data(), frames, w.coefficients);
    FloatBuffer().swap(w.clean);
    Progress("projection", ++done, total, id);
  }
  // Drawn nodes keep markers; their coefficients follow the basis.
  for (const database::MotionNode& n : old_nodes_) {
    if (n.origin != database::NodeOrigin::kDrawn) continue;
    Result<store::DrawnFrames> d = store_.LoadDrawnFrames(n.id);
    if (!d.ok()) return d.status();
    if (d->basis_version != pca_.basis->version || report_.basis_changed) {
      database::Project(*pca_.basis, d->markers.data(), n.frames, d->coefficients);
      d->basis_version = pca_.basis->version;
      commit_.drawn_coefficients.emplace_back(n.id, d->coefficients);
    }
    drawn_.push_back(std::move(*d));
  }
  Time("projection");
  return Status::Ok();
}

// The id a fresh node inherits, and whether it is deleted, from the take's old nodes.
void Inherit(const std::vector<const database::MotionNode*>& old, database::MotionNode& n) {
  for (const database::MotionNode* o : old) {
    if (o->phone == n.phone && o->first_frame == n.first_frame && o->frames == n.frames) {
      n.id = o->id;
      n.deleted = o->deleted;
      return;
    }
  }
  for (const database::MotionNode* o : old) {
    if (!o->deleted || o->phone != n.phone) continue;
    const int64_t overlap = std::min(o->first_frame + o->frames, n.first_frame + n.frames) -
                            std::max(o->first_frame, n.first_frame);
    if (2 * overlap >= o->frames) n.deleted = true;
  }
}

Status Rebuilder::ChopOne(TakeWork& w, std::vector<database::MotionNode>& fresh) {
  const store::TakeSummary& s = *w.summary;
  Result<std::optional<store::AlignmentRevision>> revision = store_.LoadAlignment(s.meta.id, 0);
  if (!revision.ok()) return revision.status();
  w.alignment_revision = 0;
  if (!revision->has_value()) {
    report_.warnings.push_back("take \"" + s.meta.id +
                               "\" has no alignment: its frames are in the PCA, but it has no "
                               "motion nodes (efase align auto --take, or efase align import)");
    return Status::Ok();
  }
  Result<align::ReadResult> read =
      align::ReadAlignment((*revision)->alignment, s.meta.id + ".json");
  if (!read.ok()) {
    return read.status().WithContext("take \"" + s.meta.id + "\" alignment revision " +
                                     std::to_string((*revision)->revision));
  }
  database::ChopInput in;
  in.take = s.meta.id;
  in.sentence = s.meta.sentence_id;
  in.emotion = s.meta.emotion ? std::string(devices::EmotionName(*s.meta.emotion)) : "";
  in.rate_hz = s.meta.rate_hz;
  in.frames = s.frames;
  in.alignment_revision = (*revision)->revision;
  Result<std::vector<database::MotionNode>> nodes = database::ChopTake(in, read->alignment);
  if (!nodes.ok()) return nodes.status();
  w.alignment_revision = in.alignment_revision;
  fresh = std::move(*nodes);
  return Status::Ok();
}

Status Rebuilder::Chop() {
  std::unordered_map<std::string, std::vector<const database::MotionNode*>> old_by_take;
  for (const database::MotionNode& n : old_nodes_) {
    if (n.origin == database::NodeOrigin::kCapture) old_by_take[n.take].push_back(&n);
  }
  for (auto& [id, w] : takes_) {
    w.chop = w.chop || options_.full || w.summary->nodes_stale ||
             w.summary->alignment_revision != w.alignment_revision;
  }
  const int64_t total =
      std::count_if(takes_.begin(), takes_.end(), [](const auto& t) { return t.second.chop; });
  int64_t done = 0;
  for (auto& [id, w] : takes_) {
    if (!w.chop) continue;
    store::TakeNodes& chopped = commit_.nodes.emplace_back();
    chopped.take = id;
    EFASE_RETURN_IF_ERROR(ChopOne(w, chopped.nodes));
    chopped.alignment_revision = w.alignment_revision;
    for (database::MotionNode& n : chopped.nodes) Inherit(old_by_take[id], n);
    ++report_.takes_chopped;
    Progress("nodes", ++done, total, id);
  }
  // The nodes kept, take by take (a take's nodes are found once, not once per node).
  nodes_.reserve(old_nodes_.size() + 64);
  std::vector<bool> keep(old_nodes_.size(), true);
  for (const auto& [take, nodes] : old_by_take) {
    auto w = takes_.find(take);
    if (w != takes_.end() && !w->second.chop) continue;
    for (const database::MotionNode* n : nodes) keep[n - old_nodes_.data()] = false;
  }
  for (size_t i = 0; i < old_nodes_.size(); ++i) {
    if (keep[i]) nodes_.push_back(old_nodes_[i]);
  }
  EFASE_RETURN_IF_ERROR(AssignIds());
  for (store::TakeNodes& t : commit_.nodes)
    nodes_.insert(nodes_.end(), t.nodes.begin(), t.nodes.end());
  for (const database::MotionNode& n : nodes_) {
    report_.nodes_deleted += n.deleted ? 1 : 0;
    report_.nodes_drawn += n.origin == database::NodeOrigin::kDrawn ? 1 : 0;
  }
  report_.nodes = static_cast<int64_t>(nodes_.size());
  Time("nodes");
  return Status::Ok();
}

Status Rebuilder::AssignIds() {
  int64_t needed = 0;
  for (const store::TakeNodes& t : commit_.nodes) {
    for (const database::MotionNode& n : t.nodes) needed += n.id == 0 ? 1 : 0;
  }
  int64_t next = 0;
  if (needed > 0) {
    Result<int64_t> first = store_.ReserveNodeIds(needed);
    if (!first.ok()) return first.status();
    next = *first;
  }
  for (store::TakeNodes& t : commit_.nodes) {
    for (database::MotionNode& n : t.nodes) {
      if (n.id == 0) n.id = next++;
    }
    database::LinkNodes(t.nodes);
  }
  return Status::Ok();
}

Result<const std::vector<float>*> Rebuilder::Coefficients(const std::string& take) {
  TakeWork& w = takes_.at(take);
  if (w.coefficients.empty()) {
    Result<std::vector<float>> c = store_.LoadCoefficients(take);
    if (!c.ok()) return c.status();
    w.coefficients = std::move(*c);
    const int64_t expected = w.summary->frames * pca_.basis->dims();
    if (static_cast<int64_t>(w.coefficients.size()) != expected) {
      return Status::Error("the stored coefficients of take \"" + take +
                           "\" do not match the basis; run a full rebuild (--full)");
    }
  }
  return &w.coefficients;
}

bool Rebuilder::StillCurrent(const store::PhonemeMap& map,
                             const std::vector<const database::MotionNode*>& nodes) const {
  if (report_.basis_changed || map.basis_version != pca_.basis->version) return false;
  // Too few points for a map with the neighbours asked for now: UpdateMap drops it.
  if (map.nodes.size() < static_cast<size_t>(options_.isomap.neighbours) + 1) return false;
  size_t at = 0;
  for (const database::MotionNode* n : nodes) {
    const bool drawn = n->origin == database::NodeOrigin::kDrawn;
    if (!drawn) {
      auto w = takes_.find(n->take);
      if (w == takes_.end() || w->second.project) return false;
    }
    const int64_t first = drawn ? 0 : n->first_frame;
    if (at + static_cast<size_t>(n->frames) > map.nodes.size()) return false;
    for (int64_t j = 0; j < n->frames; ++j, ++at) {
      if (map.nodes[at] != n->id || map.frames[at] != first + j) return false;
    }
  }
  return at == map.nodes.size();
}

Rebuilder::MapIndex Rebuilder::MakeMapIndex() const {
  MapIndex index;
  for (const store::TakeSummary& t : summaries_) index.take_index.emplace(t.meta.id, 0);
  for (const database::MotionNode& n : old_nodes_) {
    if (!n.take.empty()) index.take_index.emplace(n.take, 0);
  }
  uint32_t next = 0;
  for (auto& [id, i] : index.take_index) i = next++;
  for (const database::MotionNode& n : old_nodes_) index.old_by_id.emplace(n.id, &n);
  for (const store::DrawnFrames& d : drawn_) index.drawn_by_id.emplace(d.node, &d);
  return index;
}

Result<internal::ClusterPoints> Rebuilder::Cluster(const std::string& phone,
                                                   std::vector<const database::MotionNode*>& nodes,
                                                   const MapIndex& index) {
  const int dims = pca_.basis->dims();
  SortForCluster(nodes);
  internal::ClusterPoints cluster;
  cluster.phone = phone;
  std::vector<const float*> rows;
  std::vector<Eigen::RowVector2d> drawn_positions;
  for (const database::MotionNode* n : nodes) {
    const bool drawn = n->origin == database::NodeOrigin::kDrawn;
    const float* coefficients = nullptr;
    bool changed = report_.basis_changed;
    int group = 0;
    if (drawn) {
      coefficients = index.drawn_by_id.at(n->id)->coefficients.data();
      group = static_cast<int>(index.take_index.size() + (n->id % 1000000));
    } else {
      Result<const std::vector<float>*> c = Coefficients(n->take);
      if (!c.ok()) return c.status();
      coefficients = (*c)->data() + n->first_frame * dims;
      changed = changed || takes_.at(n->take).project;
      group = static_cast<int>(index.take_index.at(n->take));
    }
    for (int64_t j = 0; j < n->frames; ++j) {
      const float* row = coefficients + j * dims;
      if (!std::isfinite(row[0])) continue;  // a frame with a missing sample
      const int64_t frame = drawn ? j : n->first_frame + j;
      cluster.keys.push_back(drawn ? internal::DrawnKey(n->id, static_cast<uint32_t>(j))
                                   : internal::CapturedKey(group, static_cast<uint32_t>(frame)));
      cluster.nodes.push_back(n->id);
      cluster.frames.push_back(static_cast<int32_t>(frame));
      cluster.emotions.push_back(database::EmotionIndex(n->emotion));
      cluster.groups.push_back(group);
      cluster.changed.push_back(changed);
      cluster.has_position.push_back(drawn);
      drawn_positions.push_back(
          drawn ? Eigen::RowVector2d(index.drawn_by_id.at(n->id)->trajectory.row(j))
                : Eigen::RowVector2d::Zero());
      rows.push_back(row);
    }
  }
  cluster.coefficients.resize(static_cast<Eigen::Index>(rows.size()), dims);
  for (size_t i = 0; i < rows.size(); ++i) {
    cluster.coefficients.row(static_cast<Eigen::Index>(i)) =
        Eigen::Map<const Eigen::RowVectorXf>(rows[i], dims);
  }
  cluster.positions.resize(static_cast<Eigen::Index>(rows.size()), 2);
  for (size_t i = 0; i < rows.size(); ++i) {
    cluster.positions.row(static_cast<Eigen::Index>(i)) = drawn_positions[i];
  }
  return cluster;
}

std::vector<uint64_t> Rebuilder::PreviousKeys(const store::PhonemeMap& p,
                                              const MapIndex& index) const {
  std::vector<uint64_t> keys;
  keys.reserve(p.nodes.size());
  for (size_t i = 0; i < p.nodes.size(); ++i) {
    auto it = index.old_by_id.find(p.nodes[i]);
    if (it == index.old_by_id.end()) {
      keys.push_back(~uint64_t{0});
    } else if (it->second->origin == database::NodeOrigin::kDrawn) {
      keys.push_back(internal::DrawnKey(p.nodes[i], static_cast<uint32_t>(p.frames[i])));
    } else {
      keys.push_back(internal::CapturedKey(index.take_index.at(it->second->take),
                                           static_cast<uint32_t>(p.frames[i])));
    }
  }
  return keys;
}

void Rebuilder::CountMap(const std::string& phone, bool had_map, internal::MapUpdate& update) {
  if (update.map && update.outcome == MapOutcome::kEmbedded && update.map->isomap.components > 1) {
    disconnected_phones_ += (disconnected_phones_.empty() ? "" : ", ") + phone + " " +
                            std::to_string(update.map->isomap.components);
    ++disconnected_;
  } else if (!update.warning.empty()) {
    report_.warnings.push_back(update.warning);
  }
  switch (update.outcome) {
    case MapOutcome::kEmbedded:
      ++report_.maps_embedded;
      break;
    case MapOutcome::kUpdated:
      ++report_.maps_updated;
      break;
    case MapOutcome::kRelabelled:
      ++report_.maps_relabelled;
      break;
    case MapOutcome::kUnchanged:
      ++report_.maps_unchanged;
      break;
    case MapOutcome::kDropped:
      if (had_map) {
        commit_.maps_dropped.push_back(phone);
        ++report_.maps_dropped;
      }
      break;
  }
  if (update.outcome != MapOutcome::kDropped) ++report_.maps;
  if (update.map) commit_.maps.push_back(std::move(*update.map));
}

Status Rebuilder::Maps() {
  const MapIndex index = MakeMapIndex();
  std::map<std::string, std::vector<const database::MotionNode*>> by_phone;
  for (const database::MotionNode& n : nodes_) {
    if (!n.deleted) by_phone[n.phone].push_back(&n);
  }
  Result<std::vector<store::PhonemeMapSummary>> stored = store_.ListMaps();
  if (!stored.ok()) return stored.status();
  for (const store::PhonemeMapSummary& m : *stored)
    by_phone[m.phone];  // phones that may lose a map

  // Two maps at a time where they are updated (fewer on a machine with one core), one at a time
  // where every map is embedded again: each map's own work, its Isomap above all, is spread
  // over the cores already, and more at a time would only multiply threads and memory.
  const int threads =
      options_.full || report_.basis_changed
          ? 1
          : static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 2u));
  int64_t done = 0;
  const auto total = static_cast<int64_t>(by_phone.size());
  MapQueue queue(threads, [&](const std::string& phone, bool had_map, internal::MapUpdate& u) {
    CountMap(phone, had_map, u);
    Progress("maps", ++done, total, phone);
  });
  for (auto& [phone, nodes] : by_phone) {
    Result<std::optional<store::PhonemeMap>> previous = store_.LoadMap(phone, false);
    if (!previous.ok()) return previous.status();
    SortForCluster(nodes);
    if (previous->has_value() && StillCurrent(**previous, nodes)) {
      queue.AddUnchanged(phone);
      continue;
    }
    Result<internal::ClusterPoints> cluster = Cluster(phone, nodes, index);
    if (!cluster.ok()) return cluster.status();
    auto keys = std::make_shared<std::vector<uint64_t>>(
        previous->has_value() ? PreviousKeys(**previous, index) : std::vector<uint64_t>());
    auto points = std::make_shared<internal::ClusterPoints>(std::move(*cluster));
    auto before = std::make_shared<std::optional<store::PhonemeMap>>(std::move(*previous));
    const bool basis_changed = report_.basis_changed;
    const int64_t version = pca_.basis->version;
    EFASE_RETURN_IF_ERROR(
        queue.Add(phone, before->has_value(), [=, this](database::IsomapWorkspace& workspace) {
          return internal::UpdateMap(*points,
                                     before->has_value() ? &**before : nullptr,
                                     *keys,
                                     basis_changed,
                                     version,
                                     options_,
                                     workspace);
        }));
  }
  EFASE_RETURN_IF_ERROR(queue.Finish());
  if (disconnected_ > 0) {
    report_.warnings.push_back(
        std::to_string(disconnected_) +
        " maps had a neighbour graph in several parts (frames of one take far from the "
        "others), joined by the shortest edge between every two parts: " +
        disconnected_phones_);
  }
  Time("maps");
  return Status::Ok();
}

Result<RebuildReport> Rebuilder::Run() {
  EFASE_RETURN_IF_ERROR(options_.Check());
  const auto start = std::chrono::steady_clock::now();
  report_.full = options_.full;
  EFASE_RETURN_IF_ERROR(Load());
  report_.full = options_.full || !state_.pca;
  EFASE_RETURN_IF_ERROR(UpdateSums());
  EFASE_RETURN_IF_ERROR(ChooseBasis());
  EFASE_RETURN_IF_ERROR(Project());
  EFASE_RETURN_IF_ERROR(Chop());
  EFASE_RETURN_IF_ERROR(Maps());
  for (auto& [id, w] : takes_) {
    if (!w.project && !w.chop) continue;
    store::ModelTake t;
    t.take = id;
    t.clean_revision = w.summary->clean_revision;
    t.frames = w.summary->frames;
    t.frames_summed = w.frames_summed;
    t.basis_version = pca_.basis->version;
    t.alignment_revision = w.alignment_revision;
    commit_.takes.push_back(t);
    commit_.coefficients.push_back(w.project ? std::move(w.coefficients) : std::vector<float>());
  }
  report_.generation = commit_.base_generation + 1;
  report_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  commit_.report = report_.ToJson();
  EFASE_RETURN_IF_ERROR(store_.CommitModel(commit_));
  report_.timings.push_back({"commit", lap_.Lap()});
  report_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  report_.peak_rss_mb = PeakResidentMegabytes();
  return report_;
}

}  // namespace

Status RebuildOptions::Check() const {
  EFASE_RETURN_IF_ERROR(pca.Check());
  EFASE_RETURN_IF_ERROR(isomap.Check());
  EFASE_RETURN_IF_ERROR(image.Check());
  if (!(basis_tolerance_mm >= 0)) {
    return Status::Error("basis_tolerance_mm " + std::to_string(basis_tolerance_mm) +
                         " is negative");
  }
  if (!(incremental_share >= 0 && incremental_share <= 1)) {
    return Status::Error("incremental_share " + std::to_string(incremental_share) +
                         " is not in [0, 1]");
  }
  if (image_size < 64 || image_size > 4096) {
    return Status::Error("image_size " + std::to_string(image_size) + " is not in 64 … 4096");
  }
  if (accuracy_voters < 0) {
    return Status::Error("accuracy_voters " + std::to_string(accuracy_voters) + " is negative");
  }
  return Status::Ok();
}

std::string RebuildReport::ToJson() const {
  nlohmann::json timing = nlohmann::json::object();
  for (const Timing& t : timings) timing[t.stage] = t.seconds;
  return nlohmann::json{{"full", full},
                        {"generation", generation},
                        {"takes", takes},
                        {"takes_added", takes_added},
                        {"takes_removed", takes_removed},
                        {"takes_chopped", takes_chopped},
                        {"frames", frames},
                        {"nodes", nodes},
                        {"nodes_deleted", nodes_deleted},
                        {"nodes_drawn", nodes_drawn},
                        {"pca_dims", pca_dims},
                        {"pca_variance", pca_variance},
                        {"basis_version", basis_version},
                        {"basis_changed", basis_changed},
                        {"basis_change_mm", basis_change_mm},
                        {"maps", maps},
                        {"maps_embedded", maps_embedded},
                        {"maps_updated", maps_updated},
                        {"maps_relabelled", maps_relabelled},
                        {"maps_unchanged", maps_unchanged},
                        {"maps_dropped", maps_dropped},
                        {"warnings", warnings},
                        {"timings", timing},
                        {"seconds", seconds},
                        {"peak_rss_mb", peak_rss_mb}}
      .dump();
}

Result<RebuildReport> Rebuild(store::Store& store,
                              const RebuildOptions& options,
                              const RebuildProgressFn& progress) {
  // One rebuild at a time, whoever starts it: a second would compute the same model and then
  // find the first one's commit in its way.
  Result<std::unique_ptr<store::StoreLock>> lock = store.Lock("rebuild", options.wait_for_other);
  if (!lock.ok()) return lock.status();
  return Rebuilder(store, options, progress).Run();
}

}  // namespace efase::pipeline
