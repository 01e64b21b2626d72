// Hallway: a closed tube (floor, two walls, ceiling) along +x from x = 0 to x = length, centred on y = 0.
// The start end (x = 0) is always open so nothing there constrains x; closed_end adds a wall at x = length.
// With feature_density > 0 each wall gets recessed doors, pillars and side openings (alcoves) at seeded positions.
// With bend_radius R > 0 the same corridor is built in pieces along x and then bent: (x, y, z) goes to
// ((R - y) sin(x / R), R - (R - y) cos(x / R), z), so the centre line is an arc of radius R about (0, R) turning
// left, x its arc length, and lines across the corridor stay straight and radial.
// With a glass block each long wall is cut, between its features, into cells of kGlassCell, each a glass pane (floor to
// opening height, in a gap of the wall, a room as deep as an alcove behind it) with probability glass.fraction.
// With wall_roughness > 0 (featureless only) each long wall is a grid displaced along its normal by seeded noise.
// With corners N > 0 the centre line is N + 1 equal straight legs joined at right angles. Each leg is built like
// the straight corridor in its own frame (u along the leg from its start corner, v to its left) and mapped to the
// world by a rotation through a multiple of 90 degrees; at a corner the incoming leg owns the square where the two
// meet (floor and ceiling), its inner wall stops at the inner corner and its outer wall runs on to the outer one,
// where the next leg's outer wall starts: the square's far side. The route turns on a quarter circle of radius
// width / 2 about the inner corner, so it keeps half the width from every wall there too.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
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

constexpr double kWallThickness = 0.2;     // collision boxes behind each wall plane [m]
constexpr double kEndMargin = 1.0;         // no features this close to either end [m]
constexpr double kMinFeatureGap = 0.3;     // least wall between two features [m]
constexpr double kJunctionMargin = 0.5;    // no features this close to the side corridor [m]
constexpr double kSideCorridorLength = 15.0;  // t-junction side corridor length along +y [m]
constexpr double kRouteStart = 1.0;        // first waypoint x [m]
constexpr double kRouteEndOpen = 1.0;      // last waypoint this far before an open end [m]
constexpr double kRouteEndClosed = 2.0;    // ... and before a closed end wall [m]
constexpr double kWaypointSpacing = 1.0;   // [m]

// bend
constexpr double kChordError = 0.01;       // most distance between a bent mesh or route leg and its arc [m]
constexpr double kMaxBendDegrees = 270.0;  // longest bend, so the corridor stays clear of itself

// rough walls
constexpr double kRoughWavelength = 2.0;   // lattice spacing of the roughness noise's coarse octave [m]
constexpr double kRoughFineWeight = 0.5;   // weight of the octave at half that wavelength
constexpr double kRoughCell = 0.25;        // grid spacing of a rough wall along x and z, at most [m]
constexpr double kMaxRoughnessPerWidth = 0.1;

// corners
constexpr int kMaxCorners = 20;
// no features this close to a corner square along either wall [m]: the alcoves of the two legs' inner walls stay
// apart (each reaches kAlcoveDepth + kWallThickness behind its wall), and pillars stay out of the turn, where the
// vehicle strays farthest from its route
constexpr double kCornerMargin = 2.5;

// features
constexpr double kDoorShare = 0.45, kPillarShare = 0.35;  // the rest are side openings
constexpr double kDoorWidth[2] = {0.9, 1.1};              // [m]
constexpr double kDoorHeight = 2.1;                       // [m], capped below the ceiling
constexpr double kDoorRecess = 0.15;                      // door panel behind the wall plane [m]
constexpr double kPillarWidth[2] = {0.3, 0.5};            // along x [m]
constexpr double kPillarProtrusion = 0.25;                // into the corridor, capped by the route clearance [m]
constexpr double kMinPillarProtrusion = 0.05;             // below this pillars are replaced by doors [m]
constexpr double kOpeningWidth[2] = {1.2, 2.0};           // [m]
constexpr double kOpeningHeight = 2.4;                    // [m], capped below the ceiling
constexpr double kAlcoveDepth = 2.0;                      // room behind a side opening [m]
constexpr double kHeadroom = 0.2;                         // least wall above a door or opening [m]
constexpr double kMeanFeatureWidth = 0.5 * (kDoorWidth[0] + kDoorWidth[1]);
constexpr double kGlassCell = 1.5;                        // wall cell of one glass pane, its frame included [m]
constexpr double kGlassFrame = kMinFeatureGap;            // wall between two panes (or a pane and a feature) [m]

// reflectivities [%]
constexpr double kFloorReflectivity = 35.0;    // concrete / linoleum
constexpr double kCeilingReflectivity = 70.0;  // painted plaster
constexpr double kDoorReflectivity[2] = {30.0, 50.0};
constexpr double kPillarReflectivity[2] = {35.0, 50.0};  // concrete

/// How many pieces no longer than @p piece [m] cover @p length [m]; one when @p piece is infinite (straight).
int pieces_of(double length, double piece) {
  return std::isfinite(piece) ? std::max(1, static_cast<int>(std::ceil(length / piece))) : 1;
}

/// quad(xa, xb) over each piece of [x0, x1], the pieces no longer than @p piece [m], in one mesh.
template <class Quad> TriangleMesh along_x(double x0, double x1, double piece, const Quad& quad) {
  const int n = pieces_of(x1 - x0, piece);
  if (n == 1) return quad(x0, x1);
  TriangleMesh m;
  for (int k = 0; k < n; ++k) m.append(quad(x0 + (x1 - x0) * k / n, x0 + (x1 - x0) * (k + 1) / n));
  return m;
}

