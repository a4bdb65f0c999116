#include "face/mesh.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "base/text.h"

namespace efase::face {
namespace {

Status LineError(const std::string& name, int line, const std::string& what) {
  return Status::Error(name + ":" + std::to_string(line) + ": " + what);
}

}  // namespace

Result<Mesh> ParseObj(std::string_view text, const std::string& name) {
  Mesh mesh;
  int line_no = 0;
  size_t at = 0;
  std::vector<int32_t> face;
  while (at <= text.size()) {
    size_t end = text.find('\n', at);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = Trim(text.substr(at, end - at));
    at = end + 1;
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string_view> fields = SplitWhitespace(line);
    if (fields[0] == "v") {
      if (fields.size() < 4) return LineError(name, line_no, "a vertex needs x, y and z");
      for (int k = 1; k <= 3; ++k) {
        const std::optional<float> v = ParseFloat(fields[k]);
        if (!v || !std::isfinite(*v)) {
          return LineError(
              name,
              line_no,
              "vertex coordinate '" + Printable(fields[k]) + "' is not a finite number");
        }
        mesh.vertices.push_back(*v);
      }
    } else if (fields[0] == "f") {
      if (fields.size() < 4) return LineError(name, line_no, "a face needs at least 3 vertices");
      face.clear();
      const long long count = mesh.vertex_count();
      for (size_t i = 1; i < fields.size(); ++i) {
        const std::string_view ref = fields[i].substr(0, fields[i].find('/'));
        const std::optional<long long> index = ParseInt(ref);
        if (!index || *index == 0) {
          return LineError(
              name, line_no, "face vertex '" + Printable(fields[i]) + "' is not a vertex number");
        }
        // 1-based; negative counts back from the last vertex read so far.
        const long long zero_based = *index > 0 ? *index - 1 : count + *index;
        if (zero_based < 0 || zero_based >= count) {
          return LineError(name,
                           line_no,
                           "face vertex " + std::to_string(*index) + " is not one of the " +
                               std::to_string(count) + " vertices read so far");
        }
        face.push_back(static_cast<int32_t>(zero_based));
      }
      for (size_t i = 1; i + 1 < face.size(); ++i) {
        mesh.triangles.insert(mesh.triangles.end(), {face[0], face[i], face[i + 1]});
      }
    }
    if (end == text.size()) break;
  }
  if (mesh.vertices.empty()) return Status::Error(name + ": no vertices (v lines): not a mesh");
  if (mesh.triangles.empty()) {
    return Status::Error(name + ": " + std::to_string(mesh.vertex_count()) +
                         " vertices but no faces (f lines): a face model needs its surface");
  }
  return mesh;
}

Result<Mesh> ReadObj(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot read the mesh");
  std::stringstream text;
  text << in.rdbuf();
  return ParseObj(text.str(), path);
}

std::string WriteObj(const Mesh& mesh) {
  std::string out;
  out.reserve(mesh.vertices.size() * 12 + mesh.triangles.size() * 8);
  char line[192];  // three floats of up to 39 digits and 4 decimals each fit
  for (int v = 0; v < mesh.vertex_count(); ++v) {
    std::snprintf(line,
                  sizeof line,
                  "v %.4f %.4f %.4f\n",
                  mesh.vertices[3 * v],
                  mesh.vertices[3 * v + 1],
                  mesh.vertices[3 * v + 2]);
    out += line;
  }
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    std::snprintf(line,
                  sizeof line,
                  "f %d %d %d\n",
                  mesh.triangles[3 * t] + 1,
                  mesh.triangles[3 * t + 1] + 1,
                  mesh.triangles[3 * t + 2] + 1);
    out += line;
  }
  return out;
}

std::vector<float> VertexNormals(const Mesh& mesh) {
  std::vector<double> n(mesh.vertices.size(), 0.0);
  const float* p = mesh.vertices.data();
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    const int a = mesh.triangles[3 * t], b = mesh.triangles[3 * t + 1],
              c = mesh.triangles[3 * t + 2];
    double e1[3], e2[3];
    for (int k = 0; k < 3; ++k) {
      e1[k] = p[3 * b + k] - p[3 * a + k];
      e2[k] = p[3 * c + k] - p[3 * a + k];
    }
    // The cross product's length is twice the area: larger faces weigh more.
    const double cr[3] = {e1[1] * e2[2] - e1[2] * e2[1],
                          e1[2] * e2[0] - e1[0] * e2[2],
                          e1[0] * e2[1] - e1[1] * e2[0]};
    for (int v : {a, b, c}) {
      for (int k = 0; k < 3; ++k) n[3 * v + k] += cr[k];
    }
  }
  std::vector<float> out(n.size());
  for (size_t v = 0; v < n.size() / 3; ++v) {
    const double len =
        std::sqrt(n[3 * v] * n[3 * v] + n[3 * v + 1] * n[3 * v + 1] + n[3 * v + 2] * n[3 * v + 2]);
    for (int k = 0; k < 3; ++k)
      out[3 * v + k] = len > 0 ? static_cast<float>(n[3 * v + k] / len) : 0.0f;
  }
  return out;
}

}  // namespace efase::face
