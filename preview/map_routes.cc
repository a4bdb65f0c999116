// The phoneme-Isomap and node routes of animator_routes.h.

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "align/audio.h"
#include "align/phone_set.h"
#include "preview/alignment_edit.h"
#include "preview/animator_routes.h"
#include "preview/http_common.h"
#include "preview/map_cache.h"
#include "preview/rebuild_job.h"
#include "preview/synth_session.h"

#include "pipeline/reports.h"

namespace efase::preview {
namespace {

using nlohmann::json;

constexpr const char* kPhoneRoute = "/api/db/maps/([a-z0-9_]+)";
constexpr const char* kNodeRoute = "/api/db/nodes/(\\d+)";

// The phone of a map route; HttpError 400 when it is neither one of the phone set nor a
// non-speech label (nor "pau", whose map is the pause nodes', where `pauses` allows it).
std::string PhoneOf(const http::Request& req, bool pauses = false) {
  const std::string phone = req.matches[1];
  if (pauses && phone == "pau") return phone;
  if (!align::IsPhoneLabel(phone) || phone == "pau") {
    throw HttpError{400,
                    "/" + phone +
                        "/: not a spoken phone of Festival's US English set, nor a non-speech "
                        "label (ns_smile, say)"};
  }
  return phone;
}

// The node id of a node route; HttpError 404 for more digits than any id has.
int64_t NodeIdOf(const http::Request& req) {
  const std::string digits = req.matches[1];
  if (digits.size() > 18) throw HttpError{404, "motion node " + digits + ": no such node"};
  return std::stoll(digits);
}

// The map a route names: the stored one, or with ?actor=NAME that actor's own.
std::shared_ptr<MapEntry> RequireMap(const AnimatorContext& c,
                                     const std::string& phone,
                                     const http::Request& req) {
  int status = 500;
  Result<std::shared_ptr<MapEntry>> entry = MapFor(c, phone, req.get_param_value("actor"), &status);
  if (!entry.ok()) {
    const std::string& why = entry.message();
    const bool missing = why.find("has no phoneme-Isomap") != std::string::npos;
    // The pauses' map of no actor, or of one the database does not hold: the request's.
    throw HttpError{missing ? 404 : status == 400 ? 400 : 500, why};
  }
  return entry.value();
}

database::MotionNode RequireNode(store::Store& store, int64_t id) {
  std::optional<database::MotionNode> node = OrHttp(store.FindNode(id), 500);
  if (!node) throw HttpError{404, "motion node " + std::to_string(id) + ": no such node"};
  return *node;
}

// A query parameter as a finite number; HttpError 400 otherwise.
double NumberParam(const http::Request& req, const char* name) {
  const std::string text = req.get_param_value(name);
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(v)) {
    throw HttpError{400, std::string(name) + " \"" + text + "\": expected a finite number"};
  }
  return v;
}

// An optional one-line field: "" when absent or empty, else as LineField.
std::string OptionalLine(const json& body, const char* name, size_t max_bytes) {
  return StringField(body, name).empty() ? "" : LineField(body, name, max_bytes);
}

json EditJson(const store::NodeEdit& e) {
  return {{"id", e.id},
          {"time", e.time},
          {"kind", store::NodeEditKindName(e.kind)},
          {"node", e.node},
          {"phone", e.phone},
          {"take", e.take.empty() ? json(nullptr) : json(e.take)},
          {"first_frame", e.first_frame},
          {"frames", e.frames},
          {"author", e.author},
          {"note", e.note}};
}

// Comma-separated: integers exactly, other numbers to 9 significant digits.
template <typename T>
std::string Joined(const std::vector<T>& values) {
  std::string out;
  for (const T& v : values) {
    if (!out.empty()) out += ",";
    if constexpr (std::is_integral_v<T>) {
      out += std::to_string(v);
    } else {
      char buffer[32];
      std::snprintf(buffer, sizeof(buffer), "%.9g", static_cast<double>(v));
      out += buffer;
    }
  }
  return out;
}

void ListMaps(const AnimatorContext& c, const http::Request&, http::Response& res) {
  auto store = OpenStore(c.db);
  json out = json::array();
  for (const store::PhonemeMapSummary& m : OrHttp(store->ListMaps(), 500)) {
    auto finite = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
    out.push_back({{"phone", m.phone},
                   {"version", m.version},
                   {"points", m.points},
                   {"method", database::IsomapMethodName(m.method)},
                   {"isomap_emotion_accuracy", finite(m.isomap_emotion_accuracy)},
                   {"pca_emotion_accuracy", finite(m.pca_emotion_accuracy)},
                   {"built", m.built}});
  }
  SendJson(res, out);
}

void Map(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  std::shared_ptr<MapEntry> map = RequireMap(c, PhoneOf(req, true), req);
  res.set_header("Cache-Control", "no-cache");
  SendBody(res, map->json_text(), "application/json");
}

void Image(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  std::shared_ptr<MapEntry> map = RequireMap(c, PhoneOf(req, true), req);
  int width = map->view().width;
  if (req.has_param("width")) {
    const double w = NumberParam(req, "width");
    if (w < 64 || w > 2048 || w != std::floor(w)) {
      throw HttpError{400, "width " + req.get_param_value("width") + ": expected 64 to 2048"};
    }
    width = static_cast<int>(w);
  }
  res.set_header("X-Efase-Version", std::to_string(map->version()));
  SendBody(res, OrHttp(map->Png(width), 500), "image/png");
}

void Pick(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  std::shared_ptr<MapEntry> map = RequireMap(c, PhoneOf(req, true), req);
  const double x = NumberParam(req, "x");
  const double y = NumberParam(req, "y");
  const pipeline::PickedFrame f = OrHttp(map->Pick(x, y), 500);
  const int vertices = f.pick.triangle < 0 ? 1 : 3;
  std::vector<int64_t> nodes(f.nodes.begin(), f.nodes.begin() + vertices);
  std::vector<int64_t> frames(f.frames.begin(), f.frames.begin() + vertices);
  std::vector<double> weights(f.pick.weights.begin(), f.pick.weights.begin() + vertices);
  res.set_header("X-Efase-Nodes", Joined(nodes));
  res.set_header("X-Efase-Frames-In", Joined(frames));
  res.set_header("X-Efase-Weights", Joined(weights));
  res.set_header("X-Efase-X", Joined(std::vector<double>{f.pick.x}));
  res.set_header("X-Efase-Y", Joined(std::vector<double>{f.pick.y}));
  res.set_header("X-Efase-Snapped", f.pick.snapped ? "1" : "0");
  res.set_header("X-Efase-Version", std::to_string(map->version()));
  SendFrames(res, f.markers.data(), f.markers.size(), static_cast<int>(f.markers.size() / 3), 0);
}

// After a node edit: the maps forget the phone, the pages hear of it, a rebuild follows.
json Edited(const AnimatorContext& c, const std::string& kind, int64_t node, const std::string& p) {
  c.maps->Drop(p);
  const int64_t job = SubmitRebuild(*c.jobs, c.db, false, "after a node " + kind, true);
  json event = {{"kind", kind}, {"node", node}, {"phone", p}, {"job", job}};
  c.hub->Publish("nodes", event.dump());
  return event;
}

void Draw(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  const std::string phone = PhoneOf(req);
  if (!req.get_param_value("actor").empty()) {
    throw HttpError{400,
                    "a node is drawn on the stored map of /" + phone +
                        "/ (without ?actor=): an actor's map is made for viewing"};
  }
  const json body = ParseBody(req);
  pipeline::DrawnNodeSpec spec;
  spec.phone = phone;
  const json& line = body.contains("trajectory") ? body["trajectory"] : json();
  if (!line.is_array() || line.empty() || line.size() > 100000) {
    throw HttpError{400, "trajectory: expected [[x, y], ...], 1 to 100,000 points"};
  }
  for (const json& p : line) {
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number() ||
        !std::isfinite(p[0].get<double>()) || !std::isfinite(p[1].get<double>())) {
      throw HttpError{400, "trajectory: each point is [x, y], two finite numbers"};
    }
    spec.trajectory.push_back({p[0].get<double>(), p[1].get<double>()});
  }
  if (!body.contains("duration_s") || !body["duration_s"].is_number()) {
    throw HttpError{400, "duration_s: expected a number of seconds"};
  }
  spec.duration_s = body["duration_s"].get<double>();
  if (!(spec.duration_s <= 10)) throw HttpError{400, "duration_s: at most 10 s"};
  spec.emotion = StringField(body, "emotion", true);
  for (auto [field, value] :
       {std::pair{"prev_phone", &spec.prev_phone}, std::pair{"next_phone", &spec.next_phone}}) {
    if (body.contains(field)) *value = StringField(body, field);
    if (!align::IsFestivalPhone(*value)) {
      throw HttpError{400, std::string(field) + " \"" + *value + "\": not a Festival phone"};
    }
  }
  spec.author = LineField(body, "author", kMaxAuthorBytes);
  spec.note = OptionalLine(body, "note", kMaxNoteBytes);
  auto store = OpenStore(c.db);
  Result<int64_t> made = pipeline::DrawNode(*store, spec);
  if (!made.ok()) {
    const bool no_map = made.message().find("has no phoneme-Isomap") != std::string::npos;
    throw HttpError{no_map ? 404 : 400, made.message()};
  }
  const int64_t id = made.value();
  json out = Edited(c, "draw", id, phone);
  out["node"] = pipeline::NodeJson(RequireNode(*store, id));
  SendJson(res, out, 201);
}

