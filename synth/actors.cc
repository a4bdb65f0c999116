#include "synth/actors.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>

#include <Eigen/Dense>

#include "base/text.h"

namespace efase::synth {
namespace {

using Vec3 = Eigen::Vector3d;

Vec3 At(const std::vector<float>& face, int k) {
  return Vec3(face[3 * k], face[3 * k + 1], face[3 * k + 2]);
}

// The root-mean-square distance of a face's markers from their centroid.
double Size(const std::vector<float>& face, int markers) {
  Vec3 centre = Vec3::Zero();
  for (int k = 0; k < markers; ++k) centre += At(face, k);
  centre /= markers;
  double sum = 0;
  for (int k = 0; k < markers; ++k) sum += (At(face, k) - centre).squaredNorm();
  return std::sqrt(sum / markers);
}

// Marker k's map: the offsets to its nearest markers on `from` onto the same offsets on `to`.
std::array<double, 9> FitMap(const std::vector<float>& from,
                             const std::vector<float>& to,
                             int k,
                             double ratio,
                             const RetargetOptions& options) {
  const int markers = static_cast<int>(from.size() / 3);
  std::vector<int> order(markers);
  std::iota(order.begin(), order.end(), 0);
  std::vector<double> distance(markers);
  for (int j = 0; j < markers; ++j) distance[j] = (At(from, j) - At(from, k)).squaredNorm();
  std::partial_sort(
      order.begin(), order.begin() + options.neighbours + 1, order.end(), [&](int a, int b) {
        return distance[a] < distance[b];
      });
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero(), b = Eigen::Matrix3d::Zero();
  for (int i = 0; i <= options.neighbours; ++i) {
    const int j = order[i];
    if (j == k) continue;
    const Vec3 a = At(from, j) - At(from, k);
    m += a * a.transpose();
    b += (At(to, j) - At(to, k)) * a.transpose();
  }
  const double hold = options.stiffness * m.trace() / 3 + 1e-9;
  m += hold * Eigen::Matrix3d::Identity();
  b += hold * ratio * Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d map = b * m.inverse();
  std::array<double, 9> out;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out[3 * r + c] = map(r, c);
  }
  return out;
}

}  // namespace

Status RetargetOptions::Check() const {
  if (neighbours < 3) return Status::Error("retargeting needs at least 3 neighbours a marker");
  if (!(stiffness >= 0) || !std::isfinite(stiffness)) {
    return Status::Error("retargeting stiffness must be finite and not negative");
  }
  return Status::Ok();
}

Result<FaceRetarget> FaceRetarget::Create(const std::vector<float>& from,
                                          const std::vector<float>& to,
                                          const RetargetOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  if (from.size() != to.size() || from.size() % 3 != 0) {
    return Status::Error("retargeting: the two faces have different markers");
  }
  const int markers = static_cast<int>(from.size() / 3);
  if (markers < options.neighbours + 1) {
    return Status::Error("retargeting: " + std::to_string(markers) + " markers are too few for " +
                         std::to_string(options.neighbours) + " neighbours each");
  }
  for (size_t i = 0; i < from.size(); ++i) {
    if (!std::isfinite(from[i]) || !std::isfinite(to[i])) {
      return Status::Error("retargeting: a neutral face has a missing marker");
    }
  }
  FaceRetarget r;
  r.from_ = from;
  r.to_ = to;
  r.maps_.assign(markers, {1, 0, 0, 0, 1, 0, 0, 0, 1});
  if (from == to) return r;  // onto its own face: every map is exactly the identity
  const double size = Size(from, markers);
  if (!(size > 0)) return Status::Error("retargeting: a neutral face has no extent");
  const double ratio = Size(to, markers) / size;
  for (int k = 0; k < markers; ++k) r.maps_[k] = FitMap(from, to, k, ratio, options);
  return r;
}

void FaceRetarget::Apply(const float* frame, float* out) const {
  for (int k = 0; k < markers(); ++k) {
    const float* x = frame + 3 * k;
    if (!std::isfinite(x[0]) || !std::isfinite(x[1]) || !std::isfinite(x[2])) {
      out[3 * k] = out[3 * k + 1] = out[3 * k + 2] = std::nanf("");
      continue;
    }
    double d[3];
    for (int c = 0; c < 3; ++c) d[c] = double{x[c]} - double{from_[3 * k + c]};  // exact
    const std::array<double, 9>& j = maps_[k];
    for (int r = 0; r < 3; ++r) {
      out[3 * k + r] = static_cast<float>(to_[3 * k + r] + j[3 * r] * d[0] + j[3 * r + 1] * d[1] +
                                          j[3 * r + 2] * d[2]);
    }
  }
}

