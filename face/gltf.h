#pragma once

// Face models in glTF 2.0. Writing, as binary glTF (.glb) for Blender, three.js and other tools:
// a deformed face's animation (the neutral mesh's positions, normals and triangles, one morph
// target per animation frame holding its vertex displacements from the neutral mesh, and an
// animation of the morph weights that shows frame k from k / rate seconds on, with STEP
// interpolation, so every frame is exactly the deformed mesh), or a mesh with its blendshapes
// as named morph targets. Reading, from .glb or .gltf (JSON with base64 data URIs or buffer
// files beside it): one mesh, its primitives merged, placed by its node's transform, and its
// morph targets as blendshapes. Millimetres become metres in the file (glTF's unit) and back;
// the face keeps its orientation (y up, z forward: glTF's +Z is the front of a model).

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"

#include "face/blendshapes.h"
#include "face/mesh.h"

namespace efase::face {

struct GltfAnimation {
  std::string name = "face";
  double rate_hz = 120;
  int frames = 0;
  std::vector<float> vertices;  // frames × V × 3, mm: the deformed mesh at each frame
};

// At most this many frames: a morph target a frame, and the weights animation holds every
// target's weight at every frame (frames² numbers).
inline constexpr int kMaxGltfFrames = 3000;
// At most this many deformed-vertex coordinates (frames × V × 3) in one file (about 256 MB).
inline constexpr int64_t kMaxGltfValues = int64_t{1} << 26;

// The animation as .glb bytes. Errors: no frames, a vertex count that does not match the mesh, a
// rate that is not positive, more than kMaxGltfFrames frames or kMaxGltfValues coordinates,
// non-finite vertices.
Result<std::vector<uint8_t>> WriteGlb(const Mesh& neutral, const GltfAnimation& animation);

// The checks of frame count and size WriteGlb makes, before the frames are made.
Status CheckGltfAnimationSize(int64_t frames, int vertices);

// The neutral mesh and its blendshapes (shape k displaces every vertex by its deltas, in mm) as
// a .glb: POSITION, NORMAL and indices, one morph target per shape, the shapes' names in
// mesh.extras.targetNames (Blender's and three.js's convention) and the mesh's weights all 0; no
// animation. An empty set writes no morph targets. Errors: a mesh without vertices or triangles,
// a triangle index out of range, blendshapes of another vertex count, deltas that are not
// shapes × V × 3, non-finite vertices or deltas.
Result<std::vector<uint8_t>> WriteGlbModel(const Mesh& neutral, const BlendshapeSet& shapes);

struct GltfModel {
  Mesh mesh;                  // mm, in the glTF scene's frame (the mesh's node transform applied)
  BlendshapeSet blendshapes;  // the morph targets (mm, same frame); empty when there are none
};

// Reads a glTF 2.0 file's face mesh from its bytes: binary .glb (header, JSON chunk, optional
// BIN chunk, which is buffer 0 when that buffer has no uri) or .gltf JSON, whose buffers are
// base64 data URIs (application/octet-stream or application/gltf-buffer) or files relative to
// `base_dir` (no absolute paths, no ".."). The mesh is that of the first node with one, depth
// first from the default scene (else scene 0, else node 0), with that node's world transform
// applied (its parents' and its own matrix or translation, rotation and scale); mesh 0 as it is
// when no node has a mesh. All its TRIANGLES primitives (mode 4) are merged into one Mesh,
// other modes skipped; positions must be FLOAT VEC3, indices unsigned bytes, shorts or ints, or
// absent (consecutive triples). Morph target k of every primitive becomes blendshape k, its
// displacements turned by the transform's linear part, named from mesh.extras.targetNames
// (else "target_<k>"). Normals, texture coordinates, materials, skins and animations are not
// read. Metres become millimetres.
//
// Errors, one line naming `name`: not glTF, a version other than 2.x, a truncated file or
// chunk, a buffer shorter than its byteLength, a bufferView or accessor outside its buffer, an
// index out of range, no vertices or no triangles, non-finite coordinates, sparse accessors,
// positions that are not plain floats, primitives with different numbers of morph targets, a
// required extension (extensionsRequired; e.g. Draco compression), an external buffer that is
// absolute, goes up with "..", or is missing.
Result<GltfModel> ParseGltf(const std::vector<uint8_t>& bytes,
                            const std::string& name,
                            const std::string& base_dir);
// The same for a file; external buffers are looked up in its folder, and errors name `path`.
Result<GltfModel> ReadGltf(const std::string& path);

}  // namespace efase::face
