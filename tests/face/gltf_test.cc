// The glTF export, checked the way a loader reads it: the GLB container, every accessor inside
// its buffer view and the buffer, morph targets and animation weights that agree, and each
// frame rebuilt from the file equal to the deformed mesh. Then the reader: our own files read
// back, hand-written .gltf files (data URIs, external buffers, interleaved views, node
// transforms, non-indexed triangles), and each malformed file refused with its reason.

#include "face/gltf.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/face/face_fixture.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::face {
namespace {

using nlohmann::json;

uint32_t U32(const std::vector<uint8_t>& b, size_t at) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | b[at + i];
  return v;
}

struct Glb {
  json doc;
  std::vector<uint8_t> bin;
};

// Reads the container and checks what every glTF loader relies on.
Glb Validate(const std::vector<uint8_t>& glb) {
  Glb out;
  EXPECT_GE(glb.size(), 28u);
  EXPECT_EQ(U32(glb, 0), 0x46546C67u) << "magic glTF";
  EXPECT_EQ(U32(glb, 4), 2u) << "version 2";
  EXPECT_EQ(U32(glb, 8), glb.size()) << "the header's length";
  const uint32_t json_length = U32(glb, 12);
  EXPECT_EQ(U32(glb, 16), 0x4E4F534Au) << "the JSON chunk first";
  EXPECT_EQ(json_length % 4, 0u);
  out.doc = json::parse(glb.begin() + 20, glb.begin() + 20 + json_length);
  const size_t bin_at = 20 + json_length;
  const uint32_t bin_length = U32(glb, bin_at);
  EXPECT_EQ(U32(glb, bin_at + 4), 0x004E4942u) << "then BIN";
  EXPECT_EQ(bin_at + 8 + bin_length, glb.size());
  out.bin.assign(glb.begin() + bin_at + 8, glb.end());
  const json& d = out.doc;
  EXPECT_EQ(d["asset"]["version"], "2.0");
  EXPECT_EQ(d["buffers"][0]["byteLength"], bin_length);
  for (const json& v : d["bufferViews"]) {
    EXPECT_LE(v["byteOffset"].get<size_t>() + v["byteLength"].get<size_t>(), bin_length);
    EXPECT_EQ(v["byteOffset"].get<size_t>() % 4, 0u);
  }
  for (const json& a : d["accessors"]) {
    const json& view = d["bufferViews"][a["bufferView"].get<size_t>()];
    const std::string type = a["type"];
    const size_t components = type == "VEC3" ? 3 : type == "SCALAR" ? 1 : 0;
    EXPECT_NE(components, 0u) << type;
    EXPECT_TRUE(a["componentType"] == 5126 || a["componentType"] == 5125);
    EXPECT_EQ(a["count"].get<size_t>() * components * 4, view["byteLength"].get<size_t>());
  }
  return out;
}

std::vector<float> FloatsOf(const Glb& g, int accessor) {
  const json& a = g.doc["accessors"][accessor];
  const json& v = g.doc["bufferViews"][a["bufferView"].get<size_t>()];
  std::vector<float> out(v["byteLength"].get<size_t>() / 4);
  std::memcpy(out.data(), g.bin.data() + v["byteOffset"].get<size_t>(), out.size() * 4);
  return out;
}

