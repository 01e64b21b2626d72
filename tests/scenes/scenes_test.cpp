// Scene generators against analytic answers: heightfield interpolation, determinism, route clearance and terrain
// coverage, hallway degeneracy, campus contents and the size of a kilometre forest loop.
#include "kf/scenes/scene.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace kf::scenes {
namespace {

constexpr double kMaxWaypointGap = 2.0;  // [m]

// ---- helpers ----

double distance_to_segment(const Vec2d& p, const Vec2d& a, const Vec2d& b) {
  const Vec2d ab = b - a;
  const double t = ab.squaredNorm() > 0 ? std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}

/// Exact distance in the plane between segment [a, b] and an axis-aligned rectangle |x| <= hx, |y| <= hy.
double segment_to_rect(const Vec2d& a, const Vec2d& b, double hx, double hy) {
  // clip the segment against the rectangle (Liang-Barsky): any overlap means distance 0
  double t0 = 0, t1 = 1;
  const Vec2d d = b - a;
  const double p[4] = {-d.x(), d.x(), -d.y(), d.y()};
  const double q[4] = {a.x() + hx, hx - a.x(), a.y() + hy, hy - a.y()};
  bool hit = true;
  for (int i = 0; i < 4 && hit; ++i) {
    if (p[i] == 0) {
      hit = q[i] >= 0;
    } else {
      const double t = q[i] / p[i];
      if (p[i] < 0) t0 = std::max(t0, t);
      else t1 = std::min(t1, t);
      hit = t0 <= t1;
    }
  }
  if (hit) return 0.0;
  // disjoint convex shapes: the nearest pair involves an end point or a corner
  auto point_to_rect = [&](const Vec2d& q2) {
    return Vec2d(std::max(std::abs(q2.x()) - hx, 0.0), std::max(std::abs(q2.y()) - hy, 0.0)).norm();
  };
  double best = std::min(point_to_rect(a), point_to_rect(b));
  for (double sx : {-hx, hx})
    for (double sy : {-hy, hy}) best = std::min(best, distance_to_segment(Vec2d(sx, sy), a, b));
  return best;
}

std::vector<std::pair<Vec2d, Vec2d>> route_legs(const Route& route) {
  std::vector<std::pair<Vec2d, Vec2d>> legs;
  for (size_t i = 1; i < route.waypoints.size(); ++i) legs.emplace_back(route.waypoints[i - 1], route.waypoints[i]);
  if (route.mode == RouteMode::Loop) legs.emplace_back(route.waypoints.back(), route.waypoints.front());
  return legs;
}

/// Least horizontal distance between the route polyline and any collision primitive [m].
double route_clearance(const Scene& s) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& [a, b] : route_legs(s.route)) {
    for (const auto& c : s.cylinders) best = std::min(best, distance_to_segment(c.base.head<2>(), a, b) - c.radius);
    for (const auto& box : s.boxes) {
      // segment in the box frame
      const Eigen::Rotation2Dd R(-box.yaw);
      const Vec2d c = box.center.head<2>();
      best = std::min(best, segment_to_rect(R * (a - c), R * (b - c), box.half_extents.x(), box.half_extents.y()));
    }
  }
  return best;
}

void expect_route_drivable(const Scene& s, double clearance) {
  ASSERT_GE(s.route.waypoints.size(), 2u);
  // legs short enough, waypoints inside the terrain grid
  for (const auto& [a, b] : route_legs(s.route)) EXPECT_LE((b - a).norm(), kMaxWaypointGap);
  const Heightfield& hf = s.terrain;
  const Vec2d hi = hf.origin + hf.cell * Vec2d(hf.nx - 1, hf.ny - 1);
  for (const auto& w : s.route.waypoints) {
    EXPECT_GE(w.x(), hf.origin.x());
    EXPECT_GE(w.y(), hf.origin.y());
    EXPECT_LE(w.x(), hi.x());
    EXPECT_LE(w.y(), hi.y());
  }
  // clear of every collision primitive by the vehicle margin
  EXPECT_GE(route_clearance(s), clearance - 1e-9) << s.type << " seed " << s.seed;
}

void expect_identical(const Scene& a, const Scene& b) {
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (size_t i = 0; i < a.objects.size(); ++i) {
    EXPECT_EQ(a.objects[i].name, b.objects[i].name);
    EXPECT_EQ(a.objects[i].reflectivity, b.objects[i].reflectivity);
    EXPECT_EQ(a.objects[i].mesh.vertices, b.objects[i].mesh.vertices) << a.objects[i].name;
    EXPECT_EQ(a.objects[i].mesh.triangles, b.objects[i].mesh.triangles) << a.objects[i].name;
  }
  EXPECT_EQ(a.terrain.z, b.terrain.z);
  EXPECT_EQ(a.route.waypoints, b.route.waypoints);
  ASSERT_EQ(a.boxes.size(), b.boxes.size());
  for (size_t i = 0; i < a.boxes.size(); ++i) EXPECT_EQ(a.boxes[i].center, b.boxes[i].center);
  ASSERT_EQ(a.cylinders.size(), b.cylinders.size());
  for (size_t i = 0; i < a.cylinders.size(); ++i) EXPECT_EQ(a.cylinders[i].base, b.cylinders[i].base);
}

bool same_geometry(const Scene& a, const Scene& b) {
  if (a.objects.size() != b.objects.size()) return false;
  for (size_t i = 0; i < a.objects.size(); ++i)
    if (a.objects[i].mesh.vertices != b.objects[i].mesh.vertices) return false;
  return true;
}

/// Structural checks every scene must pass.
void expect_well_formed(const Scene& s) {
  ASSERT_FALSE(s.objects.empty());
  EXPECT_TRUE(s.objects[0].kind == SurfaceKind::Terrain || s.objects[0].kind == SurfaceKind::Floor);
  std::set<std::string> names;
  for (const auto& o : s.objects) {
    EXPECT_TRUE(names.insert(o.name).second) << "duplicate name " << o.name;
    EXPECT_FALSE(o.mesh.empty()) << o.name;
    EXPECT_GT(o.reflectivity, 0.0f) << o.name;
    EXPECT_LE(o.reflectivity, 255.0f) << o.name;
    for (const auto& t : o.mesh.triangles)
      for (int k = 0; k < 3; ++k) {
        ASSERT_GE(t[k], 0);
        ASSERT_LT(t[k], static_cast<int>(o.mesh.vertices.size()));
      }
    for (const auto& v : o.mesh.vertices) EXPECT_TRUE(s.bounds.contains(v.cast<double>())) << o.name;
  }
  EXPECT_EQ(s.terrain.z.size(), static_cast<size_t>(s.terrain.nx) * static_cast<size_t>(s.terrain.ny));
  // ground surfaces face up
  for (const auto& o : s.objects) {
    if (o.kind != SurfaceKind::Terrain && o.kind != SurfaceKind::Floor && o.kind != SurfaceKind::Pavement) continue;
    for (int i = 0; i < static_cast<int>(o.mesh.triangles.size()); ++i)
      ASSERT_GT(triangle_normal(o.mesh, i).z(), 0.5f) << o.name << " triangle " << i;
  }
}

std::size_t mesh_bytes(const Scene& s) {
  std::size_t bytes = s.terrain.z.size() * sizeof(float);
  for (const auto& o : s.objects)
    bytes += o.mesh.vertices.size() * sizeof(Vec3f) + o.mesh.triangles.size() * sizeof(Eigen::Vector3i);
  return bytes;
}

int count_kind(const Scene& s, SurfaceKind kind) {
  return static_cast<int>(std::count_if(s.objects.begin(), s.objects.end(), [&](const auto& o) { return o.kind == kind; }));
}

const SceneObject* find(const Scene& s, const std::string& name) {
  for (const auto& o : s.objects)
    if (o.name == name) return &o;
  return nullptr;
}

