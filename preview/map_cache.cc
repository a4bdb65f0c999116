#include "preview/map_cache.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "database/map_image.h"

#include "pipeline/actor_maps.h"
#include "pipeline/reports.h"

namespace efase::preview {
namespace {

using nlohmann::json;

// A coordinate rounded to `scale`'s decimal places (a power of ten): divided back by the exact
// power, the nearest double to the decimal, which the JSON text writes short.
double Rounded(double v, double scale) { return std::round(v * scale) / scale; }

}  // namespace

Result<std::shared_ptr<MapEntry>> MapEntry::Load(const std::string& db, const std::string& phone) {
  std::shared_ptr<MapEntry> entry(new MapEntry());
  Result<std::unique_ptr<store::Store>> store = store::Store::Open(db);
  if (!store.ok()) return store.status();
  entry->store_ = std::move(store).value();
  Result<std::unique_ptr<pipeline::MapPicker>> picker =
      pipeline::MapPicker::Load(*entry->store_, phone);
  if (!picker.ok()) return picker.status();
  entry->picker_ = std::move(picker).value();
  EFASE_RETURN_IF_ERROR(entry->Finish(phone, ""));
  return entry;
}

Result<std::shared_ptr<MapEntry>> MapEntry::FromMade(const std::string& db,
                                                     Made made,
                                                     const std::string& actor) {
  std::shared_ptr<MapEntry> entry(new MapEntry());
  Result<std::unique_ptr<store::Store>> store = store::Store::Open(db);
  if (!store.ok()) return store.status();
  entry->store_ = std::move(store).value();
  const std::string phone = made.map.phone;
  Result<std::unique_ptr<pipeline::MapPicker>> picker =
      pipeline::MapPicker::FromMap(*entry->store_, std::move(made.map), std::move(made.nodes));
  if (!picker.ok()) return picker.status();
  entry->picker_ = std::move(picker).value();
  EFASE_RETURN_IF_ERROR(entry->Finish(phone, actor));
  return entry;
}

std::vector<uint64_t> MapEntry::Keys() const {
  const store::PhonemeMap& m = picker_->map();
  std::vector<uint64_t> keys(static_cast<size_t>(m.points()), ~uint64_t{0});
  for (int32_t i = 0; i < m.points(); ++i) {
    auto n = picker_->nodes().find(m.nodes[i]);
    if (n != picker_->nodes().end() && !n->second.take.empty()) {
      keys[i] = pipeline::FrameKey(n->second.take, m.frames[i]);
    }
  }
  return keys;
}

Status MapEntry::Finish(const std::string& phone, const std::string& actor) {
  phone_ = phone;
  actor_ = actor;
  version_ = picker_->map().version;
  Result<std::optional<devices::MarkerLayout>> layout = store_->Layout();
  if (!layout.ok()) return layout.status();
  MakeJson(*layout ? (*layout)->names : std::vector<std::string>());
  return Status::Ok();
}

void MapEntry::MakeJson(const std::vector<std::string>& markers) {
  const store::PhonemeMap& map = picker_->map();
  const database::MapView& v = map.view;
  // A ten-thousandth of the view's extent, or finer: enough for any picture.
  const double extent = std::max(v.x1 - v.x0, v.y1 - v.y0);
  const double step = std::pow(10.0, std::floor(std::log10(extent > 0 ? extent * 1e-4 : 1e-4)));
  const double scale = 1.0 / step >= 1 ? std::round(1.0 / step) : 1.0 / step;
  json x = json::array(), y = json::array(), node = json::array(), frame = json::array();
  json nodes = json::array();
  std::unordered_map<int64_t, int> index;
  for (int32_t i = 0; i < map.points(); ++i) {
    const int64_t id = map.nodes[i];
    auto it = index.find(id);
    if (it == index.end()) {
      it = index.emplace(id, static_cast<int>(nodes.size())).first;
      auto n = picker_->nodes().find(id);
      json j = n == picker_->nodes().end() ? json{{"id", id}, {"deleted", true}, {"gone", true}}
                                           : pipeline::NodeJson(n->second);
      j["first_point"] = i;
      j["point_count"] = 0;
      nodes.push_back(std::move(j));
      points_of_[id] = {i, 0};
    }
    json& n = nodes[it->second];
    n["point_count"] = n["point_count"].get<int>() + 1;
    ++points_of_[id].second;
    const bool captured = n.value("origin", "") == "capture";
    const int64_t first = captured ? n["first_frame"].get<int64_t>() : 0;
    x.push_back(Rounded(map.coordinates(i, 0), scale));
    y.push_back(Rounded(map.coordinates(i, 1), scale));
    node.push_back(it->second);
    frame.push_back(map.frames[i] - first);
  }
  json out = {
      {"phone", map.phone},
      {"actor", actor_.empty() ? json(nullptr) : json(actor_)},
      {"version", map.version},
      {"built", map.built},
      {"method", database::IsomapMethodName(map.isomap.method)},
      {"points", map.points()},
      {"isomap_emotion_accuracy",
       std::isfinite(map.isomap_emotion_accuracy) ? json(map.isomap_emotion_accuracy)
                                                  : json(nullptr)},
      {"pca_emotion_accuracy",
       std::isfinite(map.pca_emotion_accuracy) ? json(map.pca_emotion_accuracy) : json(nullptr)},
      {"view",
       {{"x0", v.x0},
        {"y0", v.y0},
        {"x1", v.x1},
        {"y1", v.y1},
        {"width", v.width},
        {"height", v.height}}},
      {"markers", markers},
      {"x", std::move(x)},
      {"y", std::move(y)},
      {"node", std::move(node)},
      {"frame", std::move(frame)},
      {"nodes", std::move(nodes)}};
  json_ = out.dump();
}

Result<std::string> MapEntry::Png(int width) {
  std::lock_guard lock(mu_);
  if (auto it = pngs_.find(width); it != pngs_.end()) return it->second;
  const store::PhonemeMap& map = picker_->map();
  database::MapPoints points;
  std::vector<int> kept;
  for (int32_t i = 0; i < map.points(); ++i) {
    auto n = picker_->nodes().find(map.nodes[i]);
    if (n == picker_->nodes().end() || n->second.deleted) continue;
    kept.push_back(i);
    points.node.push_back(map.nodes[i]);
    points.emotion.push_back(database::EmotionIndex(n->second.emotion));
  }
  points.coordinates.resize(static_cast<Eigen::Index>(kept.size()), 2);
  for (size_t k = 0; k < kept.size(); ++k) {
    points.coordinates.row(static_cast<Eigen::Index>(k)) = map.coordinates.row(kept[k]);
  }
  database::MapView view = map.view;
  view.width = width;
  view.height = std::max(
      1,
      static_cast<int>(std::lround(1.0 * width * map.view.height / std::max(1, map.view.width))));
  database::MapImageOptions options;
  options.trajectories = false;
  options.legend = false;
  options.sigma_px = 2.5 * width / std::max(1, map.view.width);
  Result<std::vector<uint8_t>> png = database::RenderMapPng(points, view, options);
  if (!png.ok()) return png.status();
  if (pngs_.size() >= 3) pngs_.erase(pngs_.begin());
  return pngs_.emplace(width, std::string(png->begin(), png->end())).first->second;
}

Result<pipeline::PickedFrame> MapEntry::Pick(double x, double y) {
  std::lock_guard lock(mu_);
  return picker_->Pick(x, y);
}

std::optional<std::array<double, 2>> MapEntry::Where(int64_t node, int frame) const {
  auto it = points_of_.find(node);
  if (it == points_of_.end()) return std::nullopt;
  const store::PhonemeMap& map = picker_->map();
  auto n = picker_->nodes().find(node);
  const int64_t first =
      n != picker_->nodes().end() && n->second.origin == database::NodeOrigin::kCapture
          ? n->second.first_frame
          : 0;
  int32_t best = it->second.first;
  int64_t best_distance = std::numeric_limits<int64_t>::max();
  for (int32_t i = it->second.first; i < it->second.first + it->second.second; ++i) {
    const int64_t d = std::llabs(map.frames[i] - first - frame);
    if (d < best_distance) {
      best_distance = d;
      best = i;
    }
  }
  return std::array<double, 2>{map.coordinates(best, 0), map.coordinates(best, 1)};
}

Result<std::shared_ptr<MapEntry>> MapCache::Get(const std::string& phone,
                                                const std::string& actor,
                                                const MakeMap& make) {
  std::lock_guard lock(mu_);
  if (!probe_) {
    Result<std::unique_ptr<store::Store>> store = store::Store::Open(db_);
    if (!store.ok()) return store.status();
    probe_ = std::move(store).value();
  }
  // An actor's own map of a phone, made here (pipeline/actor_maps.h).
  const MakeMap actor_map = [&](const store::PhonemeMap* previous,
                                const std::vector<uint64_t>& keys) -> Result<MapEntry::Made> {
    Result<store::PhonemeMap> map = pipeline::ActorMap(*probe_, phone, actor, {}, previous, keys);
    if (!map.ok()) return map.status();
    return MapEntry::Made{std::move(map).value(), {}};
  };
  const MakeMap& maker = make || actor.empty() ? make : actor_map;
  int64_t version = -1;
  if (!maker) {
    Result<std::vector<store::PhonemeMapSummary>> maps = probe_->ListMaps();
    if (!maps.ok()) return maps.status();
    for (const store::PhonemeMapSummary& m : *maps) {
      if (m.phone == phone) version = m.version;
    }
  } else {
    Result<int64_t> generation = probe_->ModelGeneration();  // an actor's map is of the model now
    if (!generation.ok()) return generation.status();
    version = *generation;
  }
  auto it = std::find_if(entries_.begin(), entries_.end(), [&](const auto& e) {
    return e->phone() == phone && e->actor() == actor;
  });
  // A map made here again keeps the orientation of the one it replaces.
  std::shared_ptr<MapEntry> old;
  if (it != entries_.end()) {
    if ((*it)->version() == version) {
      entries_.splice(entries_.begin(), entries_, it);
      return entries_.front();
    }
    if (maker) old = *it;
    entries_.erase(it);
  }
  // Loaded under the lock: two requests for a map not loaded yet load it once.
  Result<std::shared_ptr<MapEntry>> entry = Status::Error("");
  if (maker) {
    Result<MapEntry::Made> made =
        old ? maker(&old->map(), old->Keys()) : maker(nullptr, std::vector<uint64_t>());
    if (!made.ok()) return made.status();
    entry = MapEntry::FromMade(db_, std::move(made).value(), actor);
  } else {
    entry = MapEntry::Load(db_, phone);
  }
  if (!entry.ok()) return entry.status();
  entries_.push_front(entry.value());
  while (entries_.size() > keep_) entries_.pop_back();
  return entry;
}

void MapCache::Drop(const std::string& phone) {
  std::lock_guard lock(mu_);
  entries_.remove_if([&](const auto& e) { return phone.empty() || e->phone() == phone; });
}

}  // namespace efase::preview