TEST(GltfExport, EveryFrameIsTheDeformedMeshAndTheFileHoldsTogether) {
  const Mesh mesh = GridFace(12, 14);
  GltfAnimation a;
  a.frames = 5;
  a.rate_hz = 120;
  for (int f = 0; f < a.frames; ++f) {
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      a.vertices.push_back(mesh.vertices[i] + static_cast<float>(f * std::sin(0.3 * i)));
    }
  }
  Result<std::vector<uint8_t>> glb = WriteGlb(mesh, a);
  ASSERT_TRUE(glb.ok()) << glb.message();
  const Glb g = Validate(*glb);
  const json& primitive = g.doc["meshes"][0]["primitives"][0];
  ASSERT_EQ(primitive["targets"].size(), 5u);
  EXPECT_EQ(g.doc["meshes"][0]["weights"].size(), 5u);
  const json& position = g.doc["accessors"][primitive["attributes"]["POSITION"].get<int>()];
  EXPECT_EQ(position["count"], mesh.vertex_count());
  EXPECT_TRUE(position.contains("min") && position.contains("max"));
  EXPECT_EQ(g.doc["accessors"][primitive["indices"].get<int>()]["count"], mesh.triangles.size());
  const json& sampler = g.doc["animations"][0]["samplers"][0];
  EXPECT_EQ(sampler["interpolation"], "STEP");
  const std::vector<float> times = FloatsOf(g, sampler["input"]);
  const std::vector<float> weights = FloatsOf(g, sampler["output"]);
  ASSERT_EQ(times.size(), 5u);
  ASSERT_EQ(weights.size(), 25u) << "a weight per target per key";
  EXPECT_NEAR(times[3], 3 / 120.0, 1e-7);
  const std::vector<float> neutral = FloatsOf(g, primitive["attributes"]["POSITION"].get<int>());
  for (int f = 0; f < 5; ++f) {
    // The weights at key f: target f alone.
    for (int t = 0; t < 5; ++t) EXPECT_EQ(weights[5 * f + t], t == f ? 1.0f : 0.0f);
    const json& target = primitive["targets"][f];
    EXPECT_TRUE(g.doc["accessors"][target["POSITION"].get<int>()].contains("min"));
    const std::vector<float> delta = FloatsOf(g, target["POSITION"].get<int>());
    double worst = 0;
    for (size_t i = 0; i < neutral.size(); ++i) {
      const double metres = neutral[i] + delta[i];
      worst = std::max(worst, std::abs(metres * 1000 - a.vertices[f * neutral.size() + i]));
    }
    EXPECT_LT(worst, 1e-3) << "mm, frame " << f;
  }
}

TEST(GltfExport, RefusesWhatItCannotWrite) {
  const Mesh mesh = GridFace(2, 2);
  GltfAnimation a;
  EXPECT_FALSE(WriteGlb(mesh, a).ok());
  a.frames = 2;
  a.vertices.assign(mesh.vertices.size(), 0);  // one frame's worth for two frames
  const Result<std::vector<uint8_t>> short_frames = WriteGlb(mesh, a);
  ASSERT_FALSE(short_frames.ok());
  EXPECT_THAT(short_frames.message(), HasSubstr("for 2 frames"));
  a.vertices.assign(2 * mesh.vertices.size(), NAN);
  EXPECT_FALSE(WriteGlb(mesh, a).ok());
  a.vertices.assign(2 * mesh.vertices.size(), 1);
  a.rate_hz = 0;
  EXPECT_FALSE(WriteGlb(mesh, a).ok());
  // Sizes are refused before any frame is made: too many frames, or too much for one file.
  EXPECT_TRUE(CheckGltfAnimationSize(kMaxGltfFrames, 1000).ok());
  const Status frames = CheckGltfAnimationSize(kMaxGltfFrames + 1, 1000);
  EXPECT_THAT(frames.message(), HasSubstr("choose a lower rate")) << frames.message();
  const Status large = CheckGltfAnimationSize(2000, 20000);
  EXPECT_THAT(large.message(), HasSubstr("too large for one file (at most 1118 frames of it)"))
      << large.message();
}

// ---- Reading ----