/// What make_hallway says of @p c: its std::invalid_argument's message, "" when the corridor is built.
std::string hallway_error(const HallwayConfig& c) {
  try {
    make_hallway(c, 1);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

// ---- heightfield ----

/// 4 x 3 grid sampled from z = a + b x + c y + d x y, which bilinear interpolation reproduces exactly.
Heightfield bilinear_grid(double a, double b, double c, double d) {
  Heightfield hf;
  hf.origin = Vec2d(1.0, -2.0);
  hf.cell = 0.5;
  hf.nx = 4;
  hf.ny = 3;
  for (int j = 0; j < hf.ny; ++j)
    for (int i = 0; i < hf.nx; ++i) {
      const double x = hf.origin.x() + i * hf.cell, y = hf.origin.y() + j * hf.cell;
      hf.z.push_back(static_cast<float>(a + b * x + c * y + d * x * y));
    }
  return hf;
}

TEST(Heightfield, HeightMatchesAnalyticBilinearSurface) {
  const double a = 0.5, b = 0.25, c = -0.5, d = 0.125;
  const Heightfield hf = bilinear_grid(a, b, c, d);
  auto f = [&](double x, double y) { return a + b * x + c * y + d * x * y; };
  // on samples, inside cells and on the far border
  for (double x : {1.0, 1.1, 1.25, 1.6, 2.0, 2.5})
    for (double y : {-2.0, -1.9, -1.5, -1.2, -1.0}) EXPECT_NEAR(hf.height(x, y), f(x, y), 1e-6) << x << " " << y;
  // outside the grid the height is clamped to the nearest border point
  EXPECT_NEAR(hf.height(-5.0, -1.5), f(1.0, -1.5), 1e-6);
  EXPECT_NEAR(hf.height(9.0, 7.0), f(2.5, -1.0), 1e-6);
  EXPECT_NEAR(hf.height(1.8, -9.0), f(1.8, -2.0), 1e-6);
}

TEST(Heightfield, NormalOfPlaneAndMeshSize) {
  const double b = 0.2, c = -0.1;
  const Heightfield hf = bilinear_grid(1.0, b, c, 0.0);
  const Vec3d expected = Vec3d(-b, -c, 1.0).normalized();
  EXPECT_NEAR((hf.normal(1.7, -1.6) - expected).norm(), 0.0, 1e-6);
  const TriangleMesh m = hf.mesh();
  EXPECT_EQ(m.vertices.size(), 12u);
  EXPECT_EQ(m.triangles.size(), static_cast<size_t>(2 * 3 * 2));
  for (int i = 0; i < static_cast<int>(m.triangles.size()); ++i)
    EXPECT_NEAR((triangle_normal(m, i).cast<double>() - expected).norm(), 0.0, 1e-5);
}

// ---- determinism (parameterised over the three generators) ----

Scene make(const std::string& type, std::uint64_t seed) {
  SceneConfig config;
  config.type = type;
  config.hallway.feature_density = 0.3;  // a featureless hallway has nothing random in it
  config.hallway.t_junction = true;
  return make_scene(config, seed);
}

class Generator : public ::testing::TestWithParam<std::string> {};

TEST_P(Generator, SameSeedGivesIdenticalScene) {
  const Scene a = make(GetParam(), 7), b = make(GetParam(), 7);
  EXPECT_EQ(a.type, GetParam());
  EXPECT_EQ(a.seed, 7u);
  expect_identical(a, b);
}

TEST_P(Generator, DifferentSeedGivesDifferentScene) {
  EXPECT_FALSE(same_geometry(make(GetParam(), 7), make(GetParam(), 8)));
}

TEST_P(Generator, WellFormedAndRouteDrivable) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const Scene s = make(GetParam(), seed);
    expect_well_formed(s);
    expect_route_drivable(s, kRouteClearance);
  }
}

// the blocks SceneConfig::fields lists
struct SceneBlocks {
  std::vector<std::string> keys;
  template <class Choices = std::initializer_list<const char*>> void choice(const char*, std::string&, const Choices&) {}
  template <class S> void sub(const char* key, S&) { keys.emplace_back(key); }
  void points2(const char*, std::vector<Vec2d>&, const char*) {}
};

TEST_P(Generator, DocumentedAndItsOptionsAreASceneConfigBlock) {
  const SceneRegistry::Entry& entry = scene_types().at(GetParam());
  EXPECT_FALSE(entry.doc.empty());
  // "scene.NAME: {...}": the block SceneConfig reads for it
  SceneBlocks blocks;
  SceneConfig config;
  config.fields(blocks);
  const std::string block = entry.options.substr(0, entry.options.find(':'));
  EXPECT_EQ(block.rfind("scene.", 0), 0u) << entry.options;
  EXPECT_NE(std::find(blocks.keys.begin(), blocks.keys.end(), block.substr(6)), blocks.keys.end()) << entry.options;
}

// every entry of the scene-type table
INSTANTIATE_TEST_SUITE_P(Scenes, Generator, ::testing::ValuesIn(scene_type_names()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

TEST(SceneTable, UnknownTypeIsAnErrorNamingTheKeyAndTheTypes) {
  SceneConfig config;
  config.type = "desert";
  try {
    make_scene(config, 1);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "scene.type: 'desert' is not one of \"forest\", \"hallway\", \"campus\"");
  }
}

// ---- forest ----

TEST(Forest, TerrainAmplitudeTrailAndObjects) {
  const ForestConfig config;
  const Scene s = make_forest(config, 11);
  // heightfield peak-to-peak equals the configured amplitude; the grid covers the extent
  const auto [lo, hi] = std::minmax_element(s.terrain.z.begin(), s.terrain.z.end());
  EXPECT_NEAR(*hi - *lo, config.terrain_amplitude, 1e-4);
  EXPECT_GE((s.terrain.nx - 1) * s.terrain.cell, config.extent);
  // a closed trail around the origin at about loop_radius
  EXPECT_EQ(s.route.mode, RouteMode::Loop);
  for (const auto& w : s.route.waypoints) EXPECT_NEAR(w.norm(), config.loop_radius, 0.12 * config.loop_radius + 1e-9);
  // drivable slopes along the trail
  for (const auto& w : s.route.waypoints) EXPECT_GT(s.terrain.normal(w.x(), w.y()).z(), std::cos(20.0 * M_PI / 180));
  // trees: trunk + canopy each, about density x area minus the trail corridor
  const int trees = count_kind(s, SurfaceKind::Trunk);
  const double expected = config.tree_density * config.extent * config.extent;
  EXPECT_EQ(count_kind(s, SurfaceKind::Canopy), trees);
  EXPECT_EQ(static_cast<int>(s.cylinders.size()), trees);
  EXPECT_GT(trees, 0.7 * expected);
  EXPECT_LT(trees, 1.1 * expected);
  EXPECT_GT(count_kind(s, SurfaceKind::Shrub), 0);
  EXPECT_EQ(static_cast<int>(s.boxes.size()), count_kind(s, SurfaceKind::Rock));
  // per-kind reflectivity: bark darker than foliage
  for (const auto& o : s.objects) {
    if (o.kind == SurfaceKind::Trunk) {
      EXPECT_TRUE(o.reflectivity >= 15 && o.reflectivity <= 30) << o.name;
    }
    if (o.kind == SurfaceKind::Canopy) {
      EXPECT_TRUE(o.reflectivity >= 40 && o.reflectivity <= 60) << o.name;
    }
  }
  ASSERT_NE(find(s, "tree_17/trunk"), nullptr);
}

TEST(Forest, WideTrailKeepsObjectsOutOfCorridor) {
  ForestConfig config;
  config.trail_width = 6.0;
  config.tree_density = 0.2;
  const Scene s = make_forest(config, 5);
  expect_route_drivable(s, 0.5 * config.trail_width);
}

TEST(Forest, KilometreLoopStaysBounded) {
  // a 1 km trail: loop_radius = 1000 / (2 pi); about 1.1 M triangles and 22 MB of meshes when written
  ForestConfig config;
  config.loop_radius = 1000.0 / (2 * M_PI);
  const Scene s = make_forest(config, 3);
  EXPECT_GE(s.route.length(), 1000.0);
  EXPECT_LE(s.route.length(), 1150.0);
  EXPECT_LE(static_cast<size_t>(s.terrain.nx) * static_cast<size_t>(s.terrain.ny), 4'004'001u);
  EXPECT_LT(s.triangle_count(), 2'000'000u);
  EXPECT_LT(mesh_bytes(s), 48u << 20);
  expect_route_drivable(s, kRouteClearance);
}

// ---- mission trails ----

/// Signed curvature at each inner waypoint of a polyline (turn angle over the mean of the two legs) [1/m].
std::vector<double> curvatures(const std::vector<Vec2d>& w, bool closed) {
  std::vector<double> out;
  const int n = static_cast<int>(w.size());
  for (int i = closed ? 0 : 1; i < (closed ? n : n - 1); ++i) {
    const Vec2d a = w[static_cast<size_t>((i - 1 + n) % n)], b = w[static_cast<size_t>(i)],
                c = w[static_cast<size_t>((i + 1) % n)];
    const Vec2d u = b - a, v = c - b;
    out.push_back(std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v)) / (0.5 * (u.norm() + v.norm())));
  }
  return out;
}

