#pragma once
/// @file scene.hpp
/// A static world: triangle meshes with per-object reflectivity (what the LiDAR sees), terrain and primitive
/// collision shapes (what the vehicle touches), and a drivable route. Everything is in the world frame, metres,
/// z up. Generators are pure functions of (config, seed).

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "kf/core/geometry.hpp"
#include "kf/core/registry.hpp"
#include "kf/scenes/crowns.hpp"

namespace kf::scenes {

/// What a surface is; used for default reflectivity, colours in snapshots and per-class statistics.
enum class SurfaceKind : std::uint8_t {
  Terrain, Trunk, Canopy, Shrub, Rock,                     // forest
  Floor, Wall, Ceiling, Door, Pillar,                      // hallway
  Building, Window, Sculpture, Lamp, Bench, Pavement,      // campus
  Other
};
const char* to_string(SurfaceKind kind);

/// Clear glass as the LiDAR sees it (scene.hallway.glass): a pane returns the beam only near normal incidence, where
/// its specular reflection goes back into the receiver; otherwise the beam passes through to whatever lies behind,
/// or is lost (scattered, or reflected away). Each hit draws once from the simulator's generator (sim/lidar.hpp).
struct GlassMaterial {
  double specular_angle_deg = 3.0;  ///< largest incidence angle with a specular return [deg]
  double specular_return = 0.9;     ///< probability of a return from the pane within specular_angle_deg
  double transmission = 0.8;        ///< probability that a beam the pane does not return passes through (else lost)
};

/// One visible object. Its id for ray-hit ground truth is its index in Scene::objects plus one (0 = no hit).
struct SceneObject {
  std::string name;                        ///< unique, e.g. "tree_17/trunk"
  SurfaceKind kind = SurfaceKind::Other;
  TriangleMesh mesh;                       ///< world frame [m]
  float reflectivity = 20.0f;              ///< Lambertian reflectivity [%], 0-100; above 100 is retro-reflective
  /// A porous crown (crowns.model porous): the LiDAR sees this leaf volume instead of the mesh, which stays for
  /// export, snapshots and triangle counts. Empty for every other object.
  std::optional<CrownVolume> volume;
  /// A glass pane: the LiDAR returns from it, passes through it or loses the beam (GlassMaterial); reflectivity is
  /// that of its specular returns. Empty for every other object.
  std::optional<GlassMaterial> glass;
};

/// Regular grid of terrain heights; the ground the vehicle drives on.
struct Heightfield {
  Vec2d origin = Vec2d::Zero();  ///< world xy of sample (0, 0) [m]
  double cell = 0.5;             ///< sample spacing [m]
  int nx = 0, ny = 0;            ///< samples along x and y
  std::vector<float> z;          ///< heights [m], row-major: z[iy * nx + ix]

  /// Bilinear height at world (x, y) [m]; clamps outside the grid.
  double height(double x, double y) const;
  /// Upward unit normal at world (x, y), from central differences.
  Vec3d normal(double x, double y) const;
  /// Triangulated surface (two triangles per cell).
  TriangleMesh mesh() const;
};

/// Collision primitives for the physics engine (world frame). The visible meshes need not match exactly.
struct CollisionBox {
  Vec3d center = Vec3d::Zero();        ///< [m]
  Vec3d half_extents = Vec3d::Ones();  ///< [m]
  double yaw = 0.0;                    ///< rotation about z [rad]
};
struct CollisionCylinder {
  Vec3d base = Vec3d::Zero();  ///< centre of the bottom disc [m]
  double radius = 0.1;         ///< [m]
  double height = 1.0;         ///< [m], along +z
};

/// Least horizontal distance every generator keeps between a route's centre line and any collision primitive [m]:
/// half the 1.4 m vehicle width plus 0.5 m of margin. (A hallway narrower than 2 * kRouteClearance gets
/// width / 2 instead: the walls themselves are closer.)
inline constexpr double kRouteClearance = 1.2;

/// How the vehicle follows the waypoints.
enum class RouteMode : std::uint8_t { Loop, OutAndBack, Traverse };
const char* to_string(RouteMode mode);

/// A drivable route: waypoints on the terrain (xy; z comes from the terrain).
struct Route {
  std::vector<Vec2d> waypoints;      ///< world xy [m], at most a few metres apart
  RouteMode mode = RouteMode::Loop;  ///< Loop closes back to the first waypoint
  double length() const;             ///< path length of one pass [m], including the closing leg for Loop
};

/// The direction along which scan alignment is unconstrained, as a field over the world: the unit tangent of a
/// corridor's centre line at the point nearest a world position (a straight corridor's axis everywhere; for a
/// corridor bent at a constant radius, the tangent of the circle about the bend's centre through the point; for
/// straight legs joined at corners, the tangent of the nearest leg or rounded turn of the route's centre line). Its
/// sign carries no meaning.
struct DegenerateAxis {
  Vec3d axis = Vec3d::UnitX();   ///< straight: the axis; bent or cornered: the tangent at the start (world frame)
  double bend_radius = 0.0;      ///< radius of the centre line's arc [m]; 0 = straight
  Vec2d centre = Vec2d::Zero();  ///< bent: world xy of the arc's centre [m]; the corridor turns left about it
  /// Cornered: the centre line's vertices, world xy [m]: its start, each corner, its end (empty otherwise). Each
  /// corner is rounded by a quarter circle of turn_radius tangent to both legs (the route's turn).
  std::vector<Vec2d> centre_line;
  double turn_radius = 0.0;      ///< cornered: radius of each rounded turn [m]

