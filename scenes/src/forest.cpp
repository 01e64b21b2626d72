// Forest: noise terrain, a trail (a wobbly loop, a mission loop or a winding out-and-back), trees (trunk + cone
// or sphere canopy), shrubs and rocks placed in tiles within a band around the trail, so kilometre trails stay
// small in memory.
#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "kf/core/random.hpp"
#include "kf/scenes/primitives.hpp"
#include "kf/scenes/scene.hpp"
#include "scene_util.hpp"

namespace kf::scenes {

namespace {

using detail::uniform;

// trail shape
constexpr std::array<int, 3> kWobbleHarmonics = {2, 3, 4};  // radius r(a) = R (1 + sum_k a_k sin(k a + p_k))
constexpr double kMaxWobble = 0.04;                          // largest relative amplitude a_k per harmonic
constexpr double kWaypointSpacing = 1.5;                     // most distance between trail waypoints [m]
constexpr int kMinWaypoints = 32;
constexpr double kTerrainMargin = 10.0;  // terrain reaches at least this far beyond the trail [m]

// placement
constexpr double kBand = 50.0;           // objects and terrain triangles only within this distance of the trail [m]
constexpr double kTile = 10.0;           // side of a placement tile [m]; draws are keyed by tile
constexpr double kSink = 0.3;            // trunks reach this far below the terrain (slopes leave no gap) [m]
constexpr double kVehicleHeadroom = 2.5; // foliage below this height is kept out of the trail corridor [m]

// trees
constexpr double kConiferShare = 0.6;
constexpr double kMinTrunkRadius = 0.03;  // [m]
constexpr double kMinTreeHeight = 2.0;    // [m]
constexpr int kTrunkSegments = 12;
constexpr int kConeSegments = 12;
constexpr int kCanopySubdivisions = 1;    // 80-triangle icospheres
constexpr double kBarkReflectivity[2] = {15.0, 30.0};     // [%]
constexpr double kFoliageReflectivity[2] = {40.0, 60.0};  // near-IR foliage [%]

// shrubs and rocks
constexpr double kShrubRadius[2] = {0.3, 0.9};           // [m]
constexpr double kShrubFlattening = 0.6;                 // vertical / horizontal radius
constexpr double kRockRadius[2] = {0.25, 0.9};           // [m]
constexpr double kRockJitter = 0.15;                     // relative radial jitter of rock vertices
constexpr double kRockReflectivity[2] = {20.0, 40.0};    // [%]
constexpr double kTerrainReflectivity = 25.0;            // soil and leaf litter [%]

/// The trail: a polyline of waypoints (closed for a loop), with a grid of its segments for distance queries.
struct Trail {
  std::vector<Vec2d> points;  ///< waypoints; a loop's last point connects back to the first [m]
  bool closed = true;
  double reach = 0.0;         ///< largest waypoint distance from the origin [m]

  /// Buckets every segment into the grid cells its bounding box overlaps (call once the points are final).
  void index() {
    reach = 0.0;
    Vec2d lo = points.front(), hi = points.front();
    for (const Vec2d& p : points) {
      reach = std::max(reach, p.norm());
      lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    }
    origin_ = lo;
    nx_ = static_cast<int>((hi.x() - lo.x()) / kSegmentCell) + 1;
    ny_ = static_cast<int>((hi.y() - lo.y()) / kSegmentCell) + 1;
    cells_.assign(static_cast<size_t>(nx_) * static_cast<size_t>(ny_), {});
    for (int k = 0; k < segments(); ++k) {
      const Vec2d& a = points[static_cast<size_t>(k)];
      const Vec2d& b = points[static_cast<size_t>((k + 1) % static_cast<int>(points.size()))];
      const auto [i0, j0] = cell_of(a.cwiseMin(b));
      const auto [i1, j1] = cell_of(a.cwiseMax(b));
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) cells_[static_cast<size_t>(j * nx_ + i)].push_back(k);
    }
  }

