#include "face/correspondence.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <set>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "base/text.h"

namespace efase::face {
namespace {

using nlohmann::json;

Eigen::Vector3d Vertex(const Mesh& m, int v) {
  return {m.vertices[3 * v], m.vertices[3 * v + 1], m.vertices[3 * v + 2]};
}

// The nearest surface point of the whole mesh to `p` (brute force over the triangles).
SurfacePoint Nearest(const Mesh& mesh, const float* p, double* distance2) {
  SurfacePoint best;
  double best_d2 = 1e300;
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    double d2 = 0;
    const SurfacePoint s = NearestOnTriangle(mesh, t, p, &d2);
    if (d2 < best_d2) {
      best_d2 = d2;
      best = s;
    }
  }
  *distance2 = best_d2;
  return best;
}

Eigen::Vector3d At(const Mesh& mesh, const SurfacePoint& s) {
  const int* tri = &mesh.triangles[3 * s.triangle];
  return (1 - s.u - s.v) * Vertex(mesh, tri[0]) + s.u * Vertex(mesh, tri[1]) +
         s.v * Vertex(mesh, tri[2]);
}

}  // namespace

void Similarity::Apply(const float* p, float* out) const {
  for (int r = 0; r < 3; ++r) {
    const double v =
        rotation[3 * r] * p[0] + rotation[3 * r + 1] * p[1] + rotation[3 * r + 2] * p[2];
    out[r] = static_cast<float>(scale * v + translation[r]);
  }
}

SurfacePoint NearestOnTriangle(const Mesh& mesh, int t, const float* point, double* distance2) {
  // Ericson, Real-Time Collision Detection, 5.1.5: by the Voronoi regions of the triangle.
  const int* tri = &mesh.triangles[3 * t];
  const Eigen::Vector3d a = Vertex(mesh, tri[0]), b = Vertex(mesh, tri[1]),
                        c = Vertex(mesh, tri[2]);
  const Eigen::Vector3d p(point[0], point[1], point[2]);
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  double u = 0, v = 0;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  const Eigen::Vector3d bp = p - b, cp = p - c;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp), d5 = ab.dot(cp), d6 = ac.dot(cp);
  const double vc = d1 * d4 - d3 * d2, vb = d5 * d2 - d1 * d6, va = d3 * d6 - d5 * d4;
  if (d1 <= 0 && d2 <= 0) {
    u = v = 0;  // a
  } else if (d3 >= 0 && d4 <= d3) {
    u = 1, v = 0;  // b
  } else if (d6 >= 0 && d5 <= d6) {
    u = 0, v = 1;  // c
  } else if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    u = d1 / (d1 - d3), v = 0;  // edge ab
  } else if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    u = 0, v = d2 / (d2 - d6);  // edge ac
  } else if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));  // edge bc
    u = 1 - w, v = w;
  } else {
    const double denom = 1 / (va + vb + vc);  // inside
    u = vb * denom, v = vc * denom;
  }
  const Eigen::Vector3d q = a + u * ab + v * ac;
  *distance2 = (p - q).squaredNorm();
  return {t, static_cast<float>(u), static_cast<float>(v)};
}

std::vector<float> SurfacePositions(const Mesh& mesh, const Correspondence& c) {
  std::vector<float> out;
  out.reserve(3 * c.points.size());
  for (const SurfacePoint& s : c.points) {
    const Eigen::Vector3d q = At(mesh, s);
    out.insert(out.end(),
               {static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z())});
  }
  return out;
}

