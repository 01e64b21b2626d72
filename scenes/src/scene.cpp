#include "kf/scenes/scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace kf::scenes {

const char* to_string(SurfaceKind kind) {
  switch (kind) {
    case SurfaceKind::Terrain: return "terrain";
    case SurfaceKind::Trunk: return "trunk";
    case SurfaceKind::Canopy: return "canopy";
    case SurfaceKind::Shrub: return "shrub";
    case SurfaceKind::Rock: return "rock";
    case SurfaceKind::Floor: return "floor";
    case SurfaceKind::Wall: return "wall";
    case SurfaceKind::Ceiling: return "ceiling";
    case SurfaceKind::Door: return "door";
    case SurfaceKind::Pillar: return "pillar";
    case SurfaceKind::Building: return "building";
    case SurfaceKind::Window: return "window";
    case SurfaceKind::Sculpture: return "sculpture";
    case SurfaceKind::Lamp: return "lamp";
    case SurfaceKind::Bench: return "bench";
    case SurfaceKind::Pavement: return "pavement";
    case SurfaceKind::Other: return "other";
  }
  return "other";
}

const char* to_string(RouteMode mode) {
  switch (mode) {
    case RouteMode::Loop: return "loop";
    case RouteMode::OutAndBack: return "out_and_back";
    case RouteMode::Traverse: return "traverse";
  }
  return "loop";
}

double Heightfield::height(double x, double y) const {
  if (nx == 0 || ny == 0) return 0.0;
  // continuous grid coordinates, clamped to the grid
  const double gx = std::clamp((x - origin.x()) / cell, 0.0, static_cast<double>(nx - 1));
  const double gy = std::clamp((y - origin.y()) / cell, 0.0, static_cast<double>(ny - 1));
  const int ix = std::min(static_cast<int>(gx), std::max(nx - 2, 0));
  const int iy = std::min(static_cast<int>(gy), std::max(ny - 2, 0));
  const double fx = gx - ix, fy = gy - iy;
  auto at = [&](int i, int j) {
    return static_cast<double>(z[static_cast<size_t>(std::min(j, ny - 1) * nx + std::min(i, nx - 1))]);
  };
  // bilinear blend of the four surrounding samples
  return (1 - fx) * (1 - fy) * at(ix, iy) + fx * (1 - fy) * at(ix + 1, iy) + (1 - fx) * fy * at(ix, iy + 1) +
         fx * fy * at(ix + 1, iy + 1);
}

Vec3d Heightfield::normal(double x, double y) const {
  const double h = 0.5 * cell;
  const double dzdx = (height(x + h, y) - height(x - h, y)) / (2 * h);
  const double dzdy = (height(x, y + h) - height(x, y - h)) / (2 * h);
  return Vec3d(-dzdx, -dzdy, 1.0).normalized();
}

TriangleMesh Heightfield::mesh() const {
  TriangleMesh m;
  m.vertices.reserve(static_cast<size_t>(nx) * static_cast<size_t>(ny));
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      m.vertices.emplace_back(static_cast<float>(origin.x() + i * cell), static_cast<float>(origin.y() + j * cell),
                              z[static_cast<size_t>(j * nx + i)]);
  // two counter-clockwise (seen from above) triangles per cell
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i, b = a + 1, c = a + nx, d = c + 1;
      m.triangles.emplace_back(a, b, d);
      m.triangles.emplace_back(a, d, c);
    }
  return m;
}

namespace {

/// The unit tangent of a cornered centre line @p c (vertices: start, corners, end) whose corners are rounded by
/// quarter circles of radius @p rho, at the piece (leg or turn) nearest @p p; ties go to the earlier piece.
Vec3d cornered_tangent(const std::vector<Vec2d>& c, double rho, const Vec2d& p) {
  double best = std::numeric_limits<double>::infinity();
  Vec2d tangent = (c[1] - c[0]).normalized();
  for (std::size_t k = 0; k + 1 < c.size(); ++k) {
    // the leg between its turns
    const Vec2d d = (c[k + 1] - c[k]).normalized();
    const double a = k == 0 ? 0.0 : rho, b = (c[k + 1] - c[k]).norm() - (k + 2 == c.size() ? 0.0 : rho);
    const double u = std::clamp((p - c[k]).dot(d), a, b);
    if (const double dist = (p - (c[k] + u * d)).norm(); dist < best) {
      best = dist;
      tangent = d;
    }
    if (k + 2 == c.size()) break;
    // the turn at corner k + 1: centre o, points o - rho d2 cos(phi) + rho d sin(phi) for phi in [0, pi / 2]
    const Vec2d d2 = (c[k + 2] - c[k + 1]).normalized();
    const Vec2d r = p - (c[k + 1] - rho * d + rho * d2);
    const double cos_phi = -r.dot(d2), sin_phi = r.dot(d), rn = r.norm();
    if (cos_phi < 0.0 || sin_phi < 0.0 || rn == 0.0) continue;  // outside the turn's wedge: a leg is nearer
    if (const double dist = std::abs(rn - rho); dist < best) {
      best = dist;
      tangent = (cos_phi * d + sin_phi * d2) / rn;
    }
  }
  return Vec3d(tangent.x(), tangent.y(), 0.0);
}

}  // namespace

