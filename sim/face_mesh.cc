#include "sim/face_mesh.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "face/gltf.h"

namespace efase::sim {
namespace {

// The mesh covers the markers' outline seen from the front and 4 mm around it (the face from
// the forehead's markers to the jaw line's: below the jaw is the neck, which the markers do not
// say how to move), a grid of 2.5 mm with a vertex moved onto each marker.
constexpr double kSpacingMm = 2.5;
constexpr double kHalfWidthMm = 78;
constexpr double kHalfHeightMm = 95;
constexpr double kCentreYMm = -2;

// The markers' outline seen from the front (their convex hull in x, y), counter-clockwise.
std::vector<std::array<double, 2>> Outline() {
  std::vector<std::array<double, 2>> p;
  for (const FaceMarker& m : DefaultFace().markers) p.push_back({m.neutral[0], m.neutral[1]});
  std::sort(p.begin(), p.end());
  auto cross = [](const auto& o, const auto& a, const auto& b) {
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  };
  std::vector<std::array<double, 2>> hull(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {  // lower chain
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], p[i]) <= 0) --k;
    hull[k++] = p[i];
  }
  for (size_t i = p.size() - 1, lower = k + 1; i-- > 0;) {  // upper chain
    while (k >= lower && cross(hull[k - 2], hull[k - 1], p[i]) <= 0) --k;
    hull[k++] = p[i];
  }
  hull.resize(k - 1);
  return hull;
}

// Inside the markers' outline or within the margin of it.
bool OnFace(double x, double y) {
  static const std::vector<std::array<double, 2>> outline = Outline();
  constexpr double margin = 4;  // mm
  bool inside = true;
  double nearest = 1e300;
  for (size_t i = 0; i < outline.size(); ++i) {
    const auto& a = outline[i];
    const auto& b = outline[(i + 1) % outline.size()];
    const double ex = b[0] - a[0], ey = b[1] - a[1];
    if (ex * (y - a[1]) - ey * (x - a[0]) < 0) inside = false;
    const double t =
        std::clamp(((x - a[0]) * ex + (y - a[1]) * ey) / (ex * ex + ey * ey), 0.0, 1.0);
    nearest = std::min(nearest, std::hypot(x - a[0] - t * ex, y - a[1] - t * ey));
  }
  return inside || nearest <= margin;
}

// How much of a shape a vertex at x takes when only one half of the face moves (left: x > 0):
// all of it beyond 5 mm from the midline, half on it.
float HalfShare(float x, double side) {
  return static_cast<float>(std::clamp(0.5 + side * x / 10.0, 0.0, 1.0));
}

struct Shape {
  const char* name;
  double side;  // +1 the face's left half, -1 its right half, 0 both
  FaceControls on;
  FaceControls base;  // the shape is the motion from `base` to `on`
};

std::vector<Shape> Shapes() {
  auto with = [](auto set) {
    FaceControls c;
    set(c);
    return c;
  };
  const FaceControls rest;
  const FaceControls open = with([](FaceControls& c) { c.jaw_deg = 20; });
  std::vector<Shape> shapes = {
      {"JawOpen", 0, open, rest},
      {"MouthClose",
       0,
       with([](FaceControls& c) {
         c.jaw_deg = 20;
         c.closure = 1;
       }),
       open},
      {"MouthPucker", 0, with([](FaceControls& c) { c.round = 1; }), rest},
      {"MouthRollLower", 0, with([](FaceControls& c) { c.tuck = 1; }), rest},
      {"BrowInnerUp", 0, with([](FaceControls& c) { c.inner_brow_raise = 1; }), rest},
  };
  struct Sided {
    const char* left;
    const char* right;
    FaceControls on;
  };
  const Sided sided[] = {
      {"MouthSmileLeft", "MouthSmileRight", with([](FaceControls& c) { c.smile = 1; })},
      {"MouthFrownLeft", "MouthFrownRight", with([](FaceControls& c) { c.corner_depress = 1; })},
      {"MouthStretchLeft", "MouthStretchRight", with([](FaceControls& c) { c.spread = 1; })},
      {"MouthUpperUpLeft", "MouthUpperUpRight", with([](FaceControls& c) { c.upper_raise = 1; })},
      {"MouthLowerDownLeft", "MouthLowerDownRight", with([](FaceControls& c) { c.lip_open = 1; })},
      {"MouthPressLeft", "MouthPressRight", with([](FaceControls& c) { c.lip_press = 1; })},
      {"CheekSquintLeft", "CheekSquintRight", with([](FaceControls& c) { c.cheek_raise = 1; })},
      {"BrowDownLeft", "BrowDownRight", with([](FaceControls& c) { c.brow_lower = 1; })},
      {"EyeBlinkLeft", "EyeBlinkRight", with([](FaceControls& c) { c.blink = 1; })},
  };
  for (const Sided& s : sided) {
    shapes.push_back({s.left, 1, s.on, rest});
    shapes.push_back({s.right, -1, s.on, rest});
  }
  return shapes;
}

Status WriteBytes(const std::filesystem::path& path, const void* data, size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) return Status::Error("cannot write " + path.string());
  return Status::Ok();
}

}  // namespace

