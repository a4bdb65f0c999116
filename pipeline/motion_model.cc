#include "pipeline/motion_model.h"

#include <algorithm>
#include <cmath>

namespace efase::pipeline {
namespace {

Status NoMap(const std::string& phone) {
  return Status::Error("/" + phone + "/ has no phoneme-Isomap (too few frames, or the model is " +
                       "not built yet: efase db rebuild)");
}

// `count` points evenly spaced along the polyline by arc length.
std::vector<std::array<double, 2>> Resample(const std::vector<std::array<double, 2>>& line,
                                            int64_t count) {
  std::vector<double> at(line.size(), 0);
  for (size_t i = 1; i < line.size(); ++i) {
    at[i] = at[i - 1] + std::hypot(line[i][0] - line[i - 1][0], line[i][1] - line[i - 1][1]);
  }
  std::vector<std::array<double, 2>> out;
  size_t segment = 0;
  for (int64_t k = 0; k < count; ++k) {
    const double s = count == 1 ? 0 : at.back() * static_cast<double>(k) / (count - 1);
    while (segment + 2 < line.size() && at[segment + 1] < s) ++segment;
    if (line.size() == 1 || at[segment + 1] <= at[segment]) {
      out.push_back(line[std::min(segment, line.size() - 1)]);
      continue;
    }
    const double t = std::clamp((s - at[segment]) / (at[segment + 1] - at[segment]), 0.0, 1.0);
    out.push_back({line[segment][0] + t * (line[segment + 1][0] - line[segment][0]),
                   line[segment][1] + t * (line[segment + 1][1] - line[segment][1])});
  }
  return out;
}

}  // namespace

MapPicker::MapPicker(store::Store& store, store::PhonemeMap map)
    : store_(store), map_(std::move(map)) {
  locator_ = std::make_unique<database::PointLocator>(map_.coordinates, map_.triangles);
}

MapPicker::~MapPicker() = default;

Result<std::unique_ptr<MapPicker>> MapPicker::Load(store::Store& store, const std::string& phone) {
  Result<std::optional<store::PhonemeMap>> map = store.LoadMap(phone, false);
  if (!map.ok()) return map.status();
  if (!map->has_value()) return NoMap(phone);
  return FromMap(store, std::move(**map));
}

Result<std::unique_ptr<MapPicker>> MapPicker::FromMap(store::Store& store,
                                                      store::PhonemeMap map,
                                                      std::vector<database::MotionNode> extra) {
  const std::string phone = map.phone;
  Result<std::optional<devices::MarkerLayout>> layout = store.Layout();
  if (!layout.ok()) return layout.status();
  Result<store::ModelState> state = store.LoadModel();
  if (!state.ok()) return state.status();
  if (!layout->has_value() || !state->pca || !state->pca->basis) return NoMap(phone);
  std::unique_ptr<MapPicker> picker(new MapPicker(store, std::move(map)));
  MapPicker& p = *picker;
  p.dims_ = state->pca->basis->dims();
  p.markers_ = (*layout)->size();
  Result<std::vector<database::MotionNode>> nodes = store.ListNodes(phone);
  if (!nodes.ok()) return nodes.status();
  for (database::MotionNode& n : *nodes) p.nodes_.emplace(n.id, std::move(n));
  for (database::MotionNode& n : extra) p.nodes_.emplace(n.id, std::move(n));
  const size_t points = static_cast<size_t>(p.map_.points());
  std::unordered_map<std::string, int32_t> source_of;
  p.point_source_.assign(points, -1);
  for (size_t i = 0; i < points; ++i) {
    auto n = p.nodes_.find(p.map_.nodes[i]);
    if (n == p.nodes_.end()) continue;
    const bool drawn = n->second.origin == database::NodeOrigin::kDrawn;
    const std::string key = drawn ? "#" + std::to_string(n->first) : n->second.take;
    auto [it, added] = source_of.emplace(key, static_cast<int32_t>(p.sources_.size()));
    if (added) {
      p.sources_.push_back(key);
      p.source_points_.emplace_back();
    }
    p.point_source_[i] = it->second;
    p.source_points_[it->second].push_back(static_cast<int32_t>(i));
  }
  p.source_loaded_.assign(p.sources_.size(), 0);
  // Not initialized: pages are touched only as sources load.
  p.coefficients_.reset(new float[points * p.dims_]);
  p.markers_xyz_.reset(new float[points * p.markers_ * 3]);
  return picker;
}

Status MapPicker::LoadSource(int32_t source) {
  const std::string& key = sources_[source];
  std::vector<float> coefficients;
  FloatBuffer markers;
  if (key[0] == '#') {
    Result<store::DrawnFrames> d = store_.LoadDrawnFrames(std::stoll(key.substr(1)));
    if (!d.ok()) return d.status();
    coefficients = std::move(d->coefficients);
    markers = std::move(d->markers);
  } else {
    Result<std::vector<float>> c = store_.LoadCoefficients(key);
    if (!c.ok()) return c.status();
    coefficients = std::move(*c);
    store::LoadParts parts;
    parts.raw = parts.poses = parts.attachments = false;
    Result<store::TakeRecord> take = store_.LoadTake(key, parts);
    if (!take.ok()) return take.status();
    markers = std::move(take->clean);
  }
  const size_t values = static_cast<size_t>(markers_) * 3;
  for (int32_t point : source_points_[source]) {
    const int32_t frame = map_.frames[point];
    const size_t c_at = static_cast<size_t>(frame) * dims_;
    const size_t m_at = static_cast<size_t>(frame) * values;
    if (frame < 0 || c_at + dims_ > coefficients.size() || m_at + values > markers.size()) {
      return Status::Error("the map of /" + map_.phone + "/ names frame " + std::to_string(frame) +
                           " of node " + std::to_string(map_.nodes[point]) +
                           ", which its take does not have; rebuild");
    }
    std::copy_n(coefficients.data() + c_at, dims_, coefficients_.get() + point * dims_);
    std::copy_n(markers.data() + m_at, values, markers_xyz_.get() + point * values);
  }
  source_loaded_[source] = 1;
  return Status::Ok();
}

Status MapPicker::Vertex(int32_t point, const float*& coefficients, const float*& markers) {
  const int32_t source = point_source_[point];
  if (source < 0) {
    return Status::Error("the map of /" + map_.phone + "/ names motion node " +
                         std::to_string(map_.nodes[point]) +
                         ", which is gone; rebuild (efase db rebuild)");
  }
  if (!source_loaded_[source]) EFASE_RETURN_IF_ERROR(LoadSource(source));
  coefficients = coefficients_.get() + static_cast<size_t>(point) * dims_;
  markers = markers_xyz_.get() + static_cast<size_t>(point) * markers_ * 3;
  return Status::Ok();
}

Result<PickedFrame> MapPicker::Pick(double x, double y) {
  if (!std::isfinite(x) || !std::isfinite(y)) {
    return Status::Error("a picked point needs finite coordinates");
  }
  PickedFrame out;
  out.pick = locator_->Locate(x, y);
  out.coefficients.assign(dims_, 0.0f);
  out.markers.assign(static_cast<size_t>(markers_) * 3, 0.0f);
  for (int k = 0; k < 3; ++k) {
    const double w = out.pick.weights[k];
    if (out.pick.triangle < 0 && k > 0) break;
    const int32_t v = out.pick.vertices[k];
    if (v < 0 || v >= map_.points()) break;
    out.nodes[k] = map_.nodes[v];
    out.frames[k] = map_.frames[v];
    const float* c = nullptr;
    const float* m = nullptr;
    EFASE_RETURN_IF_ERROR(Vertex(v, c, m));
    for (int i = 0; i < dims_; ++i) out.coefficients[i] += static_cast<float>(w * c[i]);
    for (int i = 0; i < 3 * markers_; ++i) out.markers[i] += static_cast<float>(w * m[i]);
  }
  return out;
}

Result<int64_t> DrawNode(store::Store& store, const DrawnNodeSpec& spec) {
  Result<devices::Emotion> emotion = devices::ParseEmotion(spec.emotion);
  if (!emotion.ok()) return emotion.status().WithContext("a drawn node's emotion");
  if (spec.trajectory.empty()) return Status::Error("a drawn node needs at least one point");
  Result<std::vector<store::TakeSummary>> takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  const double rate = takes->empty() ? 120.0 : takes->front().meta.rate_hz;
  const int64_t frames = std::llround(spec.duration_s * rate);
  if (!(spec.duration_s > 0) || frames < 1) {
    return Status::Error("a drawn node of " + std::to_string(spec.duration_s) +
                         " s is shorter than one frame at " + std::to_string(rate) + " Hz");
  }
  Result<std::unique_ptr<MapPicker>> picker = MapPicker::Load(store, spec.phone);
  if (!picker.ok()) return picker.status();
  Result<store::ModelState> state = store.LoadModel();
  if (!state.ok()) return state.status();
  store::DrawnFrames drawn;
  drawn.rate_hz = rate;
  drawn.trajectory.resize(frames, 2);
  drawn.basis_version = state->pca->basis->version;
  const auto points = Resample(spec.trajectory, frames);
  for (int64_t j = 0; j < frames; ++j) {
    Result<PickedFrame> f = (*picker)->Pick(points[j][0], points[j][1]);
    if (!f.ok()) return f.status();
    drawn.trajectory.row(j) << f->pick.x, f->pick.y;
    drawn.markers.insert(drawn.markers.end(), f->markers.begin(), f->markers.end());
    drawn.coefficients.insert(
        drawn.coefficients.end(), f->coefficients.begin(), f->coefficients.end());
  }
  Result<int64_t> id = store.ReserveNodeIds(1);
  if (!id.ok()) return id.status();
  database::MotionNode node;
  node.id = *id;
  node.origin = database::NodeOrigin::kDrawn;
  node.phone = spec.phone;
  node.prev_phone = spec.prev_phone;
  node.next_phone = spec.next_phone;
  node.emotion = std::string(devices::EmotionName(*emotion));
  node.frames = frames;
  node.end_s = static_cast<double>(frames) / rate;
  drawn.node = node.id;
  EFASE_RETURN_IF_ERROR(store.InsertDrawnNode(node, drawn, spec.author, spec.note));
  return node.id;
}

Result<std::vector<ClusterRow>> ExportCluster(store::Store& store, const std::string& phone) {
  Result<std::unique_ptr<MapPicker>> picker = MapPicker::Load(store, phone);
  if (!picker.ok()) return picker.status();
  const store::PhonemeMap& map = (*picker)->map();
  Result<std::vector<database::MotionNode>> nodes = store.ListNodes(phone);
  if (!nodes.ok()) return nodes.status();
  std::unordered_map<int64_t, const database::MotionNode*> by_id;
  for (const database::MotionNode& n : *nodes) by_id.emplace(n.id, &n);
  Result<std::vector<store::TakeSummary>> takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  std::unordered_map<std::string, double> rate;
  for (const store::TakeSummary& t : *takes) rate.emplace(t.meta.id, t.meta.rate_hz);
  Result<store::ModelState> state = store.LoadModel();
  if (!state.ok()) return state.status();
  const int dims = state->pca->basis->dims();
  std::unordered_map<std::string, std::vector<float>> coefficients;
  std::vector<ClusterRow> rows;
  rows.reserve(map.nodes.size());
  for (size_t i = 0; i < map.nodes.size(); ++i) {
    auto n = by_id.find(map.nodes[i]);
    if (n == by_id.end()) return Status::Error("the map of /" + phone + "/ is stale; rebuild");
    const database::MotionNode& node = *n->second;
    const bool drawn = node.origin == database::NodeOrigin::kDrawn;
    const std::string key = drawn ? "#" + std::to_string(node.id) : node.take;
    auto c = coefficients.find(key);
    if (c == coefficients.end()) {
      std::vector<float> values;
      if (drawn) {
        Result<store::DrawnFrames> d = store.LoadDrawnFrames(node.id);
        if (!d.ok()) return d.status();
        values = std::move(d->coefficients);
      } else {
        Result<std::vector<float>> v = store.LoadCoefficients(node.take);
        if (!v.ok()) return v.status();
        values = std::move(*v);
      }
      c = coefficients.emplace(key, std::move(values)).first;
    }
    ClusterRow& row = rows.emplace_back();
    row.node = node.id;
    row.emotion = node.emotion;
    const int64_t j = drawn ? map.frames[i] : map.frames[i] - node.first_frame;
    row.rel_time =
        drawn ? static_cast<double>(j) / static_cast<double>(node.frames)
              : database::RelativeTime(node, j, rate.count(node.take) ? rate.at(node.take) : 120.0);
    const float* v = c->second.data() + static_cast<size_t>(map.frames[i]) * dims;
    row.coefficients.assign(v, v + dims);
    row.x = map.coordinates(static_cast<Eigen::Index>(i), 0);
    row.y = map.coordinates(static_cast<Eigen::Index>(i), 1);
  }
  return rows;
}

}  // namespace efase::pipeline