  /// The unit tangent at world point @p p_world [m]: axis when straight; when bent, z x (p - centre) normalised
  /// (axis at the centre itself); when cornered, the direction of the nearest leg, or inside a turn's quarter
  /// (the wedge between its two radii) the tangent of the turn's circle there when that is nearer.
  Vec3d at(const Vec3d& p_world) const;
};

/// A generated world.
struct Scene {
  std::string type;                          ///< its name in scene_types()
  std::uint64_t seed = 0;
  std::vector<SceneObject> objects;          ///< objects[0] is the terrain/floor mesh
  Heightfield terrain;
  std::vector<CollisionBox> boxes;
  std::vector<CollisionCylinder> cylinders;
  Route route;
  std::optional<DegenerateAxis> degenerate_axis;  ///< where scan alignment is unconstrained (hallway)
  Eigen::AlignedBox3d bounds;                ///< box holding every mesh [m]

  std::size_t triangle_count() const;
  /// All meshes merged, for export.
  TriangleMesh merged_mesh() const;
};

// ---- generator configurations (defaults give a short scene that runs quickly) ----

/// The forest trail shapes (ForestConfig::trail).
inline constexpr std::array<const char*, 3> kForestTrailNames = {"loop", "closed_curve", "out_and_back"};

struct ForestConfig {
  double extent = 80.0;              ///< square side of the forest [m] (grown to hold the trail)
  /// The trail, which is the route: "loop", a circle of loop_radius with a slight wobble (a few percent);
  /// "closed_curve", a mission loop of trail_length: a star-shaped polygon of 9 corners at seeded angles and
  /// radii, joined by straights and rounded by fillets of seeded size (straights of varying length, turns of
  /// varying radius; about a third of its length is straight); "out_and_back", a winding trail of trail_length
  /// one way (driven out and back, so twice that): 12 legs of seeded length swinging 20-55 degrees left and right
  /// of +x, rounded the same way, never crossing itself. Both are centred on the origin.
  std::string trail = "loop";
  double loop_radius = 25.0;         ///< trail "loop": mean radius [m]; up to ~2000 for kilometre loops
  double trail_length = 2300.0;      ///< trails "closed_curve" (the loop) and "out_and_back" (one way): length [m]
  double trail_width = 3.0;          ///< clear width along the trail [m]
  double tree_density = 0.04;        ///< trees per square metre
  double trunk_radius_mean = 0.18;   ///< [m]
  double trunk_radius_sd = 0.06;     ///< [m]
  double tree_height_mean = 12.0;    ///< [m]
  double tree_height_sd = 3.0;       ///< [m]
  double undergrowth_density = 0.02; ///< shrubs per square metre
  double rock_density = 0.005;       ///< rocks per square metre
  double terrain_amplitude = 1.5;    ///< peak-to-peak height of the noise terrain [m]
  double terrain_wavelength = 25.0;  ///< dominant wavelength of the terrain noise [m]
  std::optional<CrownConfig> crowns; ///< the tree crowns' model (crowns.hpp); left out = solid