std::string Base64(const std::vector<uint8_t>& bytes) {
  static const char kDigits[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (size_t i = 0; i < bytes.size(); i += 3) {
    const size_t n = std::min<size_t>(3, bytes.size() - i);
    uint32_t v = 0;
    for (size_t k = 0; k < 3; ++k) v = v << 8 | (k < n ? bytes[i + k] : 0);
    for (size_t k = 0; k < 4; ++k) out.push_back(k <= n ? kDigits[(v >> (18 - 6 * k)) & 63] : '=');
  }
  return out;
}

void PutFloats(std::vector<uint8_t>& bin, size_t at, std::initializer_list<float> values) {
  for (float v : values) {
    std::memcpy(bin.data() + at, &v, 4);
    at += 4;
  }
}

// A square of 4 vertices (metres, z = 0) interleaved with normals in one bufferView of stride
// 24, two triangles of UNSIGNED_SHORT indices, and a morph target lifting every vertex 1 cm;
// the mesh sits in a child node (turned 90 degrees about z) of a node that moves and scales it.
struct Handmade {
  json doc;
  std::vector<uint8_t> bin;  // buffer 0, written as a data URI unless the test gives a uri
};

Handmade Square() {
  Handmade h;
  h.bin.assign(156, 0);
  const float corners[4][2] = {{0, 0}, {0.1f, 0}, {0.1f, 0.1f}, {0, 0.1f}};
  for (int v = 0; v < 4; ++v) {
    PutFloats(h.bin, 24 * v, {corners[v][0], corners[v][1], 0, 0, 0, 1});
    PutFloats(h.bin, 108 + 12 * v, {0, 0, 0.01f});
  }
  const uint16_t indices[6] = {0, 1, 2, 0, 2, 3};
  std::memcpy(h.bin.data() + 96, indices, sizeof indices);
  h.doc = json::parse(R"({
    "asset": {"version": "2.0"},
    "scene": 0,
    "scenes": [{"nodes": [0]}],
    "nodes": [{"children": [1], "translation": [0.01, 0.02, 0.03], "scale": [2, 2, 2]},
              {"mesh": 0, "rotation": [0, 0, 0.7071067811865476, 0.7071067811865476]}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2,
                                "targets": [{"POSITION": 3}]}],
                "extras": {"targetNames": ["jawOpen"]}}],
    "buffers": [{"byteLength": 156}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 96, "byteStride": 24},
                    {"buffer": 0, "byteOffset": 96, "byteLength": 12},
                    {"buffer": 0, "byteOffset": 108, "byteLength": 48}],
    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                   "min": [0, 0, 0], "max": [0.1, 0.1, 0]},
                  {"bufferView": 0, "byteOffset": 12, "componentType": 5126, "count": 4,
                   "type": "VEC3"},
                  {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"},
                  {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC3"}]
  })");
  return h;
}

std::vector<uint8_t> Bytes(const std::string& text) { return {text.begin(), text.end()}; }

Result<GltfModel> Parse(const Handmade& h, const std::string& base_dir = "/nonexistent") {
  json doc = h.doc;
  if (!doc["buffers"][0].contains("uri")) {
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + Base64(h.bin);
  }
  return ParseGltf(Bytes(doc.dump()), "square.gltf", base_dir);
}

// Checks the square as the nodes place it: x' = t + 2 R x, R turning x into y, in mm.
void ExpectPlacedSquare(const GltfModel& m) {
  const float expected[4][3] = {{10, 20, 30}, {10, 220, 30}, {-190, 220, 30}, {-190, 20, 30}};
  ASSERT_EQ(m.mesh.vertex_count(), 4);
  for (int v = 0; v < 4; ++v) {
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(m.mesh.vertices[3 * v + k], expected[v][k], 1e-4);
  }
  EXPECT_EQ(m.mesh.triangles, (std::vector<int32_t>{0, 1, 2, 0, 2, 3}));
  ASSERT_EQ(m.blendshapes.names, std::vector<std::string>{"jawOpen"});
  EXPECT_EQ(m.blendshapes.vertices, 4);
  ASSERT_EQ(m.blendshapes.deltas.size(), 12u);
  for (int v = 0; v < 4; ++v) {
    EXPECT_NEAR(m.blendshapes.deltas[3 * v], 0, 1e-5);
    EXPECT_NEAR(m.blendshapes.deltas[3 * v + 1], 0, 1e-5);
    EXPECT_NEAR(m.blendshapes.deltas[3 * v + 2], 20, 1e-4) << "1 cm, scaled by 2";
  }
}

// Expects `r` to have failed with a message naming the file and containing `reason`.
void ExpectRefused(const Result<GltfModel>& r, const std::string& file, const std::string& reason) {
  ASSERT_FALSE(r.ok()) << "expected: " << reason;
  EXPECT_EQ(r.message().rfind(file + ": ", 0), 0u) << r.message();
  EXPECT_THAT(r.message(), HasSubstr(reason)) << r.message();
  EXPECT_EQ(r.message().find('\n'), std::string::npos) << r.message();
}