enum class FeatureKind { Door, Pillar, Opening, Glass };
struct Feature {
  FeatureKind kind;
  double x0, x1;  ///< extent along the wall [m]
};
/// A hole in a wall plane from x0 to x1, from the floor up to top [m].
struct Gap {
  double x0, x1, top;
};

/// The corridor's dimensions, derived once from the options.
struct Geometry {
  double L, H, hw;   // length, height, half width [m]
  double xj;         // t-junction centre [m]
  double door_h, opening_h, pillar_p;  // door and opening heights, pillar protrusion [m]
  double R = 0.0;    // bend radius [m], 0 = straight
  double piece = std::numeric_limits<double>::infinity();  // longest piece along x [m]; infinite when straight
  // each long wall (0 = left, 1 = right) from wall_lo to wall_hi along x, its features between feature_lo and
  // feature_hi; floor and ceiling from floor_lo to floor_hi [m] (straight: 0, L, kEndMargin, L - kEndMargin)
  double wall_lo[2] = {0.0, 0.0}, wall_hi[2] = {0.0, 0.0};
  double feature_lo[2] = {0.0, 0.0}, feature_hi[2] = {0.0, 0.0};
  double floor_lo = 0.0, floor_hi = 0.0;
  // a cornered corridor's leg: its index (names "legK/...", feature draws), its frame's origin and direction in
  // the world (local (x, y, z) -> origin + x dir + y left(dir), z); framed false = the world frame itself
  bool framed = false;
  int leg = 0;
  Vec2d origin = Vec2d::Zero(), dir = Vec2d::UnitX();

  /// A point from the leg's frame to the world (dir is a unit axis, so each product is exact).
  Vec3d to_world(const Vec3d& p) const {
    if (!framed) return p;
    return {origin.x() + p.x() * dir.x() - p.y() * dir.y(), origin.y() + p.x() * dir.y() + p.y() * dir.x(), p.z()};
  }
  /// A direction from the leg's frame to the world.
  Vec3d turn(const Vec3d& e) const {
    if (!framed) return e;
    return {e.x() * dir.x() - e.y() * dir.y(), e.x() * dir.y() + e.y() * dir.x(), e.z()};
  }
  /// An object's name: "legK/" before it on a cornered corridor.
  std::string name(const std::string& base) const { return framed ? "leg" + std::to_string(leg) + "/" + base : base; }
};

/// make_quad in the leg's frame.
TriangleMesh quad(const Geometry& g, const Vec3d& c, const Vec3d& u, const Vec3d& v) {
  return g.framed ? make_quad(g.to_world(c), g.turn(u), g.turn(v)) : make_quad(c, u, v);
}

/// Axis-aligned rectangle (in the leg's frame) in the plane y = const facing +y (facing > 0) or -y, in pieces
/// along x of at most g.piece [m].
TriangleMesh y_quad(double y, double x0, double x1, double z0, double z1, int facing, const Geometry& g) {
  return along_x(x0, x1, g.piece, [&](double xa, double xb) {
    const Vec3d c(xa, y, z0), u(xb - xa, 0, 0), v(0, 0, z1 - z0);
    return facing > 0 ? quad(g, c, v, u) : quad(g, c, u, v);
  });
}
/// Axis-aligned rectangle (in the leg's frame) in the plane x = const facing +x (facing > 0) or -x.
TriangleMesh x_quad(double x, double y0, double y1, double z0, double z1, int facing, const Geometry& g) {
  const Vec3d c(x, y0, z0), u(0, y1 - y0, 0), v(0, 0, z1 - z0);
  return facing > 0 ? quad(g, c, u, v) : quad(g, c, v, u);
}
/// Axis-aligned rectangle (in the leg's frame) in the plane z = const facing +z (facing > 0) or -z, in pieces
/// along x of at most g.piece [m].
TriangleMesh z_quad(double z, double x0, double x1, double y0, double y1, int facing, const Geometry& g) {
  return along_x(x0, x1, g.piece, [&](double xa, double xb) {
    const Vec3d c(xa, y0, z), u(xb - xa, 0, 0), v(0, y1 - y0, 0);
    return facing > 0 ? quad(g, c, u, v) : quad(g, c, v, u);
  });
}

/// Box spanning the given ranges in the leg's frame [m], in the world (a leg along y swaps its x and y extents).
CollisionBox range_box(const Geometry& g, double x0, double x1, double y0, double y1, double z0, double z1) {
  CollisionBox box{Vec3d(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1)),
                   Vec3d(0.5 * std::abs(x1 - x0), 0.5 * std::abs(y1 - y0), 0.5 * std::abs(z1 - z0)), 0.0};
  if (!g.framed) return box;
  box.center = g.to_world(box.center);
  if (g.dir.x() == 0.0) std::swap(box.half_extents.x(), box.half_extents.y());
  return box;
}

/// The straight corridor's point @p p on the bend of radius @p R [m] (file comment).
Vec3d on_bend(const Vec3d& p, double R) {
  const double r = R - p.y(), a = p.x() / R;
  return {r * std::sin(a), R - r * std::cos(a), p.z()};
}

