#pragma once
/// @file point_cloud.hpp
/// Point clouds for scan alignment: points with per-point covariances, one kd-tree per cloud (reused for
/// covariance estimation and correspondence search), and the preprocessing chain
///   drop invalid points -> crop the vehicle footprint -> voxel downsample -> kd-tree -> covariances.
/// Frames follow geometry.hpp: a cloud's points are given in the frame its owner names (sensor frame for a scan,
/// world frame for a submap); T_b_a maps frame-a points into frame b. Units: m, m^2 for covariances.

#include "kf/core/geometry.hpp"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace kf {

/// Points and (optionally) their 3x3 covariances, index-aligned.
struct PointCloud {
  std::vector<Vec3d> points;       ///< [m], in the owner's frame
  std::vector<Mat3d> covariances;  ///< [m^2]; empty or one per point

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool has_covariances() const { return !points.empty() && covariances.size() == points.size(); }
};

/// Returns the cloud mapped by T_b_a: p_b = T_b_a p_a and C_b = R C_a R^T.
PointCloud transform_cloud(const PointCloud& cloud_a, const Iso3d& T_b_a);

/// A static kd-tree (nanoflann) over a point buffer. It reads the buffer in place: the vector it was built from
/// must outlive the tree and must not be resized or modified (moving the vector is fine, copying the cloud
/// gives a copy the tree does not see). Queries are const and thread-safe.
class KdTree {
 public:
  KdTree();
  /// Builds the tree over @p points (may be empty; queries then find nothing).
  explicit KdTree(const std::vector<Vec3d>& points);
  ~KdTree();
  KdTree(KdTree&&) noexcept;
  KdTree& operator=(KdTree&&) noexcept;
  KdTree(const KdTree&) = delete;
  KdTree& operator=(const KdTree&) = delete;

  /// Number of points indexed.
  std::size_t size() const;
  /// The k nearest points to @p query, closest first; writes up to k indices and squared distances [m^2] and
  /// returns how many were found (fewer than k only when the tree holds fewer points).
  std::size_t knn(const Vec3d& query, std::size_t k, std::uint32_t* indices, double* sq_dists) const;
  /// The nearest point within sqrt(@p max_sq_dist) [m^2]; false when there is none.
  bool nearest(const Vec3d& query, double max_sq_dist, std::uint32_t* index, double* sq_dist) const;
  /// The k nearest points closer than sqrt(@p max_sq_dist) [m^2], closest first (equal distances in the order
  /// nearest() meets them, so indices[0] is what nearest() returns); returns how many were found.
  std::size_t knn_within(const Vec3d& query, std::size_t k, double max_sq_dist, std::uint32_t* indices,
                         double* sq_dists) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// What one nearest-neighbour search at a query position proved: the nearest point, its distance d1 and the
/// distance d2 to the second nearest (or to the search radius when there is none). While the query moves by
/// delta with d1 + 2 delta < d2 the same point stays the unique nearest, so no new search is needed.
struct NearestMemo {
  static constexpr std::uint32_t kNone = 0xffffffffu;
  Vec3d query = Vec3d::Zero();     ///< where the search was made [m]
  std::uint32_t index = kNone;     ///< nearest point; kNone when nothing lay within the search radius
  double d1_m = 0.0;               ///< distance to it (the search radius when kNone) [m]
  double d2_m = 0.0;               ///< distance to the second nearest, or the search radius [m]
  bool valid = false;              ///< false: no search made yet
};

/// The nearest point to @p query closer than sqrt(@p max_sq_dist), exactly as KdTree::nearest returns it, but
/// reusing @p memo when the query has moved so little since its last search that the answer provably stays
/// the same (the correspondence caching of DLIO's nano_gicp / small_gicp, made exact by the second-nearest
/// distance); otherwise searches the 2 nearest within @p search_radius_m (>= sqrt(max_sq_dist)) and refreshes
/// the memo. Writes index and squared distance [m^2]; @p searched (optional) tells whether the tree was used.
bool nearest_memo(const KdTree& tree, const std::vector<Vec3d>& points, const Vec3d& query, double max_sq_dist,
                  double search_radius_m, NearestMemo& memo, std::uint32_t* index, double* sq_dist,
                  bool* searched = nullptr);

/// Preprocessing options (one struct for the whole chain).
struct PreprocessConfig {
  double min_range_m = 0.3;        ///< points closer to the sensor origin are dropped [m]; 0 keeps all
  double max_range_m = 0.0;        ///< points farther away are dropped [m]; 0 = no limit
  bool crop_footprint = false;     ///< drop points inside the vehicle's footprint box
  Vec3d footprint_min_m{-0.5, -0.5, -0.5};  ///< footprint box, lower corner, sensor frame [m]
  Vec3d footprint_max_m{0.5, 0.5, 0.5};     ///< footprint box, upper corner, sensor frame [m]
  double voxel_size_m = 0.25;      ///< voxel edge for downsampling [m]; 0 = no downsampling
  int num_neighbors = 16;          ///< k nearest neighbours (including the point itself) per covariance
  double plane_epsilon = 1e-3;     ///< regularised covariance eigenvalues are (eps, 1, 1) [m^2]
  /// A neighbourhood whose smallest covariance eigenvalue exceeds this share of the middle one is not a plane
  /// (an edge or corner where two surfaces meet, a thin stem, foliage): it keeps the identity covariance, as one
  /// of too few points does, instead of a plane whose normal leans between the surfaces. 0 = off, every
  /// neighbourhood a plane, as DLIO (nano_gicp's calculate_covariances). Beyond DLIO: see reports/sweep_corridor,
  /// "Bright walls".
  double max_plane_ratio = 0.0;
  /// Apply max_plane_ratio only to a scan that follows one whose alignment held a direction at the prediction
  /// (GicpConfig::remap_threshold), i.e. only inside a degenerate stretch, so that the odometry is DLIO's
  /// wherever nothing is degenerate (the odometry keeps this state; estimate_covariances ignores the flag).
  bool plane_filter_while_remapped = false;
  int num_threads = 1;             ///< threads for covariance estimation; <= 0 = all hardware threads