namespace {

// The "transform" object of a correspondence file. Errors start with the file's `name`.
Status ParseTransform(const json& t, const std::string& name, Similarity& out) {
  const auto bad = [&](const std::string& why) { return Status::Error(name + ": " + why); };
  const auto numbers = [&](const char* key, size_t n, double* values) -> Status {
    if (!t.contains(key) || !t[key].is_array() || t[key].size() != n) {
      return bad(std::string("transform.") + key + ": " + std::to_string(n) + " numbers");
    }
    for (size_t i = 0; i < n; ++i) {
      if (!t[key][i].is_number() || !std::isfinite(t[key][i].get<double>())) {
        return bad(std::string("transform.") + key + ": not a finite number");
      }
      values[i] = t[key][i].get<double>();
    }
    return Status::Ok();
  };
  if (!t.is_object()) return bad("transform: an object");
  if (!t.contains("scale") || !t["scale"].is_number() || !(t["scale"].get<double>() > 0)) {
    return bad("transform.scale: a number > 0");
  }
  out.scale = t["scale"].get<double>();
  EFASE_RETURN_IF_ERROR(numbers("rotation", 9, out.rotation.data()));
  EFASE_RETURN_IF_ERROR(numbers("translation", 3, out.translation.data()));
  const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> r(out.rotation.data());
  if (!(r * r.transpose()).isApprox(Eigen::Matrix3d::Identity(), 1e-4) || r.determinant() < 0) {
    return bad("transform.rotation is not a rotation");
  }
  return Status::Ok();
}

// Where one marker of a correspondence file sits on the mesh: a vertex (as a corner of the first
// triangle that has it) or a triangle and barycentric coordinates. Errors start with `what`.
Result<SurfacePoint> ParseSurfacePoint(const json& m, const std::string& what, const Mesh& mesh) {
  const auto bad = [&](const std::string& why) { return Status::Error(what + ": " + why); };
  if (m.contains("vertex")) {
    if (!m["vertex"].is_number_integer()) return bad("vertex: an integer");
    const long long v = m["vertex"].get<long long>();
    if (v < 0 || v >= mesh.vertex_count()) {
      return bad("vertex " + std::to_string(v) + " is not one of the mesh's " +
                 std::to_string(mesh.vertex_count()));
    }
    for (int t = 0; t < mesh.triangle_count(); ++t) {
      for (int k = 0; k < 3; ++k) {
        if (mesh.triangles[3 * t + k] == v) {
          return SurfacePoint{t, k == 1 ? 1.0f : 0.0f, k == 2 ? 1.0f : 0.0f};
        }
      }
    }
    return bad("vertex " + std::to_string(v) + " is on no triangle");
  }
  if (!m.contains("triangle") || !m.contains("barycentric")) {
    return bad("give a vertex, or a triangle and its barycentric [u, v]");
  }
  if (!m["triangle"].is_number_integer()) return bad("triangle: an integer");
  const long long t = m["triangle"].get<long long>();
  if (t < 0 || t >= mesh.triangle_count()) {
    return bad("triangle " + std::to_string(t) + " is not one of the mesh's " +
               std::to_string(mesh.triangle_count()));
  }
  const json& b = m["barycentric"];
  if (!b.is_array() || b.size() != 2 || !b[0].is_number() || !b[1].is_number()) {
    return bad("barycentric: [u, v]");
  }
  const double u = b[0].get<double>(), v = b[1].get<double>();
  constexpr double kSlack = 1e-4;
  if (!(u >= -kSlack && v >= -kSlack && u + v <= 1 + kSlack)) {
    return bad("barycentric [" + std::to_string(u) + ", " + std::to_string(v) +
               "] is outside its triangle: the marker would be off the mesh");
  }
  return SurfacePoint{static_cast<int>(t), static_cast<float>(u), static_cast<float>(v)};
}

}  // namespace

Result<Correspondence> ParseCorrespondence(std::string_view text,
                                           const std::string& name,
                                           const Mesh& mesh,
                                           const std::vector<std::string>& known) {
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  const auto bad = [&](const std::string& why) { return Status::Error(name + ": " + why); };
  if (j.is_discarded()) return bad("not valid JSON");
  if (!j.is_object() || !j.contains("format") || !j["format"].is_string() ||
      j["format"].get<std::string>() != "efase-face-correspondence") {
    return bad("not a face correspondence (format \"efase-face-correspondence\")");
  }
  if (!j.contains("version") || j["version"] != 1) return bad("only version 1 is known");
  Correspondence c;
  if (j.contains("transform"))
    EFASE_RETURN_IF_ERROR(ParseTransform(j["transform"], name, c.transform));
  if (!j.contains("markers") || !j["markers"].is_array()) return bad("markers: a list");
  const std::set<std::string> layout(known.begin(), known.end());
  std::set<std::string> seen;
  for (const json& m : j["markers"]) {
    if (!m.is_object() || !m.contains("name") || !m["name"].is_string()) {
      return bad("every marker needs its name");
    }
    const std::string marker = m["name"].get<std::string>();
    const std::string what = "marker " + Printable(marker);
    if (!known.empty() && !layout.count(marker)) {
      return bad(what + " is not one of the database layout's markers");
    }
    if (!seen.insert(marker).second) return bad(what + " is given twice");
    Result<SurfacePoint> s = ParseSurfacePoint(m, name + ": " + what, mesh);
    if (!s.ok()) return s.status();
    c.markers.push_back(marker);
    c.points.push_back(*s);
  }
  if (c.markers.size() < 4) return bad("at least 4 markers are needed to deform a face");
  return c;
}