/// Seeded features along each wall (0 = left at +y, 1 = right at -y), walking from feature_lo towards feature_hi
/// (a cornered corridor's leg K draws as walls 2K and 2K + 1).
void place_features(const HallwayConfig& config, std::uint64_t seed, const Geometry& g,
                    std::vector<Feature> (&wall_features)[2]) {
  const double xj = g.xj, hw = g.hw;
  const double mean_gap = std::max(0.0, 1.0 / config.feature_density - kMeanFeatureWidth);
  for (int w = 0; w < 2; ++w) {
    double x = g.feature_lo[w];
    const std::uint64_t wall = static_cast<std::uint64_t>(2 * g.leg + w);
    for (std::uint64_t k = 0;; ++k) {
      CounterRng rng(seed, stream_id("hallway/feature"), wall, k);
      const double gap = kMinFeatureGap - mean_gap * std::log(1.0 - rng.uniform());
      const double pick = rng.uniform();
      FeatureKind kind = pick < kDoorShare                  ? FeatureKind::Door
                         : pick < kDoorShare + kPillarShare ? FeatureKind::Pillar
                                                            : FeatureKind::Opening;
      if (kind == FeatureKind::Pillar && g.pillar_p < kMinPillarProtrusion) kind = FeatureKind::Door;
      const double width = kind == FeatureKind::Door     ? uniform(rng, kDoorWidth[0], kDoorWidth[1])
                           : kind == FeatureKind::Pillar ? uniform(rng, kPillarWidth[0], kPillarWidth[1])
                                                         : uniform(rng, kOpeningWidth[0], kOpeningWidth[1]);
      const double x0 = x + gap, x1 = x0 + width;
      if (x1 > g.feature_hi[w]) break;
      // skip the stretch of left wall opened by the side corridor
      if (w == 0 && config.t_junction && x1 > xj - hw - kJunctionMargin && x0 < xj + hw + kJunctionMargin) {
        x = std::max(x, xj + hw + kJunctionMargin);
        continue;
      }
      wall_features[w].push_back({kind, x0, x1});
      x = x1;
    }
  }
}

/// Glass panes in the cells of each wall between feature_lo and feature_hi that keep kGlassFrame from every feature
/// (and from the side corridor's opening), each with probability glass.fraction; appended after the features, so
/// the features' own draws are those without glass.
void place_glass(const HallwayConfig& config, std::uint64_t seed, const Geometry& g,
                 std::vector<Feature> (&wall_features)[2]) {
  const double fraction = config.glass->fraction, xj = g.xj, hw = g.hw;
  for (int w = 0; w < 2; ++w) {
    const std::uint64_t wall = static_cast<std::uint64_t>(2 * g.leg + w);
    const std::vector<Feature> features = wall_features[w];
    const int cells = static_cast<int>(std::floor((g.feature_hi[w] - g.feature_lo[w]) / kGlassCell));
    for (int k = 0; k < cells; ++k) {
      const double x0 = g.feature_lo[w] + k * kGlassCell + 0.5 * kGlassFrame;
      const double x1 = x0 + kGlassCell - kGlassFrame;
      const bool clear = std::none_of(features.begin(), features.end(), [&](const Feature& f) {
        return f.x0 < x1 + kGlassFrame && f.x1 > x0 - kGlassFrame;
      });
      const bool junction = w == 0 && config.t_junction && x1 > xj - hw - kJunctionMargin && x0 < xj + hw + kJunctionMargin;
      CounterRng rng(seed, stream_id("hallway/glass"), wall, static_cast<std::uint64_t>(k));
      if (clear && !junction && rng.uniform() < fraction) wall_features[w].push_back({FeatureKind::Glass, x0, x1});
    }
  }
}

/// The features: door recesses, pillars and alcoves (with their collision boxes); the gaps they leave in each wall;
/// on a cornered corridor's leg also the floor under each recess and alcove, appended to @p floor.
void add_features(Scene& scene, const HallwayConfig& config, std::uint64_t seed, const Geometry& g,
                  const std::vector<Feature> (&wall_features)[2], std::vector<Gap> (&gaps)[2], TriangleMesh& floor) {
  const double H = g.H, hw = g.hw, door_h = g.door_h, opening_h = g.opening_h, pillar_p = g.pillar_p;
  int door_id = 0, pillar_id = 0, opening_id = 0, glass_id = 0;
  for (int w = 0; w < 2; ++w) {
    const double s = w == 0 ? 1.0 : -1.0;  // side: +y or -y
    const int inward = w == 0 ? -1 : 1;    // wall normals face the corridor centre
    for (size_t k = 0; k < wall_features[w].size(); ++k) {
      const Feature& f = wall_features[w][k];
      CounterRng rng(seed, stream_id("hallway/feature_look"), static_cast<std::uint64_t>(2 * g.leg + w), k);
      const double y_wall = s * hw, y_back = s * (hw + (f.kind == FeatureKind::Door ? kDoorRecess : kAlcoveDepth));
      const double y0 = std::min(y_wall, y_back), y1 = std::max(y_wall, y_back);
      if (g.framed && f.kind != FeatureKind::Pillar) floor.append(z_quad(0.0, f.x0, f.x1, y0, y1, +1, g));
      if (f.kind == FeatureKind::Door) {
        // recessed panel with jambs and a head, in one object
        TriangleMesh m = y_quad(y_back, f.x0, f.x1, 0.0, door_h, inward, g);
        m.append(x_quad(f.x0, y0, y1, 0.0, door_h, +1, g));
        m.append(x_quad(f.x1, y0, y1, 0.0, door_h, -1, g));
        m.append(z_quad(door_h, f.x0, f.x1, y0, y1, -1, g));
        detail::add_object(scene, g.name("door_" + std::to_string(door_id++)), SurfaceKind::Door, std::move(m),
                           uniform(rng, kDoorReflectivity[0], kDoorReflectivity[1]));
        scene.boxes.push_back(range_box(g, f.x0, f.x1, y_back, y_back + s * kWallThickness, 0.0, door_h));
        gaps[w].push_back({f.x0, f.x1, door_h});
      } else if (f.kind == FeatureKind::Pillar) {
        // box standing against the wall, reaching pillar_p into the corridor
        const double yi = s * (hw - pillar_p), yo = s * (hw + kWallThickness);
        const CollisionBox box = range_box(g, f.x0, f.x1, yi, yo, 0.0, H);
        detail::add_object(scene, g.name("pillar_" + std::to_string(pillar_id++)), SurfaceKind::Pillar,
                           make_box(box.center, box.half_extents),
                           uniform(rng, kPillarReflectivity[0], kPillarReflectivity[1]));
        scene.boxes.push_back(box);
      } else {
        // alcove behind a wide opening (or a room behind a glass pane): back wall, two side walls and a ceiling
        TriangleMesh m = y_quad(y_back, f.x0, f.x1, 0.0, H, inward, g);
        m.append(x_quad(f.x0, y0, y1, 0.0, H, +1, g));
        m.append(x_quad(f.x1, y0, y1, 0.0, H, -1, g));
        m.append(z_quad(H, f.x0, f.x1, y0, y1, -1, g));
        if (f.kind == FeatureKind::Glass) {
          // the pane in the wall's plane, facing the corridor, with its material
          const std::string id = std::to_string(glass_id++);
          detail::add_object(scene, g.name("glass_room_" + id), SurfaceKind::Wall, std::move(m), config.wall_reflectivity);
          SceneObject& pane = detail::add_object(scene, g.name("glass_" + id), SurfaceKind::Window,
                                                 y_quad(y_wall, f.x0, f.x1, 0.0, opening_h, inward, g),
                                                 config.glass->reflectivity);
          pane.glass = GlassMaterial{config.glass->specular_angle, config.glass->specular_return,
                                     config.glass->transmission};
          scene.boxes.push_back(range_box(g, f.x0, f.x1, y_wall, y_wall + s * kWallThickness, 0.0, opening_h));
        } else {
          detail::add_object(scene, g.name("opening_" + std::to_string(opening_id++)), SurfaceKind::Wall, std::move(m),
                             config.wall_reflectivity);
        }
        const double yb = y_back + s * kWallThickness;
        scene.boxes.push_back(range_box(g, f.x0, f.x1, y_back, yb, 0.0, H));
        scene.boxes.push_back(range_box(g, f.x0 - kWallThickness, f.x0, y_wall, yb, 0.0, H));
        scene.boxes.push_back(range_box(g, f.x1, f.x1 + kWallThickness, y_wall, yb, 0.0, H));
        gaps[w].push_back({f.x0, f.x1, opening_h});
      }
    }
  }
}

