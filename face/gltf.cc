#include "face/gltf.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <optional>

#include <nlohmann/json.hpp>

#include "base/text.h"

#include "face/gltf_format.h"

namespace efase::face {
namespace {

using nlohmann::json;
using namespace gltf_format;

// ---- Writing ----

// The binary chunk being assembled, with its buffer views and accessors.
class Builder {
 public:
  // Appends floats as a buffer view and a VEC3/SCALAR accessor; returns the accessor's index.
  int Floats(
      const std::vector<float>& values, const char* type, int components, bool bounds, int target) {
    const size_t view = Append(values.data(), values.size() * sizeof(float), target);
    json accessor = {{"bufferView", view},
                     {"componentType", kFloat},
                     {"count", values.size() / components},
                     {"type", type}};
    if (bounds) {
      std::vector<float> lo(components, std::numeric_limits<float>::max());
      std::vector<float> hi(components, std::numeric_limits<float>::lowest());
      for (size_t i = 0; i < values.size(); ++i) {
        lo[i % components] = std::min(lo[i % components], values[i]);
        hi[i % components] = std::max(hi[i % components], values[i]);
      }
      accessor["min"] = lo;
      accessor["max"] = hi;
    }
    accessors.push_back(accessor);
    return static_cast<int>(accessors.size() - 1);
  }
  int Indices(const std::vector<int32_t>& indices) {
    const size_t view =
        Append(indices.data(), indices.size() * sizeof(int32_t), kElementArrayBuffer);
    accessors.push_back({{"bufferView", view},
                         {"componentType", kUnsignedInt},
                         {"count", indices.size()},
                         {"type", "SCALAR"}});
    return static_cast<int>(accessors.size() - 1);
  }

  std::vector<uint8_t> bin;
  json views = json::array();
  json accessors = json::array();

 private:
  size_t Append(const void* data, size_t bytes, int target) {
    while (bin.size() % 4 != 0) bin.push_back(0);
    json view = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes}};
    if (target) view["target"] = target;
    const auto* p = static_cast<const uint8_t*>(data);
    bin.insert(bin.end(), p, p + bytes);
    views.push_back(view);
    return views.size() - 1;
  }
};

void PutU32(std::vector<uint8_t>& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<uint8_t>(v >> (8 * i)));
}

// The neutral mesh as one TRIANGLES primitive (positions in metres, normals, indices) in `b`.
json MeshPrimitive(Builder& b, const Mesh& mesh) {
  std::vector<float> positions(mesh.vertices.size());
  for (size_t i = 0; i < positions.size(); ++i)
    positions[i] = static_cast<float>(mesh.vertices[i] * kMetresPerMm);
  const int position = b.Floats(positions, "VEC3", 3, true, kArrayBuffer);
  const int normal = b.Floats(VertexNormals(mesh), "VEC3", 3, false, kArrayBuffer);
  const int indices = b.Indices(mesh.triangles);
  json primitive = {{"attributes", {{"POSITION", position}, {"NORMAL", normal}}},
                    {"indices", indices},
                    {"mode", kTriangles}};
  return primitive;
}

// A morph target displacing the vertices by `delta_mm` (V × 3, mm), written in metres.
json MorphTarget(Builder& b, const float* delta_mm, size_t v3) {
  std::vector<float> metres(v3);
  for (size_t i = 0; i < v3; ++i) metres[i] = static_cast<float>(delta_mm[i] * kMetresPerMm);
  json target = {{"POSITION", b.Floats(metres, "VEC3", 3, true, kArrayBuffer)}};
  return target;
}