std::string WriteCorrespondence(const Correspondence& c) {
  json markers = json::array();
  for (size_t i = 0; i < c.markers.size(); ++i) {
    markers.push_back({{"name", c.markers[i]},
                       {"triangle", c.points[i].triangle},
                       {"barycentric", {c.points[i].u, c.points[i].v}}});
  }
  return json({{"format", "efase-face-correspondence"},
               {"version", 1},
               {"transform",
                {{"scale", c.transform.scale},
                 {"rotation", c.transform.rotation},
                 {"translation", c.transform.translation}}},
               {"markers", markers}})
      .dump(1);
}

Status FitOptions::Check() const {
  if (iterations < 1 || iterations > 10000) return Status::Error("fit: 1 to 10000 iterations");
  return Status::Ok();
}

namespace {

// The similarity (or rigid motion) taking the markers named in both to the guide's points:
// Umeyama's closed form.
Status GuessFromGuide(const Mesh& mesh,
                      const std::vector<std::string>& names,
                      const Eigen::Matrix3Xd& source,
                      const FitOptions& options,
                      Eigen::Matrix4d& transform) {
  const std::vector<float> guide = SurfacePositions(mesh, *options.guide);
  std::vector<int> from, to;
  for (size_t i = 0; i < names.size(); ++i) {
    const auto at =
        std::find(options.guide->markers.begin(), options.guide->markers.end(), names[i]);
    if (at == options.guide->markers.end()) continue;
    from.push_back(static_cast<int>(i));
    to.push_back(static_cast<int>(at - options.guide->markers.begin()));
  }
  if (from.size() < 3) {
    return Status::Error("fit: the guide names " + std::to_string(from.size()) +
                         " of the markers; at least 3 are needed to place the layout");
  }
  Eigen::Matrix3Xd a(3, from.size()), b(3, from.size());
  for (size_t k = 0; k < from.size(); ++k) {
    a.col(k) = source.col(from[k]);
    b.col(k) = Eigen::Vector3d(guide[3 * to[k]], guide[3 * to[k] + 1], guide[3 * to[k] + 2]);
  }
  // Three points not on a line fix a rotation: the centred guide points must spread in two
  // directions at least.
  const Eigen::Matrix3Xd centred = b.colwise() - b.rowwise().mean();
  const Eigen::Vector3d spread = Eigen::JacobiSVD<Eigen::Matrix3Xd>(centred).singularValues();
  if (!(spread(1) > 1e-3 * spread(0))) {
    return Status::Error(
        "fit: the markers the guide names are on a line; they cannot place the "
        "layout");
  }
  transform = Eigen::umeyama(a, b, options.scale);
  if (!transform.allFinite()) return Status::Error("fit: the guide's markers are on a line");
  return Status::Ok();
}

}  // namespace

namespace {

// One point-to-plane step's normal equations: each source point under `transform` against the
// tangent plane at its closest point of the mesh. Returns the squared distances' sum.
double PointToPlane(const Mesh& mesh,
                    const Eigen::Matrix3Xd& source,
                    const Eigen::Matrix4d& transform,
                    bool scale,
                    Eigen::MatrixXd& normal,
                    Eigen::VectorXd& rhs) {
  const int n = static_cast<int>(source.cols());
  const int unknowns = scale ? 7 : 6;
  normal = Eigen::MatrixXd::Zero(unknowns, unknowns);
  rhs = Eigen::VectorXd::Zero(unknowns);
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d q = (transform * source.col(i).homogeneous()).head<3>();
    const float qf[3] = {
        static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z())};
    double d2 = 0;
    const SurfacePoint near = Nearest(mesh, qf, &d2);
    sum += d2;
    const int* tri = &mesh.triangles[3 * near.triangle];
    const Eigen::Vector3d c = At(mesh, near);
    Eigen::Vector3d nrm = (Vertex(mesh, tri[1]) - Vertex(mesh, tri[0]))
                              .cross(Vertex(mesh, tri[2]) - Vertex(mesh, tri[0]));
    // On an edge or a corner (past the mesh's border, or over a ridge) the tangent plane is
    // not where the point is pulled: the direction to the point is.
    const bool edge = near.u <= 0 || near.v <= 0 || near.u + near.v >= 1;
    if (edge && (q - c).norm() > 1e-6) nrm = q - c;
    if (nrm.norm() == 0) continue;  // a degenerate triangle says nothing
    nrm.normalize();
    const double r = (q - c).dot(nrm);
    Eigen::VectorXd row(unknowns);
    const Eigen::Vector3d qxn = q.cross(nrm);
    row.segment<3>(0) = qxn;  // rotation
    row.segment<3>(3) = nrm;  // translation
    if (scale) row(6) = q.dot(nrm);
    normal += row * row.transpose();
    rhs -= row * r;
  }
  return sum;
}