/// Whether segments ab and cd cross (proper intersection).
bool crosses(const Vec2d& a, const Vec2d& b, const Vec2d& c, const Vec2d& d) {
  auto side = [](const Vec2d& p, const Vec2d& q, const Vec2d& r) {
    const Vec2d u = q - p, v = r - p;
    return u.x() * v.y() - u.y() * v.x();
  };
  return side(a, b, c) * side(a, b, d) < 0 && side(c, d, a) * side(c, d, b) < 0;
}

bool self_crossing(const Route& route) {
  const auto legs = route_legs(route);
  for (size_t i = 0; i < legs.size(); ++i)
    for (size_t j = i + 2; j < legs.size(); ++j) {
      if (i == 0 && j + 1 == legs.size() && route.mode == RouteMode::Loop) continue;  // the closing neighbours
      if (crosses(legs[i].first, legs[i].second, legs[j].first, legs[j].second)) return true;
    }
  return false;
}

// the mission loop: the asked length, closed, drivable, never crossing itself, and not a circle: straights and
// turns of varying radius (a circle of that length has one curvature, 2 pi / L, everywhere)
TEST(Forest, MissionLoopHasItsLengthStraightsAndTurnsOfVaryingRadius) {
  for (std::uint64_t seed : {1, 2, 3}) {
    ForestConfig config;
    config.trail = "closed_curve";
    config.trail_length = 2300.0;
    config.tree_density = 0.005;  // the trail's shape is the point here; objects only for clearance
    config.undergrowth_density = 0.0;
    const Scene s = make_forest(config, seed);
    EXPECT_EQ(s.route.mode, RouteMode::Loop);
    EXPECT_NEAR(s.route.length(), config.trail_length, 0.002 * config.trail_length) << seed;
    expect_route_drivable(s, kRouteClearance);
    EXPECT_FALSE(self_crossing(s.route)) << seed;
    const std::vector<double> k = curvatures(s.route.waypoints, true);
    const double circle = 2 * M_PI / config.trail_length;
    std::vector<double> turning;  // |curvature| of the waypoints on turns
    double straight = 0;
    for (double ki : k) std::abs(ki) < 1e-6 ? straight += 1 : (turning.push_back(std::abs(ki)), 0.0);
    EXPECT_GT(straight / k.size(), 0.15) << seed;  // straights
    ASSERT_FALSE(turning.empty());
    const auto [lo, hi] = std::minmax_element(turning.begin(), turning.end());
    EXPECT_GT(*hi, 3 * circle) << seed;    // turns much tighter than the circle's
    EXPECT_GT(*hi / *lo, 3.0) << seed;     // of varying radius
    // about the origin, at radii that vary by more than a wobble
    double r_min = 1e9, r_max = 0;
    for (const Vec2d& w : s.route.waypoints) r_min = std::min(r_min, w.norm()), r_max = std::max(r_max, w.norm());
    EXPECT_GT(r_max / r_min, 1.3) << seed;
  }
}

// the winding out-and-back: the asked length one way, driven out and back, always heading +x within 55 degrees
// (so it never crosses itself), centred on the origin
TEST(Forest, WindingOutAndBackHasItsLengthAndNeverTurnsBack) {
  for (std::uint64_t seed : {1, 2}) {
    ForestConfig config;
    config.trail = "out_and_back";
    config.trail_length = 3100.0;
    config.tree_density = 0.005;
    config.undergrowth_density = 0.0;
    const Scene s = make_forest(config, seed);
    EXPECT_EQ(s.route.mode, RouteMode::OutAndBack);
    EXPECT_NEAR(s.route.length(), config.trail_length, 0.002 * config.trail_length) << seed;
    expect_route_drivable(s, kRouteClearance);
    const auto& w = s.route.waypoints;
    for (size_t i = 1; i < w.size(); ++i) {
      const Vec2d d = w[i] - w[i - 1];
      ASSERT_GT(d.x(), 0.0) << seed << " " << i;
      EXPECT_LE(std::abs(std::atan2(d.y(), d.x())), 55.0 * M_PI / 180 + 1e-9);
    }
    Vec2d lo = w.front(), hi = lo;
    for (const Vec2d& p : w) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    EXPECT_LT((0.5 * (lo + hi)).norm(), 1e-6);
    const std::vector<double> k = curvatures(w, false);
    EXPECT_GT(std::count_if(k.begin(), k.end(), [](double ki) { return std::abs(ki) < 1e-6; }), k.size() / 6);
  }
}

TEST(Forest, UnknownTrailIsAnErrorNamingTheFieldAndTheShapes) {
  ForestConfig config;
  config.trail = "spiral";
  try {
    make_forest(config, 1);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "scene.forest.trail: 'spiral' is not one of \"loop\", \"closed_curve\", \"out_and_back\"");
  }
}

// ---- hallway ----

TEST(Hallway, FeaturelessIsATubeWhoseNormalsArePerpendicularToX) {
  const HallwayConfig config;
  const Scene s = make_hallway(config, 1);
  ASSERT_TRUE(s.degenerate_axis.has_value());
  EXPECT_EQ(s.degenerate_axis->axis, Vec3d::UnitX());
  EXPECT_EQ(s.degenerate_axis->bend_radius, 0.0);
  EXPECT_EQ(s.degenerate_axis->at(Vec3d(17.0, -1.0, 2.0)), Vec3d::UnitX());
  // floor, two walls and a ceiling, nothing else
  ASSERT_EQ(s.objects.size(), 4u);
  EXPECT_EQ(s.objects[0].kind, SurfaceKind::Floor);
  EXPECT_EQ(count_kind(s, SurfaceKind::Wall), 2);
  EXPECT_EQ(count_kind(s, SurfaceKind::Ceiling), 1);
  // every triangle normal has exactly zero x component and points into the corridor
  for (const auto& o : s.objects)
    for (int i = 0; i < static_cast<int>(o.mesh.triangles.size()); ++i) {
      const Vec3f n = triangle_normal(o.mesh, i);
      EXPECT_EQ(n.x(), 0.0f) << o.name << " triangle " << i;
      const Vec3f c = o.mesh.vertices[static_cast<size_t>(o.mesh.triangles[static_cast<size_t>(i)][0])];
      const Vec3f inside(c.x(), 0.0f, static_cast<float>(0.5 * config.height));
      EXPECT_GE(n.dot(inside - c), 0.0f) << o.name;
    }
  // walls at +-width/2, ceiling at height
  for (const auto& v : find(s, "wall_left")->mesh.vertices) EXPECT_FLOAT_EQ(v.y(), 0.5f * config.width);
  for (const auto& v : find(s, "wall_right")->mesh.vertices) EXPECT_FLOAT_EQ(v.y(), -0.5f * config.width);
  for (const auto& v : find(s, "ceiling")->mesh.vertices) EXPECT_FLOAT_EQ(v.z(), config.height);
  for (float z : s.terrain.z) EXPECT_EQ(z, 0.0f);
  // route along the centre line from x = 1 to x = length - 1
  EXPECT_EQ(s.route.mode, RouteMode::Traverse);
  EXPECT_DOUBLE_EQ(s.route.waypoints.front().x(), 1.0);
  EXPECT_DOUBLE_EQ(s.route.waypoints.back().x(), config.length - 1.0);
  for (const auto& w : s.route.waypoints) EXPECT_EQ(w.y(), 0.0);
  expect_route_drivable(s, 0.5 * config.width);
  EXPECT_NEAR(s.bounds.max().x(), config.length, 1e-4);
}

TEST(Hallway, FeatureDensitySetsFeatureCount) {
  HallwayConfig config;
  config.length = 200.0;
  for (double density : {0.1, 0.3}) {
    config.feature_density = density;
    const Scene s = make_hallway(config, 4);
    const int features = count_kind(s, SurfaceKind::Door) + count_kind(s, SurfaceKind::Pillar) +
                         static_cast<int>(std::count_if(s.objects.begin(), s.objects.end(), [](const auto& o) {
                           return o.name.rfind("opening_", 0) == 0;
                         }));
    const double expected = density * 2 * config.length;
    EXPECT_GT(features, 0.6 * expected) << density;
    EXPECT_LT(features, 1.3 * expected) << density;
    EXPECT_GT(count_kind(s, SurfaceKind::Door), 0);
    EXPECT_GT(count_kind(s, SurfaceKind::Pillar), 0);
    expect_route_drivable(s, kRouteClearance);
  }
}

