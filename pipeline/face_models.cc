#include "pipeline/face_models.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "base/text.h"
#include "devices/motion_file.h"

#include "face/gltf.h"

namespace efase::pipeline {
namespace {

constexpr double kNeutralSeconds = 0.05;

std::string FormatRate(double hz) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", hz);
  return text;
}

float Median(std::vector<float>& values) {
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid), values.end());
  return values[mid];
}

Result<std::string> ReadText(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot read the " + what);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The head's rotation relative to its first frame as yaw (about y, up), pitch (about x) and
// roll (about z, forward), radians.
void HeadAngles(const ingest::HeadPose& first,
                const ingest::HeadPose& pose,
                face::LiveLinkFrame& out) {
  auto matrix = [](const ingest::HeadPose& p) {
    const double w = p.q[0], x = p.q[1], y = p.q[2], z = p.q[3];
    return std::array<double, 9>{1 - 2 * (y * y + z * z),
                                 2 * (x * y - w * z),
                                 2 * (x * z + w * y),
                                 2 * (x * y + w * z),
                                 1 - 2 * (x * x + z * z),
                                 2 * (y * z - w * x),
                                 2 * (x * z - w * y),
                                 2 * (y * z + w * x),
                                 1 - 2 * (x * x + y * y)};
  };
  const std::array<double, 9> a = matrix(first), b = matrix(pose);
  double r[9];  // first^T · pose
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      r[3 * i + j] = a[i] * b[j] + a[3 + i] * b[3 + j] + a[6 + i] * b[6 + j];
    }
  }
  out.head_yaw = std::atan2(r[2], r[8]);
  out.head_pitch = std::asin(std::clamp(-r[5], -1.0, 1.0));
  out.head_roll = std::atan2(r[3], r[4]);
}

}  // namespace

Result<NeutralFace> EstimateNeutralFace(store::Store& store) {
  Result<std::optional<devices::MarkerLayout>> layout = store.Layout();
  if (!layout.ok()) return layout.status();
  if (!layout->has_value()) return Status::Error("the database has no takes yet: no neutral face");
  Result<std::vector<store::TakeSummary>> takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  std::vector<std::string> chosen, clean;
  for (const store::TakeSummary& t : *takes) {
    if (t.state != store::TakeState::kClean || t.frames == 0) continue;
    clean.push_back(t.meta.id);
    if (t.meta.emotion == devices::Emotion::kNeutral) chosen.push_back(t.meta.id);
  }
  if (chosen.empty()) chosen = clean;
  if (chosen.empty()) return Status::Error("the database has no clean take: no neutral face");
  NeutralFace face;
  face.layout = **layout;
  const size_t markers = face.layout.names.size();
  std::vector<std::vector<float>> samples(3 * markers);
  store::LoadParts parts;
  parts.raw = false;
  parts.poses = false;
  parts.attachments = false;
  for (const std::string& id : chosen) {
    Result<store::TakeRecord> take = store.LoadTake(id, parts);
    if (!take.ok()) return take.status();
    const int64_t frames = static_cast<int64_t>(take->clean.size() / (3 * markers));
    if (frames < 1) continue;
    const int64_t use =
        std::clamp<int64_t>(std::llround(kNeutralSeconds * take->meta.rate_hz), 1, frames);
    for (int64_t f = 0; f < use; ++f) {
      const float* row = take->clean.data() + f * 3 * markers;
      for (size_t i = 0; i < 3 * markers; ++i) {
        if (std::isfinite(row[i])) samples[i].push_back(row[i]);
      }
    }
    ++face.takes;
  }
  face.positions.resize(3 * markers);
  for (size_t i = 0; i < 3 * markers; ++i) {
    if (samples[i].empty()) {
      return Status::Error("marker " + face.layout.names[i / 3] +
                           " is never seen at the start of a take: no neutral position for it");
    }
    face.positions[i] = Median(samples[i]);
  }
  return face;
}

Result<MeshFile> ReadMeshFile(const std::string& path) {
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  MeshFile file;
  if (ext == ".obj") {
    Result<face::Mesh> mesh = face::ReadObj(path);
    if (!mesh.ok()) return mesh.status();
    file.mesh = std::move(*mesh);
  } else if (ext == ".glb" || ext == ".gltf") {
    Result<face::GltfModel> model = face::ReadGltf(path);
    if (!model.ok()) return model.status();
    file.mesh = std::move(model->mesh);
    file.blendshapes = std::move(model->blendshapes);
  } else {
    return Status::Error(path + ": a face mesh is .obj, .glb or .gltf");
  }
  return file;
}