/// Long wall @p w (0 = left at +y, 1 = right) of a featureless corridor as a grid of at most kRoughCell squares,
/// each vertex moved into the corridor by d(x, z): two octaves of value noise (kRoughWavelength and half of it),
/// rescaled so that its extremes over the wall are exactly -+roughness. Faces the corridor.
TriangleMesh rough_wall(std::uint64_t seed, const Geometry& g, int w, double roughness) {
  const double s = w == 0 ? 1.0 : -1.0;
  const int nx = static_cast<int>(std::ceil(g.L / kRoughCell)) + 1, nz = static_cast<int>(std::ceil(g.H / kRoughCell)) + 1;
  const std::uint64_t stream = stream_id("hallway/roughness"), coarse = 2 * static_cast<std::uint64_t>(w);
  auto x_of = [&](int i) { return g.L * i / (nx - 1); };
  auto z_of = [&](int j) { return g.H * j / (nz - 1); };

  // the noise at every vertex, then its range
  std::vector<double> d(static_cast<size_t>(nx) * static_cast<size_t>(nz));
  for (int j = 0; j < nz; ++j)
    for (int i = 0; i < nx; ++i) {
      const double u = x_of(i) / kRoughWavelength, v = z_of(j) / kRoughWavelength;
      d[static_cast<size_t>(j * nx + i)] = detail::value_noise(seed, stream, coarse, u, v) +
                                           kRoughFineWeight * detail::value_noise(seed, stream, coarse + 1, 2 * u, 2 * v);
    }
  const auto [lo, hi] = std::minmax_element(d.begin(), d.end());
  const double mid = 0.5 * (*lo + *hi), scale = *hi > *lo ? 2.0 * roughness / (*hi - *lo) : 0.0;

  // vertices moved along the normal, two triangles per cell facing the centre line (-y on the left wall)
  TriangleMesh m;
  for (int j = 0; j < nz; ++j)
    for (int i = 0; i < nx; ++i)
      m.vertices.emplace_back(static_cast<float>(x_of(i)),
                              static_cast<float>(s * (g.hw - (d[static_cast<size_t>(j * nx + i)] - mid) * scale)),
                              static_cast<float>(z_of(j)));
  for (int j = 0; j + 1 < nz; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i, b = a + 1, c = a + nx + 1, e = a + nx;  // (i, j), (i+1, j), (i+1, j+1), (i, j+1)
      if (w == 0) {
        m.triangles.emplace_back(a, b, c);
        m.triangles.emplace_back(a, c, e);
      } else {
        m.triangles.emplace_back(a, e, c);
        m.triangles.emplace_back(a, c, b);
      }
    }
  return m;
}