// The GLB container (glTF 2.0, "GLB File Format Specification"): a 12-byte header (magic, version
// 2, total length), the JSON chunk padded with spaces to 4 bytes, then the BIN chunk padded with
// zeros. Sets `doc`'s single buffer to the BIN chunk. `what` names the content in the size error.
Result<std::vector<uint8_t>> AssembleGlb(json doc, std::vector<uint8_t> bin, const char* what) {
  while (bin.size() % 4 != 0) bin.push_back(0);
  const json buffer = {{"byteLength", bin.size()}};
  doc["buffers"] = json::array({buffer});
  // Names not in UTF-8 (JSON's encoding) get U+FFFD rather than an exception.
  std::string text = doc.dump(-1, ' ', false, json::error_handler_t::replace);
  while (text.size() % 4 != 0) text.push_back(' ');
  const size_t total = 12 + 8 + text.size() + 8 + bin.size();
  if (total > 0xffffffffu) {
    return Status::Error(std::string("glTF: the ") + what + " is larger than 4 GB");
  }
  std::vector<uint8_t> out;
  out.reserve(total);
  PutU32(out, kGlbMagic);
  PutU32(out, 2);
  PutU32(out, static_cast<uint32_t>(total));
  PutU32(out, static_cast<uint32_t>(text.size()));
  PutU32(out, kJsonChunk);
  out.insert(out.end(), text.begin(), text.end());
  PutU32(out, static_cast<uint32_t>(bin.size()));
  PutU32(out, kBinChunk);
  out.insert(out.end(), bin.begin(), bin.end());
  return out;
}

// Errors WriteGlbModel gives for a mesh it could not write as a valid file.
Status CheckMeshToWrite(const Mesh& mesh) {
  if (mesh.vertices.empty() || mesh.vertices.size() % 3 != 0 || mesh.triangles.empty() ||
      mesh.triangles.size() % 3 != 0) {
    return Status::Error("glTF: the mesh needs vertices and triangles (" +
                         std::to_string(mesh.vertices.size()) + " coordinates, " +
                         std::to_string(mesh.triangles.size()) + " triangle indices)");
  }
  for (float v : mesh.vertices) {
    if (!std::isfinite(v)) return Status::Error("glTF: a mesh vertex is not finite");
  }
  for (int32_t i : mesh.triangles) {
    if (i < 0 || i >= mesh.vertex_count()) {
      return Status::Error("glTF: triangle index " + std::to_string(i) + " is not one of the " +
                           std::to_string(mesh.vertex_count()) + " vertices");
    }
  }
  return Status::Ok();
}

}  // namespace

Status CheckGltfAnimationSize(int64_t frames, int vertices) {
  if (frames < 1) return Status::Error("glTF: an animation needs at least one frame");
  if (frames > kMaxGltfFrames) {
    return Status::Error("glTF: " + std::to_string(frames) +
                         " frames are too many for one morph target a frame (at most " +
                         std::to_string(kMaxGltfFrames) + "): choose a lower rate");
  }
  if (frames * 3 * static_cast<int64_t>(vertices) > kMaxGltfValues) {
    return Status::Error("glTF: " + std::to_string(frames) + " frames of a mesh of " +
                         std::to_string(vertices) +
                         " vertices are too large for one file (at most " +
                         std::to_string(kMaxGltfValues / (3 * std::max(vertices, 1))) +
                         " frames of it): choose a lower rate");
  }
  return Status::Ok();
}

