#include "synth/library.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include <Eigen/Eigenvalues>

#include "base/check.h"
#include "base/digest.h"
#include "base/text.h"
#include "synth/costs.h"

namespace efase::synth {
namespace {

// Linear interpolation of a node's trajectory at relative time r, by its frames' relative times.
void SampleAt(
    const LibraryNode& n, const std::vector<double>& times, double r, int dims, float* out) {
  const float* c = n.coefficients;
  const int frames = static_cast<int>(times.size());
  if (frames == 1 || r <= times.front()) {
    std::copy(c, c + dims, out);
    return;
  }
  if (r >= times.back()) {
    std::copy(
        c + static_cast<size_t>(frames - 1) * dims, c + static_cast<size_t>(frames) * dims, out);
    return;
  }
  const int k = static_cast<int>(std::upper_bound(times.begin(), times.end(), r) - times.begin());
  const double w = (r - times[k - 1]) / (times[k] - times[k - 1]);
  const float* a = c + static_cast<size_t>(k - 1) * dims;
  const float* b = a + dims;
  for (int d = 0; d < dims; ++d) out[d] = static_cast<float>(a[d] + w * (b[d] - a[d]));
}

bool AllFinite(const float* p, size_t count) {
  for (size_t i = 0; i < count; ++i) {
    if (!std::isfinite(p[i])) return false;
  }
  return true;
}

const std::vector<int> kNone;

// Leaves in `model` only the takes of `actors`. Errors: none of theirs, a store error.
Status KeepActors(store::Store& store,
                  const std::vector<std::string>& actors,
                  store::ModelState& model) {
  Result<std::vector<store::TakeSummary>> takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  const std::set<std::string> wanted(actors.begin(), actors.end());
  std::set<std::string> keep, known;
  for (const store::TakeSummary& t : takes.value()) {
    known.insert(t.meta.actor);
    if (wanted.count(t.meta.actor)) keep.insert(t.meta.id);
  }
  std::erase_if(model.takes, [&](const store::ModelTake& t) { return !keep.count(t.take); });
  if (model.takes.empty()) {
    const std::string names = Join(known, ", ");
    return Status::Error("the motion database holds no take of " + actors.front() +
                         (actors.size() > 1 ? " and the others asked for" : "") +
                         (names.empty() ? "" : " (its actors: " + names + ")"));
  }
  return Status::Ok();
}

// A short tag of a library's actors for its snapshot's file name: the same actors always name
// the same file, which each rebuild overwrites (the digest inside says whose model it holds).
std::string ActorsTag(const std::vector<std::string>& actors) {
  Digest128 h;
  for (const std::string& a : actors) {
    h.AddBytes(a.data(), a.size());
    h.Add(a.size());
  }
  char tag[17];
  std::snprintf(tag, sizeof tag, "%016llx", static_cast<unsigned long long>(h.b));
  return tag;
}

}  // namespace

Result<std::shared_ptr<const NodeLibrary>> NodeLibrary::Load(store::Store& store,
                                                             const LibraryOptions& options) {
  Result<store::ModelState> model = store.LoadModel();
  if (!model.ok()) return model.status();
  if (!model.value().pca || !model.value().pca->basis) {
    return Status::Error("the motion database has no model yet; run `efase db rebuild` first");
  }
  Result<std::optional<devices::MarkerLayout>> layout = store.Layout();
  if (!layout.ok()) return layout.status();
  const devices::MarkerLayout marker_layout = layout.value().value_or(devices::MarkerLayout{});
  if (!options.actors.empty()) EFASE_RETURN_IF_ERROR(KeepActors(store, options.actors, *model));
  const bool plain = options.exclude_sentences.empty() &&
                     options.signature_samples == LibraryOptions{}.signature_samples;
  std::string snapshot = plain ? SnapshotPath(store.path()) : "";
  const Digest digest = DigestOf(*model, marker_layout, options.actors);
  if (!snapshot.empty() && !options.actors.empty()) snapshot += "-" + ActorsTag(options.actors);
  if (!snapshot.empty()) {
    std::shared_ptr<NodeLibrary> lib = ReadSnapshot(snapshot, digest);
    if (lib != nullptr && lib->dims_ == model.value().pca->basis->dims()) {
      lib->basis_ = *model.value().pca->basis;
      lib->layout_ = marker_layout;
      lib->generation_ = model.value().generation;
      return std::shared_ptr<const NodeLibrary>(std::move(lib));
    }
  }
  Result<std::vector<MotionNode>> nodes = store.ListNodes();
  if (!nodes.ok()) return nodes.status();

  std::shared_ptr<NodeLibrary> lib(new NodeLibrary());
  lib->basis_ = *model.value().pca->basis;
  lib->dims_ = lib->basis_.dims();
  lib->layout_ = marker_layout;
  lib->generation_ = model.value().generation;
  std::map<std::string, int> block_of;
  EFASE_RETURN_IF_ERROR(lib->LoadBlocks(store, *model, *nodes, block_of));
  EFASE_RETURN_IF_ERROR(lib->LoadNodes(store, *nodes, block_of));
  if (lib->rate_hz_ <= 0) lib->rate_hz_ = 120;
  EFASE_RETURN_IF_ERROR(lib->Finish(options));
  // Not being able to keep the snapshot costs the next reader time, nothing else.
  if (!snapshot.empty()) (void)lib->WriteSnapshot(snapshot, digest);
  return std::shared_ptr<const NodeLibrary>(std::move(lib));
}

Status NodeLibrary::LoadBlocks(store::Store& store,
                               const store::ModelState& model,
                               const std::vector<MotionNode>& nodes,
                               std::map<std::string, int>& block_of) {
  Result<std::vector<store::TakeSummary>> takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  std::map<std::string, double> rates;
  for (const store::TakeSummary& t : takes.value()) rates[t.meta.id] = t.meta.rate_hz;

  // Coefficient blocks of the takes the model holds, and the rest frames between their nodes.
  std::map<std::string, std::vector<const MotionNode*>> by_take;
  for (const MotionNode& n : nodes) {
    if (n.origin == database::NodeOrigin::kCapture) by_take[n.take].push_back(&n);
  }
  std::map<std::string, std::pair<std::vector<double>, int64_t>> rest_sums;
  const int dims = dims_;
  for (const store::ModelTake& t : model.takes) {
    if (t.frames == 0) continue;
    if (t.basis_version != basis_.version) {
      return Status::Error("take \"" + t.take +
                           "\": its coefficients are in an older PCA basis than the model's; run "
                           "`efase db rebuild` first");
    }
    Result<std::vector<float>> c = store.LoadCoefficients(t.take);
    if (!c.ok()) return c.status();
    if (static_cast<int64_t>(c.value().size()) != t.frames * dims) {
      return Status::Error("take \"" + t.take + "\": coefficients do not match its frames");
    }
    if (rate_hz_ == 0 && rates.count(t.take)) rate_hz_ = rates[t.take];
    std::vector<bool> covered(t.frames, false);
    std::string emotion;
    for (const MotionNode* n : by_take[t.take]) {
      emotion = n->emotion;
      for (int64_t f = n->first_frame; f < std::min(t.frames, n->first_frame + n->frames); ++f)
        covered[f] = true;
    }
    auto& [sum, count] = rest_sums[emotion];
    sum.resize(dims, 0.0);
    for (int64_t f = 0; f < t.frames; ++f) {
      const float* row = &c.value()[f * dims];
      if (covered[f] || !AllFinite(row, dims)) continue;
      for (int d = 0; d < dims; ++d) sum[d] += row[d];
      ++count;
    }
    block_of[t.take] = static_cast<int>(blocks_.size());
    blocks_.push_back(std::move(c).value());
    AddPauseNodes(t.take, t.frames, by_take[t.take], covered);
  }
  std::vector<double> all(dims, 0.0);
  int64_t all_count = 0;
  for (const auto& [emotion, sc] : rest_sums) {
    if (sc.second == 0) continue;
    std::vector<float> mean(dims);
    for (int d = 0; d < dims; ++d) {
      mean[d] = static_cast<float>(sc.first[d] / sc.second);
      all[d] += sc.first[d];
    }
    all_count += sc.second;
    if (!emotion.empty()) rest_.by_emotion[emotion] = std::move(mean);
  }
  rest_.overall.assign(dims, 0.0f);
  if (all_count > 0) {
    for (int d = 0; d < dims; ++d) rest_.overall[d] = static_cast<float>(all[d] / all_count);
  }

  return Status::Ok();
}

void NodeLibrary::AddPauseNodes(const std::string& take,
                                int64_t frames,
                                std::vector<const MotionNode*> nodes,
                                const std::vector<bool>& covered) {
  if (nodes.empty()) return;  // a take without an alignment has no pauses to tell
  std::sort(nodes.begin(), nodes.end(), [](const MotionNode* a, const MotionNode* b) {
    return a->first_frame < b->first_frame;
  });
  const float* block = blocks_.back().data();
  const double rate = rate_hz_ > 0 ? rate_hz_ : 120;
  size_t next = 0;  // the first node starting at or after the run
  for (int64_t a = 0; a < frames;) {
    if (covered[a]) {
      ++a;
      continue;
    }
    int64_t b = a;
    while (b < frames && !covered[b]) ++b;
    while (next < nodes.size() && nodes[next]->first_frame < b) ++next;
    const MotionNode* before = next > 0 ? nodes[next - 1] : nullptr;
    const MotionNode* after =
        next < nodes.size() && nodes[next]->first_frame < frames ? nodes[next] : nullptr;
    // A pause between deleted nodes (a contaminated stretch of a take) is left out with them.
    const bool gone =
        (before == nullptr || before->deleted) && (after == nullptr || after->deleted);
    if (b - a >= kMinPauseFrames && !gone) {
      LibraryNode ln;
      MotionNode& n = ln.node;
      n.id = --last_pause_id_;
      n.take = take;
      n.sentence = nodes.front()->sentence;
      n.phone = "pau";
      n.prev_phone = before != nullptr ? before->phone : "pau";
      n.next_phone = after != nullptr ? after->phone : "pau";
      n.emotion = nodes.front()->emotion;
      n.first_frame = a;
      n.frames = b - a;
      n.start_s = static_cast<double>(a) / rate;
      n.end_s = static_cast<double>(b) / rate;
      n.pred = before != nullptr ? before->id : 0;
      n.succ = after != nullptr ? after->id : 0;
      ln.coefficients = block + a * dims_;
      nodes_.push_back(std::move(ln));
    }
    a = b;
  }
}

Status NodeLibrary::LoadNodes(store::Store& store,
                              const std::vector<MotionNode>& nodes,
                              const std::map<std::string, int>& block_of) {
  const int dims = dims_;
  for (const MotionNode& n : nodes) {
    LibraryNode ln;
    ln.node = n;
    if (n.origin == database::NodeOrigin::kCapture) {
      auto b = block_of.find(n.take);
      if (b == block_of.end()) continue;  // the model does not hold its take (yet)
      const std::vector<float>& block = blocks_[b->second];
      if ((n.first_frame + n.frames) * dims > static_cast<int64_t>(block.size())) continue;
      ln.coefficients = block.data() + n.first_frame * dims;
    } else {
      Result<store::DrawnFrames> drawn = store.LoadDrawnFrames(n.id);
      if (!drawn.ok()) return drawn.status();
      if (drawn.value().basis_version != basis_.version ||
          static_cast<int64_t>(drawn.value().coefficients.size()) != n.frames * dims) {
        continue;  // not projected into the current basis yet: the next rebuild does it
      }
      blocks_.push_back(std::move(drawn.value().coefficients));
      ln.coefficients = blocks_.back().data();
    }
    nodes_.push_back(std::move(ln));
  }
  return Status::Ok();
}

Result<std::shared_ptr<const NodeLibrary>> NodeLibrary::Build(Source source,
                                                              const LibraryOptions& options) {
  if (source.nodes.size() != source.coefficients.size()) {
    return Status::Error("a library source needs coefficients for every node");
  }
  if (source.rate_hz <= 0) return Status::Error("a library source needs a positive rate");
  std::shared_ptr<NodeLibrary> lib(new NodeLibrary());
  lib->basis_ = std::move(source.basis);
  lib->dims_ = lib->basis_.dims();
  lib->layout_ = std::move(source.layout);
  lib->rate_hz_ = source.rate_hz;
  lib->rest_ = std::move(source.rest);
  lib->generation_ = source.generation;
  if (lib->rest_.overall.empty()) lib->rest_.overall.assign(lib->dims_, 0.0f);
  lib->blocks_ = std::move(source.coefficients);
  for (size_t i = 0; i < source.nodes.size(); ++i) {
    const MotionNode& n = source.nodes[i];
    if (static_cast<int64_t>(lib->blocks_[i].size()) != n.frames * lib->dims_ || n.frames < 1) {
      return Status::Error("node " + std::to_string(n.id) + ": coefficients do not match " +
                           std::to_string(n.frames) + " frames of " + std::to_string(lib->dims_) +
                           " dimensions");
    }
    LibraryNode ln;
    ln.node = n;
    ln.coefficients = lib->blocks_[i].data();
    lib->nodes_.push_back(std::move(ln));
  }
  EFASE_RETURN_IF_ERROR(lib->Finish(options));
  return std::shared_ptr<const NodeLibrary>(std::move(lib));
}

Status NodeLibrary::Finish(const LibraryOptions& options) {
  if (options.signature_samples < 1) return Status::Error("signature_samples must be at least 1");
  if (dims_ < 1) return Status::Error("the PCA basis has no dimensions");
  samples_ = options.signature_samples;
  stride_ = static_cast<size_t>(samples_ * dims_ + 5 * dims_);
  const std::set<std::string> excluded(options.exclude_sentences.begin(),
                                       options.exclude_sentences.end());
  std::sort(nodes_.begin(), nodes_.end(), [](const LibraryNode& a, const LibraryNode& b) {
    return a.node.id < b.node.id;
  });
  ids_.resize(nodes_.size());
  for (int s = 0; s < size(); ++s) {
    ids_[s] = nodes_[s].node.id;
    if (s > 0 && ids_[s] == ids_[s - 1]) {
      return Status::Error("node id " + std::to_string(ids_[s]) + " appears twice");
    }
  }
  MeasureScales(excluded);
  MakeFeatures();
  return Status::Ok();
}

void NodeLibrary::MeasureScales(const std::set<std::string>& excluded) {
  // Scales: σ² is the variance the basis keeps; σ_v² the mean squared frame velocity.
  double variance = 0;
  for (int d = 0; d < dims_ && d < basis_.eigenvalues.size(); ++d)
    variance += basis_.eigenvalues[d];
  double velocity = 0;
  int64_t steps = 0;
  for (LibraryNode& n : nodes_) {
    const size_t values = static_cast<size_t>(n.node.frames) * dims_;
    const bool finite = AllFinite(n.coefficients, values);
    n.candidate = !n.node.deleted && finite && !excluded.count(n.node.sentence);
    if (!finite || n.node.phone == "pau") continue;  // the scales are the phones' own
    for (int64_t f = 1; f < n.node.frames; ++f) {
      const float* a = n.coefficients + (f - 1) * dims_;
      for (int d = 0; d < dims_; ++d) {
        const double v = (a[dims_ + d] - a[d]) * rate_hz_;
        velocity += v * v;
      }
      ++steps;
    }
  }
  if (!(variance > 0)) {
    // A basis without eigenvalues (a library built by hand): the coefficients' own spread.
    double sum = 0;
    int64_t count = 0;
    for (const LibraryNode& n : nodes_) {
      if (n.node.phone == "pau") continue;
      for (int64_t i = 0; i < n.node.frames * dims_; ++i) {
        if (std::isfinite(n.coefficients[i])) sum += double(n.coefficients[i]) * n.coefficients[i];
      }
      count += n.node.frames;
    }
    variance = count > 0 && sum > 0 ? sum / count : 1.0;
  }
  variance_ = variance;
  velocity_variance_ = steps > 0 && velocity > 0 ? velocity / steps : variance * rate_hz_;
}

void NodeLibrary::MakeFeatures() {
  owned_features_.assign(stride_ * nodes_.size(), 0.0f);
  features_ = owned_features_.data();
  by_phone_.clear();
  candidate_count_ = 0;
  const float sig_scale = static_cast<float>(1.0 / std::sqrt(samples_ * variance_));
  const float pos_scale = static_cast<float>(1.0 / std::sqrt(variance_));
  const float vel_scale = static_cast<float>(1.0 / std::sqrt(velocity_variance_));
  std::vector<double> times;
  for (int s = 0; s < size(); ++s) {
    LibraryNode& n = nodes_[s];
    n.predecessor = n.node.pred != 0 ? SlotOf(n.node.pred) : -1;
    n.prev_phone = PhoneIndex(n.node.prev_phone);
    n.next_phone = PhoneIndex(n.node.next_phone);
    if (n.candidate) {
      by_phone_[n.node.phone].push_back(s);
      if (n.node.phone != "pau") ++candidate_count_;
    }
    if (!AllFinite(n.coefficients, static_cast<size_t>(n.node.frames) * dims_)) continue;
    times.resize(n.node.frames);
    for (int64_t j = 0; j < n.node.frames; ++j)
      times[j] = database::RelativeTime(n.node, j, rate_hz_);
    float* sig = &owned_features_[Offset(s)];
    for (int k = 0; k < samples_; ++k) {
      SampleAt(n, times, (k + 0.5) / samples_, dims_, sig + k * dims_);
    }
    for (int i = 0; i < samples_ * dims_; ++i) sig[i] *= sig_scale;
    const int64_t f = n.node.frames;
    const float* c = n.coefficients;
    const float* c_last = c + (f - 1) * dims_;
    float* first = sig + samples_ * dims_;
    float* last = first + dims_;
    float* predicted = last + dims_;
    float* v_first = predicted + dims_;
    float* v_last = v_first + dims_;
    const float* c_before_last = f > 1 ? c_last - dims_ : c_last;
    const float* c_second = f > 1 ? c + dims_ : c;
    for (int d = 0; d < dims_; ++d) {
      first[d] = c[d] * pos_scale;
      last[d] = c_last[d] * pos_scale;
      predicted[d] = (2.0f * c_last[d] - c_before_last[d]) * pos_scale;
      v_first[d] = static_cast<float>((c_second[d] - c[d]) * rate_hz_) * vel_scale;
      v_last[d] = static_cast<float>((c_last[d] - c_before_last[d]) * rate_hz_) * vel_scale;
    }
  }
}

int NodeLibrary::SlotOf(int64_t id) const {
  auto it = std::lower_bound(ids_.begin(), ids_.end(), id);
  return it != ids_.end() && *it == id ? static_cast<int>(it - ids_.begin()) : -1;
}

const std::vector<int>& NodeLibrary::Candidates(std::string_view phone) const {
  auto it = by_phone_.find(std::string(phone));
  return it == by_phone_.end() ? kNone : it->second;
}

std::vector<std::string> NodeLibrary::Phones() const {
  std::vector<std::string> phones;
  for (const auto& [phone, slots] : by_phone_) {
    if (phone != "pau") phones.push_back(phone);
  }
  std::sort(phones.begin(), phones.end());
  return phones;
}

}  // namespace efase::synth