  template <class V> void fields(V& v) {
    v.num("min_range", min_range_m, 0.0, 100.0, "m");
    v.num("max_range", max_range_m, 0.0, 10000.0, "m");
    v.flag("crop_footprint", crop_footprint);
    v.vec3("footprint_min", footprint_min_m, "m");
    v.vec3("footprint_max", footprint_max_m, "m");
    v.num("voxel_size", voxel_size_m, 0.0, 100.0, "m");
    v.num("num_neighbors", num_neighbors, 3, 256, "");
    v.num("plane_epsilon", plane_epsilon, 1e-9, 1.0, "m^2");
    v.num("max_plane_ratio", max_plane_ratio, 0.0, 1.0, "");
    v.flag("plane_filter_while_remapped", plane_filter_while_remapped);
    v.num("num_threads", num_threads, 0, 1024, "");
  }
};

/// Counts of what each preprocessing step did.
struct PreprocessStats {
  std::size_t input_points = 0;
  std::size_t non_finite = 0;         ///< dropped: NaN or infinite coordinates
  std::size_t out_of_range = 0;       ///< dropped: closer than min_range or farther than max_range
  std::size_t in_footprint = 0;       ///< dropped: inside the footprint box
  std::size_t out_of_voxel_grid = 0;  ///< dropped: too far from the origin for the 21-bit voxel key
  std::size_t output_points = 0;
  std::size_t degenerate_covariances = 0;  ///< points with fewer than 3 neighbours (identity covariance)
  std::size_t nonplanar_covariances = 0;   ///< points whose neighbourhood is not a plane (max_plane_ratio; identity)
  double mean_nn_sq_dist_m2 = 0.0;    ///< mean squared distance to the nearest other point [m^2]
  /// density z as DLIO computes it (src/nano_gicp/nano_gicp.cc, NanoGICP::calculate_covariances): per point the
  /// sum of the squared distances to its k - 1 nearest other points divided by (k - 1)(k + 2) / 2, averaged over
  /// the points, k = num_neighbors (the point itself is the first of the k) [m^2]
  double density_m2 = 0.0;
};

/// Drops non-finite points, points outside [min_range, max_range] and (if enabled) points inside the footprint
/// box. Input and output in the sensor frame; keeps input order. Adds its counts to @p stats if given.
std::vector<Vec3d> filter_points(const std::vector<Vec3d>& points_sensor, const PreprocessConfig& config,
                                 PreprocessStats* stats = nullptr);

/// Voxel-grid downsampling: one point per occupied voxel (edge @p voxel_size_m), the centroid of its points
/// (summed in input order). Voxel keys are floor(p / voxel_size); the output is sorted by key (x, then y, then
/// z), so it does not depend on input order beyond the centroid rounding. Points whose key does not fit 21 bits
/// per axis are dropped and counted. voxel_size_m <= 0 returns the input unchanged. Covariances are not kept.
std::vector<Vec3d> voxel_downsample(const std::vector<Vec3d>& points, double voxel_size_m,
                                    PreprocessStats* stats = nullptr);

/// Estimates per-point covariances from the @p num_neighbors nearest neighbours (the point itself included)
/// found with @p tree (built over cloud.points), regularised to a plane: the sample covariance's eigenvectors
/// are kept and its eigenvalues replaced by (plane_epsilon, 1, 1), i.e. unit in-plane variance and a small
/// variance along the normal. Fills cloud.covariances; returns the density statistics in @p stats.
void estimate_covariances(PointCloud& cloud, const KdTree& tree, const PreprocessConfig& config,
                          PreprocessStats* stats = nullptr);

/// A preprocessed scan: cloud with covariances and its kd-tree. Movable, not copyable (the tree reads the
/// cloud's buffer). Do not modify cloud.points afterwards.
struct PreparedCloud {
  PointCloud cloud;
  KdTree tree;
  PreprocessStats stats;
};

/// The whole chain: filter_points -> voxel_downsample -> KdTree -> estimate_covariances. Never throws on bad
/// data; an input with no valid point gives an empty cloud (check stats / cloud.empty()).
PreparedCloud preprocess(const std::vector<Vec3d>& points_sensor, const PreprocessConfig& config);

/// Builds the tree and covariances for a cloud that is already filtered and downsampled (e.g. a submap).
PreparedCloud prepare_cloud(std::vector<Vec3d> points, const PreprocessConfig& config);

}  // namespace kf