TEST(GltfImport, ReadsBackAnAnimationWrittenByWriteGlb) {
  const Mesh mesh = GridFace(12, 14);
  GltfAnimation a;
  a.frames = 4;
  for (int f = 0; f < a.frames; ++f) {
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      a.vertices.push_back(mesh.vertices[i] + static_cast<float>((f + 1) * std::cos(0.7 * i)));
    }
  }
  Result<std::vector<uint8_t>> glb = WriteGlb(mesh, a);
  ASSERT_TRUE(glb.ok()) << glb.message();
  Result<GltfModel> m = ParseGltf(*glb, "face.glb", "/nonexistent");
  ASSERT_TRUE(m.ok()) << m.message();
  ASSERT_EQ(m->mesh.vertices.size(), mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    EXPECT_NEAR(m->mesh.vertices[i], mesh.vertices[i], 1e-3) << i;
  }
  EXPECT_EQ(m->mesh.triangles, mesh.triangles);
  const BlendshapeSet& s = m->blendshapes;
  ASSERT_EQ(s.names.size(), 4u) << "a blendshape per frame";
  EXPECT_EQ(s.names[2], "target_2");
  EXPECT_EQ(s.vertices, mesh.vertex_count());
  ASSERT_EQ(s.deltas.size(), 4 * mesh.vertices.size());
  for (size_t i = 0; i < s.deltas.size(); ++i) {
    EXPECT_NEAR(s.deltas[i], a.vertices[i] - mesh.vertices[i % mesh.vertices.size()], 1e-3) << i;
  }
}

TEST(GltfImport, ReadsBackAModelWrittenByWriteGlbModel) {
  const Mesh mesh = GridFace(6, 7);
  BlendshapeSet shapes;
  shapes.names = {"jawOpen", "mouthSmileLeft", "eyeBlinkRight"};
  shapes.vertices = mesh.vertex_count();
  for (size_t i = 0; i < 3 * mesh.vertices.size(); ++i) {
    shapes.deltas.push_back(static_cast<float>(5 * std::sin(0.11 * i)));
  }
  Result<std::vector<uint8_t>> glb = WriteGlbModel(mesh, shapes);
  ASSERT_TRUE(glb.ok()) << glb.message();
  const Glb g = Validate(*glb);
  EXPECT_FALSE(g.doc.contains("animations"));
  EXPECT_EQ(g.doc["meshes"][0]["weights"], json::array({0, 0, 0}));
  Result<GltfModel> m = ParseGltf(*glb, "model.glb", "/nonexistent");
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_EQ(m->mesh.triangles, mesh.triangles);
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    EXPECT_NEAR(m->mesh.vertices[i], mesh.vertices[i], 1e-3) << i;
  }
  EXPECT_EQ(m->blendshapes.names, shapes.names);
  EXPECT_EQ(m->blendshapes.vertices, mesh.vertex_count());
  ASSERT_EQ(m->blendshapes.deltas.size(), shapes.deltas.size());
  for (size_t i = 0; i < shapes.deltas.size(); ++i) {
    EXPECT_NEAR(m->blendshapes.deltas[i], shapes.deltas[i], 1e-4) << i;
  }
  // Without blendshapes: no morph targets, and none read back.
  glb = WriteGlbModel(mesh, BlendshapeSet{});
  ASSERT_TRUE(glb.ok()) << glb.message();
  m = ParseGltf(*glb, "model.glb", "/nonexistent");
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_TRUE(m->blendshapes.names.empty());
  EXPECT_TRUE(m->blendshapes.deltas.empty());
  EXPECT_EQ(m->blendshapes.vertices, 0);
}

TEST(GltfImport, ReadsTextWithADataUriAStrideAndNodeTransforms) {
  Result<GltfModel> m = Parse(Square());
  ASSERT_TRUE(m.ok()) << m.message();
  ExpectPlacedSquare(*m);
  // The other media type for buffers, and a matrix instead of translation and scale.
  Handmade h = Square();
  h.doc["buffers"][0]["uri"] = "data:application/gltf-buffer;base64," + Base64(h.bin);
  h.doc["nodes"][0].erase("translation");
  h.doc["nodes"][0].erase("scale");
  h.doc["nodes"][0]["matrix"] = {2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0.01, 0.02, 0.03, 1};
  m = Parse(h);
  ASSERT_TRUE(m.ok()) << m.message();
  ExpectPlacedSquare(*m);
}

