#pragma once
/// @file keyframes.hpp
/// Keyframes and submaps behind small interfaces, with the DLIO/DLIOM-style baselines the paper compares
/// against (paper Sec. V; DESIGN.md Sec. 5 "Baselines"):
///  - KeyframePolicy decides whether the current scan becomes a keyframe (fixed distance; DLIO's adaptive
///    distance-or-rotation rule). The paper's Alg. 1 selector implements the same interface later.
///  - SubmapPolicy picks the keyframes the scan is aligned against (DLIO: k nearest + k nearest convex-hull +
///    k nearest concave-hull keyframes). The paper's Alg. 2 generator implements the same interface later.
///  - KeyframeStore owns the keyframes (cloud, kd-tree, pose, descriptor) and counts their bytes.
///  - SubmapBuilder merges the selected keyframes into one world-frame cloud with one kd-tree, rebuilt only when
///    the selected id set changes.
/// Frames follow geometry.hpp: T_world_sensor maps sensor-frame points into the world frame. Units: m, rad inside
/// (degrees only in config fields named *_deg).

#include "kf/core/geometry.hpp"
#include "kf/core/point_cloud.hpp"

#include <cstddef>
#include <span>
#include <vector>

namespace kf {

// ---------------------------------------------------------------------------------------------------------------
// interfaces

/// What a keyframe policy may look at besides the pose. Fields a policy does not use may stay at their defaults.
struct ScanStats {
  TimeNs t = 0;                       ///< scan time stamp [ns]
  double spaciousness_m = 0.0;        ///< smoothed spaciousness m (median horizontal range) [m]
  double density_m2 = 0.0;            ///< smoothed density z (DLIO: mean squared distance to k neighbours) [m^2]
  double lambda_min_tt = 0.0;         ///< smallest eigenvalue of the alignment's H_tt per correspondence [1/m^2]
  double degeneracy_m3 = 0.0;         ///< d = m^2 / (lambda_min sqrt(z)) [m^3]
  std::span<const float> descriptor;  ///< unit descriptor phi(E) of the scan; empty until descriptors exist
};

/// A keyframe as the policies see it (no points).
struct KeyframeInfo {
  int id = -1;                                ///< index in the KeyframeStore
  TimeNs t = 0;                               ///< time stamp of the keyframe's scan [ns]
  Iso3d T_world_sensor = Iso3d::Identity();   ///< pose of the keyframe's scan
  std::span<const float> descriptor;          ///< phi(K); empty until descriptors exist
};

/// Decides whether the current scan (pose T_world_sensor, already aligned) becomes a keyframe.
class KeyframePolicy {
 public:
  virtual ~KeyframePolicy() = default;
  /// True when the scan should be added. @p keyframes are the existing ones (possibly none: then true).
  /// A policy may keep state (e.g. its last threshold); call once per scan, in scan order.
  virtual bool should_add(const Iso3d& T_world_sensor, const ScanStats& stats,
                          const std::vector<KeyframeInfo>& keyframes) = 0;
  /// Short name for reports.
  virtual const char* name() const = 0;
};

/// Picks the keyframes the current scan is aligned against.
class SubmapPolicy {
 public:
  virtual ~SubmapPolicy() = default;
  /// Ids of the selected keyframes, sorted ascending, unique. Empty when there are no keyframes.
  virtual std::vector<int> select(const Iso3d& T_world_sensor, const std::vector<KeyframeInfo>& keyframes) = 0;
  /// Short name for reports.
  virtual const char* name() const = 0;
};

// ---------------------------------------------------------------------------------------------------------------
// keyframe baselines

/// Fixed-distance baseline options.
struct FixedDistanceKeyframeConfig {
  double distance_m = 5.0;  ///< new keyframe when the nearest keyframe is farther than this [m]

