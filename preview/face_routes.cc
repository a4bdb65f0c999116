#include "preview/face_routes.h"

#include <algorithm>
#include <cstdlib>

#include "preview/http_common.h"
#include "preview/synth_session.h"

namespace efase::preview {
namespace {

using nlohmann::json;

constexpr const char* kModelPattern = "([A-Za-z0-9._-]+)";

std::string ModelRoute(const char* rest) {
  return std::string("/api/face/models/") + kModelPattern + rest;
}

void Models(const FaceContext& c, const http::Request&, http::Response& res) {
  std::unique_ptr<store::Store> store = OpenStore(c.db);
  json out = json::array();
  for (const store::FaceModelRecord& m : OrHttp(store->ListFaceModels(), 500)) {
    out.push_back({{"name", m.name},
                   {"source", m.source},
                   {"vertices", m.vertices},
                   {"blendshapes", m.blendshapes},
                   {"fit_rms_mm", m.fit_rms_mm ? json(*m.fit_rms_mm) : json(nullptr)},
                   {"version", m.version},
                   {"created", m.created}});
  }
  SendJson(res, out);
}

// The request's `version`, when given, must be the model's: a page that loaded a model's rig
// must not get the mesh or weights of another version of it.
void CheckVersion(const http::Request& req, const std::string& version) {
  if (req.has_param("version") && req.get_param_value("version") != version) {
    throw HttpError{409, "the face model changed since its rig was loaded: load it again"};
  }
}

std::shared_ptr<FaceRigCache::Entry> RequireRig(const FaceContext& c, const std::string& name) {
  std::unique_ptr<store::Store> store = OpenStore(c.db);
  std::shared_ptr<FaceRigCache::Entry> e = OrHttp(c.rigs->Get(*store, name), 500);
  if (!e) throw HttpError{404, "no face model \"" + name + "\""};
  return e;
}

void Mesh(const FaceContext& c, const http::Request& req, http::Response& res) {
  std::unique_ptr<store::Store> store = OpenStore(c.db);
  const std::string name = req.matches[1];
  std::optional<store::FaceModelRecord> m = OrHttp(store->LoadFaceModel(name), 500);
  if (!m) throw HttpError{404, "no face model \"" + name + "\""};
  CheckVersion(req, m->version);
  SendBody(res, std::string(m->glb.begin(), m->glb.end()), "model/gltf-binary");
}

void Rig(const FaceContext& c, const http::Request& req, http::Response& res) {
  const std::string name = req.matches[1];
  std::shared_ptr<FaceRigCache::Entry> e = RequireRig(c, name);
  const pipeline::FaceRig& rig = *e->rig;
  const face::Similarity& t = rig.correspondence().transform;
  const std::string query = "?version=" + e->version;
  SendJson(res,
           {{"name", name},
            {"version", e->version},
            {"vertices", rig.mesh().vertex_count()},
            {"markers", rig.correspondence().markers},
            {"neutral", rig.neutral()},
            {"transform",
             {{"scale", t.scale}, {"rotation", t.rotation}, {"translation", t.translation}}},
            {"mesh_url", "/api/face/models/" + name + "/mesh.glb" + query},
            {"weights_url", "/api/face/models/" + name + "/weights" + query}});
}

void Weights(const FaceContext& c, const http::Request& req, http::Response& res) {
  std::shared_ptr<FaceRigCache::Entry> e = RequireRig(c, req.matches[1]);
  CheckVersion(req, e->version);
  const std::vector<float>& w = e->rig->deformer().weights();
  res.set_header("X-Efase-Vertices", std::to_string(e->rig->mesh().vertex_count()));
  res.set_header("X-Efase-Markers", std::to_string(e->rig->deformer().point_count()));
  SendBody(res,
           std::string(reinterpret_cast<const char*>(w.data()), w.size() * sizeof(float)),
           "application/octet-stream");
}

// The animation `animation` on the request's model in the request's format, as an attachment.
void SendFace(const FaceContext& c,
              const http::Request& req,
              http::Response& res,
              const pipeline::MarkerAnimation& animation,
              const std::string& file_stem) {
  const std::string name = req.has_param("model") ? req.get_param_value("model") : "";
  if (name.empty()) throw HttpError{400, "model: give the face model's name"};
  const std::string format = req.has_param("format") ? req.get_param_value("format") : "glb";
  if (format != "glb" && format != "livelink") {
    throw HttpError{400, "format: glb (the deformed mesh) or livelink (Live Link Face CSV)"};
  }
  double rate = 0;
  if (req.has_param("rate") && format == "livelink") {
    throw HttpError{400, "rate: for glb only; the Live Link CSV keeps every frame"};
  }
  if (req.has_param("rate")) {
    char* end = nullptr;
    const std::string text = req.get_param_value("rate");
    rate = std::strtod(text.c_str(), &end);
    if (end == text.c_str() || *end != 0 || !(rate > 0) || rate > 1000) {
      throw HttpError{400, "rate: frames per second, above 0 and at most 1000"};
    }
  }
  std::shared_ptr<FaceRigCache::Entry> e = RequireRig(c, name);
  std::lock_guard lock(e->deforming);
  if (format == "glb") {
    std::vector<uint8_t> glb = OrHttp(pipeline::ExportGlb(*e->rig, animation, rate));
    res.set_header("Content-Disposition",
                   "attachment; filename=\"" + file_stem + "_" + name + ".glb\"");
    SendBody(res, std::string(glb.begin(), glb.end()), "model/gltf-binary");
  } else {
    std::string csv = OrHttp(pipeline::ExportLiveLink(*e->rig, animation));
    res.set_header("Content-Disposition",
                   "attachment; filename=\"" + file_stem + "_" + name + ".csv\"");
    SendBody(res, std::move(csv), "text/csv; charset=utf-8");
  }
}

void TakeFace(const FaceContext& c, const http::Request& req, http::Response& res) {
  const std::string id = TakeId(req);
  pipeline::MarkerAnimation animation;
  {
    std::unique_ptr<store::Store> store = OpenStore(c.db);
    RequireTake(*store, id);
    animation = OrHttp(pipeline::TakeAnimation(*store, id), 409);
  }
  SendFace(c, req, res, animation, id);
}

void SynthFace(const FaceContext& c, const http::Request& req, http::Response& res) {
  const std::string digits = req.matches[1];
  const int64_t id = digits.size() <= 18 ? std::stoll(digits) : -1;
  std::shared_ptr<const SynthResult> r = c.synthesis->Find(id);
  if (!r) throw HttpError{404, "no synthesis result " + digits + " (results are kept for a while)"};
  const devices::Take& take = r->synthesis.take;
  pipeline::MarkerAnimation animation;
  animation.name = "synthesis_" + digits;
  animation.rate_hz = take.meta.rate_hz;
  animation.frames = take.frames();
  animation.xyz.assign(take.xyz.data(), take.xyz.data() + take.xyz.size());
  SendFace(c, req, res, animation, animation.name);
}

}  // namespace

Result<std::shared_ptr<FaceRigCache::Entry>> FaceRigCache::Get(store::Store& store,
                                                               const std::string& name) {
  Result<std::vector<store::FaceModelRecord>> models = store.ListFaceModels();
  if (!models.ok()) return models.status();
  const auto model =
      std::find_if(models->begin(), models->end(), [&](const auto& m) { return m.name == name; });
  const auto find = [&]() -> std::shared_ptr<Entry> {
    std::lock_guard lock(mu_);
    // Rigs of models removed or put again are dropped.
    std::erase_if(entries_, [&](const std::shared_ptr<Entry>& e) {
      return e->name == name && (model == models->end() || e->version != model->version);
    });
    for (const std::shared_ptr<Entry>& e : entries_) {
      if (e->name == name) return e;
    }
    return nullptr;
  };
  if (model == models->end()) {
    find();
    return std::shared_ptr<Entry>();
  }
  if (std::shared_ptr<Entry> e = find()) return e;
  // One build at a time: a second request for the same rig waits and finds it.
  std::lock_guard building(building_);
  if (std::shared_ptr<Entry> e = find()) return e;
  Result<std::unique_ptr<pipeline::FaceRig>> rig = pipeline::FaceRig::Load(store, name);
  if (!rig.ok()) return rig.status();
  auto entry = std::make_shared<Entry>();
  entry->name = name;
  entry->version = (*rig)->version();
  entry->rig = std::move(*rig);
  std::lock_guard lock(mu_);
  entries_.push_back(entry);
  return entry;
}

void AddFaceRoutes(http::Router& http, const FaceContext& context) {
  http.Get("/api/face/models", Bound(context, Models));
  http.Get(ModelRoute("/mesh\\.glb"), Bound(context, Mesh));
  http.Get(ModelRoute("/rig"), Bound(context, Rig));
  http.Get(ModelRoute("/weights"), Bound(context, Weights));
  http.Get(TakeRoute("/face"), Bound(context, TakeFace));
  http.Get(R"(/api/synth/(\d+)/face)", Bound(context, SynthFace));
}

}  // namespace efase::preview