TEST(Hallway, NarrowAndLowHallwayWithFeatures) {
  // narrower than 2 * kRouteClearance: pillars give way to doors and the walls set the clearance
  HallwayConfig config;
  config.width = 2.0;
  config.height = 2.0;
  config.feature_density = 0.5;
  config.t_junction = true;
  const Scene s = make_hallway(config, 6);
  expect_well_formed(s);
  EXPECT_EQ(count_kind(s, SurfaceKind::Pillar), 0);
  EXPECT_GT(count_kind(s, SurfaceKind::Door), 0);
  expect_route_drivable(s, 0.5 * config.width);
}

TEST(Hallway, ClosedEndAndTJunction) {
  HallwayConfig config;
  config.closed_end = true;
  config.t_junction = true;
  const Scene s = make_hallway(config, 1);
  // the end wall faces back down the corridor (-x) at x = length
  const SceneObject* end = find(s, "end_wall");
  ASSERT_NE(end, nullptr);
  for (int i = 0; i < static_cast<int>(end->mesh.triangles.size()); ++i)
    EXPECT_EQ(triangle_normal(end->mesh, i), Vec3f(-1, 0, 0));
  for (const auto& v : end->mesh.vertices) EXPECT_FLOAT_EQ(v.x(), config.length);
  // the route stops short of it
  EXPECT_LT(s.route.waypoints.back().x(), config.length - kRouteClearance);
  // side corridor walls face +-x; the floor grid reaches under the side corridor
  const SceneObject* side = find(s, "side_corridor/walls");
  ASSERT_NE(side, nullptr);
  int along_x = 0;
  for (int i = 0; i < static_cast<int>(side->mesh.triangles.size()); ++i)
    along_x += std::abs(triangle_normal(side->mesh, i).x()) == 1.0f;
  EXPECT_EQ(along_x, 4);
  EXPECT_GT(s.terrain.origin.y() + (s.terrain.ny - 1) * s.terrain.cell, 0.5 * config.width + 10.0);
  expect_route_drivable(s, kRouteClearance);
}

// ---- bent hallway ----

constexpr double kChordError = 0.01;  // the bend's promise: meshes and route legs within 1 cm of their arcs [m]

/// Distance from the bend's centre (0, R) in the plane [m] and angle about it from the start [rad].
double radius_about(const Vec3f& v, double R) { return Vec2d(v.x(), v.y() - R).norm(); }
double angle_about(const Vec2d& p, double R) { return std::atan2(p.x(), R - p.y()); }

TEST(DegenerateAxis, BendFieldIsTheAnalyticTangentOnAndOffTheCentreLine) {
  const double R = 40.0;
  const DegenerateAxis field{Vec3d::UnitX(), R, Vec2d(0.0, R)};
  // p = (r sin t, R - r cos t, z): the tangent of the circle through it is (cos t, sin t, 0) at every r and z
  for (double t : {0.0, 0.3, 1.2, 2.5, 3.6, 4.5})
    for (double r : {R, R - 1.4, R + 1.4, 3.0, 90.0})
      for (double z : {0.0, 0.9, 2.7}) {
        const Vec3d p(r * std::sin(t), R - r * std::cos(t), z);
        EXPECT_LT((field.at(p) - Vec3d(std::cos(t), std::sin(t), 0.0)).norm(), 1e-12) << t << " " << r << " " << z;
      }
  // the centre itself has no tangent: the start's axis
  EXPECT_EQ(field.at(Vec3d(0.0, R, 1.0)), Vec3d::UnitX());
  // straight: the axis everywhere
  const DegenerateAxis straight;
  EXPECT_EQ(straight.at(Vec3d(-3.0, 7.0, 1.0)), Vec3d::UnitX());
}

TEST(Hallway, BentWallsLieOnTheirCirclesAndTheRouteOnTheArc) {
  HallwayConfig config;
  config.length = 100.0;
  config.bend_radius = 40.0;
  const Scene s = make_hallway(config, 1);
  const double R = config.bend_radius, hw = 0.5 * config.width, end = config.length / R;
  expect_well_formed(s);
  ASSERT_EQ(s.objects.size(), 4u);
  // the field: the bend's circle about (0, R)
  ASSERT_TRUE(s.degenerate_axis.has_value());
  EXPECT_EQ(s.degenerate_axis->bend_radius, R);
  EXPECT_EQ(s.degenerate_axis->centre, Vec2d(0.0, R));
  // every vertex of a wall on its circle, R - w/2 (left, inner) and R + w/2; between the vertices the triangles'
  // chords stay within the chord error inside it; every vertex between the start and the end angle
  auto expect_on_circle = [&](const char* name, double r) {
    const SceneObject* o = find(s, name);
    ASSERT_NE(o, nullptr) << name;
    for (const Vec3f& v : o->mesh.vertices) {
      EXPECT_NEAR(radius_about(v, R), r, 1e-4) << name;
      const double a = angle_about(v.head<2>().cast<double>(), R);
      EXPECT_GE(a, -1e-6) << name;
      EXPECT_LE(a, end + 1e-6) << name;
    }
    for (const auto& t : o->mesh.triangles) {
      const Vec3f mid = 0.5f * (o->mesh.vertices[static_cast<size_t>(t[0])] + o->mesh.vertices[static_cast<size_t>(t[1])]);
      EXPECT_LE(radius_about(mid, R), r + 1e-4) << name;
      EXPECT_GE(radius_about(mid, R), r - kChordError) << name;
    }
  };
  expect_on_circle("wall_left", R - hw);
  expect_on_circle("wall_right", R + hw);
  // walls face the centre line: horizontal normals along the radius, pointing at the circle of radius R
  for (const char* name : {"wall_left", "wall_right"}) {
    const SceneObject* o = find(s, name);
    for (int i = 0; i < static_cast<int>(o->mesh.triangles.size()); ++i) {
      const Vec3f n = triangle_normal(o->mesh, i);
      const Vec3f c = o->mesh.vertices[static_cast<size_t>(o->mesh.triangles[static_cast<size_t>(i)][0])];
      const Vec2d radial = Vec2d(c.x(), c.y() - R).normalized();
      EXPECT_NEAR(n.z(), 0.0f, 1e-6f) << name;
      const double toward = (radius_about(c, R) < R ? 1.0 : -1.0) * n.head<2>().cast<double>().dot(radial);
      EXPECT_GT(toward, 0.99) << name << " triangle " << i;
    }
  }
  // floor and ceiling span the corridor between the walls
  for (const char* name : {"floor", "ceiling"})
    for (const Vec3f& v : find(s, name)->mesh.vertices) {
      EXPECT_GE(radius_about(v, R), R - hw - 1e-4) << name;
      EXPECT_LE(radius_about(v, R), R + hw + 1e-4) << name;
      EXPECT_FLOAT_EQ(v.z(), std::string(name) == "floor" ? 0.0f : static_cast<float>(config.height));
    }
  // the route: waypoints on the arc from arc length 1 m to length - 1 m, at most 1 m apart, tangent to the field
  const auto& w = s.route.waypoints;
  ASSERT_GE(w.size(), 2u);
  for (const Vec2d& p : w) EXPECT_NEAR((p - Vec2d(0.0, R)).norm(), R, 1e-9);
  EXPECT_NEAR(angle_about(w.front(), R) * R, 1.0, 1e-9);
  EXPECT_NEAR(angle_about(w.back(), R) * R, config.length - 1.0, 1e-9);
  for (size_t i = 1; i < w.size(); ++i) {
    EXPECT_LE((w[i] - w[i - 1]).norm(), 1.0 + 1e-9);
    const Vec2d mid = 0.5 * (w[i] + w[i - 1]), leg = (w[i] - w[i - 1]).normalized();
    EXPECT_GT(s.degenerate_axis->at(Vec3d(mid.x(), mid.y(), 0.9)).head<2>().dot(leg), std::cos(1e-3));
  }
  // the legs' chords and the wall boxes' chords cost at most a chord error each of the walls' distance
  expect_route_drivable(s, hw - 2.0 * kChordError);
  // the collision boxes follow the arc: every box centre lies behind a wall, turned to its angle
  for (const CollisionBox& b : s.boxes) {
    const double r = Vec2d(b.center.x(), b.center.y() - R).norm();
    EXPECT_TRUE(std::abs(r - (R - hw - 0.1)) < 1e-6 || std::abs(r - (R + hw + 0.1)) < 1e-6) << r;
    EXPECT_NEAR(b.yaw, angle_about(b.center.head<2>(), R), 1e-9);
  }
}