/// The two long walls: full-height stretches between the gaps plus lintels above them; rough walls (no gaps) as
/// one grid each, with their collision box from their innermost point back.
void add_long_walls(Scene& scene, const HallwayConfig& config, std::uint64_t seed, const Geometry& g,
                    std::vector<Gap> (&gaps)[2]) {
  const double L = g.L, H = g.H, hw = g.hw, rough = config.wall_roughness;
  for (int w = 0; w < 2; ++w) {
    const double s = w == 0 ? 1.0 : -1.0;
    const int inward = w == 0 ? -1 : 1;
    const double y = s * hw, yb = s * (hw + kWallThickness);
    const std::string name = g.name(w == 0 ? "wall_left" : "wall_right");
    if (rough > 0) {
      detail::add_object(scene, name, SurfaceKind::Wall, rough_wall(seed, g, w, rough), config.wall_reflectivity);
      scene.boxes.push_back(range_box(g, 0.0, L, s * (hw - rough), yb, 0.0, H));
      continue;
    }
    std::sort(gaps[w].begin(), gaps[w].end(), [](const Gap& a, const Gap& b) { return a.x0 < b.x0; });
    TriangleMesh m;
    double x = g.wall_lo[w];
    auto stretch = [&](double x0, double x1, double z0, double z1) {
      if (x1 <= x0 || z1 <= z0) return;
      m.append(y_quad(y, x0, x1, z0, z1, inward, g));
      scene.boxes.push_back(range_box(g, x0, x1, y, yb, z0, z1));
    };
    for (const Gap& gap : gaps[w]) {
      stretch(x, gap.x0, 0.0, H);
      stretch(gap.x0, gap.x1, gap.top, H);
      x = gap.x1;
    }
    stretch(x, g.wall_hi[w], 0.0, H);
    detail::add_object(scene, name, SurfaceKind::Wall, std::move(m), config.wall_reflectivity);
  }
}

/// The side corridor along +y at mid-length, closed at its far end.
void add_side_corridor(Scene& scene, const HallwayConfig& config, const Geometry& g) {
  const double H = g.H, hw = g.hw, xj = g.xj;
  const double xa = xj - hw, xb = xj + hw, ya = hw, yb = hw + kSideCorridorLength;
  TriangleMesh m = x_quad(xa, ya, yb, 0.0, H, +1, g);
  m.append(x_quad(xb, ya, yb, 0.0, H, -1, g));
  m.append(y_quad(yb, xa, xb, 0.0, H, -1, g));
  detail::add_object(scene, "side_corridor/walls", SurfaceKind::Wall, std::move(m), config.wall_reflectivity);
  detail::add_object(scene, "side_corridor/ceiling", SurfaceKind::Ceiling, z_quad(H, xa, xb, ya, yb, -1, g),
                     kCeilingReflectivity);
  scene.boxes.push_back(range_box(g, xa - kWallThickness, xa, ya, yb, 0.0, H));
  scene.boxes.push_back(range_box(g, xb, xb + kWallThickness, ya, yb, 0.0, H));
  scene.boxes.push_back(range_box(g, xa, xb, yb, yb + kWallThickness, 0.0, H));
}

/// The floor under the corridor, the alcoves and the side corridor, from y_lo to y_hi [m]: straight, the terrain grid
/// and its mesh; bent, a strip in pieces along x (bend() maps it and lays the grid under it).
void add_floor(Scene& scene, const Geometry& g, double y_lo, double y_hi) {
  if (g.R > 0) {
    detail::add_object(scene, "floor", SurfaceKind::Floor, z_quad(0.0, 0.0, g.L, y_lo, y_hi, +1, g),
                       kFloorReflectivity);
    return;
  }
  Heightfield& floor = scene.terrain;
  floor.cell = detail::kMinTerrainCell;
  floor.origin = Vec2d(0.0, y_lo);
  floor.nx = static_cast<int>(std::ceil(g.L / floor.cell)) + 1;
  floor.ny = static_cast<int>(std::ceil((y_hi - y_lo) / floor.cell)) + 1;
  floor.z.assign(static_cast<size_t>(floor.nx) * static_cast<size_t>(floor.ny), 0.0f);
  detail::add_object(scene, "floor", SurfaceKind::Floor, floor.mesh(), kFloorReflectivity);
}

void flat_terrain_under_floor(Scene& scene);

/// Bends the straight corridor built in pieces (file comment): every mesh vertex mapped; every collision box split
/// into pieces along x, each turned to its arc's mid angle and widened so neighbours meet at their outer (farther
/// from the centre) faces; a flat terrain grid under the floor strip's bounding box, one cell beyond it.
void bend(Scene& scene, const Geometry& g) {
  // meshes
  for (SceneObject& o : scene.objects)
    for (Vec3f& v : o.mesh.vertices) v = on_bend(v.cast<double>(), g.R).cast<float>();

  // collision boxes (built axis-aligned)
  std::vector<CollisionBox> bent;
  for (const CollisionBox& b : scene.boxes) {
    const Vec3d& e = b.half_extents;
    const int n = pieces_of(2.0 * e.x(), g.piece);
    const double dx = 2.0 * e.x() / n, r_out = g.R - (b.center.y() - e.y());
    for (int k = 0; k < n; ++k) {
      const double x = b.center.x() - e.x() + (k + 0.5) * dx;
      bent.push_back({on_bend(Vec3d(x, b.center.y(), b.center.z()), g.R),
                      Vec3d(r_out * std::tan(0.5 * dx / g.R), e.y(), e.z()), x / g.R});
    }
  }
  scene.boxes = std::move(bent);
  flat_terrain_under_floor(scene);
}

/// A flat terrain grid (the vehicle's ground) under the floor mesh's bounding box, one cell beyond it.
void flat_terrain_under_floor(Scene& scene) {
  Eigen::AlignedBox2d box;
  for (const Vec3f& v : scene.objects[0].mesh.vertices) box.extend(v.head<2>().cast<double>());
  Heightfield& floor = scene.terrain;
  floor.cell = detail::terrain_cell(box.sizes().maxCoeff() + 2.0 * detail::kMinTerrainCell);
  floor.origin = box.min() - Vec2d::Constant(floor.cell);
  floor.nx = static_cast<int>(std::ceil(box.sizes().x() / floor.cell)) + 3;
  floor.ny = static_cast<int>(std::ceil(box.sizes().y() / floor.cell)) + 3;
  floor.z.assign(static_cast<size_t>(floor.nx) * static_cast<size_t>(floor.ny), 0.0f);
}

