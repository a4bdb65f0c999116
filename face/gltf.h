#pragma once

// A deformed face's animation as binary glTF 2.0 (.glb), for Blender, three.js and other tools:
// the neutral mesh (positions, normals, triangles), one morph target per animation frame (its
// vertex displacements from the neutral mesh) and an animation of the morph weights that shows
// frame k from k / rate seconds on (STEP interpolation), so every frame is exactly the deformed
// mesh. Millimetres become metres (glTF's unit); the face keeps its orientation (y up, z
// forward: glTF's +Z is the front of a model).

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"

#include "face/mesh.h"

namespace efase::face {

struct GltfAnimation {
  std::string name = "face";
  double rate_hz = 120;
  int frames = 0;
  std::vector<float> vertices;  // frames × V × 3, mm: the deformed mesh at each frame
};

// The .glb bytes. Errors: no frames, a vertex count that does not match the mesh, a rate that
// is not positive, more than 10,000 frames (morph targets are one per frame), non-finite
// vertices.
Result<std::vector<uint8_t>> WriteGlb(const Mesh& neutral, const GltfAnimation& animation);

}  // namespace efase::face
