#include "devices/natnet_receiver.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <set>
#include <utility>
#include <variant>

namespace efase::devices {
namespace {

constexpr size_t kRateSteps = 32;  // timestamp steps the rate is the median of
constexpr float kMetresToMm = 1000.0f;
constexpr double kAskAgainS = 1.0;  // definitions asked for at most this often
// Before the rate is known, a frame number this far behind the last is late, not a restart.
constexpr int64_t kLateFramesUnknownRate = 240;

// Motive's clock counts whole frames: 119.99997 Hz is 120.
double RoundRate(double hz) {
  return std::fabs(hz - std::round(hz)) < 0.01 * std::max(1.0, hz / 100) ? std::round(hz) : hz;
}

const natnet::MarkerSetDescription* SetNamed(const natnet::ModelDefinitions& d,
                                             const std::string& name) {
  for (const natnet::MarkerSetDescription& s : d.marker_sets) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

// A model's marker names: its marker set's (NatNet 3 and earlier), else its own (4.x), else
// numbers; `count` markers.
std::vector<std::string> MarkerNames(const natnet::ModelDefinitions& d,
                                     const std::string& model,
                                     const std::vector<std::string>& own,
                                     size_t count) {
  std::vector<std::string> names;
  const natnet::MarkerSetDescription* set = SetNamed(d, model);
  for (size_t i = 0; i < count; ++i) {
    std::string name;
    if (set != nullptr && i < set->marker_names.size()) name = set->marker_names[i];
    if (name.empty() && i < own.size()) name = own[i];
    if (name.empty()) name = std::to_string(i + 1);
    // Motive names a model's markers "<model>_<n>" already.
    if (name.rfind(model + "_", 0) != 0) name = model + "_" + name;
    names.push_back(std::move(name));
  }
  return names;
}

std::string Plural(size_t n, const char* one) {
  return std::to_string(n) + " " + one + (n == 1 ? "" : "s");
}

}  // namespace

NatNetReceiver::NatNetReceiver(std::optional<natnet::Version> version) : forced_version_(version) {}

std::optional<natnet::Version> NatNetReceiver::version() const {
  if (server_) return server_->natnet_version;
  return forced_version_;
}

std::string NatNetReceiver::ServerName() const {
  if (!server_) return "";
  return server_->app_name + " " + server_->app_version.ToString();
}

std::string NatNetReceiver::LabelledName(uint32_t id) const {
  auto it = labelled_slot_.find(id);
  return it == labelled_slot_.end() ? "" : layout_.names[it->second];
}

void NatNetReceiver::IndexSlots() {
  labelled_slot_.clear();
  for (size_t i = 0; i < slots_.size(); ++i) {
    if (slots_[i] && slots_[i]->labelled) labelled_slot_[slots_[i]->id] = i;
  }
  ++generation_;
}

NatNetReceiver::Definitions NatNetReceiver::Describe(const natnet::ModelDefinitions& d) {
  Definitions out;
  std::set<std::string> models;
  auto add_model = [&](const std::string& kind,
                       const std::string& name,
                       int32_t id,
                       const std::vector<std::string>& own,
                       size_t count) {
    models.insert(name);
    const std::vector<std::string> names = MarkerNames(d, name, own, count);
    for (size_t i = 0; i < names.size(); ++i) {
      out.names.push_back(names[i]);
      out.slots.push_back(
          {true, (static_cast<uint32_t>(id) << 16) | static_cast<uint32_t>(i + 1), "", 0});
    }
    out.models.push_back(name + " (" + kind + " " + std::to_string(id) + ", " +
                         Plural(count, "marker") + ")");
  };
  for (const natnet::RigidBodyDescription& rb : d.rigid_bodies) {
    std::vector<std::string> own;
    for (const natnet::RigidBodyMarkerDescription& m : rb.markers) own.push_back(m.name);
    const natnet::MarkerSetDescription* set = SetNamed(d, rb.name);
    const size_t count = set != nullptr ? set->marker_names.size() : rb.markers.size();
    add_model("rigid body", rb.name, rb.id, own, count);
  }
  for (const natnet::SkeletonDescription& s : d.skeletons) {
    const natnet::MarkerSetDescription* set = SetNamed(d, s.name);
    add_model("skeleton", s.name, s.id, {}, set != nullptr ? set->marker_names.size() : 0);
  }
  for (const natnet::AssetDescription& a : d.assets) {
    std::vector<std::string> own;
    for (const natnet::AssetMarkerDescription& m : a.markers) own.push_back(m.name);
    add_model("asset", a.name, a.id, own, a.markers.size());
  }
  // Marker sets of no model, but not "all" (every labelled marker again).
  for (const natnet::MarkerSetDescription& s : d.marker_sets) {
    if (models.count(s.name) != 0 || s.name == "all") continue;
    for (size_t i = 0; i < s.marker_names.size(); ++i) {
      out.names.push_back(s.name + "_" + s.marker_names[i]);
      out.slots.push_back({false, 0, s.name, i});
    }
    out.models.push_back(s.name + " (marker set, " + Plural(s.marker_names.size(), "marker") + ")");
  }
  // Unique names: a repeated one gets its place.
  std::map<std::string, int> seen;
  for (size_t i = 0; i < out.names.size(); ++i) {
    if (seen[out.names[i]]++ > 0) out.names[i] += "#" + std::to_string(i + 1);
  }
  return out;
}

void NatNetReceiver::AcceptDefinitions(const natnet::ModelDefinitions& definitions,
                                       Update& update) {
  definitions_wanted_ = false;
  Definitions d = Describe(definitions);
  models_ = d.models;
  if (layout_.names.empty()) {
    if (d.names.empty()) {
      update.problem = "the model definitions define no markers";
      return;
    }
    layout_.names = d.names;
    slots_.assign(d.slots.begin(), d.slots.end());
    IndexSlots();
    return;
  }
  // Later definitions: the layout stays; its markers are found again by name.
  std::vector<std::optional<Slot>> slots(layout_.names.size());
  int unknown = 0;
  for (size_t i = 0; i < d.names.size(); ++i) {
    const std::optional<int> at = layout_.Find(d.names[i]);
    if (at)
      slots[*at] = d.slots[i];
    else
      ++unknown;
  }
  slots_ = std::move(slots);
  IndexSlots();
  if (unknown > 0) {
    update.problem = "the models changed: " + Plural(unknown, "marker") +
                     " not in the take's layout, not streamed";
  }
}

void NatNetReceiver::Ask(double received_s, Update& update) {
  if (last_ask_s_ && received_s >= *last_ask_s_ && received_s - *last_ask_s_ < kAskAgainS) return;
  last_ask_s_ = received_s;
  update.wants_definitions = true;
}

void NatNetReceiver::LearnRate(const natnet::FrameOfData& f, double received_s, int64_t step) {
  // Motive's timestamps, or (NatNet 2.5 has none) the arrival times.
  std::optional<double> t = f.timestamp_s;
  if (!t && received_s > 0) t = received_s;
  if (!t || !std::isfinite(*t)) return;
  if (last_time_s_ && *t > *last_time_s_ && step > 0 && !rate_from_server_) {
    steps_s_.push_back((*t - *last_time_s_) / static_cast<double>(step));
    if (steps_s_.size() > kRateSteps) steps_s_.erase(steps_s_.begin());
    std::vector<double> sorted = steps_s_;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    rate_hz_ = RoundRate(1.0 / sorted[sorted.size() / 2]);
  }
  last_time_s_ = t;
}

void NatNetReceiver::AcceptFrame(const natnet::FrameOfData& f, double received_s, Update& update) {
  if (f.tracked_models_changed) definitions_wanted_ = true;
  if (layout_.names.empty() || definitions_wanted_) Ask(received_s, update);
  if (layout_.names.empty()) {
    update.problem = "a frame before the model definitions: dropped";
    return;
  }
  const int64_t number = f.frame_number;
  int64_t step = 1;
  if (last_frame_) {
    step = number - *last_frame_;
    // Up to a second behind: a datagram that came late or twice. Further: Motive started over.
    const int64_t late = rate_hz_ > 0 ? std::llround(rate_hz_) : kLateFramesUnknownRate;
    if (step <= 0 && step >= -late) {
      update.problem = "frame " + std::to_string(number) + " came late or twice: dropped";
      return;
    }
    if (step < 0) {
      update.restarted = true;
      definitions_wanted_ = true;  // its model ids may mean other markers now
      Ask(received_s, update);
    } else {
      update.lost = step - 1;
    }
  }
  last_frame_ = number;
  LearnRate(f, received_s, update.restarted ? 0 : step);
  update.frame = Place(f, received_s);
}

StreamFrame NatNetReceiver::Place(const natnet::FrameOfData& f, double received_s) const {
  StreamFrame frame;
  frame.index = f.frame_number;
  frame.time_s = f.timestamp_s && std::isfinite(*f.timestamp_s)
                     ? *f.timestamp_s
                     : (rate_hz_ > 0 ? f.frame_number / rate_hz_ : 0);
  frame.received_s = received_s;
  frame.xyz.assign(3 * layout_.names.size(), std::numeric_limits<float>::quiet_NaN());
  auto put = [&](size_t i, const std::array<float, 3>& p, bool missing) {
    const bool finite = std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
    for (int k = 0; k < 3; ++k) {
      frame.xyz[3 * i + k] =
          missing || !finite ? std::numeric_limits<float>::quiet_NaN() : p[k] * kMetresToMm;
    }
  };
  for (const natnet::LabeledMarker& m : f.labeled_markers) {
    auto it = labelled_slot_.find(m.id);
    if (it != labelled_slot_.end()) put(it->second, m.position_m, m.occluded);
  }
  for (size_t i = 0; i < slots_.size(); ++i) {
    if (!slots_[i] || slots_[i]->labelled) continue;
    const Slot& s = *slots_[i];
    for (const natnet::MarkerSetData& set : f.marker_sets) {
      if (set.name == s.set && s.index < set.positions_m.size()) {
        put(i, set.positions_m[s.index], false);
      }
    }
  }
  return frame;
}

// A request the client sent, or its answer: the answer to "FrameRate" is the rate.
void NatNetReceiver::AcceptText(natnet::MessageId id, std::span<const uint8_t> datagram) {
  Result<natnet::Packet> p = natnet::DecodePacket(datagram, natnet::kNewestKnownVersion);
  if (!p.ok()) return;
  const auto* text = std::get_if<natnet::TextMessage>(&p->message);
  if (text == nullptr) return;
  if (id == natnet::MessageId::kRequest) {
    frame_rate_asked_ = text->text == "FrameRate";
    return;
  }
  if (!frame_rate_asked_ || text->payload.size() != 4) return;
  frame_rate_asked_ = false;
  float rate = 0;
  std::memcpy(&rate, text->payload.data(), 4);
  if (std::isfinite(rate) && rate > 0 && rate <= 100000) {
    rate_hz_ = RoundRate(rate);
    rate_from_server_ = true;
  }
}

NatNetReceiver::Update NatNetReceiver::Accept(std::span<const uint8_t> datagram,
                                              double received_s) {
  Update update;
  Result<natnet::PacketHeader> header = natnet::DecodeHeader(datagram);
  if (!header.ok()) {
    update.problem = header.message();
    return update;
  }
  const auto id = static_cast<natnet::MessageId>(header->message_id);
  if (id == natnet::MessageId::kServerInfo) {
    Result<natnet::ServerInfo> info = natnet::DecodeServerInfo(datagram);
    if (!info.ok()) {
      update.problem = info.message();
    } else {
      server_ = std::move(*info);
      ++server_infos_;
      ++generation_;
    }
    return update;
  }
  if (id == natnet::MessageId::kRequest || id == natnet::MessageId::kResponse) {
    AcceptText(id, datagram);
    return update;
  }
  if (id != natnet::MessageId::kModelDef && id != natnet::MessageId::kFrameOfData) return update;
  const std::optional<natnet::Version> v = version();
  if (!v) {
    update.problem = "a " + std::string(natnet::MessageName(id)) +
                     " before the server said its NatNet version (give one)";
    return update;
  }
  if (id == natnet::MessageId::kModelDef) {
    Result<natnet::ModelDefinitions> d = natnet::DecodeModelDefinitions(datagram, *v);
    if (!d.ok())
      update.problem = d.message();
    else
      AcceptDefinitions(*d, update);
    return update;
  }
  Result<natnet::FrameOfData> f = natnet::DecodeFrameOfData(datagram, *v);
  if (!f.ok())
    update.problem = f.message();
  else
    AcceptFrame(*f, received_s, update);
  return update;
}

}  // namespace efase::devices