void SetDeleted(const AnimatorContext& c,
                const http::Request& req,
                http::Response& res,
                bool deleted) {
  const int64_t id = NodeIdOf(req);
  const json body = ParseBody(req);
  const std::string author = LineField(body, "author", kMaxAuthorBytes);
  const std::string note = OptionalLine(body, "note", kMaxNoteBytes);
  auto store = OpenStore(c.db);
  const database::MotionNode node = RequireNode(*store, id);
  if (node.deleted == deleted) {
    throw HttpError{409,
                    "motion node " + std::to_string(id) + " is " +
                        (deleted ? "deleted already" : "not deleted")};
  }
  Result<store::NodeEdit> edited = store->SetNodeDeleted(id, deleted, author, note);
  if (!edited.ok()) {
    // Another request may have made the same edit since the check above.
    const bool same =
        edited.message().find(deleted ? "deleted already" : "not deleted") != std::string::npos;
    throw HttpError{same ? 409 : 500, edited.message()};
  }
  const store::NodeEdit edit = std::move(edited).value();
  json out = Edited(c, deleted ? "delete" : "restore", id, node.phone);
  out["edit"] = EditJson(edit);
  SendJson(res, out);
}

void Node(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  auto store = OpenStore(c.db);
  SendJson(res, pipeline::NodeJson(RequireNode(*store, NodeIdOf(req))));
}