std::vector<float> NeutralFace(const NodeLibrary& library) {
  const RestPoses& rest = library.rest();
  auto neutral = rest.by_emotion.find("neutral");
  const std::vector<float>& pose =
      neutral != rest.by_emotion.end() ? neutral->second : rest.overall;
  std::vector<float> c(static_cast<size_t>(library.dims()), 0.0f);
  std::copy_n(pose.begin(), std::min(pose.size(), c.size()), c.begin());
  std::vector<float> face;
  database::Reconstruct(library.basis(), c.data(), 1, face);
  return face;
}

Result<std::vector<std::string>> ModelActors(store::Store& store) {
  Result<store::ModelState> model = store.LoadModel();
  if (!model.ok()) return model.status();
  Result<std::vector<store::TakeSummary>> takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  std::set<std::string> in_model;
  for (const store::ModelTake& t : model->takes) in_model.insert(t.take);
  std::set<std::string> actors;
  for (const store::TakeSummary& t : takes.value()) {
    if (in_model.count(t.meta.id) && !t.meta.actor.empty()) actors.insert(t.meta.actor);
  }
  return std::vector<std::string>(actors.begin(), actors.end());
}

namespace {

// The other actors `choice` asks for, checked against the database's.
Result<std::vector<std::string>> OthersOf(const ActorChoice& choice,
                                          const std::vector<std::string>& actors) {
  std::vector<std::string> others;
  for (const std::string& a : choice.others.empty() ? actors : choice.others) {
    EFASE_RETURN_IF_ERROR(CheckActor(a, actors));
    if (a == choice.actor) {
      if (!choice.others.empty()) {
        return Status::Error("actor \"" + a + "\" is the target: the others are other actors");
      }
      continue;
    }
    if (std::find(others.begin(), others.end(), a) == others.end()) others.push_back(a);
  }
  if (others.empty()) return Status::Error("no other actor to combine with " + choice.actor);
  return others;
}

}  // namespace

Status CheckActor(const std::string& actor, const std::vector<std::string>& actors) {
  if (actor.empty() || std::find(actors.begin(), actors.end(), actor) != actors.end())
    return Status::Ok();
  return Status::Error("actor \"" + actor + "\": the motion database has no such actor" +
                       (actors.empty() ? "" : " (its actors: " + Join(actors, ", ") + ")"));
}

Status ParseLibraryKind(const std::string& name, ActorChoice& choice) {
  if (name != "own" && name != "combined" && name != "others") {
    return Status::Error(name + ": expected own, combined or others");
  }
  choice.combined = name != "own";
  choice.own = name != "others";
  return Status::Ok();
}

Result<ActorLibrary> LoadActorLibrary(store::Store& store,
                                      const ActorChoice& choice,
                                      const LibraryOptions& options) {
  Result<std::vector<std::string>> actors = ModelActors(store);
  if (!actors.ok()) return actors.status();
  ActorLibrary out;
  out.actors = actors.value();
  EFASE_RETURN_IF_ERROR(CheckActor(choice.actor, out.actors));
  LibraryOptions own = options;
  own.exclude_sentences.insert(
      own.exclude_sentences.end(), choice.exclude_own.begin(), choice.exclude_own.end());
  if (out.actors.size() <= 1) {
    if (choice.combined) {
      return Status::Error("the motion database holds one actor: there are no others to combine");
    }
    Result<std::shared_ptr<const NodeLibrary>> lib = NodeLibrary::Load(store, own);
    if (!lib.ok()) return lib.status();
    out.actor = out.actors.empty() ? "" : out.actors.front();
    out.library = out.own_library = lib.value();
    out.own_candidates = out.library->candidates();
    return out;
  }
  if (choice.actor.empty()) {
    return Status::Error("the motion database holds " + std::to_string(out.actors.size()) +
                         " actors (" + Join(out.actors, ", ") +
                         "): choose the one to synthesize with --actor");
  }
  out.actor = choice.actor;
  out.own = choice.own;
  own.actors = {choice.actor};
  Result<std::shared_ptr<const NodeLibrary>> target = NodeLibrary::Load(store, own);
  if (!target.ok()) return target.status();
  out.own_candidates = target.value()->candidates();
  out.own_library = target.value();
  if (!choice.combined) {
    out.library = target.value();
    return out;
  }
  Result<std::vector<std::string>> others = OthersOf(choice, out.actors);
  if (!others.ok()) return others.status();
  out.others = others.value();
  std::vector<std::shared_ptr<const NodeLibrary>> libraries;
  for (const std::string& a : out.others) {
    LibraryOptions theirs = options;
    theirs.actors = {a};
    Result<std::shared_ptr<const NodeLibrary>> lib = NodeLibrary::Load(store, theirs);
    if (!lib.ok()) return lib.status();
    libraries.push_back(lib.value());
  }
  Result<std::shared_ptr<const NodeLibrary>> combined =
      CombineLibraries(target.value(), libraries, choice.own, choice.retarget);
  if (!combined.ok()) return combined.status();
  out.library = combined.value();
  return out;
}