  /// min(distance from @p p to the trail, @p cutoff) [m]: the segments of the cells within cutoff of p (a segment
  /// nearer than cutoff has a point in one of them, and is bucketed there), each once.
  double distance(const Vec2d& p, double cutoff) const {
    const auto [i0, j0] = cell_of(p - Vec2d::Constant(cutoff));
    const auto [i1, j1] = cell_of(p + Vec2d::Constant(cutoff));
    double best = cutoff;
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i)
        for (int k : cells_[static_cast<size_t>(j * nx_ + i)]) {
          const Vec2d& a = points[static_cast<size_t>(k)];
          const Vec2d& b = points[static_cast<size_t>((k + 1) % static_cast<int>(points.size()))];
          best = std::min(best, detail::distance_to_segment(p, a, b));
        }
    return best;
  }

 private:
  static constexpr double kSegmentCell = 20.0;  // grid cell for the segment buckets [m]
  int segments() const { return static_cast<int>(points.size()) - (closed ? 0 : 1); }
  std::pair<int, int> cell_of(const Vec2d& p) const {
    auto clamp_cell = [](double u, int n) {
      return std::clamp(static_cast<int>(std::floor(u / kSegmentCell)), 0, n - 1);
    };
    return {clamp_cell(p.x() - origin_.x(), nx_), clamp_cell(p.y() - origin_.y(), ny_)};
  }
  Vec2d origin_ = Vec2d::Zero();
  int nx_ = 1, ny_ = 1;
  std::vector<std::vector<int>> cells_;
};

/// The default trail: a wobbly circle around the origin, sampled at uniform angle (waypoint k at angle 2 pi k / n).
Trail wobbly_loop(double radius, std::uint64_t seed) {
  // draw the wobble harmonics
  CounterRng rng(seed, stream_id("forest/trail"));
  std::array<double, kWobbleHarmonics.size()> amp{}, phase{};
  double sum_amp = 0, sum_slope = 0;
  for (size_t k = 0; k < kWobbleHarmonics.size(); ++k) {
    amp[k] = uniform(rng, 0.0, kMaxWobble);
    phase[k] = uniform(rng, 0.0, 2.0 * M_PI);
    sum_amp += amp[k];
    sum_slope += kWobbleHarmonics[k] * amp[k];
  }
  // enough waypoints that no leg exceeds kWaypointSpacing (|dP/da| <= R sqrt((1 + sum a)^2 + (sum k a)^2))
  const double max_speed = radius * std::hypot(1.0 + sum_amp, sum_slope);
  const int n = std::max(kMinWaypoints, static_cast<int>(std::ceil(2.0 * M_PI * max_speed / kWaypointSpacing)));
  Trail trail;
  trail.points.reserve(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    double r = radius;
    for (size_t k = 0; k < kWobbleHarmonics.size(); ++k)
      r += radius * amp[k] * std::sin(kWobbleHarmonics[k] * a + phase[k]);
    trail.points.emplace_back(r * std::cos(a), r * std::sin(a));
  }
  return trail;
}