void NodeFrames(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  auto store = OpenStore(c.db);
  const database::MotionNode node = RequireNode(*store, NodeIdOf(req));
  if (node.origin == database::NodeOrigin::kDrawn) {
    const store::DrawnFrames d = OrHttp(store->LoadDrawnFrames(node.id), 500);
    const int markers =
        static_cast<int>(d.markers.size() / (3 * std::max<int64_t>(1, node.frames)));
    SendFrames(res, d.markers.data(), d.markers.size(), markers, d.rate_hz);
    return;
  }
  store::LoadParts parts;
  parts.raw = parts.poses = parts.attachments = false;
  const store::TakeRecord take = OrHttp(store->LoadTake(node.take, parts), 500);
  auto layout = OrHttp(store->Layout(), 500);
  const int markers = layout ? layout->size() : 0;
  const size_t per_frame = static_cast<size_t>(markers) * 3;
  if (markers == 0 || node.first_frame < 0 ||
      static_cast<size_t>(node.first_frame + node.frames) * per_frame > take.clean.size()) {
    throw HttpError{409, "motion node " + std::to_string(node.id) + ": its take changed; rebuild"};
  }
  SendFrames(res,
             take.clean.data() + node.first_frame * per_frame,
             node.frames * per_frame,
             markers,
             take.meta.rate_hz);
}