TEST(Hallway, BentWithFeaturesAndAClosedEndKeepsTheStraightLayout) {
  HallwayConfig config;
  config.length = 60.0;
  config.bend_radius = 20.0;
  config.feature_density = 0.3;
  config.closed_end = true;
  HallwayConfig straight_config = config;
  straight_config.bend_radius = 0.0;
  for (std::uint64_t seed : {1u, 2u}) {
    const Scene s = make_hallway(config, seed), straight = make_hallway(straight_config, seed);
    expect_well_formed(s);
    expect_route_drivable(s, kRouteClearance);
    // the same doors, pillars and openings, in the same order
    ASSERT_EQ(s.objects.size(), straight.objects.size());
    for (size_t i = 0; i < s.objects.size(); ++i) EXPECT_EQ(s.objects[i].name, straight.objects[i].name);
  }
  // the end wall stands across the corridor at the end angle, facing back along the tangent there
  const Scene s = make_hallway(config, 1);
  const double end = config.length / config.bend_radius;
  const SceneObject* wall = find(s, "end_wall");
  ASSERT_NE(wall, nullptr);
  for (const Vec3f& v : wall->mesh.vertices) EXPECT_NEAR(angle_about(v.head<2>().cast<double>(), config.bend_radius), end, 1e-5);
  for (int i = 0; i < static_cast<int>(wall->mesh.triangles.size()); ++i)
    EXPECT_LT((triangle_normal(wall->mesh, i).cast<double>() + Vec3d(std::cos(end), std::sin(end), 0.0)).norm(), 1e-5);
}

TEST(Hallway, BendLimitsAreErrorsNamingTheFields) {
  HallwayConfig config;
  config.bend_radius = 5.0;  // width 3 m: the inner alcoves need 2 (1.5 + 2.2) = 7.4 m
  EXPECT_EQ(hallway_error(config), "scene.hallway.bend_radius: got '5', expected 0 (straight) or at least 2 (width / 2 + "
                              "2.2) = 7.4 m for scene.hallway.width 3 m");
  config.bend_radius = 12.0;  // 60 m at 12 m: 286 degrees
  EXPECT_EQ(hallway_error(config), "scene.hallway.bend_radius: got '12' with scene.hallway.length 60 m, a bend of 286.479 "
                              "degrees, expected at most 270 (bend_radius at least length / 4.71239 = 12.7324 m)");
  config.bend_radius = 40.0;
  config.t_junction = true;
  EXPECT_EQ(hallway_error(config), "scene.hallway.t_junction: a side corridor on a bent corridor (scene.hallway.bend_radius "
                              "40 m) is not supported; set t_junction false or bend_radius 0");
  config.t_junction = false;
  EXPECT_EQ(hallway_error(config), "");
}

// ---- rough walls ----

/// FNV-1a over the bits of a scene's meshes, collision boxes, route and terrain heights.
std::uint64_t geometry_hash(const Scene& s) {
  std::uint64_t h = 1469598103934665603ull;
  auto add = [&](const void* data, size_t bytes) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 1099511628211ull;
  };
  for (const auto& o : s.objects) {
    add(o.mesh.vertices.data(), o.mesh.vertices.size() * sizeof(Vec3f));
    add(o.mesh.triangles.data(), o.mesh.triangles.size() * sizeof(Eigen::Vector3i));
  }
  for (const auto& b : s.boxes) {
    add(b.center.data(), 3 * sizeof(double));
    add(b.half_extents.data(), 3 * sizeof(double));
    add(&b.yaw, sizeof(double));
  }
  add(s.route.waypoints.data(), s.route.waypoints.size() * sizeof(Vec2d));
  add(s.terrain.z.data(), s.terrain.z.size() * sizeof(float));
  add(s.terrain.origin.data(), 2 * sizeof(double));
  return h;
}

TEST(Hallway, FlatStraightCorridorsAreBitIdenticalToBeforeBendsAndRoughness) {
  // the hashes of the generator before bend_radius and wall_roughness came (their 0 must be the corridor as it
  // was): featureless, and with features, a T junction and a closed end
  HallwayConfig plain;
  HallwayConfig featured;
  featured.feature_density = 0.3;
  featured.t_junction = true;
  featured.closed_end = true;
  EXPECT_EQ(geometry_hash(make_hallway(plain, 1)), 0xbc0a547226bd96ecull);
  EXPECT_EQ(geometry_hash(make_hallway(featured, 2)), 0x1c455e3a71e5e0b7ull);
}

TEST(Forest, LoopTrailsAreBitIdenticalToBeforeMissionTrails) {
  // the hashes of the generator before the mission trails came (its segment grid must find the same nearest
  // segments as the old angular window): the default, a 1 km loop, and a denser, larger one
  ForestConfig one_km;
  one_km.loop_radius = 1000.0 / (2 * M_PI);
  ForestConfig dense;
  dense.tree_density = 0.05;
  dense.extent = 200;
  dense.loop_radius = 80;
  EXPECT_EQ(geometry_hash(make_forest(ForestConfig{}, 11)), 0x13b1f8b14b900d94ull);
  EXPECT_EQ(geometry_hash(make_forest(one_km, 3)), 0xed417175e96e6ecfull);
  EXPECT_EQ(geometry_hash(make_forest(dense, 7)), 0xcd8ab1d97bb45a6dull);
}

TEST(Hallway, CorridorsWithoutCornersAreBitIdenticalToBeforeCorners) {
  // the hashes of the generator before corners came (corners 0 must leave every corridor as it was): bent, bent
  // with features and a closed end, rough (the flat straight ones: the test above)
  HallwayConfig bent;
  bent.length = 100.0;
  bent.bend_radius = 40.0;
  HallwayConfig bent_featured;
  bent_featured.length = 60.0;
  bent_featured.bend_radius = 20.0;
  bent_featured.feature_density = 0.3;
  bent_featured.closed_end = true;
  HallwayConfig rough;
  rough.length = 80.0;
  rough.wall_roughness = 0.1;
  EXPECT_EQ(geometry_hash(make_hallway(bent, 1)), 0xf4584e615884dd34ull);
  EXPECT_EQ(geometry_hash(make_hallway(bent_featured, 2)), 0x66ecbc3471f4d9d4ull);
  EXPECT_EQ(geometry_hash(make_hallway(rough, 1)), 0xc84eea53c56dfc42ull);
}