Result<std::vector<uint8_t>> WriteGlb(const Mesh& neutral, const GltfAnimation& a) {
  const size_t v3 = neutral.vertices.size();
  EFASE_RETURN_IF_ERROR(CheckGltfAnimationSize(a.frames, neutral.vertex_count()));
  if (!(a.rate_hz > 0)) return Status::Error("glTF: the frame rate must be positive");
  if (a.vertices.size() != v3 * static_cast<size_t>(a.frames)) {
    return Status::Error("glTF: " + std::to_string(a.vertices.size()) + " vertex coordinates for " +
                         std::to_string(a.frames) + " frames of a mesh of " +
                         std::to_string(neutral.vertex_count()) + " vertices");
  }
  for (float v : a.vertices) {
    if (!std::isfinite(v)) return Status::Error("glTF: a deformed vertex is not finite");
  }
  Builder b;
  json primitive = MeshPrimitive(b, neutral);
  json targets = json::array();
  std::vector<float> delta(v3);
  for (int f = 0; f < a.frames; ++f) {
    const float* frame = a.vertices.data() + v3 * f;
    for (size_t i = 0; i < v3; ++i) delta[i] = frame[i] - neutral.vertices[i];
    targets.push_back(MorphTarget(b, delta.data(), v3));
  }
  primitive["targets"] = targets;
  // Frame k's weights: 1 for target k, 0 for the others, from k / rate on.
  std::vector<float> times(a.frames), weights(static_cast<size_t>(a.frames) * a.frames, 0.0f);
  for (int f = 0; f < a.frames; ++f) {
    times[f] = static_cast<float>(f / a.rate_hz);
    weights[static_cast<size_t>(f) * a.frames + f] = 1;
  }
  const int input = b.Floats(times, "SCALAR", 1, true, 0);
  const int output = b.Floats(weights, "SCALAR", 1, false, 0);
  json doc = {
      {"asset", {{"version", "2.0"}, {"generator", "efase"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"name", a.name}}}},
      {"meshes",
       {{{"name", a.name},
         {"primitives", json::array({primitive})},
         {"weights", std::vector<float>(a.frames, 0.0f)}}}},
      {"animations",
       {{{"name", a.name},
         {"samplers", {{{"input", input}, {"output", output}, {"interpolation", "STEP"}}}},
         {"channels", {{{"sampler", 0}, {"target", {{"node", 0}, {"path", "weights"}}}}}}}}},
      {"bufferViews", b.views},
      {"accessors", b.accessors}};
  return AssembleGlb(std::move(doc), std::move(b.bin), "animation");
}

Result<std::vector<uint8_t>> WriteGlbModel(const Mesh& neutral, const BlendshapeSet& shapes) {
  EFASE_RETURN_IF_ERROR(CheckMeshToWrite(neutral));
  const size_t v3 = neutral.vertices.size();
  const bool any = !shapes.names.empty() || !shapes.deltas.empty();
  if (any && shapes.vertices != neutral.vertex_count()) {
    return Status::Error("glTF: blendshapes of " + std::to_string(shapes.vertices) +
                         " vertices for a mesh of " + std::to_string(neutral.vertex_count()));
  }
  if (shapes.deltas.size() != shapes.names.size() * v3) {
    return Status::Error("glTF: " + std::to_string(shapes.deltas.size()) + " delta values for " +
                         std::to_string(shapes.names.size()) + " shapes of " +
                         std::to_string(neutral.vertex_count()) + " vertices");
  }
  for (float v : shapes.deltas) {
    if (!std::isfinite(v)) return Status::Error("glTF: a blendshape delta is not finite");
  }
  Builder b;
  json primitive = MeshPrimitive(b, neutral);
  json mesh = {{"name", "face"}};
  if (!shapes.names.empty()) {
    json targets = json::array();
    for (size_t k = 0; k < shapes.names.size(); ++k) {
      targets.push_back(MorphTarget(b, shapes.deltas.data() + v3 * k, v3));
    }
    primitive["targets"] = targets;
    mesh["weights"] = std::vector<float>(shapes.names.size(), 0.0f);
    mesh["extras"] = {{"targetNames", shapes.names}};
  }
  mesh["primitives"] = json::array({primitive});
  json doc = {{"asset", {{"version", "2.0"}, {"generator", "efase"}}},
              {"scene", 0},
              {"scenes", {{{"nodes", {0}}}}},
              {"nodes", {{{"mesh", 0}, {"name", "face"}}}},
              {"meshes", json::array({mesh})},
              {"bufferViews", b.views},
              {"accessors", b.accessors}};
  return AssembleGlb(std::move(doc), std::move(b.bin), "model");
}

}  // namespace efase::face