void NodeAudio(const AnimatorContext& c, const http::Request& req, http::Response& res) {
  auto store = OpenStore(c.db);
  const database::MotionNode node = RequireNode(*store, NodeIdOf(req));
  const std::string name = "motion node " + std::to_string(node.id);
  if (node.origin == database::NodeOrigin::kDrawn) throw HttpError{404, name + " was drawn"};
  store::LoadParts parts;
  parts.raw = parts.clean = parts.poses = false;
  const store::TakeRecord take = OrHttp(store->LoadTake(node.take, parts), 500);
  for (const store::Attachment& a : take.attachments) {
    if (a.kind != store::AttachmentKind::kAudio) continue;
    align::Audio audio = OrHttp(align::ReadWavBytes(a.bytes), 500);
    const auto at = [&](double t) {
      const int64_t frames = static_cast<int64_t>(audio.samples.size()) / audio.channels;
      return std::clamp<int64_t>(std::llround(t * audio.rate_hz), 0, frames) * audio.channels;
    };
    const int64_t from = at(node.start_s), to = at(node.end_s);
    audio.samples = std::vector<float>(audio.samples.begin() + from, audio.samples.begin() + to);
    const std::vector<uint8_t> wav = align::EncodeWav(audio);
    SendBody(res, std::string(wav.begin(), wav.end()), "audio/wav");
    return;
  }
  throw HttpError{404, name + ": take \"" + node.take + "\" has no audio"};
}

void Edits(const AnimatorContext& c, const http::Request&, http::Response& res) {
  auto store = OpenStore(c.db);
  json out = json::array();
  for (const store::NodeEdit& e : OrHttp(store->NodeEdits(), 500)) out.push_back(EditJson(e));
  SendJson(res, out);
}

}  // namespace

Result<std::shared_ptr<MapEntry>> MapFor(const AnimatorContext& c,
                                         const std::string& phone,
                                         const std::string& actor,
                                         int* status) {
  if (phone != "pau") return c.maps->Get(phone, actor);
  // The pauses' map, of the library of the actor's own nodes.
  LibraryChoice choice;
  choice.actor = actor;
  return c.maps->Get(phone,
                     actor,
                     [&](const store::PhonemeMap* previous,
                         const std::vector<uint64_t>& keys) -> Result<MapEntry::Made> {
                       int pauses_status = 500;
                       Result<SynthSession::PauseMap> pauses =
                           c.synthesis->Pauses(choice, pauses_status, previous, keys);
                       if (status != nullptr) *status = pauses_status;
                       if (!pauses.ok()) return pauses.status();
                       return MapEntry::Made{std::move(pauses->map), std::move(pauses->nodes)};
                     });
}

void AddMapRoutes(http::Router& http, const AnimatorContext& context) {
  auto on = [&context](auto handler) { return Bound(context, handler); };
  const std::string phone = kPhoneRoute, node = kNodeRoute;
  http.Get("/api/db/maps", on(ListMaps));
  http.Get(phone, on(Map));
  http.Get(phone + "/image.png", on(Image));
  http.Get(phone + "/pick", on(Pick));
  http.Post(phone + "/draw", on(Draw));
  http.Get(node, on(Node));
  http.Get(node + "/frames", on(NodeFrames));
  http.Get(node + "/audio", on(NodeAudio));
  http.Post(node + "/delete",
            on([](const AnimatorContext& c, const http::Request& q, http::Response& r) {
              SetDeleted(c, q, r, true);
            }));
  http.Post(node + "/restore",
            on([](const AnimatorContext& c, const http::Request& q, http::Response& r) {
              SetDeleted(c, q, r, false);
            }));
  http.Get("/api/db/edits", on(Edits));
}

}  // namespace efase::preview