  template <class V> void fields(V& v) { v.num("distance", distance_m, 0.0, 1e4, "m"); }
};

/// New keyframe when the distance from the scan position to the nearest keyframe position exceeds distance_m
/// (strictly); the first scan is always a keyframe. Orientation is ignored.
class FixedDistanceKeyframePolicy final : public KeyframePolicy {
 public:
  explicit FixedDistanceKeyframePolicy(const FixedDistanceKeyframeConfig& config = {}) : config_(config) {}
  bool should_add(const Iso3d& T_world_sensor, const ScanStats& stats,
                  const std::vector<KeyframeInfo>& keyframes) override;
  const char* name() const override { return "fixed_distance"; }

 private:
  FixedDistanceKeyframeConfig config_;
};

/// DLIO keyframe rule options (Chen, Nemiroff, Lopez 2023; defaults as in DLIO's cfg and DESIGN.md).
struct DlioKeyframeConfig {
  bool adaptive = true;            ///< threshold = clamp(spaciousness, min, max); false: threshold = distance_m
  double distance_m = 1.0;         ///< fixed distance threshold when not adaptive (DLIO's keyframe/threshD) [m]
  double adaptive_min_m = 0.5;     ///< lower clamp of the adaptive threshold [m]
  double adaptive_max_m = 5.0;     ///< upper clamp of the adaptive threshold [m]
  double rotation_deg = 45.0;      ///< rotation to the nearest keyframe that triggers a keyframe [deg]; 0 = off
  double nearby_factor = 1.5;      ///< keyframes within nearby_factor * threshold count as "nearby"
  int max_nearby = 1;              ///< the rotation trigger fires only with at most this many nearby keyframes

  template <class V> void fields(V& v) {
    v.flag("adaptive", adaptive);
    v.num("distance", distance_m, 0.0, 1e4, "m");
    v.num("adaptive_min", adaptive_min_m, 0.0, 1e4, "m");
    v.num("adaptive_max", adaptive_max_m, 0.0, 1e4, "m");
    v.num("rotation", rotation_deg, 0.0, 180.0, "deg");
    v.num("nearby_factor", nearby_factor, 0.0, 100.0, "");
    v.num("max_nearby", max_nearby, 0, 1000000, "");
  }
};

/// DLIO's rule (dlio::OdomNode::updateKeyframes with setAdaptiveParams): threshold D = clamp(m, 0.5, 5) m with m
/// the smoothed spaciousness (ScanStats::spaciousness_m), or the fixed distance_m. With d the distance to the
/// nearest keyframe (ties: lowest id) and theta the rotation angle between the scan and that keyframe:
///   add if d > D, or if theta > rotation_deg and at most max_nearby keyframes lie within nearby_factor * D
///   (distance <= 1.5 D, the nearest one included). The first scan is always a keyframe.
class DlioKeyframePolicy final : public KeyframePolicy {
 public:
  explicit DlioKeyframePolicy(const DlioKeyframeConfig& config = {}) : config_(config) {}
  bool should_add(const Iso3d& T_world_sensor, const ScanStats& stats,
                  const std::vector<KeyframeInfo>& keyframes) override;
  const char* name() const override { return "dlio"; }
  /// Distance threshold D used by the last should_add call [m] (DLIO also sets its concave-hull alpha to it).
  double threshold_m() const { return threshold_m_; }

 private:
  DlioKeyframeConfig config_;
  double threshold_m_ = 0.0;
};

// ---------------------------------------------------------------------------------------------------------------
// submap baseline

/// DLIO submap options (DLIO cfg submap/keyframe/{knn, kcv, kcc}).
struct DlioSubmapConfig {
  int knn = 10;                    ///< nearest keyframes by position
  int convex_knn = 10;             ///< nearest keyframes among the convex-hull vertices
  int concave_knn = 10;            ///< nearest keyframes among the concave-hull (alpha shape) vertices
  double concave_alpha_m = 1.0;    ///< alpha of pcl::ConcaveHull [m] (DLIO: the keyframe distance threshold)
  int min_keyframes_convex = 4;    ///< fewer keyframes: no convex hull (as DLIO)
  int min_keyframes_concave = 5;   ///< fewer keyframes: no concave hull (as DLIO)
  double flat_ratio = 1e-3;        ///< layout eigenvalue ratio below which a dimension counts as flat (as PCL)
  bool include_ties = false;       ///< DLIO keeps every keyframe at the k-th distance; false: exactly k, low id first