/// Straight legs between @p corners joined by circular fillets, scaled to @p length [m] and sampled at most
/// kWaypointSpacing apart. Corner i's fillet starts and ends share[i] x kMaxTangentShare of its shorter leg
/// before and after it (so fillets never overlap); a loop rounds every corner, an open path the inner ones.
constexpr double kMaxTangentShare = 0.45;
Trail rounded_path(const std::vector<Vec2d>& corners, const std::vector<double>& share, bool closed, double length) {
  const int n = static_cast<int>(corners.size());
  auto at = [&](int i) { return corners[static_cast<size_t>(((i % n) + n) % n)]; };
  // per corner: fillet start a, end b, centre, radius and signed turn (none at an open path's ends)
  struct Fillet {
    Vec2d a, b, centre = Vec2d::Zero();
    double radius = 0.0, turn = 0.0;
  };
  std::vector<Fillet> fillets(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    Fillet& f = fillets[static_cast<size_t>(i)];
    f.a = f.b = at(i);
    if (!closed && (i == 0 || i == n - 1)) continue;
    const Vec2d in = at(i) - at(i - 1), out = at(i + 1) - at(i);
    const Vec2d u = in.normalized(), v = out.normalized();
    f.turn = std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v));
    if (std::abs(f.turn) < 1e-6) continue;
    const double t = share[static_cast<size_t>(i)] * kMaxTangentShare * std::min(in.norm(), out.norm());
    f.radius = t / std::tan(0.5 * std::abs(f.turn));
    f.a = at(i) - t * u;
    f.b = at(i) + t * v;
    f.centre = f.a + (f.turn > 0 ? 1.0 : -1.0) * f.radius * Vec2d(-u.y(), u.x());
  }
  // the path's length at unit scale, then the scale that gives the asked length
  double unit = 0.0;
  const int legs = closed ? n : n - 1;
  for (int i = 0; i < legs; ++i)
    unit += (fillets[static_cast<size_t>((i + 1) % n)].a - fillets[static_cast<size_t>(i)].b).norm();
  for (const Fillet& f : fillets) unit += f.radius * std::abs(f.turn);
  const double scale = length / unit;
  // sample: each corner's arc, then the straight to the next corner's arc (end points excluded but the last)
  Trail trail;
  trail.closed = closed;
  auto piece = [&](double piece_length, const auto& point_at) {
    const int steps = std::max(1, static_cast<int>(std::ceil(scale * piece_length / kWaypointSpacing)));
    for (int k = 0; k < steps; ++k) trail.points.push_back(scale * point_at(static_cast<double>(k) / steps));
  };
  for (int i = 0; i < n; ++i) {
    const Fillet& f = fillets[static_cast<size_t>(i)];
    if (f.radius > 0) {
      const double start = std::atan2(f.a.y() - f.centre.y(), f.a.x() - f.centre.x());
      piece(f.radius * std::abs(f.turn), [&](double s) {
        const double angle = start + s * f.turn;
        return Vec2d(f.centre + f.radius * Vec2d(std::cos(angle), std::sin(angle)));
      });
    }
    if (i < legs) {
      const Vec2d a = f.b, b = fillets[static_cast<size_t>((i + 1) % n)].a;
      piece((b - a).norm(), [&](double s) { return Vec2d(a + s * (b - a)); });
    }
  }
  if (!closed) trail.points.push_back(scale * corners.back());
  return trail;
}

/// A mission loop (trail "closed_curve"): a star-shaped polygon of kMissionCorners corners at jittered angles
/// and radii, rounded by fillets of random size: straights of varying length, turns of varying radius.
constexpr int kMissionCorners = 9;
Trail closed_curve(double length, std::uint64_t seed) {
  CounterRng rng(seed, stream_id("forest/closed_curve"));
  std::vector<Vec2d> corners;
  std::vector<double> share;
  for (int i = 0; i < kMissionCorners; ++i) {
    const double angle = 2.0 * M_PI * (i + uniform(rng, -0.3, 0.3)) / kMissionCorners;
    const double radius = uniform(rng, 0.6, 1.25);
    corners.emplace_back(radius * std::cos(angle), radius * std::sin(angle));
    share.push_back(uniform(rng, 0.3, 1.0));
  }
  return rounded_path(corners, share, true, length);
}

