#pragma once

// A face mesh: vertices (mm) and triangles, read from Wavefront OBJ. Polygons are split into
// triangle fans; texture coordinates and normals in the file are not kept (normals are computed
// when needed).

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace efase::face {

struct Mesh {
  std::vector<float> vertices;     // V × 3, mm
  std::vector<int32_t> triangles;  // T × 3 vertex indices, counter-clockwise seen from outside

  int vertex_count() const { return static_cast<int>(vertices.size() / 3); }
  int triangle_count() const { return static_cast<int>(triangles.size() / 3); }
};

// Parses OBJ text ("v x y z", "f a b c ...", with a/b/c, a//c and negative indices; other
// statements ignored). `name` names the input in errors, each with its line. Errors: no
// vertices, no faces, an index out of range, a face of fewer than 3 vertices, a non-finite
// coordinate.
Result<Mesh> ParseObj(std::string_view text, const std::string& name);
Result<Mesh> ReadObj(const std::string& path);

// The mesh as OBJ text (vertices to 1e-4 mm, 1-based faces).
std::string WriteObj(const Mesh& mesh);

// Per-vertex normals (area-weighted face normals, normalized), V × 3.
std::vector<float> VertexNormals(const Mesh& mesh);

}  // namespace efase::face