  template <class V> void fields(V& v) {
    v.num("knn", knn, 0, 100000, "");
    v.num("convex_knn", convex_knn, 0, 100000, "");
    v.num("concave_knn", concave_knn, 0, 100000, "");
    v.num("concave_alpha", concave_alpha_m, 1e-6, 1e6, "m");
    v.num("min_keyframes_convex", min_keyframes_convex, 3, 100000, "");
    v.num("min_keyframes_concave", min_keyframes_concave, 3, 100000, "");
    v.num("flat_ratio", flat_ratio, 0.0, 1.0, "");
    v.flag("include_ties", include_ties);
  }
};

/// Hull vertices of a keyframe layout, as indices into the positions given.
struct KeyframeHulls {
  int dimension = 0;             ///< affine dimension of the layout used: 0 (one point), 1, 2 or 3
  std::vector<int> convex;       ///< convex-hull vertices, ascending
  std::vector<int> concave;      ///< concave-hull (alpha shape boundary) vertices, ascending
};

/// Convex and concave hull vertices of @p positions_world [m]. The layout's affine dimension comes from the
/// eigenvalues l1 >= l2 >= l3 of the position covariance: l2 < flat_ratio l1 is a line, l3 < flat_ratio l1 a
/// plane. 3-D: pcl::ConvexHull and pcl::ConcaveHull (dimension 3). Plane: positions projected onto the best-fit
/// plane; the convex hull by Andrew's monotone chain (PCL's 2-D hull picks its projection from three sample
/// points and can fall back to rand()), the concave hull by pcl::ConcaveHull (dimension 2). Line: convex hull =
/// the two extreme points, no concave hull. A point: nothing. Hulls are skipped below min_keyframes_*. qhull is
/// never given a degenerate layout, so it prints nothing.
KeyframeHulls keyframe_hulls(const std::vector<Vec3d>& positions_world, const DlioSubmapConfig& config);

/// DLIO's submap (dlio::OdomNode::buildSubmap): the union of the knn keyframes nearest to the scan position, the
/// convex_knn nearest convex-hull vertices and the concave_knn nearest concave-hull vertices, sorted and unique.
/// Hulls are of the keyframe positions (keyframe_hulls). Distances are Euclidean in 3-D; ties go to the lower id
/// unless include_ties.
class DlioSubmapPolicy final : public SubmapPolicy {
 public:
  explicit DlioSubmapPolicy(const DlioSubmapConfig& config = {}) : config_(config) {}
  std::vector<int> select(const Iso3d& T_world_sensor, const std::vector<KeyframeInfo>& keyframes) override;
  const char* name() const override { return "dlio"; }
  /// Sets the concave-hull alpha [m] (DLIO couples it to the adaptive keyframe threshold).
  void set_concave_alpha(double alpha_m) { config_.concave_alpha_m = alpha_m; }
  /// Hulls computed by the last select call (keyframe ids), for reports and tests.
  const KeyframeHulls& last_hulls() const { return hulls_; }

 private:
  DlioSubmapConfig config_;
  KeyframeHulls hulls_;
};

/// Remembers the last submap id set and says whether a new one differs (so the merged cloud and kd-tree are
/// rebuilt only on change).
class SubmapSetTracker {
 public:
  /// Stores @p ids (sorted, unique) and returns true when they differ from the previous call's (true on the
  /// first call).
  bool update(const std::vector<int>& ids);
  const std::vector<int>& ids() const { return ids_; }
  /// Forgets the set, so the next update reports a change (e.g. after keyframe poses were corrected).
  void reset() { ids_.clear(), valid_ = false; }

