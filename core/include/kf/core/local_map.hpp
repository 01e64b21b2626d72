#pragma once
/// @file local_map.hpp
/// A keyframe-free local map in the style of FAST-LIO2 (hku-mars/FAST_LIO, commit 7cc4175), for comparing maps
/// with and without keyframes on the same scans and the same registration (our GICP, not FAST-LIO2's iterated
/// Kalman filter). It is FAST-LIO2's map rules, not FAST-LIO2:
///
///   - one incremental map, every aligned scan inserted at its estimated pose (src/laserMapping.cpp,
///     map_incremental, l. 427-474), voxel-downsampled as ikd-tree's Add_Points with downsample on
///     (hku-mars/ikd-Tree c0e36a1, ikd-Tree/ikd_Tree.cpp l. 414-450): a point's voxel is the box
///     floor(p / voxel) voxel .. + voxel, and of the points in it only the one nearest the voxel's centre stays
///     (a new point replaces the kept one only when strictly nearer). FAST-LIO2's shortcut that adds a point
///     without downsampling when its nearest map neighbour lies outside the voxel in all three axes is not
///     copied: here every voxel holds at most one point.
///   - a cube of side cube_side_m kept around the sensor (lasermap_fov_segment, l. 231-277): at the first scan it
///     is centred on the sensor; when the sensor comes within move_threshold x detection_range_m of a face (any
///     axis), the cube moves along that axis by mov_dist = max((cube_side - 2 thr) / 2 x 0.9, range (thr - 1)),
///     thr = move_threshold x detection_range, and what lies outside the new cube is deleted. FAST-LIO2 deletes
///     the slabs the old cube left (Delete_Point_Boxes); for points inside the old cube that is the same set.
///     Here points outside the new cube are deleted wherever they are (FAST-LIO2 would keep a point inserted
///     beyond the old cube, which a scan within detection range never is).
///   - defaults from FAST-LIO2's Ouster launch and config files: filter_size_map 0.5 m and cube_side_length 1000 m
///     (launch/mapping_ouster64.launch), det_range 150 m (config/ouster64.yaml), MOV_THRESHOLD 1.5
///     (src/laserMapping.cpp l. 78). FAST-LIO2's blind distance (preprocess/blind 4 m in config/ouster64.yaml,
///     src/preprocess.cpp l. 210, oust64_handler) is a front-end setting: the strategies of a comparison share theirs
///     (preprocess.min_range), so it is not part of the map.
///
/// Each map point keeps the covariance its scan gave it (rotated into the world frame), as a keyframe's points do
/// in a merged submap, so GICP uses the same factor against either. The index is nanoflann's dynamic kd-tree
/// (KDTreeSingleIndexDynamicAdaptor, Debian's libnanoflann-dev): insertions are logarithmic (it keeps static
/// trees of 2^i points and merges them), deletions mark a point; the map is compacted (rebuilt from its live
/// points, in index order) when deleted points outnumber live ones. Chosen over ikd-tree because it is packaged
/// and already the project's kd-tree. Deterministic: the same inserts give the same map, index and answers.

#include "kf/core/geometry.hpp"
#include "kf/core/point_cloud.hpp"

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace kf {

/// Options of the moving-cube map (FAST-LIO2's names in brackets; defaults from its Ouster files, see above).
struct MovingCubeMapConfig {
  double voxel_m = 0.5;              ///< downsampling voxel edge (filter_size_map) [m]
  double cube_side_m = 1000.0;       ///< side of the cube kept around the sensor (cube_side_length) [m]
  double detection_range_m = 150.0;  ///< the sensor's range for the move rule (mapping/det_range) [m]
  double move_threshold = 1.5;       ///< move when a face is within this many detection ranges (MOV_THRESHOLD)

  template <class V>
  void fields(V& v) {
    v.num("voxel", voxel_m, 0.01, 100.0, "m");
    v.num("cube_side", cube_side_m, 1.0, 1.0e6, "m");
    v.num("detection_range", detection_range_m, 0.1, 1.0e5, "m");
    v.num("move_threshold", move_threshold, 1.0, 100.0, "");
  }
};

/// The map (see the file comment). Not thread-safe for writes; nearest() is const and may run on many threads.
class MovingCubeMap {
 public:
  /// Throws std::invalid_argument naming the field for a value outside its range.
  explicit MovingCubeMap(const MovingCubeMapConfig& config = {});
  ~MovingCubeMap();
  MovingCubeMap(const MovingCubeMap&) = delete;
  MovingCubeMap& operator=(const MovingCubeMap&) = delete;

  /// FAST-LIO2's lasermap_fov_segment for the sensor at @p p_world_sensor [m]: the first call centres the cube
  /// there; later calls move it when a face is near (see the file comment) and delete the points left outside.
  /// Returns whether the cube moved.
  bool follow(const Vec3d& p_world_sensor);
  /// Inserts @p cloud_world (points and covariances in the world frame; without covariances each point gets the
  /// identity), one point per voxel, the one nearest the voxel's centre. Returns how many points were added
  /// (a replacement counts as one).
  std::size_t insert(const PointCloud& cloud_world);

  /// The nearest live point within sqrt(@p max_sq_dist) [m^2] of @p query; false when there is none.
  bool nearest(const Vec3d& query, double max_sq_dist, std::uint32_t* index, double* sq_dist) const;
  /// Point @p index (as nearest() returns it) [m], world frame, and its covariance [m^2].
  const Vec3d& point(std::uint32_t index) const;
  const Mat3d& covariance(std::uint32_t index) const;

  /// Live points (one per occupied voxel).
  std::size_t size() const;
  bool empty() const { return size() == 0; }
  /// The live points, in index order [m] (export, tests).
  std::vector<Vec3d> points() const;
  /// The cube; empty before the first follow().
  const Eigen::AlignedBox3d& cube() const;
  /// Times the cube moved.
  std::size_t moves() const;
  /// Bytes the map holds [B]: its point and covariance buffers (deleted slots included until compaction), the
  /// voxel table and the index's per-point arrays (an estimate for the hash table and the trees' nodes).
  std::size_t bytes() const;
  const MovingCubeMapConfig& config() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kf