TEST(Hallway, RoughWallsStayWithinTheirRoughness) {
  HallwayConfig config;
  config.length = 40.0;
  config.wall_roughness = 0.1;
  const Scene s = make_hallway(config, 5);
  const double hw = 0.5 * config.width, r = config.wall_roughness;
  expect_well_formed(s);
  ASSERT_EQ(s.objects.size(), 4u);
  for (const char* name : {"wall_left", "wall_right"}) {
    const SceneObject* o = find(s, name);
    ASSERT_NE(o, nullptr);
    const double side = std::string(name) == "wall_left" ? 1.0 : -1.0;
    // the displacement into the corridor, hw - |y|: within +-roughness, reaching both ends, and not flat
    double lo = 1e9, hi = -1e9, sum2 = 0.0;
    for (const Vec3f& v : o->mesh.vertices) {
      const double d = hw - side * v.y();
      lo = std::min(lo, d), hi = std::max(hi, d), sum2 += d * d;
    }
    EXPECT_NEAR(lo, -r, 1e-6) << name;
    EXPECT_NEAR(hi, r, 1e-6) << name;
    EXPECT_GT(std::sqrt(sum2 / static_cast<double>(o->mesh.vertices.size())), 0.2 * r) << name;
    // tessellated both ways, at most 0.25 m apart, and smooth: every triangle still faces the centre line, within
    // 30 degrees of the flat wall's normal
    std::set<float> xs, zs;
    for (const Vec3f& v : o->mesh.vertices) xs.insert(v.x()), zs.insert(v.z());
    EXPECT_GE(xs.size(), static_cast<size_t>(config.length / 0.25) + 1) << name;
    EXPECT_GE(zs.size(), static_cast<size_t>(config.height / 0.25) + 1) << name;
    double worst = 0.0;
    for (int i = 0; i < static_cast<int>(o->mesh.triangles.size()); ++i)
      worst = std::max(worst, std::acos(std::min(1.0, -side * static_cast<double>(triangle_normal(o->mesh, i).y()))));
    EXPECT_LT(worst * 180.0 / M_PI, 30.0) << name;
  }
  // the two walls differ, another seed gives other walls, the floor and ceiling reach the outermost points
  EXPECT_NE(find(s, "wall_left")->mesh.vertices.size(), 0u);
  Scene other = make_hallway(config, 6);
  EXPECT_NE(find(s, "wall_left")->mesh.vertices, find(other, "wall_left")->mesh.vertices);
  for (const Vec3f& v : find(s, "ceiling")->mesh.vertices) EXPECT_FLOAT_EQ(std::abs(v.y()), static_cast<float>(hw + r));
  EXPECT_LE(s.terrain.origin.y(), -hw - r);
  EXPECT_EQ(s.degenerate_axis->at(Vec3d(3.0, 0.2, 1.0)), Vec3d::UnitX());
  // the collision boxes start at the walls' innermost points
  expect_route_drivable(s, hw - r - 1e-9);
  EXPECT_NEAR(route_clearance(s), hw - r, 1e-9);

  // on a bend: the displacement is radial, within +-roughness of the wall's circle
  config.bend_radius = 30.0;
  const Scene bent = make_hallway(config, 5);
  for (const Vec3f& v : find(bent, "wall_left")->mesh.vertices) EXPECT_LE(std::abs(radius_about(v, 30.0) - (30.0 - hw)), r + 1e-4);
  for (const Vec3f& v : find(bent, "wall_right")->mesh.vertices) EXPECT_LE(std::abs(radius_about(v, 30.0) - (30.0 + hw)), r + 1e-4);
  expect_route_drivable(bent, hw - r - 2.0 * kChordError);
}

TEST(Hallway, RoughnessLimitsAreErrorsNamingTheFields) {
  HallwayConfig config;
  config.wall_roughness = 0.4;
  EXPECT_EQ(hallway_error(config), "scene.hallway.wall_roughness: got '0.4', expected at most a tenth of "
                              "scene.hallway.width 3 m: 0.3 m");
  config.wall_roughness = 0.05;
  config.feature_density = 0.2;
  EXPECT_EQ(hallway_error(config), "scene.hallway.wall_roughness: a rough wall (0.05 m) with doors, pillars and openings "
                              "(scene.hallway.feature_density 0.2) or a side corridor (scene.hallway.t_junction false) "
                              "is not supported; set wall_roughness 0, or feature_density 0 and t_junction false");
  config.feature_density = 0.0;
  config.closed_end = true;
  EXPECT_EQ(hallway_error(config), "");
}

// ---- corners ----

/// A featureless corridor of @p corners corners turning @p turns, legs of 20 m.
HallwayConfig cornered(int corners, const char* turns) {
  HallwayConfig c;
  c.corners = corners;
  c.corner_turns = turns;
  c.length = 20.0 * (corners + 1);
  return c;
}

/// One leg of a cornered corridor, from its field's centre line: start, unit direction, left normal, length.
struct LegFrame {
  Vec2d start, dir, left;
  double length;
  /// (along, across) of world point @p p in this leg's frame [m]
  Vec2d local(const Vec2d& p) const { return Vec2d((p - start).dot(dir), (p - start).dot(left)); }
};
std::vector<LegFrame> leg_frames(const Scene& s) {
  std::vector<LegFrame> legs;
  const auto& c = s.degenerate_axis->centre_line;
  for (size_t k = 0; k + 1 < c.size(); ++k) {
    const Vec2d d = (c[k + 1] - c[k]).normalized();
    legs.push_back({c[k], d, Vec2d(-d.y(), d.x()), (c[k + 1] - c[k]).norm()});
  }
  return legs;
}

/// The quads (pairs of triangles, as make_quad writes them) of @p m: each one's axis-aligned bounding box.
std::vector<Eigen::AlignedBox3d> quad_boxes(const TriangleMesh& m) {
  std::vector<Eigen::AlignedBox3d> boxes;
  for (size_t t = 0; t + 1 < m.triangles.size(); t += 2) {
    Eigen::AlignedBox3d b;
    for (size_t u : {t, t + 1})
      for (int k = 0; k < 3; ++k) b.extend(m.vertices[static_cast<size_t>(m.triangles[u][k])].cast<double>());
    boxes.push_back(b);
  }
  return boxes;
}

double mesh_area(const TriangleMesh& m) {
  double a = 0.0;
  for (const auto& t : m.triangles) {
    const Vec3d p0 = m.vertices[static_cast<size_t>(t[0])].cast<double>();
    const Vec3d p1 = m.vertices[static_cast<size_t>(t[1])].cast<double>();
    const Vec3d p2 = m.vertices[static_cast<size_t>(t[2])].cast<double>();
    a += 0.5 * (p1 - p0).cross(p2 - p0).norm();
  }
  return a;
}

bool has_vertex(const TriangleMesh& m, const Vec3d& p) {
  return std::any_of(m.vertices.begin(), m.vertices.end(), [&](const Vec3f& v) { return v == p.cast<float>(); });
}

TEST(DegenerateAxis, CornerFieldIsEachLegsDirectionAndEachTurnsTangent) {
  // legs (0, 0) -> (20, 0) along +x, -> (20, 20) along +y (a left turn), -> (40, 20) along +x (a right turn); the
  // turns are quarter circles of radius 1.5 about (18.5, 1.5) and (21.5, 18.5)
  const double rho = 1.5;
  DegenerateAxis field;
  field.centre_line = {Vec2d(0, 0), Vec2d(20, 0), Vec2d(20, 20), Vec2d(40, 20)};
  field.turn_radius = rho;
  const Vec2d start[3] = {Vec2d(0, 0), Vec2d(20, 0), Vec2d(20, 20)}, dir[3] = {Vec2d(1, 0), Vec2d(0, 1), Vec2d(1, 0)};
  // along each leg, across the whole width and at any height, clear of the turns: the leg's direction, exactly
  for (int k = 0; k < 3; ++k)
    for (double u : {2.5, 10.0, 17.5})
      for (double v : {-1.4, 0.0, 1.4})
        for (double z : {0.2, 2.8}) {
          const Vec2d p = start[k] + u * dir[k] + v * Vec2d(-dir[k].y(), dir[k].x());
          EXPECT_EQ(field.at(Vec3d(p.x(), p.y(), z)), Vec3d(dir[k].x(), dir[k].y(), 0.0)) << k << " " << u << " " << v;
        }
  // before the start and beyond the end: the first and last legs' directions
  EXPECT_EQ(field.at(Vec3d(-3.0, 0.5, 1.0)), Vec3d::UnitX());
  EXPECT_EQ(field.at(Vec3d(45.0, 19.0, 1.0)), Vec3d::UnitX());
  // inside each turn's quarter, on and off its circle: the tangent of the circle about the turn's centre at the
  // point's angle phi (left turn: (cos phi, sin phi); right turn: (sin phi, cos phi))
  for (double phi : {0.2, 0.25 * M_PI, 1.3})
    for (double r : {rho - 0.4, rho, rho + 0.4}) {
      const Vec3d left(18.5 + r * std::sin(phi), 1.5 - r * std::cos(phi), 1.0);
      EXPECT_LT((field.at(left) - Vec3d(std::cos(phi), std::sin(phi), 0.0)).norm(), 1e-12) << phi << " " << r;
      const Vec3d right(21.5 - r * std::cos(phi), 18.5 + r * std::sin(phi), 1.0);
      EXPECT_LT((field.at(right) - Vec3d(std::sin(phi), std::cos(phi), 0.0)).norm(), 1e-12) << phi << " " << r;
    }
}