Result<MadeFaceModel> MakeFaceModel(store::Store& store, const FaceModelSource& source) {
  EFASE_RETURN_IF_ERROR(store::CheckFaceModelName(source.name));
  Result<MeshFile> file = ReadMeshFile(source.mesh_path);
  if (!file.ok()) return file.status();
  Result<NeutralFace> neutral = EstimateNeutralFace(store);
  if (!neutral.ok()) return neutral.status();
  const std::vector<std::string>& names = neutral->layout.names;
  MadeFaceModel made;
  face::Correspondence correspondence;
  if (!source.correspondence_path.empty()) {
    Result<std::string> text = ReadText(source.correspondence_path, "correspondence");
    if (!text.ok()) return text.status();
    Result<face::Correspondence> c =
        face::ParseCorrespondence(*text, source.correspondence_path, file->mesh, names);
    if (!c.ok()) return c.status();
    correspondence = std::move(*c);
  } else {
    face::Correspondence guide;
    face::FitOptions options;
    options.scale = !source.rigid;
    if (!source.guide_path.empty()) {
      Result<std::string> text = ReadText(source.guide_path, "guide correspondence");
      if (!text.ok()) return text.status();
      Result<face::Correspondence> g =
          face::ParseCorrespondence(*text, source.guide_path, file->mesh, {});
      if (!g.ok()) return g.status();
      guide = std::move(*g);
      options.guide = &guide;
    }
    Result<face::Correspondence> c =
        face::FitCorrespondence(file->mesh, names, neutral->positions, options, &made.fit);
    if (!c.ok()) {
      return source.guide_path.empty() ? c.status() : c.status().WithContext(source.guide_path);
    }
    correspondence = std::move(*c);
    made.fitted = true;
  }
  Result<std::vector<uint8_t>> glb = face::WriteGlbModel(file->mesh, file->blendshapes);
  if (!glb.ok()) return glb.status();
  store::FaceModelRecord& r = made.record;
  r.name = source.name;
  r.source = Printable(std::filesystem::path(source.mesh_path).filename().string(), 200);
  r.glb = std::move(*glb);
  r.correspondence = face::WriteCorrespondence(correspondence);
  for (const std::string& marker : correspondence.markers) {
    const size_t i =
        static_cast<size_t>(std::find(names.begin(), names.end(), marker) - names.begin());
    r.neutral.insert(r.neutral.end(), &neutral->positions[3 * i], &neutral->positions[3 * i + 3]);
  }
  if (made.fitted) r.fit_rms_mm = made.fit.rms_mm;
  r.vertices = file->mesh.vertex_count();
  r.blendshapes = static_cast<int>(file->blendshapes.names.size());
  // A model that does not load back is refused now, not when it is used.
  Result<std::unique_ptr<FaceRig>> rig = FaceRig::Create(r, neutral->layout);
  if (!rig.ok()) return rig.status();
  return made;
}

Result<std::unique_ptr<FaceRig>> FaceRig::Create(const store::FaceModelRecord& record,
                                                 const devices::MarkerLayout& layout) {
  const std::string what = "face model " + record.name;
  Result<face::GltfModel> model = face::ParseGltf(record.glb, what, "");
  if (!model.ok()) return model.status();
  auto rig = std::make_unique<FaceRig>();
  rig->name_ = record.name;
  rig->version_ = record.version;
  rig->layout_markers_ = layout.size();
  rig->mesh_ = std::move(model->mesh);
  rig->blendshapes_ = std::move(model->blendshapes);
  Result<face::Correspondence> c =
      face::ParseCorrespondence(record.correspondence, what, rig->mesh_, layout.names);
  if (!c.ok()) return c.status();
  rig->correspondence_ = std::move(*c);
  const size_t points = rig->correspondence_.markers.size();
  if (record.neutral.size() != 3 * points) {
    return Status::Error(what + ": " + std::to_string(record.neutral.size()) +
                         " neutral coordinates for " + std::to_string(points) + " markers");
  }
  rig->neutral_ = record.neutral;
  std::vector<bool> moving;
  for (const std::string& marker : rig->correspondence_.markers) {
    const auto at = std::find(layout.names.begin(), layout.names.end(), marker);
    const size_t i = static_cast<size_t>(at - layout.names.begin());
    rig->layout_index_.push_back(static_cast<int>(i));
    moving.push_back(i >= layout.roles.size() || layout.roles[i] != devices::MarkerRole::kRigid);
  }
  rig->points_ = face::SurfacePositions(rig->mesh_, rig->correspondence_);
  // Two markers on one point cannot move apart (the mesh may not reach where they are).
  for (size_t a = 0; a < points; ++a) {
    for (size_t b = a + 1; b < points; ++b) {
      double d2 = 0;
      for (int k = 0; k < 3; ++k)
        d2 += std::pow(rig->points_[3 * a + k] - rig->points_[3 * b + k], 2);
      if (d2 < 1e-6) {
        return Status::Error(what + ": markers " + rig->correspondence_.markers[a] + " and " +
                             rig->correspondence_.markers[b] +
                             " are at the same point of the mesh (does the mesh cover them?)");
      }
    }
  }
  Result<face::FeatureDeformer> deformer =
      face::FeatureDeformer::Create(rig->mesh_, rig->points_, moving);
  if (!deformer.ok()) return Status::Error(what + ": " + deformer.status().message());
  rig->deformer_ = std::make_unique<face::FeatureDeformer>(std::move(*deformer));
  rig->positions_.resize(rig->points_.size());
  return rig;
}

