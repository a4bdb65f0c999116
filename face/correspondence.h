#pragma once

// Which point of a face mesh each database marker sits on, and how the database's head frame
// lies in the mesh's: a similarity (scale, rotation, translation) taking marker positions (mm,
// head frame, head motion removed) into mesh coordinates. Kept as a JSON file beside the mesh:
//
//   {"format": "efase-face-correspondence", "version": 1,
//    "transform": {"scale": s, "rotation": [9 numbers, row-major], "translation": [x, y, z]},
//    "markers": [{"name": "ULO_C", "vertex": 123},
//                {"name": "LC_L", "triangle": 5, "barycentric": [u, v]}, ...]}
//
// A point on a triangle (a, b, c) with barycentric (u, v) is (1 - u - v) a + u b + v c.
// FitCorrespondence makes one: the neutral marker layout is fitted to the mesh by iterated
// closest points with a similarity, and each marker is projected to its nearest surface point.

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

#include "face/mesh.h"

namespace efase::face {

struct SurfacePoint {
  int triangle = 0;
  float u = 0, v = 0;  // barycentric weights of the triangle's 2nd and 3rd vertices
};

struct Similarity {
  double scale = 1;
  std::array<double, 9> rotation = {1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major
  std::array<double, 3> translation = {0, 0, 0};

  // s R p + t into `out` (3 floats).
  void Apply(const float* p, float* out) const;
};

struct Correspondence {
  Similarity transform;              // database head frame -> mesh
  std::vector<std::string> markers;  // names, in the order of `points`
  std::vector<SurfacePoint> points;
};

// Parses a correspondence file for `mesh`; every marker must be one of `known` (the database
// layout's names; empty: any names). Errors, one line each: not JSON or not this format, a marker
// named twice or not in the layout, a vertex or triangle out of range, a barycentric point outside
// its triangle (the marker would be off the mesh), a rotation that is not one.
Result<Correspondence> ParseCorrespondence(std::string_view text,
                                           const std::string& name,
                                           const Mesh& mesh,
                                           const std::vector<std::string>& known);
std::string WriteCorrespondence(const Correspondence& c);

// The correspondence's points on the mesh (P × 3, mm, mesh frame).
std::vector<float> SurfacePositions(const Mesh& mesh, const Correspondence& c);

// The point of triangle `t` nearest `p`, and its squared distance.
SurfacePoint NearestOnTriangle(const Mesh& mesh, int t, const float* p, double* distance2);

struct FitOptions {
  bool scale = true;     // a similarity; false: rigid
  int iterations = 100;  // of closest points and refits, at most
  // Where some of the markers are on this mesh (another layout's correspondence, say): the
  // markers named in both place the layout before the closest-point iterations begin. Without
  // one, the layout starts where its coordinates put it.
  const Correspondence* guide = nullptr;
  Status Check() const;
};

struct FitReport {
  double rms_mm = 0;  // markers to the mesh surface after the fit
  double max_mm = 0;
  std::string worst;  // the marker farthest from the surface
  int iterations = 0;
};

// Fits the neutral layout (`neutral`: markers × 3, mm, in the order of `names`) to the mesh and
// projects each marker to its nearest surface point. Errors: fewer than 4 markers, a missing
// (NaN) neutral position, bad options.
Result<Correspondence> FitCorrespondence(const Mesh& mesh,
                                         const std::vector<std::string>& names,
                                         const std::vector<float>& neutral,
                                         const FitOptions& options,
                                         FitReport* report);

}  // namespace efase::face