TEST(Hallway, CornersJoinTheLegsWithoutGapsOrOverlaps) {
  const std::vector<std::pair<const char*, std::vector<Vec2d>>> cases = {
      {"left", {Vec2d(0, 0), Vec2d(20, 0), Vec2d(20, 20), Vec2d(0, 20)}},
      {"right", {Vec2d(0, 0), Vec2d(20, 0), Vec2d(20, -20), Vec2d(0, -20)}},
      {"alternate", {Vec2d(0, 0), Vec2d(20, 0), Vec2d(20, 20), Vec2d(40, 20)}}};
  for (const auto& [turns, centre_line] : cases) {
    HallwayConfig c = cornered(2, turns);
    c.closed_end = true;
    const Scene s = make_hallway(c, 1);
    expect_well_formed(s);
    const double hw = 0.5 * c.width, H = c.height;
    // the field: the legs' vertices and the turns' radius
    ASSERT_TRUE(s.degenerate_axis.has_value());
    EXPECT_EQ(s.degenerate_axis->centre_line, centre_line) << turns;
    EXPECT_EQ(s.degenerate_axis->turn_radius, hw);
    // floor (objects[0]), three walls and a ceiling per leg, the end wall
    ASSERT_EQ(s.objects.size(), 1u + 3u * 3u + 1u) << turns;
    EXPECT_EQ(s.objects[0].name, "floor");
    EXPECT_EQ(count_kind(s, SurfaceKind::Wall), 7);
    EXPECT_EQ(count_kind(s, SurfaceKind::Ceiling), 3);
    // floor and ceiling: rectangles inside the legs' corridors (each widened to the outer corners), none
    // overlapping another, together the length times the width: the corridor covered once
    const std::vector<LegFrame> legs = leg_frames(s);
    TriangleMesh ceiling;
    for (const auto& o : s.objects)
      if (o.kind == SurfaceKind::Ceiling) ceiling.append(o.mesh);
    const TriangleMesh* const surfaces[] = {&s.objects[0].mesh, &ceiling};
    for (const TriangleMesh* m : surfaces) {
      const double z = m == &ceiling ? H : 0.0;
      EXPECT_NEAR(mesh_area(*m), c.length * c.width, 1e-6) << turns;
      const std::vector<Eigen::AlignedBox3d> boxes = quad_boxes(*m);
      for (size_t i = 0; i < boxes.size(); ++i) {
        EXPECT_EQ(boxes[i].min().z(), z);
        EXPECT_EQ(boxes[i].max().z(), z);
        const bool inside = std::any_of(legs.begin(), legs.end(), [&](const LegFrame& leg) {
          for (const Vec3d& corner : {boxes[i].min(), boxes[i].max()}) {
            const Vec2d q = leg.local(corner.head<2>());
            if (q.x() < -hw - 1e-9 || q.x() > leg.length + hw + 1e-9 || std::abs(q.y()) > hw + 1e-9) return false;
          }
          return true;
        });
        EXPECT_TRUE(inside) << turns << " quad " << i;
        for (size_t j = i + 1; j < boxes.size(); ++j) {
          const Vec3d lo = boxes[i].min().cwiseMax(boxes[j].min()), hi = boxes[i].max().cwiseMin(boxes[j].max());
          EXPECT_FALSE(hi.x() - lo.x() > 1e-9 && hi.y() - lo.y() > 1e-9) << turns << " quads " << i << " " << j;
        }
      }
    }
    // the long walls: twice the length times the height (each inner wall a half width short at a corner, each outer
    // one a half width longer); every wall vertical, facing the centre line
    double wall_area = 0.0;
    for (const auto& o : s.objects) {
      if (o.kind != SurfaceKind::Wall) continue;
      if (o.name != "leg2/end_wall") wall_area += mesh_area(o.mesh);
      for (int i = 0; i < static_cast<int>(o.mesh.triangles.size()); ++i)
        EXPECT_NEAR(triangle_normal(o.mesh, i).z(), 0.0f, 1e-6f) << o.name;
    }
    EXPECT_NEAR(wall_area, 2.0 * c.length * H, 1e-6) << turns;
    EXPECT_NEAR(mesh_area(find(s, "leg2/end_wall")->mesh), c.width * H, 1e-9);
    // at each corner the two inner walls share the inner corner's edge, the two outer walls the outer corner's
    for (size_t k = 0; k + 1 < legs.size(); ++k) {
      const double turn = legs[k].left.dot(legs[k + 1].dir);  // +1 left, -1 right
      const Vec2d corner = centre_line[k + 1];
      const Vec2d inner = corner - hw * legs[k].dir + turn * hw * legs[k].left;
      const Vec2d outer = corner + hw * legs[k].dir - turn * hw * legs[k].left;
      const std::string in = turn > 0 ? "wall_left" : "wall_right", out = turn > 0 ? "wall_right" : "wall_left";
      for (const std::string& leg : {"leg" + std::to_string(k) + "/", "leg" + std::to_string(k + 1) + "/"})
        for (double z : {0.0, H}) {
          EXPECT_TRUE(has_vertex(find(s, leg + in)->mesh, Vec3d(inner.x(), inner.y(), z))) << turns << " " << leg;
          EXPECT_TRUE(has_vertex(find(s, leg + out)->mesh, Vec3d(outer.x(), outer.y(), z))) << turns << " " << leg;
        }
    }
    // the route: from 1 m into the first leg to 2 m before the closed end; on the legs' centre lines or on the
    // turns' quarter circles about the inner corners; the field along every route leg its direction
    const auto& w = s.route.waypoints;
    EXPECT_EQ(w.front(), Vec2d(1.0, 0.0));
    EXPECT_LT((w.back() - (centre_line.back() - 2.0 * legs.back().dir)).norm(), 1e-9);
    for (const Vec2d& p : w) {
      double best = std::numeric_limits<double>::infinity();
      for (const LegFrame& leg : legs) {
        const Vec2d q = leg.local(p);
        if (q.x() >= -1e-9 && q.x() <= leg.length + 1e-9) best = std::min(best, std::abs(q.y()));
      }
      for (size_t k = 0; k + 1 < legs.size(); ++k) {
        const double turn = legs[k].left.dot(legs[k + 1].dir);
        const Vec2d inner = centre_line[k + 1] - hw * legs[k].dir + turn * hw * legs[k].left;
        best = std::min(best, std::abs((p - inner).norm() - hw));
      }
      EXPECT_LT(best, 1e-9) << turns << " waypoint " << p.transpose();
    }
    for (size_t i = 1; i < w.size(); ++i) {
      EXPECT_LE((w[i] - w[i - 1]).norm(), 1.0 + 1e-9);
      const Vec2d mid = 0.5 * (w[i] + w[i - 1]), leg = (w[i] - w[i - 1]).normalized();
      EXPECT_GT(s.degenerate_axis->at(Vec3d(mid.x(), mid.y(), 0.9)).head<2>().dot(leg), std::cos(1e-6)) << i;
    }
    // clear of every wall by the half width, less the turns' chord error
    expect_route_drivable(s, hw - kChordError);
  }
}

TEST(Hallway, CornersKeepFeaturesOnEveryLegAndOffTheOtherLegs) {
  HallwayConfig c = cornered(3, "alternate");
  c.length = 200.0;  // legs of 50 m
  for (double density : {0.1, 0.3})
    for (std::uint64_t seed : {1u, 2u}) {
      c.feature_density = density;
      const Scene s = make_hallway(c, seed);
      expect_well_formed(s);
      expect_route_drivable(s, kRouteClearance);
      const std::vector<LegFrame> legs = leg_frames(s);
      const double hw = 0.5 * c.width, band = hw + 2.2;  // alcoves reach 2 m behind the wall, their walls 0.2 m
      int features = 0;
      std::vector<int> per_leg(legs.size(), 0);
      for (const auto& o : s.objects) {
        const bool feature = o.kind == SurfaceKind::Door || o.kind == SurfaceKind::Pillar ||
                             o.name.find("/opening_") != std::string::npos;
        if (!feature) continue;
        ++features;
        const size_t k = static_cast<size_t>(std::stoi(o.name.substr(3)));
        ++per_leg[k];
        // no vertex inside another leg's stretch between its corner squares, alcove bands included
        for (size_t j = 0; j < legs.size(); ++j) {
          if (j == k) continue;
          for (const Vec3f& v : o.mesh.vertices) {
            const Vec2d q = legs[j].local(v.head<2>().cast<double>());
            EXPECT_FALSE(q.x() > hw + 1e-6 && q.x() < legs[j].length - hw - 1e-6 && std::abs(q.y()) < band - 1e-6)
                << o.name << " inside leg " << j;
          }
        }
      }
      // the straight corridor's density: features per metre of each wall
      const double expected = density * 2 * c.length;
      EXPECT_GT(features, 0.6 * expected) << density;
      EXPECT_LT(features, 1.3 * expected) << density;
      for (size_t k = 0; k < legs.size(); ++k) EXPECT_GT(per_leg[k], 0) << "leg " << k;
    }
}

