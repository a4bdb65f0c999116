#include "pipeline/reports.h"

#include <array>
#include <cmath>
#include <map>

#include <nlohmann/json.hpp>

namespace efase::pipeline {
namespace {

using nlohmann::json;

json AttachmentNames(const std::vector<store::AttachmentKind>& kinds) {
  json names = json::array();
  for (store::AttachmentKind k : kinds) names.push_back(store::AttachmentKindName(k));
  return names;
}

json Figure(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

}  // namespace

json TakeJson(const store::TakeSummary& t) {
  return {
      {"id", t.meta.id},
      {"sentence", t.meta.sentence_id},
      {"text", t.meta.text},
      {"emotion",
       t.meta.emotion ? json(std::string(devices::EmotionName(*t.meta.emotion))) : json(nullptr)},
      {"actor", t.meta.actor},
      {"session", t.meta.session},
      {"rate", t.meta.rate_hz},
      {"frames", t.frames},
      {"markers", t.raw_markers},
      {"state", std::string(store::TakeStateName(t.state))},
      {"edited_samples", t.edited_samples},
      {"attachments", AttachmentNames(t.attachments)},
      {"source", t.meta.source_path},
      {"content_hash", t.content_hash},
      {"alignment_revision", t.alignment_revision},
      {"nodes_stale", t.nodes_stale},
      {"created", t.created}};
}

Result<json> TakesJson(store::Store& store) {
  auto takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  json out = json::array();
  for (const store::TakeSummary& t : takes.value()) out.push_back(TakeJson(t));
  return out;
}

json RecordingJson(const store::RecordingSummary& r) {
  return {{"id", r.id},
          {"take", r.meta.id},
          {"state", store::RecordingStateName(r.state)},
          {"frames", r.frames},
          {"gaps", r.gaps},
          {"rate", r.meta.rate_hz},
          {"started", r.started}};
}

Result<json> RecordingsJson(store::RecordingStore& store) {
  auto list = store.ListRecordings();
  if (!list.ok()) return list.status();
  json out = json::array();
  for (const store::RecordingSummary& r : list.value()) out.push_back(RecordingJson(r));
  return out;
}

namespace {

// The model's PCA: dimensions, variance kept, frames summed (null before the first rebuild).
json PcaJson(const store::ModelState& state) {
  if (!state.pca || !state.pca->basis) return nullptr;
  return {{"dims", state.pca->basis->dims()},
          {"variance", state.pca->basis->variance_kept},
          {"frame_dims", state.pca->basis->frame_dims()},
          {"frames", state.pca->sums.count},
          {"basis_version", state.pca->basis->version}};
}

}  // namespace

Result<json> StatsJson(store::Store& store) {
  auto takes_r = store.ListTakes();
  if (!takes_r.ok()) return takes_r.status();
  const auto& takes = takes_r.value();
  auto state_r = store.LoadModel();
  if (!state_r.ok()) return state_r.status();
  const auto& state = state_r.value();
  auto nodes_r = store.ListNodes("");
  if (!nodes_r.ok()) return nodes_r.status();
  const auto& nodes = nodes_r.value();
  auto maps_r = store.ListMaps();
  if (!maps_r.ok()) return maps_r.status();
  const auto& maps = maps_r.value();
  std::map<std::string, std::array<int64_t, 3>> clusters;  // nodes, frames, deleted nodes
  int64_t deleted = 0, drawn = 0;
  for (const auto& n : nodes) {
    auto& c = clusters[n.phone];
    if (n.deleted) {
      ++c[2];
      ++deleted;
      continue;
    }
    ++c[0];
    c[1] += n.frames;
    drawn += n.origin == database::NodeOrigin::kDrawn ? 1 : 0;
  }
  std::map<std::string, const store::PhonemeMapSummary*> map_of;
  for (const auto& m : maps) map_of.emplace(m.phone, &m);
  json phonemes = json::array();
  double isomap_sum = 0, pca_sum = 0;
  int measured = 0, isomap_better = 0;
  for (const auto& [phone, c] : clusters) {
    json p = {{"phoneme", phone}, {"nodes", c[0]}, {"frames", c[1]}, {"deleted_nodes", c[2]}};
    auto m = map_of.find(phone);
    if (m != map_of.end()) {
      p["map"] = {{"points", m->second->points},
                  {"method", database::IsomapMethodName(m->second->method)},
                  {"version", m->second->version},
                  {"isomap_emotion_accuracy", Figure(m->second->isomap_emotion_accuracy)},
                  {"pca_emotion_accuracy", Figure(m->second->pca_emotion_accuracy)}};
      if (std::isfinite(m->second->isomap_emotion_accuracy) &&
          std::isfinite(m->second->pca_emotion_accuracy)) {
        isomap_sum += m->second->isomap_emotion_accuracy;
        pca_sum += m->second->pca_emotion_accuracy;
        isomap_better += m->second->isomap_emotion_accuracy > m->second->pca_emotion_accuracy;
        ++measured;
      }
    } else {
      p["map"] = nullptr;
    }
    phonemes.push_back(p);
  }
  int64_t frames = 0;
  for (const auto& t : takes) frames += t.frames;
  const json pca = PcaJson(state);
  json out = {
      {"takes", takes.size()},
      {"frames", frames},
      {"nodes", nodes.size() - deleted},
      {"nodes_deleted", deleted},
      {"nodes_drawn", drawn},
      {"phonemes", clusters.size()},
      {"maps", maps.size()},
      {"pca", pca},
      {"clusters", phonemes},
      {"emotion_separation",
       {{"method", "leave-one-take-out 5-NN emotion accuracy in 2-D, per cluster"},
        {"clusters", measured},
        {"isomap_mean", measured ? json(isomap_sum / measured) : json(nullptr)},
        {"pca_mean", measured ? json(pca_sum / measured) : json(nullptr)},
        {"isomap_better", isomap_better}}},
      {"generation", state.generation},
      {"last_rebuild", state.last_report.empty() ? json(nullptr) : json::parse(state.last_report)}};
  return out;
}

json NodeJson(const database::MotionNode& n) {
  return {{"id", n.id},
          {"origin", database::NodeOriginName(n.origin)},
          {"take", n.take.empty() ? json(nullptr) : json(n.take)},
          {"sentence", n.sentence},
          {"phoneme", n.phone},
          {"prev", n.pred ? json(n.pred) : json(nullptr)},
          {"next", n.succ ? json(n.succ) : json(nullptr)},
          {"prev_phoneme", n.prev_phone},
          {"next_phoneme", n.next_phone},
          {"emotion", n.emotion},
          {"first_frame", n.first_frame},
          {"frames", n.frames},
          {"start", n.start_s},
          {"end", n.end_s},
          {"sub_sentence", n.sub_sentence},
          {"position", n.position},
          {"deleted", n.deleted},
          {"alignment_revision", n.alignment_revision}};
}

Result<json> NodesJson(store::ModelStore& store, const std::string& phone) {
  auto nodes = store.ListNodes(phone);
  if (!nodes.ok()) return nodes.status();
  json out = json::array();
  for (const database::MotionNode& n : nodes.value()) out.push_back(NodeJson(n));
  return out;
}

}  // namespace efase::pipeline