// The step the normal equations give (a rotation by its axis-angle, a translation, a scale), or
// nullopt when there is none to take.
std::optional<Eigen::Matrix4d> SolveStep(Eigen::MatrixXd& normal,
                                         const Eigen::VectorXd& rhs,
                                         bool scale) {
  // A little damping: directions the surface does not pin (sliding along it, scale against
  // depth on a patch seen from the front) stay where they are instead of running off.
  normal.diagonal().array() += 1e-9 * normal.trace() + 1e-12;
  const Eigen::VectorXd x = normal.ldlt().solve(rhs);
  if (!x.allFinite() || x.norm() < 1e-10) return std::nullopt;
  const Eigen::Vector3d w = x.segment<3>(0);
  Eigen::Matrix4d step = Eigen::Matrix4d::Identity();
  const double angle = w.norm();
  const Eigen::Matrix3d rot = angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix()
                                        : Eigen::Matrix3d::Identity();
  step.topLeftCorner<3, 3>() = (scale ? 1 + x(6) : 1.0) * rot;
  step.topRightCorner<3, 1>() = x.segment<3>(3);
  return step;
}

}  // namespace

Result<Correspondence> FitCorrespondence(const Mesh& mesh,
                                         const std::vector<std::string>& names,
                                         const std::vector<float>& neutral,
                                         const FitOptions& options,
                                         FitReport* report) {
  EFASE_RETURN_IF_ERROR(options.Check());
  const int n = static_cast<int>(names.size());
  if (static_cast<int>(neutral.size()) != 3 * n) {
    return Status::Error("fit: " + std::to_string(n) + " names and " +
                         std::to_string(neutral.size()) + " coordinates");
  }
  if (n < 4) return Status::Error("fit: at least 4 markers are needed, not " + std::to_string(n));
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (!std::isfinite(neutral[3 * i + k])) {
        return Status::Error("fit: marker " + names[i] + " has no neutral position");
      }
    }
  }
  Eigen::Matrix3Xd source(3, n);
  for (int i = 0; i < n; ++i)
    source.col(i) = Eigen::Vector3d(neutral[3 * i], neutral[3 * i + 1], neutral[3 * i + 2]);
  // Iterated closest points, point to plane (each step a linearized least-squares update of
  // scale, rotation and translation against the tangent planes at the closest points): it
  // converges in a few steps where point-to-point creeps along the surface.
  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();
  if (options.guide) EFASE_RETURN_IF_ERROR(GuessFromGuide(mesh, names, source, options, transform));
  double last_rms = 1e300;
  int iteration = 0;
  for (; iteration < options.iterations; ++iteration) {
    Eigen::MatrixXd normal;
    Eigen::VectorXd rhs;
    const double sum = PointToPlane(mesh, source, transform, options.scale, normal, rhs);
    const double rms = std::sqrt(sum / n);
    // Converged: the last step changed the residual by less than a nanometre.
    if (iteration > 0 && std::abs(last_rms - rms) < 1e-6) break;
    last_rms = rms;
    const std::optional<Eigen::Matrix4d> step = SolveStep(normal, rhs, options.scale);
    if (!step) break;
    transform = *step * transform;
  }
  // The final projection under the final transform.
  Correspondence c;
  const double scale = std::cbrt(transform.topLeftCorner<3, 3>().determinant());
  const Eigen::Matrix3d rotation = transform.topLeftCorner<3, 3>() / scale;
  c.transform.scale = scale;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) c.transform.rotation[3 * r + k] = rotation(r, k);
    c.transform.translation[r] = transform(r, 3);
  }
  FitReport fit;
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    float q[3];
    c.transform.Apply(&neutral[3 * i], q);
    double d2 = 0;
    c.points.push_back(Nearest(mesh, q, &d2));
    c.markers.push_back(names[i]);
    sum += d2;
    if (std::sqrt(d2) > fit.max_mm) {
      fit.max_mm = std::sqrt(d2);
      fit.worst = names[i];
    }
  }
  fit.rms_mm = std::sqrt(sum / n);
  fit.iterations = iteration;
  if (report) *report = fit;
  return c;
}

}  // namespace efase::face