TEST(GltfImport, ReadsAnExternalBufferBesideTheFile) {
  const std::filesystem::path dir = efase::testing::CreateTestDir() / "k\xC3\xB6pfe";
  std::filesystem::create_directories(dir);
  Handmade h = Square();
  h.doc["buffers"][0]["uri"] = "square%20data.bin";  // percent-encoded, as URIs are
  std::ofstream(dir / "square data.bin", std::ios::binary)
      .write(reinterpret_cast<const char*>(h.bin.data()), h.bin.size());
  std::ofstream(dir / "square.gltf") << h.doc.dump(2);
  Result<GltfModel> m = ReadGltf((dir / "square.gltf").string());
  ASSERT_TRUE(m.ok()) << m.message();
  ExpectPlacedSquare(*m);
}

TEST(GltfImport, ReadsNonIndexedTrianglesAndMergesPrimitives) {
  Handmade h = Square();
  json& primitives = h.doc["meshes"][0]["primitives"];
  primitives[0].erase("indices");
  h.doc["accessors"][0]["count"] = 3;  // the first three vertices: one triangle
  h.doc["accessors"][3]["count"] = 3;
  json second = primitives[0];
  second["indices"] = 2;
  second["targets"] = json::array({json::object()});  // a target that does not move it
  h.doc["accessors"].push_back(h.doc["accessors"][0]);
  h.doc["accessors"][4]["count"] = 4;
  second["attributes"]["POSITION"] = 4;
  primitives.push_back(second);
  json lines = second;
  lines["mode"] = 1;  // LINES: skipped
  primitives.push_back(lines);
  Result<GltfModel> m = Parse(h);
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_EQ(m->mesh.vertex_count(), 7);
  EXPECT_EQ(m->mesh.triangles, (std::vector<int32_t>{0, 1, 2, 3, 4, 5, 3, 5, 6}));
  EXPECT_NEAR(m->mesh.vertices[3 * 4 + 1], 220, 1e-4) << "the second primitive placed too";
  ASSERT_EQ(m->blendshapes.deltas.size(), 21u);
  EXPECT_NEAR(m->blendshapes.deltas[3 * 2 + 2], 20, 1e-4);
  EXPECT_EQ(m->blendshapes.deltas[3 * 5 + 2], 0) << "the empty target moves nothing";
}

TEST(GltfImport, ReadsMeshZeroWhenNoNodeHasAMesh) {
  Handmade h = Square();
  h.doc.erase("nodes");
  h.doc.erase("scenes");
  h.doc.erase("scene");
  Result<GltfModel> m = Parse(h);
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_NEAR(m->mesh.vertices[3 * 2], 100, 1e-4) << "untransformed";
  EXPECT_NEAR(m->mesh.vertices[3 * 2 + 1], 100, 1e-4);
}

TEST(GltfImport, RefusesWhatIsNotGltf) {
  ExpectRefused(ParseGltf(Bytes("solid cube\nendsolid\n"), "a.gltf", "."), "a.gltf", "not glTF");
  ExpectRefused(ParseGltf(Bytes("{\"asset\": {"), "a.gltf", "."), "a.gltf", "not JSON");
  ExpectRefused(ParseGltf({}, "a.gltf", "."), "a.gltf", "not glTF");
  Handmade h = Square();
  h.doc["asset"]["version"] = "1.0";
  ExpectRefused(Parse(h), "square.gltf", "only 2.x");
  h.doc.erase("asset");
  ExpectRefused(Parse(h), "square.gltf", "no asset.version");
}

