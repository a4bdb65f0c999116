// The glTF export, checked the way a loader reads it: the GLB container, every accessor inside
// its buffer view and the buffer, morph targets and animation weights that agree, and each
// frame rebuilt from the file equal to the deformed mesh.

#include "face/gltf.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/face/face_fixture.h"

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
  EXPECT_NE(short_frames.message().find("for 2 frames"), std::string::npos);
  a.vertices.assign(2 * mesh.vertices.size(), NAN);
  EXPECT_FALSE(WriteGlb(mesh, a).ok());
  a.vertices.assign(2 * mesh.vertices.size(), 1);
  a.rate_hz = 0;
  EXPECT_FALSE(WriteGlb(mesh, a).ok());
}

}  // namespace
}  // namespace efase::face