/// Waypoints along the centre line from kRouteStart to @p x_end [m], at most kWaypointSpacing apart (closer on a
/// tight bend, so each leg's chord stays within kChordError of the arc).
void add_route(Scene& scene, const Geometry& g, double x_end) {
  const double spacing = g.R > 0 ? std::min(kWaypointSpacing, std::sqrt(8.0 * kChordError * g.R)) : kWaypointSpacing;
  const int n = static_cast<int>(std::ceil((x_end - kRouteStart) / spacing)) + 1;
  for (int i = 0; i < n; ++i) {
    const double x = kRouteStart + (x_end - kRouteStart) * i / (n - 1);
    scene.route.waypoints.push_back(g.R > 0 ? Vec2d(on_bend(Vec3d(x, 0.0, 0.0), g.R).head<2>()) : Vec2d(x, 0.0));
  }
  scene.route.mode = RouteMode::Traverse;
}

/// Least bend radius for @p width [m]: the inner wall's alcoves and the wall behind them stay on the near half.
double min_bend_radius(double width) { return 2.0 * (0.5 * width + kAlcoveDepth + kWallThickness); }

// ---- corners ----

/// One straight leg of a cornered corridor: its start (the corridor's start or a corner), unit direction (an axis),
/// length [m], and the turns into and out of it (+1 left, -1 right, 0 none: the corridor's start or end).
struct Leg {
  Vec2d start, dir;
  double length;
  int turn_in, turn_out;
};

/// The legs of config.corners + 1 equal legs, the first along +x from the origin.
std::vector<Leg> corner_legs(const HallwayConfig& config) {
  const int n = config.corners + 1;
  const double length = config.length / n;
  std::vector<Leg> legs;
  Vec2d p = Vec2d::Zero(), d = Vec2d::UnitX();
  int turn_in = 0;
  for (int k = 0; k < n; ++k) {
    const bool right = config.corner_turns == "right" || (config.corner_turns == "alternate" && k % 2 == 1);
    const int turn_out = k + 1 == n ? 0 : right ? -1 : 1;
    legs.push_back({p, d, length, turn_in, turn_out});
    p += length * d;
    d = turn_out > 0 ? Vec2d(-d.y(), d.x()) : Vec2d(d.y(), -d.x());
    turn_in = turn_out;
  }
  return legs;
}

/// Least leg length for @p width [m], and the least distance between the centre lines of two legs side by side:
/// the alcoves behind the walls facing each other, and the walls behind them, stay apart.
double min_leg_length(double width) { return 2.0 * (0.5 * width + kAlcoveDepth + kWallThickness); }

/// The first two legs that do not meet at a corner yet come closer than min_leg_length (their footprints, the
/// corridor widened by the alcoves and walls on each side and beyond each end, overlap); {-1, -1} if none.
std::pair<int, int> overlapping_legs(const std::vector<Leg>& legs, double width) {
  const double e = 0.5 * min_leg_length(width);
  std::vector<Eigen::AlignedBox2d> boxes;
  for (const Leg& leg : legs) {
    const Vec2d n(-leg.dir.y(), leg.dir.x());
    Eigen::AlignedBox2d box(leg.start - e * leg.dir - e * n);
    box.extend(leg.start + (leg.length + e) * leg.dir + e * n);
    boxes.push_back(box);
  }
  constexpr double kTouch = 1e-9;  // footprints that only touch are apart [m]
  for (size_t i = 0; i < boxes.size(); ++i)
    for (size_t j = i + 2; j < boxes.size(); ++j) {
      const Vec2d lo = boxes[i].min().cwiseMax(boxes[j].min()), hi = boxes[i].max().cwiseMin(boxes[j].max());
      if ((hi - lo).minCoeff() > kTouch) return {static_cast<int>(i), static_cast<int>(j)};
    }
  return {-1, -1};
}

/// Waypoints along a cornered corridor's centre line from kRouteStart to @p end_margin [m] before its end: straight
/// along each leg at most kWaypointSpacing apart, each corner a quarter circle of radius @p rho tangent to both
/// legs, at most kWaypointSpacing apart and closer where a chord would leave its arc by more than kChordError.
void add_cornered_route(Scene& scene, const std::vector<Leg>& legs, double rho, double end_margin) {
  std::vector<Vec2d>& w = scene.route.waypoints;
  const double arc_step = std::min(kWaypointSpacing, std::sqrt(8.0 * kChordError * rho));
  auto line = [&](const Vec2d& a, const Vec2d& b) {
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / kWaypointSpacing)));
    for (int i = w.empty() ? 0 : 1; i <= n; ++i) w.push_back(a + (b - a) * i / n);  // a ends the previous turn
  };
  for (size_t k = 0; k < legs.size(); ++k) {
    const Leg& leg = legs[k];
    const bool last = k + 1 == legs.size();
    line(leg.start + (k == 0 ? kRouteStart : rho) * leg.dir,
         leg.start + (leg.length - (last ? end_margin : rho)) * leg.dir);
    if (last) break;
    // the turn about o: o - rho d2 cos(phi) + rho d sin(phi), phi from 0 to pi / 2
    const Vec2d &d = leg.dir, &d2 = legs[k + 1].dir, o = legs[k + 1].start - rho * d + rho * d2;
    const int n = static_cast<int>(std::ceil(0.5 * M_PI * rho / arc_step));
    for (int i = 1; i <= n; ++i) {
      const double phi = 0.5 * M_PI * i / n;
      w.push_back(o - rho * std::cos(phi) * d2 + rho * std::sin(phi) * d);
    }
  }
  scene.route.mode = RouteMode::Traverse;
}