TEST(GltfImport, RefusesATruncatedOrInconsistentGlb) {
  Result<std::vector<uint8_t>> glb = WriteGlbModel(GridFace(3, 3), BlendshapeSet{});
  ASSERT_TRUE(glb.ok()) << glb.message();
  std::vector<uint8_t> cut(glb->begin(), glb->end() - 10);
  ExpectRefused(ParseGltf(cut, "m.glb", "."), "m.glb", "truncated");
  cut.assign(glb->begin(), glb->begin() + 9);
  ExpectRefused(ParseGltf(cut, "m.glb", "."), "m.glb", "truncated");
  std::vector<uint8_t> patched = *glb;
  patched[4] = 1;
  ExpectRefused(ParseGltf(patched, "m.glb", "."), "m.glb", "GLB version 1");
  patched = *glb;
  patched[15] = 0x7f;  // the JSON chunk's length
  ExpectRefused(ParseGltf(patched, "m.glb", "."), "m.glb", "runs past");
  patched = *glb;
  const size_t bin_at = 20 + U32(*glb, 12);
  patched[bin_at + 2] = 1;  // the BIN chunk 64 KiB longer
  ExpectRefused(ParseGltf(patched, "m.glb", "."), "m.glb", "runs past");
  patched = *glb;
  patched.resize(bin_at);  // no BIN chunk for buffer 0
  patched[8] = static_cast<uint8_t>(bin_at);
  patched[9] = static_cast<uint8_t>(bin_at >> 8);
  ExpectRefused(ParseGltf(patched, "m.glb", "."), "m.glb", "BIN chunk");
}

TEST(GltfImport, RefusesAccessorsAndViewsOutsideTheirBuffers) {
  Handmade h = Square();
  h.doc["accessors"][0]["count"] = 5;
  ExpectRefused(Parse(h), "square.gltf", "outside its buffer view");
  h = Square();
  h.doc["accessors"][0]["byteOffset"] = 24;
  ExpectRefused(Parse(h), "square.gltf", "outside its buffer view");
  h = Square();
  h.doc["bufferViews"][2]["byteLength"] = 60;
  ExpectRefused(Parse(h), "square.gltf", "runs past the end of buffer 0");
  h = Square();
  h.doc["buffers"][0]["byteLength"] = 4294967296.0;
  ExpectRefused(Parse(h), "square.gltf", "fewer than its byteLength");
  h = Square();
  h.doc["bufferViews"][0]["byteStride"] = 8;
  ExpectRefused(Parse(h), "square.gltf", "shorter than an element");
  h = Square();
  h.doc["accessors"][2]["bufferView"] = 7;
  ExpectRefused(Parse(h), "square.gltf", "bufferView 7 does not exist");
}

TEST(GltfImport, RefusesBadIndicesAndEmptyMeshes) {
  Handmade h = Square();
  const uint16_t nine = 9;
  std::memcpy(h.bin.data() + 96 + 2 * 4, &nine, 2);
  ExpectRefused(Parse(h), "square.gltf", "index 4 is 9, past its 4 vertices");
  h = Square();
  h.doc["accessors"][2]["count"] = 0;
  ExpectRefused(Parse(h), "square.gltf", "no triangles");
  h = Square();
  h.doc["accessors"][2]["count"] = 5;
  ExpectRefused(Parse(h), "square.gltf", "not whole triangles");
  h = Square();
  h.doc["accessors"][0]["count"] = 0;
  h.doc["meshes"][0]["primitives"][0].erase("indices");
  h.doc["meshes"][0]["primitives"][0].erase("targets");
  ExpectRefused(Parse(h), "square.gltf", "no vertices");
  h = Square();
  h.doc["meshes"][0]["primitives"][0]["mode"] = 1;
  ExpectRefused(Parse(h), "square.gltf", "no TRIANGLES primitives");
  h = Square();
  h.doc["accessors"][2]["componentType"] = 5122;  // SHORT
  ExpectRefused(Parse(h), "square.gltf", "indices are not UNSIGNED_BYTE");
}

TEST(GltfImport, RefusesNonFiniteAndNonFloatPositions) {
  Handmade h = Square();
  PutFloats(h.bin, 24 * 2 + 4, {NAN});
  ExpectRefused(Parse(h), "square.gltf", "vertex 2 is not finite");
  h = Square();
  PutFloats(h.bin, 108 + 12 * 3, {INFINITY});
  ExpectRefused(Parse(h), "square.gltf", "morph target 0 POSITION (accessor 3): vertex 3");
  h = Square();
  h.doc["accessors"][0]["normalized"] = true;
  ExpectRefused(Parse(h), "square.gltf", "is normalized");
  h = Square();
  h.doc["accessors"][0]["componentType"] = 5123;
  ExpectRefused(Parse(h), "square.gltf", "is not FLOAT VEC3");
  h = Square();
  h.doc["accessors"][0]["sparse"] = {{"count", 1}};
  ExpectRefused(Parse(h), "square.gltf", "sparse accessors are not supported");
}