  template <class V> void fields(V& v) {
    v.num("extent", extent, 20.0, 5000.0, "m");
    v.choice("trail", trail, kForestTrailNames);
    v.num("loop_radius", loop_radius, 5.0, 2000.0, "m");
    v.num("trail_length", trail_length, 100.0, 20000.0, "m");
    v.num("trail_width", trail_width, 2.0, 20.0, "m");
    v.num("tree_density", tree_density, 0.0, 1.0, "1/m^2");
    v.num("trunk_radius_mean", trunk_radius_mean, 0.03, 2.0, "m");
    v.num("trunk_radius_sd", trunk_radius_sd, 0.0, 1.0, "m");
    v.num("tree_height_mean", tree_height_mean, 1.0, 60.0, "m");
    v.num("tree_height_sd", tree_height_sd, 0.0, 20.0, "m");
    v.num("undergrowth_density", undergrowth_density, 0.0, 1.0, "1/m^2");
    v.num("rock_density", rock_density, 0.0, 1.0, "1/m^2");
    v.num("terrain_amplitude", terrain_amplitude, 0.0, 20.0, "m");
    v.num("terrain_wavelength", terrain_wavelength, 2.0, 500.0, "m");
    v.opt_block("crowns", crowns);
  }
};

/// Glass panels in a hallway's long walls (scene.hallway.glass): each wall, between its features, is cut into cells of
/// 1.5 m, and each cell is a glass pane with probability fraction, floor to opening height, with a room of the
/// alcoves' depth behind it; the panes' material is the GlassMaterial below.
struct GlassConfig {
  double fraction = 0.3;            ///< probability that a wall cell is a glass pane, 0-1
  double specular_angle = 3.0;      ///< largest incidence angle with a specular return [deg]
  double specular_return = 0.9;     ///< probability of a return from a pane within specular_angle
  double transmission = 0.8;        ///< probability that a beam a pane does not return passes through it
  double reflectivity = 100.0;      ///< reflectivity of the specular returns [%] (a mirror-like return: bright)

  template <class V> void fields(V& v) {
    v.num("fraction", fraction, 0.0, 1.0, "");
    v.num("specular_angle", specular_angle, 0.0, 90.0, "deg");
    v.num("specular_return", specular_return, 0.0, 1.0, "");
    v.num("transmission", transmission, 0.0, 1.0, "");
    v.num("reflectivity", reflectivity, 1.0, 255.0, "%");
  }
};

struct HallwayConfig {
  double length = 60.0;            ///< corridor length along its centre line, from the origin along +x [m]
  double width = 3.0;              ///< [m]
  double height = 3.0;             ///< [m]
  double feature_density = 0.0;    ///< doors/pillars/openings per metre of wall; 0 = perfectly featureless
  bool t_junction = false;         ///< a side corridor at mid-length
  bool closed_end = false;         ///< a wall at the far end (constrains the long axis)
  double wall_reflectivity = 60.0; ///< [%]
  /// Radius of a constant bend [m]: 0 = straight; otherwise the centre line is an arc of this radius about
  /// (0, bend_radius) turning left, at most 270 degrees long (check_hallway() states the limits).
  double bend_radius = 0.0;
  /// Peak displacement of the two long walls along their normals [m]: smooth seeded noise of wavelength 2 m (with
  /// a 1 m octave at half its weight), rescaled so its extremes reach +-wall_roughness; 0 = flat. Featureless
  /// corridors only, at most a tenth of the width (check_hallway).
  double wall_roughness = 0.0;
  /// Right-angle corners along the centre line [0-20]: 0 = one straight corridor; otherwise the length is split
  /// into corners + 1 equal straight legs, the first along +x from the origin, each turning by 90 degrees into
  /// the next (check_hallway() states the limits).
  int corners = 0;
  /// Which way each corner turns: "left", "right", or "alternate" (left first, then right, ...: a staircase).
  std::string corner_turns = "left";
  /// Glass panels in the long walls (GlassConfig); left out: none, every corridor as before the option existed.
  std::optional<GlassConfig> glass;