Result<std::unique_ptr<FaceRig>> FaceRig::Load(store::Store& store, const std::string& name) {
  Result<std::optional<store::FaceModelRecord>> record = store.LoadFaceModel(name);
  if (!record.ok()) return record.status();
  if (!record->has_value()) {
    return Status::Error("there is no face model \"" + Printable(name) +
                         "\" (efase face list shows the database's models)");
  }
  Result<std::optional<devices::MarkerLayout>> layout = store.Layout();
  if (!layout.ok()) return layout.status();
  if (!layout->has_value()) return Status::Error("the database has no marker layout yet");
  return Create(**record, **layout);
}

void FaceRig::Deform(const float* frame, float* vertices) const {
  const face::Similarity& s = correspondence_.transform;
  for (size_t p = 0; p < layout_index_.size(); ++p) {
    const float* x = frame + 3 * static_cast<size_t>(layout_index_[p]);
    const float* n = &neutral_[3 * p];
    float* out = &positions_[3 * p];
    if (!std::isfinite(x[0]) || !std::isfinite(x[1]) || !std::isfinite(x[2])) {
      for (int k = 0; k < 3; ++k) out[k] = std::nanf("");
      continue;
    }
    // The displacement from the neutral face, turned into the mesh's frame.
    const double d[3] = {x[0] - n[0], x[1] - n[1], x[2] - n[2]};
    for (int k = 0; k < 3; ++k) {
      const double m = s.scale * (s.rotation[3 * k] * d[0] + s.rotation[3 * k + 1] * d[1] +
                                  s.rotation[3 * k + 2] * d[2]);
      out[k] = static_cast<float>(points_[3 * p + k] + m);
    }
  }
  deformer_->Deform(positions_.data(), vertices);
}

Result<MarkerAnimation> TakeAnimation(store::Store& store, const std::string& id) {
  store::LoadParts parts;
  parts.raw = false;
  parts.attachments = false;
  Result<store::TakeRecord> take = store.LoadTake(id, parts);
  if (!take.ok()) return take.status();
  if (take->state != store::TakeState::kClean || take->clean.empty()) {
    return Status::Error("take " + id + " is not cleaned yet: it has no head-frame motion");
  }
  MarkerAnimation a;
  a.name = id;
  a.rate_hz = take->meta.rate_hz;
  a.frames = static_cast<int64_t>(take->poses.size());
  a.xyz.assign(take->clean.data(), take->clean.data() + take->clean.size());
  a.poses = std::move(take->poses);
  if (a.frames == 0 || a.xyz.size() % static_cast<size_t>(a.frames) != 0) {
    return Status::Error("take " + id + ": its clean frames and head poses do not agree");
  }
  return a;
}

Result<MarkerAnimation> MotionFileAnimation(const std::string& path,
                                            const devices::MarkerLayout& layout) {
  Result<devices::Take> take = devices::ReadMotionFile(path);
  if (!take.ok()) return take.status();
  EFASE_RETURN_IF_ERROR(devices::ConvertToMillimetres(*take));
  const int64_t frames = take->frames();
  if (frames < 1) return Status::Error(path + ": no frames");
  std::vector<int> from(layout.names.size(), -1);
  int common = 0;
  for (size_t i = 0; i < layout.names.size(); ++i) {
    const std::optional<int> at = take->layout.Find(layout.names[i]);
    if (at) {
      from[i] = *at;
      ++common;
    }
  }
  if (common == 0) {
    return Status::Error(path + ": none of its markers is one of the database layout's");
  }
  MarkerAnimation a;
  a.name = std::filesystem::path(path).stem().string();
  a.rate_hz = take->meta.rate_hz;
  a.frames = frames;
  a.xyz.assign(static_cast<size_t>(frames) * 3 * layout.names.size(), std::nanf(""));
  for (int64_t f = 0; f < frames; ++f) {
    const float* in = take->frame(f);
    float* out = a.xyz.data() + static_cast<size_t>(f) * 3 * layout.names.size();
    for (size_t i = 0; i < from.size(); ++i) {
      if (from[i] >= 0) std::copy(in + 3 * from[i], in + 3 * from[i] + 3, out + 3 * i);
    }
  }
  return a;
}