face::Mesh DefaultFaceMesh() {
  face::Mesh mesh;
  const int columns = static_cast<int>(std::floor(2 * kHalfWidthMm / kSpacingMm)) + 1;
  const int rows = static_cast<int>(std::floor(2 * kHalfHeightMm / kSpacingMm)) + 1;
  const double x0 = -kSpacingMm * (columns - 1) / 2.0;
  const double y0 = kCentreYMm - kSpacingMm * (rows - 1) / 2.0;
  std::vector<int32_t> index(static_cast<size_t>(columns) * rows, -1);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < columns; ++c) {
      const double x = x0 + kSpacingMm * c;
      const double y = y0 + kSpacingMm * r;
      if (!OnFace(x, y)) continue;
      index[static_cast<size_t>(r) * columns + c] = mesh.vertex_count();
      mesh.vertices.insert(
          mesh.vertices.end(),
          {static_cast<float>(x), static_cast<float>(y), static_cast<float>(FaceSurfaceZ(x, y))});
    }
  }
  // Each marker on a vertex of its own: the one nearest it, when that is free and within the
  // cell around the marker (two markers closer than a cell leave the second between vertices).
  std::vector<bool> taken(static_cast<size_t>(mesh.vertex_count()), false);
  for (const FaceMarker& m : DefaultFace().markers) {
    const int c = static_cast<int>(std::lround((m.neutral[0] - x0) / kSpacingMm));
    const int r = static_cast<int>(std::lround((m.neutral[1] - y0) / kSpacingMm));
    if (c < 0 || c >= columns || r < 0 || r >= rows) continue;
    const int32_t v = index[static_cast<size_t>(r) * columns + c];
    if (v < 0 || taken[static_cast<size_t>(v)]) continue;
    taken[static_cast<size_t>(v)] = true;
    for (int k = 0; k < 3; ++k) mesh.vertices[3 * v + k] = static_cast<float>(m.neutral[k]);
  }
  // Two triangles a cell, counter-clockwise seen from the front (+z); a cell's corner off the
  // face drops the triangles that use it.
  auto at = [&](int r, int c) { return index[static_cast<size_t>(r) * columns + c]; };
  for (int r = 0; r + 1 < rows; ++r) {
    for (int c = 0; c + 1 < columns; ++c) {
      const int32_t a = at(r, c), b = at(r, c + 1), d = at(r + 1, c), e = at(r + 1, c + 1);
      if (a >= 0 && b >= 0 && e >= 0) mesh.triangles.insert(mesh.triangles.end(), {a, b, e});
      if (a >= 0 && e >= 0 && d >= 0) mesh.triangles.insert(mesh.triangles.end(), {a, e, d});
    }
  }
  return mesh;
}

face::BlendshapeSet DefaultFaceBlendshapes(const face::Mesh& mesh) {
  const FaceModel& model = DefaultFace();
  const SurfaceMotion motion(model, mesh.vertices);
  face::BlendshapeSet set;
  set.vertices = mesh.vertex_count();
  std::vector<float> on(mesh.vertices.size()), base(mesh.vertices.size());
  for (const Shape& s : Shapes()) {
    motion.Move(s.on, on.data());
    motion.Move(s.base, base.data());
    set.names.push_back(s.name);
    for (size_t i = 0; i < on.size(); ++i) {
      const float share = s.side == 0 ? 1.0f : HalfShare(mesh.vertices[i - i % 3], s.side);
      set.deltas.push_back(share * (on[i] - base[i]));
    }
  }
  return set;
}

face::Correspondence DefaultFaceCorrespondence(const face::Mesh& mesh) {
  face::Correspondence c;
  for (const FaceMarker& m : DefaultFace().markers) {
    const float p[3] = {static_cast<float>(m.neutral[0]),
                        static_cast<float>(m.neutral[1]),
                        static_cast<float>(m.neutral[2])};
    double best = std::numeric_limits<double>::max();
    face::SurfacePoint nearest;
    for (int t = 0; t < mesh.triangle_count(); ++t) {
      double d2 = 0;
      const face::SurfacePoint s = face::NearestOnTriangle(mesh, t, p, &d2);
      if (d2 < best) {
        best = d2;
        nearest = s;
      }
    }
    c.markers.push_back(m.name);
    c.points.push_back(nearest);
  }
  return c;
}

Status WriteDefaultFaceModel(const std::string& dir) {
  const std::filesystem::path folder(dir);
  const face::Mesh mesh = DefaultFaceMesh();
  const std::string obj = face::WriteObj(mesh);
  EFASE_RETURN_IF_ERROR(WriteBytes(folder / "face.obj", obj.data(), obj.size()));
  Result<std::vector<uint8_t>> glb = face::WriteGlbModel(mesh, DefaultFaceBlendshapes(mesh));
  if (!glb.ok()) return glb.status();
  EFASE_RETURN_IF_ERROR(WriteBytes(folder / "face.glb", glb->data(), glb->size()));
  const std::string correspondence = face::WriteCorrespondence(DefaultFaceCorrespondence(mesh));
  return WriteBytes(
      folder / "face.correspondence.json", correspondence.data(), correspondence.size());
}

}  // namespace efase::sim