namespace efase::synth {

Result<std::shared_ptr<const NodeLibrary>> NodeLibrary::Weighted(
    std::shared_ptr<const NodeLibrary> base, const std::vector<double>& marker_weights) {
  if (base->base_ != nullptr) base = base->base_;  // weights apply to the frames as captured
  const int markers = base->layout_.size();
  if (static_cast<int>(marker_weights.size()) != markers) {
    return Status::Error("marker weights: " + std::to_string(marker_weights.size()) +
                         " weights for " + std::to_string(markers) + " markers");
  }
  for (const double w : marker_weights) {
    if (!std::isfinite(w) || w < 0) {
      return Status::Error("marker weights must be finite and not negative");
    }
  }
  const Eigen::MatrixXd& c = base->basis_.components;  // K × D
  const int k = base->dims_;
  if (c.rows() != k || c.cols() != 3 * markers || base->basis_.eigenvalues.size() < k) {
    return Status::Error("marker weights: the library's basis does not match its layout");
  }
  Eigen::VectorXd per_coordinate(c.cols());
  for (int i = 0; i < c.cols(); ++i) per_coordinate[i] = marker_weights[i / 3];
  Eigen::MatrixXd metric = c * per_coordinate.asDiagonal() * c.transpose();
  // The same mean squared distance over the model's spread as without weights.
  double kept = 0, weighted = 0;
  for (int i = 0; i < k; ++i) {
    kept += base->basis_.eigenvalues[i];
    weighted += metric(i, i) * base->basis_.eigenvalues[i];
  }
  if (!(weighted > 0) || !(kept > 0)) {
    return Status::Error("marker weights: the weighted markers do not move in the model");
  }
  metric *= kept / weighted;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(metric);
  const Eigen::MatrixXf t = (eigen.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() *
                             eigen.eigenvectors().transpose())
                                .cast<float>();

  auto out = std::shared_ptr<NodeLibrary>(new NodeLibrary());
  out->dims_ = base->dims_;
  out->samples_ = base->samples_;
  out->stride_ = base->stride_;
  out->rate_hz_ = base->rate_hz_;
  out->variance_ = base->variance_;
  out->velocity_variance_ = base->velocity_variance_;
  out->generation_ = base->generation_;
  out->candidate_count_ = base->candidate_count_;
  out->basis_ = base->basis_;
  out->layout_ = base->layout_;
  out->rest_ = base->rest_;
  out->nodes_ = base->nodes_;
  out->ids_ = base->ids_;
  out->by_phone_ = base->by_phone_;
  out->owned_features_.assign(base->stride_ * base->nodes_.size(), 0.0f);
  const int blocks = base->samples_ + 5;  // signature samples, first, last, predicted, v, v
  double velocity_before = 0, velocity_after = 0;
  for (int slot = 0; slot < base->size(); ++slot) {
    for (int b = 0; b < blocks; ++b) {
      const size_t at = base->Offset(slot) + static_cast<size_t>(b) * k;
      Eigen::Map<const Eigen::VectorXf> from(base->features_ + at, k);
      Eigen::Map<Eigen::VectorXf> to(&out->owned_features_[at], k);
      to = t * from;
      if (b >= blocks - 2 && from.allFinite() && base->nodes_[slot].node.phone != "pau") {
        velocity_before += from.squaredNorm();
        velocity_after += to.squaredNorm();
      }
    }
  }
  // Velocities keep their own mean square too: the lips move faster than the brows, so the
  // positions' scale would weigh the velocity term more than it was.
  if (velocity_after > 0 && velocity_before > 0) {
    const auto scale = static_cast<float>(std::sqrt(velocity_before / velocity_after));
    for (int slot = 0; slot < base->size(); ++slot) {
      float* v = &out->owned_features_[base->Offset(slot) + static_cast<size_t>(blocks - 2) * k];
      for (int i = 0; i < 2 * k; ++i) v[i] *= scale;
    }
  }
  out->features_ = out->owned_features_.data();
  out->base_ = std::move(base);
  return std::shared_ptr<const NodeLibrary>(out);
}

}  // namespace efase::synth