TEST(Hallway, CornerLimitsAreErrorsNamingTheFields) {
  HallwayConfig c = cornered(2, "left");
  c.bend_radius = 40.0;
  EXPECT_EQ(hallway_error(c), "scene.hallway.corners: 2 corners with a bend (scene.hallway.bend_radius 40 m), a side "
                              "corridor (scene.hallway.t_junction false) or rough walls (scene.hallway.wall_roughness "
                              "0 m) is not supported; set corners 0, or bend_radius 0, t_junction false and "
                              "wall_roughness 0");
  c.bend_radius = 0.0;
  c.length = 20.0;
  EXPECT_EQ(hallway_error(c), "scene.hallway.length: got '20' with scene.hallway.corners 2, legs of 6.66667 m, expected "
                              "legs of at least 2 (width / 2 + 2.2) = 7.4 m for scene.hallway.width 3 m (length at "
                              "least 22.2 m)");
  c = cornered(3, "left");  // the fourth leg runs back into the first
  EXPECT_EQ(hallway_error(c), "scene.hallway.corner_turns: 'left' with scene.hallway.corners 3 brings leg 3 within 7.4 m "
                              "of leg 0 (their alcoves and walls would meet); use fewer corners or corner_turns "
                              "alternate");
  c.corner_turns = "alternate";
  EXPECT_EQ(hallway_error(c), "");
  c = cornered(2, "right");  // a U turn, the first and last legs side by side 20 m apart
  EXPECT_EQ(hallway_error(c), "");
}

// ---- glass ----

TEST(Hallway, GlassPanesFillTheirShareOfTheWallCellsWithRoomsBehind) {
  for (int corners : {0, 2}) {
    HallwayConfig c = corners > 0 ? cornered(corners, "alternate") : HallwayConfig{};
    c.length = 120.0;
    c.feature_density = 0.1;
    c.glass = GlassConfig{};
    c.glass->fraction = 0.4;
    c.glass->specular_angle = 4.0;
    const Scene s = make_hallway(c, 2);
    expect_well_formed(s);
    expect_route_drivable(s, kRouteClearance);
    const double hw = 0.5 * c.width;
    int panes = 0;
    for (const auto& o : s.objects) {
      if (!o.glass) {
        EXPECT_NE(o.kind, SurfaceKind::Window) << o.name;
        continue;
      }
      ++panes;
      // a window with the configured material and reflectivity, 1.2 m wide, floor to opening height, in a wall plane
      // (straight: |y| = width / 2), a room of its own behind it
      EXPECT_EQ(o.kind, SurfaceKind::Window);
      EXPECT_EQ(o.glass->specular_angle_deg, 4.0);
      EXPECT_EQ(o.glass->specular_return, c.glass->specular_return);
      EXPECT_EQ(o.glass->transmission, c.glass->transmission);
      EXPECT_EQ(o.reflectivity, static_cast<float>(c.glass->reflectivity));
      EXPECT_NEAR(mesh_area(o.mesh), 1.2 * 2.4, 1e-5) << o.name;
      if (corners == 0) {
        for (const Vec3f& v : o.mesh.vertices) EXPECT_NEAR(std::abs(v.y()), hw, 1e-6) << o.name;
      }
      const std::string room = std::string(o.name).replace(o.name.rfind("glass_"), 6, "glass_room_");
      EXPECT_NE(find(s, room), nullptr) << room;
    }
    // a share of the cells (1.5 m of wall each, those clear of the features and the corners): between an eighth and
    // two thirds of all the wall's cells at 0.4, the features and the corners taking some
    const double cells = 2.0 * c.length / 1.5;
    EXPECT_GT(panes, 0.125 * cells) << corners;
    EXPECT_LT(panes, 0.67 * cells) << corners;
  }
  // none without the block
  const Scene plain = make_hallway(HallwayConfig{}, 2);
  EXPECT_EQ(count_kind(plain, SurfaceKind::Window), 0);
}

TEST(Hallway, GlassInRoughWallsIsAnErrorNamingTheFields) {
  HallwayConfig c;
  c.wall_roughness = 0.1;
  c.glass = GlassConfig{};
  EXPECT_EQ(hallway_error(c), "scene.hallway.glass: glass panels in rough walls (scene.hallway.wall_roughness 0.1 m) "
                              "are not supported; leave glass out or set wall_roughness 0");
}

// ---- campus ----

TEST(Campus, ContentsAndReflectivities) {
  const CampusConfig config;
  const Scene s = make_campus(config, 2);
  EXPECT_EQ(count_kind(s, SurfaceKind::Building), config.buildings);
  EXPECT_EQ(count_kind(s, SurfaceKind::Window), config.buildings);
  EXPECT_EQ(count_kind(s, SurfaceKind::Bench), config.benches);
  EXPECT_GT(count_kind(s, SurfaceKind::Trunk), config.trees / 2);
  EXPECT_LE(count_kind(s, SurfaceKind::Trunk), config.trees);
  EXPECT_GT(count_kind(s, SurfaceKind::Lamp), 0);
  EXPECT_GE(count_kind(s, SurfaceKind::Pavement), 2);
  ASSERT_NE(find(s, "sculpture/body"), nullptr);
  // glass is darker than its facade and recessed inside the facade's box
  for (int b = 0; b < config.buildings; ++b) {
    const SceneObject* glass = find(s, "building_" + std::to_string(b) + "/glass");
    const SceneObject* frame = find(s, "building_" + std::to_string(b) + "/facade");
    ASSERT_TRUE(glass && frame);
    EXPECT_LE(glass->reflectivity, 10.0f);
    EXPECT_GE(frame->reflectivity, 30.0f);
    Eigen::AlignedBox3f frame_box;
    for (const auto& v : frame->mesh.vertices) frame_box.extend(v);
    for (const auto& v : glass->mesh.vertices) EXPECT_TRUE(frame_box.contains(v));
  }
  // each lamp has a retro-reflective band
  bool retro = false;
  for (const auto& o : s.objects) retro = retro || (o.kind == SurfaceKind::Lamp && o.reflectivity > 100.0f);
  EXPECT_TRUE(retro);
  // route: a circle of loop_radius
  EXPECT_EQ(s.route.mode, RouteMode::Loop);
  for (const auto& w : s.route.waypoints) EXPECT_NEAR(w.norm(), config.loop_radius, 1e-9);
}

TEST(Campus, SculptureFlagAndSmallLoop) {
  CampusConfig config;
  config.sculpture = false;
  config.loop_radius = 8.0;
  config.buildings = 40;  // more than one ring
  const Scene s = make_campus(config, 9);
  EXPECT_EQ(count_kind(s, SurfaceKind::Sculpture), 0);
  EXPECT_GT(count_kind(s, SurfaceKind::Building), 0);
  expect_well_formed(s);
  expect_route_drivable(s, kRouteClearance);
}

// ---- custom routes from the scenario ----

TEST(CustomRoute, ReplacesTheSceneRouteSplitIntoShortLegs) {
  SceneConfig config;
  config.type = "campus";
  config.route = {Vec2d(0, 0), Vec2d(10, 0), Vec2d(10, 5)};
  const Scene traverse = make_scene(config, 1);
  EXPECT_EQ(traverse.route.mode, RouteMode::Traverse);
  EXPECT_DOUBLE_EQ(traverse.route.length(), 15.0);
  EXPECT_EQ(traverse.route.waypoints.front(), Vec2d(0, 0));
  EXPECT_EQ(traverse.route.waypoints.back(), Vec2d(10, 5));
  for (std::size_t i = 1; i < traverse.route.waypoints.size(); ++i)
    EXPECT_LE((traverse.route.waypoints[i] - traverse.route.waypoints[i - 1]).norm(), 2.0 + 1e-12);

  // repeating the first point closes a loop
  config.route.push_back(Vec2d(0, 0));
  const Scene loop = make_scene(config, 1);
  EXPECT_EQ(loop.route.mode, RouteMode::Loop);
  EXPECT_NEAR(loop.route.length(), 15.0 + std::hypot(10.0, 5.0), 1e-9);
  EXPECT_NE(loop.route.waypoints.back(), Vec2d(0, 0));

  config.route = {Vec2d(1, 1)};
  EXPECT_THROW(make_scene(config, 1), std::invalid_argument);
}

}  // namespace
}  // namespace kf::scenes
