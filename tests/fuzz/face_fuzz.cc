// libFuzzer target for the face model readers: glTF (.glb and .gltf, external buffers looked up
// in a folder that does not exist), Wavefront OBJ, and marker correspondence JSON against a
// small fixed mesh. Any bytes must give a result or a one-line error naming the input; a mesh
// that parses has indices in range and finite coordinates, and writes and reads back (glTF
// through WriteGlbModel, OBJ through WriteObj, a correspondence through WriteCorrespondence)
// the same.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "face/correspondence.h"
#include "face/gltf.h"
#include "face/mesh.h"
#include "tests/face/face_fixture.h"

namespace {

using efase::Result;
using efase::face::BlendshapeSet;
using efase::face::Correspondence;
using efase::face::GltfModel;
using efase::face::Mesh;

// Round trips hold for models of at most this many values (bigger ones only cost time) and
// coordinates well inside float's range (metres and back may round past it).
constexpr size_t kRoundTripValues = 200000;
constexpr float kRoundTripMm = 1e30f;

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "face_fuzz: invariant violated: %s\n", what);
    std::abort();
  }
}

void RequireOneLine(const std::string& message, const std::string& name) {
  if (message.rfind(name + ":", 0) != 0) std::fprintf(stderr, "%s\n", message.c_str());
  Require(message.rfind(name + ":", 0) == 0, "an error names the input");
  Require(message.find('\n') == std::string::npos, "an error is one line");
}

void CheckMesh(const Mesh& m) {
  Require(!m.vertices.empty() && m.vertices.size() % 3 == 0, "vertices are V x 3, V > 0");
  Require(!m.triangles.empty() && m.triangles.size() % 3 == 0, "triangles are T x 3, T > 0");
  for (float v : m.vertices) Require(std::isfinite(v), "finite coordinates");
  for (int32_t i : m.triangles) Require(i >= 0 && i < m.vertex_count(), "indices in range");
}

bool Moderate(const std::vector<float>& values) {
  for (float v : values) {
    if (!(std::abs(v) < kRoundTripMm)) return false;
  }
  return true;
}

bool Near(float a, float b) { return std::abs(a - b) <= 1e-5f * std::max(std::abs(a), 1.0f); }

// The model written by WriteGlbModel reads back with the same triangles, names and values.
void CheckGlbRoundTrip(const GltfModel& m) {
  const BlendshapeSet& s = m.blendshapes;
  if (m.mesh.vertices.size() + s.deltas.size() > kRoundTripValues) return;
  if (!Moderate(m.mesh.vertices) || !Moderate(s.deltas)) return;
  Result<std::vector<uint8_t>> glb = efase::face::WriteGlbModel(m.mesh, s);
  if (!glb.ok()) std::fprintf(stderr, "%s\n", glb.message().c_str());
  Require(glb.ok(), "WriteGlbModel accepts what ParseGltf returns");
  Result<GltfModel> back = efase::face::ParseGltf(*glb, "back.glb", "/nonexistent");
  if (!back.ok()) std::fprintf(stderr, "%s\n", back.message().c_str());
  Require(back.ok(), "ParseGltf reads what WriteGlbModel wrote");
  Require(back->mesh.triangles == m.mesh.triangles, "same triangles after a round trip");
  Require(back->blendshapes.names == s.names, "same target names after a round trip");
  Require(back->blendshapes.vertices == s.vertices, "same blendshape vertices after a round trip");
  Require(back->mesh.vertices.size() == m.mesh.vertices.size(), "same vertex count");
  Require(back->blendshapes.deltas.size() == s.deltas.size(), "same delta count");
  for (size_t i = 0; i < s.deltas.size(); ++i) {
    Require(Near(back->blendshapes.deltas[i], s.deltas[i]), "same deltas after a round trip");
  }
  for (size_t i = 0; i < m.mesh.vertices.size(); ++i) {
    Require(Near(back->mesh.vertices[i], m.mesh.vertices[i]), "same vertices after a round trip");
  }
}

void FuzzGltf(const uint8_t* data, size_t size) {
  const std::vector<uint8_t> bytes(data, data + size);
  Result<GltfModel> m = efase::face::ParseGltf(bytes, "fuzz.glb", "/nonexistent/efase_face_fuzz");
  if (!m.ok()) return RequireOneLine(m.message(), "fuzz.glb");
  CheckMesh(m->mesh);
  const BlendshapeSet& s = m->blendshapes;
  Require(s.deltas.size() == s.names.size() * m->mesh.vertices.size(), "deltas are K x V x 3");
  Require(s.names.empty() ? s.vertices == 0 : s.vertices == m->mesh.vertex_count(),
          "blendshapes of the mesh's vertices");
  for (float v : s.deltas) Require(std::isfinite(v), "finite deltas");
  CheckGlbRoundTrip(*m);
}

void FuzzObj(std::string_view text) {
  Result<Mesh> m = efase::face::ParseObj(text, "fuzz.obj");
  if (!m.ok()) return RequireOneLine(m.message(), "fuzz.obj");
  CheckMesh(*m);
  // WriteObj's fixed-point lines hold coordinates up to about 1e30 mm.
  if (m->vertices.size() > kRoundTripValues || !Moderate(m->vertices)) return;
  Result<Mesh> back = efase::face::ParseObj(efase::face::WriteObj(*m), "back.obj");
  Require(back.ok(), "ParseObj reads what WriteObj wrote");
  Require(back->triangles == m->triangles, "same faces after an OBJ round trip");
  Require(back->vertices.size() == m->vertices.size(), "same vertices after an OBJ round trip");
  // Any mesh from an OBJ goes through glTF as well.
  GltfModel model;
  model.mesh = *m;
  CheckGlbRoundTrip(model);
}

void FuzzCorrespondence(std::string_view text) {
  static const Mesh mesh = efase::face::GridFace(4, 4);
  static const std::vector<std::string> known = {"ULO_C", "LC_L", "LC_R", "NB", "CH_L"};
  Result<Correspondence> c = efase::face::ParseCorrespondence(text, "fuzz.json", mesh, known);
  if (!c.ok()) return RequireOneLine(c.message(), "fuzz.json");
  Require(c->markers.size() == c->points.size(), "a point per marker");
  Require(c->markers.size() >= 4, "at least 4 markers");
  for (const efase::face::SurfacePoint& p : c->points) {
    Require(p.triangle >= 0 && p.triangle < mesh.triangle_count(), "triangles in range");
    Require(std::isfinite(p.u) && std::isfinite(p.v), "finite barycentric weights");
  }
  for (float v : efase::face::SurfacePositions(mesh, *c)) Require(std::isfinite(v), "on the mesh");
  Result<Correspondence> back = efase::face::ParseCorrespondence(
      efase::face::WriteCorrespondence(*c), "back.json", mesh, known);
  if (!back.ok()) std::fprintf(stderr, "%s\n", back.message().c_str());
  Require(back.ok(), "ParseCorrespondence reads what WriteCorrespondence wrote");
  Require(back->markers == c->markers, "same markers after a round trip");
  for (size_t i = 0; i < c->points.size(); ++i) {
    Require(back->points[i].triangle == c->points[i].triangle &&
                back->points[i].u == c->points[i].u && back->points[i].v == c->points[i].v,
            "same surface points after a round trip");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  FuzzGltf(data, size);
  FuzzObj(text);
  FuzzCorrespondence(text);
  return 0;
}
