#include "face/gltf.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <nlohmann/json.hpp>

namespace efase::face {
namespace {

using nlohmann::json;

constexpr double kMetresPerMm = 0.001;
constexpr int kFloat = 5126;        // componentType FLOAT
constexpr int kUnsignedInt = 5125;  // componentType UNSIGNED_INT
constexpr int kArrayBuffer = 34962;
constexpr int kElementArrayBuffer = 34963;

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

}  // namespace

Result<std::vector<uint8_t>> WriteGlb(const Mesh& neutral, const GltfAnimation& a) {
  const size_t v3 = neutral.vertices.size();
  if (a.frames < 1) return Status::Error("glTF: an animation needs at least one frame");
  if (a.frames > 10000) {
    return Status::Error("glTF: " + std::to_string(a.frames) +
                         " frames are too many for one morph target a frame (at most 10,000)");
  }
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
  std::vector<float> positions(v3);
  for (size_t i = 0; i < v3; ++i)
    positions[i] = static_cast<float>(neutral.vertices[i] * kMetresPerMm);
  const int position = b.Floats(positions, "VEC3", 3, true, kArrayBuffer);
  const int normal = b.Floats(VertexNormals(neutral), "VEC3", 3, false, kArrayBuffer);
  const int indices = b.Indices(neutral.triangles);
  json targets = json::array();
  std::vector<float> delta(v3);
  for (int f = 0; f < a.frames; ++f) {
    const float* frame = a.vertices.data() + v3 * f;
    for (size_t i = 0; i < v3; ++i) {
      delta[i] = static_cast<float>((frame[i] - neutral.vertices[i]) * kMetresPerMm);
    }
    targets.push_back({{"POSITION", b.Floats(delta, "VEC3", 3, true, kArrayBuffer)}});
  }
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
         {"primitives",
          {{{"attributes", {{"POSITION", position}, {"NORMAL", normal}}},
            {"indices", indices},
            {"mode", 4},
            {"targets", targets}}}},
         {"weights", std::vector<float>(a.frames, 0.0f)}}}},
      {"animations",
       {{{"name", a.name},
         {"samplers", {{{"input", input}, {"output", output}, {"interpolation", "STEP"}}}},
         {"channels", {{{"sampler", 0}, {"target", {{"node", 0}, {"path", "weights"}}}}}}}}},
      {"buffers", {{{"byteLength", 0}}}},
      {"bufferViews", b.views},
      {"accessors", b.accessors}};
  while (b.bin.size() % 4 != 0) b.bin.push_back(0);
  doc["buffers"][0]["byteLength"] = b.bin.size();
  std::string text = doc.dump();
  while (text.size() % 4 != 0) text.push_back(' ');
  std::vector<uint8_t> out;
  const size_t total = 12 + 8 + text.size() + 8 + b.bin.size();
  if (total > 0xffffffffu) return Status::Error("glTF: the animation is larger than 4 GB");
  out.reserve(total);
  PutU32(out, 0x46546C67);  // "glTF"
  PutU32(out, 2);
  PutU32(out, static_cast<uint32_t>(total));
  PutU32(out, static_cast<uint32_t>(text.size()));
  PutU32(out, 0x4E4F534A);  // "JSON"
  out.insert(out.end(), text.begin(), text.end());
  PutU32(out, static_cast<uint32_t>(b.bin.size()));
  PutU32(out, 0x004E4942);  // "BIN"
  out.insert(out.end(), b.bin.begin(), b.bin.end());
  return out;
}

}  // namespace efase::face