/// A winding out-and-back trail (trail "out_and_back"): kWindingLegs legs of varying length whose headings swing
/// left and right of +x by 20-55 degrees (so the path never crosses itself), rounded by random fillets and
/// centred on the origin.
constexpr int kWindingLegs = 12;
Trail winding_path(double length, std::uint64_t seed) {
  CounterRng rng(seed, stream_id("forest/winding_path"));
  std::vector<Vec2d> corners = {Vec2d::Zero()};
  std::vector<double> share = {0.0};
  for (int i = 0; i < kWindingLegs; ++i) {
    const double heading = (i % 2 == 0 ? 1.0 : -1.0) * uniform(rng, 20.0, 55.0) * M_PI / 180.0;
    corners.push_back(corners.back() + uniform(rng, 0.6, 1.4) * Vec2d(std::cos(heading), std::sin(heading)));
    share.push_back(uniform(rng, 0.3, 1.0));
  }
  Trail trail = rounded_path(corners, share, false, length);
  Vec2d lo = trail.points.front(), hi = lo;
  for (const Vec2d& p : trail.points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  for (Vec2d& p : trail.points) p -= 0.5 * (lo + hi);
  return trail;
}

/// The configured trail, indexed.
Trail make_trail(const ForestConfig& config, std::uint64_t seed) {
  if (std::find_if(kForestTrailNames.begin(), kForestTrailNames.end(),
                   [&](const char* name) { return config.trail == name; }) == kForestTrailNames.end())
    throw std::invalid_argument("scene.forest.trail: '" + config.trail +
                                "' is not one of \"loop\", \"closed_curve\", \"out_and_back\"");
  Trail trail = config.trail == "closed_curve"   ? closed_curve(config.trail_length, seed)
                : config.trail == "out_and_back" ? winding_path(config.trail_length, seed)
                                                 : wobbly_loop(config.loop_radius, seed);
  trail.index();
  return trail;
}

/// Terrain triangles of the cells whose tile is active (vertices re-indexed to those used).
TriangleMesh band_terrain_mesh(const Heightfield& hf, const std::vector<char>& active, int tiles) {
  TriangleMesh mesh;
  std::vector<int> index(static_cast<size_t>(hf.nx) * static_cast<size_t>(hf.ny), -1);
  auto vertex = [&](int i, int j) {
    int& slot = index[static_cast<size_t>(j) * static_cast<size_t>(hf.nx) + static_cast<size_t>(i)];
    if (slot < 0) {
      slot = static_cast<int>(mesh.vertices.size());
      mesh.vertices.emplace_back(static_cast<float>(hf.origin.x() + i * hf.cell),
                                 static_cast<float>(hf.origin.y() + j * hf.cell),
                                 hf.z[static_cast<size_t>(j) * static_cast<size_t>(hf.nx) + static_cast<size_t>(i)]);
    }
    return slot;
  };
  // two counter-clockwise triangles per kept cell, as Heightfield::mesh() does
  for (int j = 0; j + 1 < hf.ny; ++j) {
    const int ty = std::min(tiles - 1, static_cast<int>(((j + 0.5) * hf.cell) / kTile));
    for (int i = 0; i + 1 < hf.nx; ++i) {
      const int tx = std::min(tiles - 1, static_cast<int>(((i + 0.5) * hf.cell) / kTile));
      if (!active[static_cast<size_t>(ty * tiles + tx)]) continue;
      const int a = vertex(i, j), b = vertex(i + 1, j), c = vertex(i, j + 1), d = vertex(i + 1, j + 1);
      mesh.triangles.emplace_back(a, b, d);
      mesh.triangles.emplace_back(a, d, c);
    }
  }
  return mesh;
}

/// Scales @p mesh about @p centre by @p s per axis.
void scale_about(TriangleMesh& mesh, const Vec3d& centre, const Vec3d& s) {
  const Eigen::Vector3f c = centre.cast<float>(), sf = s.cast<float>();
  for (auto& v : mesh.vertices) v = c + (v - c).cwiseProduct(sf);
}

/// What every object draw of one tile needs: the scene being built, its options and seed, the trail, the square
/// and the tile's corner and indices.
struct TileDraw {
  Scene& scene;
  const ForestConfig& config;
  std::uint64_t seed;
  const Trail& trail;
  double half;      // half the square's side [m]
  double corridor;  // clear half-width of the trail [m]
  Vec2d tile0;      // the tile's lower corner [m]
  std::uint64_t tx, ty;

  /// Object @p k's draws from @p stream: a position in this tile first, then the object's own draws from rng.
  struct Candidate {
    CounterRng rng;
    Vec2d p;
    double trail_distance = 0.0;  // [m]
    bool inside = false;          // in the band around the trail and in the square
  };
  Candidate draw(const char* stream, int k) const {
    Candidate c{CounterRng(seed, stream_id(stream), tx, ty, static_cast<std::uint64_t>(k)), Vec2d::Zero()};
    c.p = tile0 + Vec2d(uniform(c.rng, 0, kTile), uniform(c.rng, 0, kTile));
    c.trail_distance = trail.distance(c.p, kBand);
    c.inside = std::abs(c.p.x()) <= half && std::abs(c.p.y()) <= half && c.trail_distance < kBand;
    return c;
  }
  /// Draws per tile: floor(expected) objects plus one more with the fractional probability.
  int count(const char* stream, double density) const {
    CounterRng rng(seed, stream_id(stream), tx, ty);
    const double expected = density * kTile * kTile;
    return static_cast<int>(std::floor(expected)) + (rng.uniform() < expected - std::floor(expected) ? 1 : 0);
  }
};

/// Tree @p k of a tile: trunk cylinder plus a cone (conifer) or sphere (broadleaf) canopy.
void add_tree(const TileDraw& t, int k, int& tree_id) {
  const ForestConfig& config = t.config;
  TileDraw::Candidate c = t.draw("forest/tree", k);
  CounterRng& rng = c.rng;
  const Vec2d p = c.p;
  const double d = c.trail_distance;
  const bool inside = c.inside;
  const double r = std::clamp(config.trunk_radius_mean + config.trunk_radius_sd * rng.normal(), kMinTrunkRadius,
                              config.trunk_radius_mean + 3 * config.trunk_radius_sd);
  const double h = std::clamp(config.tree_height_mean + config.tree_height_sd * rng.normal(), kMinTreeHeight,
                              std::max(kMinTreeHeight, config.tree_height_mean + 3 * config.tree_height_sd));
  const bool conifer = rng.uniform() < kConiferShare;
  const double crown_base = h * (conifer ? uniform(rng, 0.25, 0.45) : uniform(rng, 0.40, 0.55));
  const double crown_radius = std::max(3 * r, h * (conifer ? uniform(rng, 0.12, 0.20) : uniform(rng, 0.15, 0.25)));
  const double bark = uniform(rng, kBarkReflectivity[0], kBarkReflectivity[1]);
  const double leaves = uniform(rng, kFoliageReflectivity[0], kFoliageReflectivity[1]);
  // keep the trunk, and foliage that hangs low, out of the trail corridor
  const double reach = crown_base < kVehicleHeadroom ? std::max(r, crown_radius) : r;
  if (!inside || d < t.corridor + reach) return;

  const double ground = t.scene.terrain.height(p.x(), p.y());
  const double trunk_top = conifer ? 0.75 * h : crown_base + crown_radius;
  const Vec3d base(p.x(), p.y(), ground - kSink);
  const std::string name = "tree_" + std::to_string(tree_id++);
  detail::add_object(t.scene, name + "/trunk", SurfaceKind::Trunk,
                     make_cylinder(base, r, trunk_top + kSink, kTrunkSegments), bark);
  t.scene.cylinders.push_back({base, r, trunk_top + kSink});
  const Vec3d crown_centre(p.x(), p.y(), ground + crown_base + (conifer ? 0.0 : crown_radius));  // base / centre
  TriangleMesh canopy = conifer ? make_cone(crown_centre, crown_radius, h - crown_base, kConeSegments)
                                : make_sphere(crown_centre, crown_radius, kCanopySubdivisions);
  SceneObject& crown = detail::add_object(t.scene, name + "/canopy", SurfaceKind::Canopy, std::move(canopy), leaves);
  if (config.crowns)
    crown.volume = crown_volume(*config.crowns, crown_centre, crown_radius, conifer ? h - crown_base : 0.0);
}

/// Shrub @p k of a tile: a flattened icosphere sitting on the ground; no collision (the vehicle never reaches it).
void add_shrub(const TileDraw& t, int k, int& shrub_id) {
  TileDraw::Candidate c = t.draw("forest/shrub", k);
  CounterRng& rng = c.rng;
  const Vec2d p = c.p;
  const double d = c.trail_distance;
  const bool inside = c.inside;
  const double r = uniform(rng, kShrubRadius[0], kShrubRadius[1]);
  const double leaves = uniform(rng, kFoliageReflectivity[0], kFoliageReflectivity[1]);
  if (!inside || d < t.corridor + r) return;
  const Vec3d centre(p.x(), p.y(), t.scene.terrain.height(p.x(), p.y()) + 0.5 * kShrubFlattening * r);
  TriangleMesh mesh = make_sphere(centre, r, kCanopySubdivisions);
  scale_about(mesh, centre, Vec3d(1, 1, kShrubFlattening));
  detail::add_object(t.scene, "shrub_" + std::to_string(shrub_id++), SurfaceKind::Shrub, std::move(mesh), leaves);
}

/// Rock @p k of a tile: a jittered, flattened, half-buried icosphere with a bounding collision box.
void add_rock(const TileDraw& t, int k, int& rock_id) {
  TileDraw::Candidate c = t.draw("forest/rock", k);
  CounterRng& rng = c.rng;
  const Vec2d p = c.p;
  const double d = c.trail_distance;
  const bool inside = c.inside;
  const double r = uniform(rng, kRockRadius[0], kRockRadius[1]);
  const Vec3d radii = r * Vec3d(uniform(rng, 0.8, 1.2), uniform(rng, 0.7, 1.0), uniform(rng, 0.5, 0.8));
  const double yaw = uniform(rng, 0, 2 * M_PI);
  const double stone = uniform(rng, kRockReflectivity[0], kRockReflectivity[1]);
  const Vec3d outer = (1 + kRockJitter) * radii;  // largest extent after jitter [m]
  if (!inside || d < t.corridor + std::hypot(outer.x(), outer.y())) return;

  // unit icosphere, jittered radially, scaled to the radii, yawed and placed
  const int id = rock_id++;
  TriangleMesh mesh = make_sphere(Vec3d::Zero(), 1.0, kCanopySubdivisions);
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    CounterRng jitter(t.seed, stream_id("forest/rock_shape"), static_cast<std::uint64_t>(id), v);
    const double s = 1.0 + kRockJitter * (2 * jitter.uniform() - 1);
    mesh.vertices[v] = (mesh.vertices[v].cast<double>().cwiseProduct(radii) * s).cast<float>();
  }
  const Vec3d centre(p.x(), p.y(), t.scene.terrain.height(p.x(), p.y()));
  Iso3d T = Iso3d::Identity();
  T.translate(centre).rotate(Eigen::AngleAxisd(yaw, Vec3d::UnitZ()));
  mesh.transform(T);
  detail::add_object(t.scene, "rock_" + std::to_string(id), SurfaceKind::Rock, std::move(mesh), stone);
  t.scene.boxes.push_back({centre, outer, yaw});
}

}  // namespace