/// Legs joined at right angles (file comment): each leg's features, walls, ceiling and floor in its frame, the
/// corner squares owned by the incoming leg; the floor as one mesh (objects[0]) over a flat terrain grid; the
/// route; the degenerate direction field along the route's centre line.
void make_cornered(Scene& scene, const HallwayConfig& config, std::uint64_t seed, const Geometry& g0) {
  const double H = g0.H, hw = g0.hw;
  const bool features = config.feature_density > 0;
  const std::vector<Leg> legs = corner_legs(config);
  detail::add_object(scene, "floor", SurfaceKind::Floor, {}, kFloorReflectivity);
  TriangleMesh floor;
  for (size_t k = 0; k < legs.size(); ++k) {
    const Leg& leg = legs[k];
    Geometry g = g0;
    g.framed = true;
    g.leg = static_cast<int>(k);
    g.origin = leg.start;
    g.dir = leg.dir;
    g.L = leg.length;
    // each wall: an inner one stops at the inner corner, an outer one runs on to the outer corner; features only
    // between the corner squares, kCornerMargin clear of them
    for (int w = 0; w < 2; ++w) {
      const int side = w == 0 ? 1 : -1;
      g.wall_lo[w] = leg.turn_in == 0 ? 0.0 : leg.turn_in == side ? hw : -hw;
      g.wall_hi[w] = leg.length + (leg.turn_out == 0 ? 0.0 : leg.turn_out == side ? -hw : hw);
      g.feature_lo[w] = leg.turn_in == 0 ? kEndMargin : hw + kCornerMargin;
      g.feature_hi[w] = leg.turn_out == 0 ? leg.length - kEndMargin : leg.length - hw - kCornerMargin;
    }
    // floor and ceiling from the previous corner square's side through this leg's end corner square
    g.floor_lo = k == 0 ? 0.0 : hw;
    g.floor_hi = leg.length + (leg.turn_out == 0 ? 0.0 : hw);

    // features, the walls around their gaps
    std::vector<Feature> wall_features[2];
    if (features) place_features(config, seed, g, wall_features);
    if (config.glass) place_glass(config, seed, g, wall_features);
    std::vector<Gap> gaps[2];
    add_features(scene, config, seed, g, wall_features, gaps, floor);
    add_long_walls(scene, config, seed, g, gaps);

    // ceiling and floor over the leg, the corner square a quad of its own, so that the next leg's start edge is
    // one of its edges (no T vertices)
    auto strip = [&](double z, int facing) {
      const double split = leg.turn_out == 0 ? g.floor_hi : leg.length - hw;
      TriangleMesh m = z_quad(z, g.floor_lo, split, -hw, hw, facing, g);
      if (split < g.floor_hi) m.append(z_quad(z, split, g.floor_hi, -hw, hw, facing, g));
      return m;
    };
    detail::add_object(scene, g.name("ceiling"), SurfaceKind::Ceiling, strip(H, -1), kCeilingReflectivity);
    floor.append(strip(0.0, +1));

    // optional wall closing the last leg
    if (leg.turn_out == 0 && config.closed_end) {
      detail::add_object(scene, g.name("end_wall"), SurfaceKind::Wall, x_quad(g.L, -hw, hw, 0.0, H, -1, g),
                         config.wall_reflectivity);
      scene.boxes.push_back(range_box(g, g.L, g.L + kWallThickness, -hw, hw, 0.0, H));
    }
  }
  scene.objects[0].mesh = std::move(floor);
  flat_terrain_under_floor(scene);

  // the route, turning about each inner corner at half the width; the field along it
  add_cornered_route(scene, legs, hw, config.closed_end ? kRouteEndClosed : kRouteEndOpen);
  DegenerateAxis field;
  for (const Leg& leg : legs) field.centre_line.push_back(leg.start);
  field.centre_line.push_back(legs.back().start + legs.back().length * legs.back().dir);
  field.turn_radius = hw;
  scene.degenerate_axis = field;
}

}  // namespace