  template <class V> void fields(V& v) {
    v.num("length", length, 10.0, 2000.0, "m");
    v.num("width", width, 2.0, 20.0, "m");
    v.num("height", height, 2.0, 20.0, "m");
    v.num("feature_density", feature_density, 0.0, 2.0, "1/m");
    v.flag("t_junction", t_junction);
    v.flag("closed_end", closed_end);
    v.num("wall_reflectivity", wall_reflectivity, 1.0, 100.0, "%");
    v.num("bend_radius", bend_radius, 0.0, 100000.0, "m");
    v.num("wall_roughness", wall_roughness, 0.0, 2.0, "m");
    v.num("corners", corners, 0, 20, "");
    v.choice("corner_turns", corner_turns, {"left", "right", "alternate"});
    v.opt_block("glass", glass);
  }
};

struct CampusConfig {
  double extent = 120.0;        ///< square side of the campus [m]
  int buildings = 6;            ///< number of buildings around the central plaza
  double loop_radius = 30.0;    ///< radius of the path loop around the plaza [m]
  int trees = 30;               ///< trees along paths and plazas
  int lamp_posts = 16;
  int benches = 10;
  bool sculpture = true;        ///< a large sculpture in the central plaza
  std::optional<CrownConfig> crowns;  ///< the tree crowns' model (crowns.hpp); left out = solid

  template <class V> void fields(V& v) {
    v.num("extent", extent, 40.0, 2000.0, "m");
    v.num("buildings", buildings, 0, 100, "");
    v.num("loop_radius", loop_radius, 8.0, 900.0, "m");
    v.num("trees", trees, 0, 5000, "");
    v.num("lamp_posts", lamp_posts, 0, 1000, "");
    v.num("benches", benches, 0, 1000, "");
    v.flag("sculpture", sculpture);
    v.opt_block("crowns", crowns);
  }
};

/// The scene types' names, in table order: scene_types().names().
const std::vector<std::string>& scene_type_names();

/// Which scene to build and its parameters (one block per type; only the chosen one is used). Adding a scene
/// type: its generator file, its options struct and block here, and its entry in scene_types() (scene.cpp).
struct SceneConfig {
  std::string type = "campus";   ///< one of scene_type_names()
  ForestConfig forest;
  HallwayConfig hallway;
  CampusConfig campus;
  /// Custom route replacing the scene's own: world xy waypoints [m]. A list whose last point repeats the first
  /// is a loop, otherwise a traverse; legs are split to at most 2 m. Empty = the scene's own route.
  std::vector<Vec2d> route;

  template <class V> void fields(V& v) {
    v.choice("type", type, scene_type_names());
    v.sub("forest", forest);
    v.sub("hallway", hallway);
    v.sub("campus", campus);
    v.points2("route", route, "m");
  }
};

Scene make_forest(const ForestConfig& config, std::uint64_t seed);
Scene make_hallway(const HallwayConfig& config, std::uint64_t seed);
/// The hallway checks that involve more than one field (make_hallway runs them): a bend no tighter than
/// 2 (width / 2 + 2.2 m) (the inner alcoves stay clear of the centre) and no longer than 270 degrees, no T junction
/// on a bend; wall roughness at most width / 10, and none with features, glass or a T junction; corners neither on
/// a bend nor with a T junction or rough walls, every leg at least 2 (width / 2 + 2.2 m) long, and no two legs that
/// do not meet at a corner closer than that (side by side, alcoves included: e.g. three turns the same way). Throws
/// std::invalid_argument naming the scene.hallway fields and their values.
void check_hallway(const HallwayConfig& config);
Scene make_campus(const CampusConfig& config, std::uint64_t seed);
/// The scene type table: name, description, options block and generator of each (registry.hpp).
using SceneRegistry = Registry<Scene(const SceneConfig&, std::uint64_t)>;
/// The table, in order "forest", "hallway", "campus"; add() registers another type (tests, extensions).
SceneRegistry& scene_types();
/// The scene of config.type (throws std::invalid_argument naming scene.type and the types otherwise), with
/// config.route in place of its own route when given.
Scene make_scene(const SceneConfig& config, std::uint64_t seed);

}  // namespace kf::scenes