TEST(GltfImport, RefusesRequiredExtensionsAndMismatchedTargets) {
  Handmade h = Square();
  h.doc["extensionsUsed"] = {"KHR_draco_mesh_compression"};
  h.doc["extensionsRequired"] = {"KHR_draco_mesh_compression"};
  ExpectRefused(Parse(h), "square.gltf", "KHR_draco_mesh_compression, which is not supported");
  h = Square();
  json second = h.doc["meshes"][0]["primitives"][0];
  second.erase("targets");
  h.doc["meshes"][0]["primitives"].push_back(second);
  ExpectRefused(Parse(h), "square.gltf", "primitive 1 has 0 morph targets, primitive 0 has 1");
  h = Square();
  h.doc["accessors"][3]["count"] = 3;
  ExpectRefused(Parse(h), "square.gltf", "3 positions for 4 vertices");
}

TEST(GltfImport, RefusesExternalBuffersOutsideItsFolder) {
  const std::filesystem::path dir = efase::testing::CreateTestDir();
  Handmade h = Square();
  for (const char* uri : {"/etc/hostname", "file:///etc/hostname", "C:\\data.bin"}) {
    h.doc["buffers"][0]["uri"] = uri;
    ExpectRefused(Parse(h, dir.string()), "square.gltf", "is absolute");
  }
  h.doc["buffers"][0]["uri"] = "../square.bin";
  ExpectRefused(Parse(h, dir.string()), "square.gltf", "contains \"..\"");
  h.doc["buffers"][0]["uri"] = "%2E%2E/square.bin";
  ExpectRefused(Parse(h, dir.string()), "square.gltf", "contains \"..\"");
  h.doc["buffers"][0]["uri"] = "missing.bin";
  ExpectRefused(Parse(h, dir.string()), "square.gltf", "external file 'missing.bin' is missing");
  // A file shorter than the buffer.
  std::ofstream(dir / "short.bin", std::ios::binary)
      .write(reinterpret_cast<const char*>(h.bin.data()), 100);
  h.doc["buffers"][0]["uri"] = "short.bin";
  ExpectRefused(Parse(h, dir.string()), "square.gltf", "holds 100 bytes, fewer than");
  h.doc["buffers"][0]["uri"] = "data:application/octet-stream;base64,AAAA";
  ExpectRefused(Parse(h, dir.string()), "square.gltf", "holds 3 bytes, fewer than");
  h.doc["buffers"][0]["uri"] = "data:application/octet-stream;base64,A*AA";
  ExpectRefused(Parse(h, dir.string()), "square.gltf", "not valid base64");
  ExpectRefused(
      ReadGltf((dir / "none.gltf").string()), (dir / "none.gltf").string(), "cannot read");
}

TEST(GltfImport, WriteGlbModelRefusesWhatItCannotWrite) {
  const Mesh mesh = GridFace(2, 2);
  BlendshapeSet shapes;
  shapes.names = {"jawOpen"};
  shapes.vertices = mesh.vertex_count() + 1;
  shapes.deltas.assign(3 * shapes.vertices, 0);
  Result<std::vector<uint8_t>> r = WriteGlbModel(mesh, shapes);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), HasSubstr("blendshapes of 10 vertices for a mesh of 9")) << r.message();
  shapes.vertices = mesh.vertex_count();
  r = WriteGlbModel(mesh, shapes);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), HasSubstr("30 delta values for 1 shapes")) << r.message();
  shapes.deltas.assign(mesh.vertices.size(), NAN);
  r = WriteGlbModel(mesh, shapes);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.message(), HasSubstr("not finite")) << r.message();
  Mesh bad = mesh;
  bad.vertices[4] = INFINITY;
  EXPECT_FALSE(WriteGlbModel(bad, BlendshapeSet{}).ok());
  bad = mesh;
  bad.triangles[5] = 9;
  EXPECT_FALSE(WriteGlbModel(bad, BlendshapeSet{}).ok());
  EXPECT_FALSE(WriteGlbModel(Mesh{}, BlendshapeSet{}).ok());
}

}  // namespace
}  // namespace efase::face