void check_hallway(const HallwayConfig& config) {
  const double R = config.bend_radius, rough = config.wall_roughness;
  const bool bent = R != 0.0;
  const double degrees = bent ? config.length / R * 180.0 / M_PI : 0.0;
  std::ostringstream msg;
  if (bent && R < min_bend_radius(config.width)) {
    msg << "scene.hallway.bend_radius: got '" << R << "', expected 0 (straight) or at least 2 (width / 2 + "
        << kAlcoveDepth + kWallThickness << ") = " << min_bend_radius(config.width) << " m for scene.hallway.width "
        << config.width << " m";
  } else if (bent && degrees > kMaxBendDegrees) {
    msg << "scene.hallway.bend_radius: got '" << R << "' with scene.hallway.length " << config.length
        << " m, a bend of " << degrees << " degrees, expected at most " << kMaxBendDegrees
        << " (bend_radius at least length / " << kMaxBendDegrees * M_PI / 180.0 << " = "
        << config.length / (kMaxBendDegrees * M_PI / 180.0) << " m)";
  } else if (bent && config.t_junction) {
    msg << "scene.hallway.t_junction: a side corridor on a bent corridor (scene.hallway.bend_radius " << R
        << " m) is not supported; set t_junction false or bend_radius 0";
  } else if (rough > kMaxRoughnessPerWidth * config.width) {
    msg << "scene.hallway.wall_roughness: got '" << rough << "', expected at most a tenth of scene.hallway.width "
        << config.width << " m: " << kMaxRoughnessPerWidth * config.width << " m";
  } else if (config.corners > 0 && (bent || config.t_junction || rough > 0)) {
    msg << "scene.hallway.corners: " << config.corners << " corners with a bend (scene.hallway.bend_radius " << R
        << " m), a side corridor (scene.hallway.t_junction " << (config.t_junction ? "true" : "false")
        << ") or rough walls (scene.hallway.wall_roughness " << rough << " m) is not supported; set corners 0, or "
        << "bend_radius 0, t_junction false and wall_roughness 0";
  } else if (config.corners > 0 && config.length / (config.corners + 1) < min_leg_length(config.width)) {
    msg << "scene.hallway.length: got '" << config.length << "' with scene.hallway.corners " << config.corners
        << ", legs of " << config.length / (config.corners + 1) << " m, expected legs of at least 2 (width / 2 + "
        << kAlcoveDepth + kWallThickness << ") = " << min_leg_length(config.width) << " m for scene.hallway.width "
        << config.width << " m (length at least " << min_leg_length(config.width) * (config.corners + 1) << " m)";
  } else if (const auto [i, j] = config.corners > 0 ? overlapping_legs(corner_legs(config), config.width)
                                                    : std::pair<int, int>{-1, -1};
             i >= 0) {
    msg << "scene.hallway.corner_turns: '" << config.corner_turns << "' with scene.hallway.corners "
        << config.corners << " brings leg " << j << " within " << min_leg_length(config.width) << " m of leg " << i
        << " (their alcoves and walls would meet); use fewer corners or corner_turns alternate";
  } else if (rough > 0 && config.glass) {
    msg << "scene.hallway.glass: glass panels in rough walls (scene.hallway.wall_roughness " << rough
        << " m) are not supported; leave glass out or set wall_roughness 0";
  } else if (rough > 0 && (config.feature_density > 0 || config.t_junction)) {
    msg << "scene.hallway.wall_roughness: a rough wall (" << rough << " m) with doors, pillars and openings "
        << "(scene.hallway.feature_density " << config.feature_density << ") or a side corridor "
        << "(scene.hallway.t_junction " << (config.t_junction ? "true" : "false")
        << ") is not supported; set wall_roughness 0, or feature_density 0 and t_junction false";
  } else {
    return;
  }
  throw std::invalid_argument(msg.str());
}

Scene make_hallway(const HallwayConfig& config, std::uint64_t seed) {
  check_hallway(config);
  Scene scene;
  scene.type = "hallway";
  scene.seed = seed;
  const double L = config.length, W = config.width, H = config.height, hw = 0.5 * W;
  Geometry g{L, H, hw, 0.5 * L, std::min(kDoorHeight, H - kHeadroom), std::min(kOpeningHeight, H - kHeadroom),
             std::min(kPillarProtrusion, hw - kRouteClearance)};
  g.wall_lo[0] = g.wall_lo[1] = 0.0;
  g.wall_hi[0] = g.wall_hi[1] = L;
  g.feature_lo[0] = g.feature_lo[1] = kEndMargin;
  g.feature_hi[0] = g.feature_hi[1] = L - kEndMargin;
  g.floor_lo = 0.0;
  g.floor_hi = L;
  if (config.corners > 0) {
    make_cornered(scene, config, seed, g);
    detail::update_bounds(scene);
    return scene;
  }
  const bool features = config.feature_density > 0;
  if (config.bend_radius > 0) {
    // pieces short enough that each chord stays within kChordError of its arc at the smallest radius (the back of
    // an inner alcove; at least 3.2 m by check_hallway, so pieces of 0.5 m or more)
    g.R = config.bend_radius;
    g.piece = std::sqrt(8.0 * kChordError * (g.R - hw - kAlcoveDepth - kWallThickness));
  }

  // flat floor under the corridor, the alcoves and the side corridor (and under rough walls' outermost points)
  const double r = config.wall_roughness;
  const bool rooms = features || config.glass;  // alcoves, or rooms behind glass
  const double y_lo = -hw - r - (rooms ? kAlcoveDepth : 0.0);
  const double y_hi = hw + r + std::max(rooms ? kAlcoveDepth : 0.0, config.t_junction ? kSideCorridorLength : 0.0);
  add_floor(scene, g, y_lo, y_hi);

  // features along the walls, then the walls around the gaps they leave (and the side corridor's opening)
  std::vector<Feature> wall_features[2];
  if (features) place_features(config, seed, g, wall_features);
  if (config.glass) place_glass(config, seed, g, wall_features);
  std::vector<Gap> gaps[2];
  TriangleMesh unused;  // the straight floor lies under the recesses and alcoves already
  add_features(scene, config, seed, g, wall_features, gaps, unused);
  if (config.t_junction) gaps[0].push_back({g.xj - hw, g.xj + hw, H});
  add_long_walls(scene, config, seed, g, gaps);

  // ceiling over the whole corridor (out to rough walls' outermost points)
  detail::add_object(scene, "ceiling", SurfaceKind::Ceiling, z_quad(H, g.floor_lo, g.floor_hi, -hw - r, hw + r, -1, g),
                     kCeilingReflectivity);
  if (config.t_junction) add_side_corridor(scene, config, g);

  // optional wall closing the far end
  if (config.closed_end) {
    detail::add_object(scene, "end_wall", SurfaceKind::Wall, x_quad(L, -hw - r, hw + r, 0.0, H, -1, g),
                       config.wall_reflectivity);
    scene.boxes.push_back(range_box(g, L, L + kWallThickness, -hw - r, hw + r, 0.0, H));
  }

  // the bend, then the route along the centre line stopping short of the far end; the tangent field
  if (g.R > 0) bend(scene, g);
  add_route(scene, g, L - (config.closed_end ? kRouteEndClosed : kRouteEndOpen));
  scene.degenerate_axis = DegenerateAxis{Vec3d::UnitX(), g.R, Vec2d(0.0, g.R)};
  detail::update_bounds(scene);
  return scene;
}

}  // namespace kf::scenes
