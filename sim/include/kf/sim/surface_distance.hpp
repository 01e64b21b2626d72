#pragma once
/// @file surface_distance.hpp
/// How far map points lie from the scene's true surfaces, and how much of what the sensor saw a map covers: the
/// ground truth for judging a map (dense, or a summary of it), which only a simulator has.
///
///   distance: Embree's point query (rtcPointQuery) on the ray caster's BVH, with the exact closest point on each
///             candidate triangle (Ericson, Real-Time Collision Detection, 2005, Sec. 5.1.5, by Voronoi regions);
///             the query radius shrinks to the best distance so far. Porous crowns (leaf volumes, not surfaces)
///             are measured against their hull meshes, which the LiDAR sees through: a return from inside a crown
///             lies up to its radius from that mesh.
///   coverage: the share of the voxels (edge voxel_m) holding a true return at its true pose that hold a map point.

#include "kf/core/geometry.hpp"
#include "kf/scenes/scene.hpp"
#include "kf/sim/lidar.hpp"

#include <cstddef>
#include <cstdint>
#include <span>
#include <unordered_set>
#include <vector>

namespace kf::sim {

/// Distances to the scene's meshes. Holds references to @p scene and @p caster (built from that scene), which
/// must outlive it; distance() is const and thread-safe.
class SurfaceDistance {
 public:
  SurfaceDistance(const scenes::Scene& scene, const RayCaster& caster) : scene_(scene), caster_(caster) {}
  /// Distance from @p p_world to the nearest triangle of any object, or @p max_m when none is nearer [m].
  double distance(const Vec3d& p_world, double max_m) const;

 private:
  const scenes::Scene& scene_;
  const RayCaster& caster_;
};

/// The closest point to @p p on the triangle (@p a, @p b, @p c) (exact, degenerate triangles included) [m].
Vec3d closest_point_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c);

/// A set of occupied voxels (edge voxel_m), keyed by their integer coordinates.
class VoxelSet {
 public:
  explicit VoxelSet(double voxel_m) : voxel_m_(voxel_m) {}
  void insert(const Vec3d& p_world);
  bool contains(const Vec3d& p_world) const;
  std::size_t size() const { return keys_.size(); }
  double voxel_m() const { return voxel_m_; }
  /// The keys, for intersecting two sets of the same voxel size.
  const std::unordered_set<std::uint64_t>& keys() const { return keys_; }
  /// Bytes held (keys and the hash table's nodes and buckets, estimated) [B].
  std::size_t bytes() const;

 private:
  std::uint64_t key(const Vec3d& p) const;
  double voxel_m_;
  std::unordered_set<std::uint64_t> keys_;
};

/// A map judged against the scene.
struct MapAccuracy {
  std::size_t points = 0;          ///< map points measured
  double mean_m = 0.0;             ///< mean distance to the nearest true surface [m] (capped at max_m)
  double p95_m = 0.0;              ///< its 95th percentile [m]
  double max_m = 0.0;              ///< the cap: points farther count as this far [m]
  std::size_t far_points = 0;      ///< points at or beyond the cap
  double voxel_m = 0.0;            ///< coverage voxel edge [m]
  std::size_t seen_voxels = 0;     ///< voxels holding a true return (the surface within the sensor's reach)
  std::size_t covered_voxels = 0;  ///< of those, the ones holding a map point
  double coverage = 0.0;           ///< covered / seen (0 when nothing was seen)
};

/// Judges @p map_points_world against the true surfaces and the voxels the sensor saw (@p seen, its voxel size
/// is the coverage's). Distances are computed on @p num_threads threads (<= 0: all), each point independently,
/// so the result does not depend on the count; the 95th percentile is the nearest-rank one.
MapAccuracy map_accuracy(const SurfaceDistance& surfaces, std::span<const Vec3d> map_points_world, const VoxelSet& seen,
                         double max_m = 5.0, int num_threads = 1);

}  // namespace kf::sim