namespace {

Status CheckAnimation(const FaceRig& rig, const MarkerAnimation& a) {
  if (a.frames < 1) return Status::Error(a.name + ": the animation has no frames");
  if (a.xyz.size() != static_cast<size_t>(a.frames) * 3 * rig.layout_markers()) {
    return Status::Error(a.name + ": its frames are not of the database layout's " +
                         std::to_string(rig.layout_markers()) + " markers");
  }
  return Status::Ok();
}

}  // namespace

Result<std::vector<uint8_t>> ExportGlb(const FaceRig& rig,
                                       const MarkerAnimation& animation,
                                       double rate_hz,
                                       int64_t* frames_out) {
  EFASE_RETURN_IF_ERROR(CheckAnimation(rig, animation));
  if (!(animation.rate_hz > 0)) return Status::Error("glTF export: the animation has no rate");
  if (rate_hz < 0 || !std::isfinite(rate_hz)) {
    return Status::Error("glTF export: the rate must be positive (0: the animation's own)");
  }
  const double rate = rate_hz > 0 ? rate_hz : animation.rate_hz;
  const double seconds = static_cast<double>(animation.frames) / animation.rate_hz;
  const int64_t frames = std::max<int64_t>(1, std::llround(std::floor(seconds * rate + 1e-9)));
  const size_t per_frame = animation.xyz.size() / static_cast<size_t>(animation.frames);
  const size_t v3 = rig.mesh().vertices.size();
  EFASE_RETURN_IF_ERROR(face::CheckGltfAnimationSize(frames, rig.mesh().vertex_count())
                            .WithContext(animation.name + " at " + FormatRate(rate) + " Hz"));
  if (frames_out) *frames_out = frames;
  face::GltfAnimation out;
  out.name = animation.name;
  out.rate_hz = rate;
  out.frames = static_cast<int>(frames);
  out.vertices.resize(v3 * static_cast<size_t>(frames));
  for (int64_t f = 0; f < frames; ++f) {
    const int64_t source = std::min<int64_t>(
        animation.frames - 1,
        static_cast<int64_t>(std::floor(static_cast<double>(f) * animation.rate_hz / rate + 1e-9)));
    rig.Deform(animation.xyz.data() + static_cast<size_t>(source) * per_frame,
               out.vertices.data() + static_cast<size_t>(f) * v3);
  }
  return face::WriteGlb(rig.mesh(), out);
}

Result<std::string> ExportLiveLink(const FaceRig& rig, const MarkerAnimation& animation) {
  const face::BlendshapeSet& set = rig.blendshapes();
  std::vector<int> arkit(set.names.size(), -1);
  int named = 0;
  for (size_t k = 0; k < set.names.size(); ++k) {
    arkit[k] = face::ArkitShapeIndex(set.names[k]);
    named += arkit[k] >= 0;
  }
  if (named == 0) {
    return Status::Error("face model " + rig.name() +
                         " has no ARKit blendshapes (morph targets named like JawOpen in a glTF "
                         "mesh), so its curves cannot be fitted");
  }
  EFASE_RETURN_IF_ERROR(CheckAnimation(rig, animation));
  const size_t per_frame = animation.xyz.size() / static_cast<size_t>(animation.frames);
  const std::vector<float>& neutral = rig.mesh().vertices;
  std::vector<float> vertices(neutral.size()), displacement(neutral.size());
  std::vector<face::LiveLinkFrame> frames(static_cast<size_t>(animation.frames));
  const bool head = animation.poses.size() == static_cast<size_t>(animation.frames);
  for (int64_t f = 0; f < animation.frames; ++f) {
    rig.Deform(animation.xyz.data() + static_cast<size_t>(f) * per_frame, vertices.data());
    for (size_t i = 0; i < vertices.size(); ++i) displacement[i] = vertices[i] - neutral[i];
    Result<std::vector<double>> w = face::FitBlendshapeWeights(set, displacement);
    if (!w.ok()) return w.status();
    face::LiveLinkFrame& out = frames[static_cast<size_t>(f)];
    out.weights.assign(face::ArkitShapeNames().size(), 0.0);
    for (size_t k = 0; k < arkit.size(); ++k) {
      if (arkit[k] >= 0) out.weights[static_cast<size_t>(arkit[k])] = (*w)[k];
    }
    if (head) HeadAngles(animation.poses[0], animation.poses[static_cast<size_t>(f)], out);
  }
  return face::WriteLiveLinkCsv(frames, animation.rate_hz);
}

}  // namespace efase::pipeline