Scene make_forest(const ForestConfig& config, std::uint64_t seed) {
  if (config.crowns) check_crowns(*config.crowns, "scene.forest.crowns");
  Scene scene;
  scene.type = "forest";
  scene.seed = seed;

  // the trail and the square that holds it (the configured extent, grown if the trail needs more room)
  const Trail trail = make_trail(config, seed);
  const double side = std::max(config.extent, 2.0 * (trail.reach + kTerrainMargin));
  const double half = 0.5 * side;
  const double corridor = std::max(0.5 * config.trail_width, kRouteClearance);  // clear half-width [m]

  // rough terrain
  scene.terrain = detail::noise_terrain(side, detail::kMinTerrainCell, config.terrain_amplitude, config.terrain_wavelength, seed,
                                        stream_id("forest/terrain"));

  // tiles that can hold points within kBand of the trail
  const int tiles = static_cast<int>(std::ceil(side / kTile));
  const double tile_reach = kBand + kTile * M_SQRT1_2;
  std::vector<char> active(static_cast<size_t>(tiles) * static_cast<size_t>(tiles), 0);
  for (int ty = 0; ty < tiles; ++ty)
    for (int tx = 0; tx < tiles; ++tx) {
      const Vec2d centre(-half + (tx + 0.5) * kTile, -half + (ty + 0.5) * kTile);
      active[static_cast<size_t>(ty * tiles + tx)] = trail.distance(centre, tile_reach) < tile_reach;
    }
  detail::add_object(scene, "terrain", SurfaceKind::Terrain, band_terrain_mesh(scene.terrain, active, tiles),
                     kTerrainReflectivity);

  // per active tile, in tile order: its trees, then its shrubs, then its rocks
  int tree_id = 0, shrub_id = 0, rock_id = 0;
  for (int ty = 0; ty < tiles; ++ty)
    for (int tx = 0; tx < tiles; ++tx) {
      if (!active[static_cast<size_t>(ty * tiles + tx)]) continue;
      const TileDraw t{scene, config, seed, trail, half, corridor, Vec2d(-half + tx * kTile, -half + ty * kTile),
                       static_cast<std::uint64_t>(tx), static_cast<std::uint64_t>(ty)};
      const int n_trees = t.count("forest/tree_count", config.tree_density);
      for (int k = 0; k < n_trees; ++k) add_tree(t, k, tree_id);
      const int n_shrubs = t.count("forest/shrub_count", config.undergrowth_density);
      for (int k = 0; k < n_shrubs; ++k) add_shrub(t, k, shrub_id);
      const int n_rocks = t.count("forest/rock_count", config.rock_density);
      for (int k = 0; k < n_rocks; ++k) add_rock(t, k, rock_id);
    }

  // the trail is the route
  scene.route.waypoints = trail.points;
  scene.route.mode = trail.closed ? RouteMode::Loop : RouteMode::OutAndBack;
  detail::update_bounds(scene);
  return scene;
}

}  // namespace kf::scenes