Vec3d DegenerateAxis::at(const Vec3d& p_world) const {
  if (centre_line.size() >= 2) return cornered_tangent(centre_line, turn_radius, p_world.head<2>());
  if (bend_radius <= 0.0) return axis;
  // the tangent of the circle about the centre through p, turning left: z x (p - centre)
  const Vec2d d = p_world.head<2>() - centre;
  const double r = d.norm();
  return r > 0.0 ? Vec3d(-d.y() / r, d.x() / r, 0.0) : axis;
}

double Route::length() const {
  double sum = 0.0;
  for (size_t i = 1; i < waypoints.size(); ++i) sum += (waypoints[i] - waypoints[i - 1]).norm();
  if (mode == RouteMode::Loop && waypoints.size() > 2) sum += (waypoints.front() - waypoints.back()).norm();
  return sum;
}

std::size_t Scene::triangle_count() const {
  std::size_t n = 0;
  for (const auto& o : objects) n += o.mesh.triangles.size();
  return n;
}

TriangleMesh Scene::merged_mesh() const {
  TriangleMesh all;
  for (const auto& o : objects) all.append(o.mesh);
  return all;
}

namespace {

/// A user's waypoints as a route: a repeated first point closes a loop; legs split to at most kMaxLeg.
Route custom_route(const std::vector<Vec2d>& corners) {
  constexpr double kMaxLeg = 2.0;  // [m]
  Route route;
  const bool loop = corners.size() > 2 && (corners.front() - corners.back()).norm() < 1e-9;
  route.mode = loop ? RouteMode::Loop : RouteMode::Traverse;
  // split every leg; a loop's closing point is its first waypoint, so it is not repeated
  for (std::size_t i = 0; i + 1 < corners.size(); ++i) {
    const Vec2d a = corners[i], b = corners[i + 1];
    const int pieces = std::max(1, static_cast<int>(std::ceil((b - a).norm() / kMaxLeg)));
    for (int k = 0; k < pieces; ++k) route.waypoints.push_back(a + (b - a) * (static_cast<double>(k) / pieces));
  }
  if (!loop) route.waypoints.push_back(corners.back());
  return route;
}

}  // namespace

SceneRegistry& scene_types() {
  using Seed = std::uint64_t;
  static SceneRegistry table(
      "scene.type",
      {{"forest",
        "noise terrain, a trail (a wobbly loop, a mission loop or a winding out-and-back), trees, shrubs and rocks",
        options_of<ForestConfig>("scene.forest"),
        [](const SceneConfig& c, Seed seed) { return make_forest(c.forest, seed); }},
       {"hallway", "a corridor, straight, bent at a constant radius or straight legs joined at right-angle corners, "
        "featureless (flat or rough walls) or with doors, pillars and openings; a T junction (straight only), a "
        "closed end, glass panes",
        options_of<HallwayConfig>("scene.hallway"),
        [](const SceneConfig& c, Seed seed) { return make_hallway(c.hallway, seed); }},
       {"campus", "buildings around a plaza with a sculpture, a path loop, trees, lamp posts and benches",
        options_of<CampusConfig>("scene.campus"),
        [](const SceneConfig& c, Seed seed) { return make_campus(c.campus, seed); }}});
  return table;
}

const std::vector<std::string>& scene_type_names() { return scene_types().names(); }

Scene make_scene(const SceneConfig& config, std::uint64_t seed) {
  Scene scene = scene_types().at(config.type).make(config, seed);
  if (!config.route.empty()) {
    if (config.route.size() < 2)
      throw std::invalid_argument("scene.route: needs at least 2 waypoints, got " +
                                  std::to_string(config.route.size()));
    scene.route = custom_route(config.route);
  }
  return scene;
}

}  // namespace kf::scenes