 private:
  std::vector<int> ids_;
  bool valid_ = false;
};

// ---------------------------------------------------------------------------------------------------------------
// keyframe store

/// One keyframe: the preprocessed scan in its sensor frame with its kd-tree, the pose and the descriptor.
struct Keyframe {
  int id = -1;
  TimeNs t = 0;                               ///< [ns]
  Iso3d T_world_sensor = Iso3d::Identity();
  PreparedCloud cloud;                        ///< sensor frame; points, covariances, kd-tree
  std::vector<float> descriptor;              ///< phi(K); empty until descriptors exist

  /// Bytes held: sizeof(Keyframe) + capacity() * element size of points, covariances and descriptor +
  /// kdtree_bytes_estimate(cloud.tree.size()).
  std::size_t bytes() const;
};

/// Estimated heap bytes of the nanoflann index KdTree builds (leaf size 10, uint32 indices) over @p num_points
/// points: the index array (4 B per point) plus its nodes, 48 B each as allocated, 2 ceil(n / 7) - 1 of them
/// (1 for n <= 10; nanoflann 1.4.2's middle split leaves about 7 points per leaf, within 3% on uniform and
/// voxel-grid clouds of 100..20000 points), rounded up to whole 8 KiB pool blocks (8 B of which are the block
/// header); 0 for an empty tree. The tree object itself (a few hundred bytes) is not counted.
std::size_t kdtree_bytes_estimate(std::size_t num_points);

/// Bytes of a prepared cloud's buffers: capacity() * element size of points and covariances plus
/// kdtree_bytes_estimate(tree.size()).
std::size_t prepared_cloud_bytes(const PreparedCloud& cloud);

/// Owns the keyframes. Ids are insertion indices (0, 1, ...) and are never reused.
class KeyframeStore {
 public:
  /// Adds a keyframe and returns its id. The cloud must be in the sensor frame and own its tree.
  int add(TimeNs t, const Iso3d& T_world_sensor, PreparedCloud cloud, std::vector<float> descriptor = {});
  /// Replaces a keyframe's descriptor (e.g. computed later).
  void set_descriptor(int id, std::vector<float> descriptor);

  std::size_t size() const { return keyframes_.size(); }
  bool empty() const { return keyframes_.empty(); }
  const Keyframe& operator[](int id) const { return keyframes_[static_cast<std::size_t>(id)]; }
  /// The policies' view of all keyframes, index = id (spans point into the store's descriptors).
  const std::vector<KeyframeInfo>& infos() const { return infos_; }
  /// Sum of Keyframe::bytes() over all keyframes [B].
  std::size_t total_bytes() const;

 private:
  std::vector<Keyframe> keyframes_;
  std::vector<KeyframeInfo> infos_;
};

// ---------------------------------------------------------------------------------------------------------------
// submap builder

/// Merges selected keyframes into one world-frame cloud (p_w = T_world_sensor p, C_w = R C R^T) with one
/// kd-tree, cached by the id set.
class SubmapBuilder {
 public:
  /// The submap of @p ids (sorted, unique, valid in @p store), in id order. Rebuilt only when the ids differ
  /// from the previous call's (see rebuilt()). Covariances are merged only when every selected keyframe has
  /// them; otherwise the submap has none. The reference stays valid until the next build call.
  const PreparedCloud& build(const std::vector<int>& ids, const KeyframeStore& store);
  /// Whether the last build call rebuilt the cloud and tree.
  bool rebuilt() const { return rebuilt_; }
  /// Ids of the cached submap.
  const std::vector<int>& ids() const { return tracker_.ids(); }
  /// Forces a rebuild on the next call (e.g. keyframe poses changed).
  void invalidate() { tracker_.reset(); }
  /// prepared_cloud_bytes of the cached submap [B].
  std::size_t bytes() const { return prepared_cloud_bytes(submap_); }

 private:
  SubmapSetTracker tracker_;
  PreparedCloud submap_;
  bool rebuilt_ = false;
};

}  // namespace kf