namespace {

// Whether `n` belongs in a combined library: a candidate, or a deleted node (a kept node's
// predecessor may be one). Nodes its source left out by sentence stay out.
bool Carried(const LibraryNode& n) { return n.candidate || n.node.deleted; }

}  // namespace

Result<std::shared_ptr<const NodeLibrary>> CombineLibraries(
    const std::shared_ptr<const NodeLibrary>& target,
    const std::vector<std::shared_ptr<const NodeLibrary>>& others,
    bool own,
    const RetargetOptions& options) {
  const NodeLibrary& t = *target;
  const int dims = t.dims();
  const PcaBasis& basis = t.basis();
  NodeLibrary::Source source;
  source.basis = basis;
  source.layout = t.layout();
  source.rate_hz = t.rate_hz();
  source.rest = t.rest();
  source.generation = t.generation();
  // The target's pause nodes keep their ids (a constraint names them); the others' are numbered
  // on below them.
  int64_t pause_id = 0;
  for (int s = 0; s < t.size(); ++s) pause_id = std::min(pause_id, t.node(s).node.id);
  auto add = [&](const LibraryNode& ln, std::vector<float> coefficients, bool renumber) {
    source.nodes.push_back(ln.node);
    if (renumber && ln.node.phone == "pau") source.nodes.back().id = --pause_id;
    source.coefficients.push_back(std::move(coefficients));
  };
  for (int s = 0; s < t.size(); ++s) {
    const LibraryNode& ln = t.node(s);
    // Drawn nodes belong to no actor: they stay in the others' library too.
    if (!Carried(ln) || (!own && ln.node.origin != database::NodeOrigin::kDrawn)) continue;
    add(ln, std::vector<float>(ln.coefficients, ln.coefficients + ln.node.frames * dims), false);
  }
  const std::vector<float> neutral = NeutralFace(t);
  const Eigen::MatrixXf components = basis.components.cast<float>();  // K × D
  const Eigen::VectorXf mean = basis.mean.cast<float>();
  Eigen::VectorXf x(mean.size());
  for (const std::shared_ptr<const NodeLibrary>& other : others) {
    const NodeLibrary& o = *other;
    if (o.dims() != dims || o.basis().version != basis.version ||
        o.layout().names != t.layout().names) {
      return Status::Error("libraries of different models cannot be combined");
    }
    Result<FaceRetarget> retarget = FaceRetarget::Create(NeutralFace(o), neutral, options);
    if (!retarget.ok()) return retarget.status();
    // Frames out of the basis (the same for every library of one model), retargeted, and back.
    for (int s = 0; s < o.size(); ++s) {
      const LibraryNode& ln = o.node(s);
      if (!Carried(ln) || ln.node.origin == database::NodeOrigin::kDrawn) continue;
      std::vector<float> c(static_cast<size_t>(ln.node.frames) * dims);
      for (int64_t f = 0; f < ln.node.frames; ++f) {
        Eigen::Map<const Eigen::VectorXf> from(ln.coefficients + f * dims, dims);
        x = mean + components.transpose() * from;
        retarget->Apply(x.data(), x.data());
        Eigen::Map<Eigen::VectorXf>(c.data() + f * dims, dims) = components * (x - mean);
      }
      add(ln, std::move(c), true);
    }
  }
  if (source.nodes.empty()) return Status::Error("the combined library has no nodes");
  return NodeLibrary::Build(std::move(source));
}

}  // namespace efase::synth
