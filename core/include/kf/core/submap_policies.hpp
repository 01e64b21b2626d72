#pragma once
/// @file submap_policies.hpp
/// Submap policies: which keyframes the current scan is aligned against. DLIO's submap (k nearest + k nearest
/// convex-hull + k nearest concave-hull keyframes) and the paper's Alg. 2, behind one interface, chosen by name
/// from one table (submap_policies(), registry.hpp). Adding a policy: its class (here or in its own file) and its
/// entry in that table.

#include "kf/core/geometry.hpp"
#include "kf/core/gicp.hpp"
#include "kf/core/keyframe_store.hpp"
#include "kf/core/local_map.hpp"
#include "kf/core/registry.hpp"
#include "kf/core/submap_generation.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace kf {

// ---------------------------------------------------------------------------------------------------------------
// interface

/// What a submap policy sees when it picks the submap for the scan about to be aligned.
struct SubmapQuery {
  const PointCloud& scan;                               ///< deskewed, preprocessed, with covariances; sensor frame
  Iso3d T_world_sensor_predicted = Iso3d::Identity();   ///< the scan's predicted pose
  Iso3d T_world_sensor_latest = Iso3d::Identity();      ///< the latest estimate (the previous scan's pose)
  std::uint64_t scan_index = 0;                         ///< register_scan call number (keys seeded samples)
  double keyframe_distance_m = 0.0;                     ///< the keyframe policy's distance threshold (0: none) [m]
};

/// A submap policy's answer, with what it did (for the per-scan record).
struct SubmapSelection {
  std::vector<int> ids;                 ///< selected keyframe ids, ascending, unique
  const char* stop_reason = "";         ///< Alg. 2: why the greedy stopped (kSubmapStopReasonNames)
  std::size_t candidates = 0;           ///< Alg. 2: keyframes within the candidate radius
  std::size_t evaluations = 0;          ///< Alg. 2: gain evaluations
  std::size_t evaluations_pruned = 0;   ///< Alg. 2: evaluations the bound saved
  double lambda_min = 0.0;              ///< Alg. 2: lambda_min of its own sub-Hessian objective [1/m^2]
  std::size_t queries = 0;              ///< Alg. 2: kd-tree searches for its correspondences (0 when kept)
};

/// Picks the keyframes the current scan is aligned against.
class SubmapPolicy {
 public:
  virtual ~SubmapPolicy() = default;
  /// The submap for the scan in @p query from the keyframes in @p store (empty store: empty selection).
  virtual SubmapSelection select(const SubmapQuery& query, const KeyframeStore& store) = 0;
  /// Name for reports and configuration (its entry's in submap_policies()).
  virtual const char* name() const = 0;
  /// A keyframe-free policy's own map, which the odometry aligns against and inserts every aligned scan into
  /// instead of asking select() (nullptr: the policy selects keyframes).
  virtual MovingCubeMap* local_map() { return nullptr; }
  const MovingCubeMap* local_map() const { return const_cast<SubmapPolicy*>(this)->local_map(); }
};


// ---------------------------------------------------------------------------------------------------------------
// submap baseline

/// Names of the DLIO hull modes (DlioSubmapConfig::hull_mode).
inline constexpr std::array<const char*, 2> kDlioHullModeNames = {"dlio", "layout_aware"};

/// DLIO submap options (DLIO cfg odom/submap/keyframe/{knn, kcv, kcc}).
struct DlioSubmapConfig {
  int knn = 10;                    ///< nearest keyframes by position (0: none)
  int convex_knn = 10;             ///< nearest keyframes among the convex-hull vertices (0: none)
  int concave_knn = 10;            ///< nearest keyframes among the concave-hull (alpha shape) vertices (0: none)
  double concave_alpha_m = 1.0;    ///< alpha of pcl::ConcaveHull [m] (DLIO: the keyframe distance threshold)
  /// "dlio": DLIO's rule exactly (3-D pcl hulls of every layout, a failed hull keeps the previous one);
  /// "layout_aware": hulls of the layout's own affine dimension (a plane gets a 2-D hull), see keyframe_hulls
  std::string hull_mode = "dlio";
  int min_keyframes_convex = 4;    ///< fewer keyframes: no convex hull computed (as DLIO)
  int min_keyframes_concave = 5;   ///< fewer keyframes: no concave hull computed (as DLIO)
  double flat_ratio = 1e-3;        ///< layout_aware: eigenvalue ratio below which a dimension counts as flat
  bool include_ties = true;        ///< keep every keyframe at the k-th distance (as DLIO); false: exactly k, low id first
  bool couple_concave_alpha = true;  ///< alpha = the keyframe policy's distance threshold when it has one (as DLIO)

  template <class V> void fields(V& v) {
    v.num("knn", knn, 0, 100000, "");
    v.num("convex_knn", convex_knn, 0, 100000, "");
    v.num("concave_knn", concave_knn, 0, 100000, "");
    v.num("concave_alpha", concave_alpha_m, 1e-6, 1e6, "m");
    v.choice("hull_mode", hull_mode, kDlioHullModeNames);
    v.num("min_keyframes_convex", min_keyframes_convex, 3, 100000, "");
    v.num("min_keyframes_concave", min_keyframes_concave, 3, 100000, "");
    v.num("flat_ratio", flat_ratio, 0.0, 1.0, "");
    v.flag("include_ties", include_ties);
    v.flag("couple_concave_alpha", couple_concave_alpha);
  }
};

/// Hull vertices of a keyframe layout, as indices into the positions given.
struct KeyframeHulls {
  int dimension = 0;             ///< affine dimension the hulls were computed in: 0 (one point), 1, 2 or 3
  std::vector<int> convex;       ///< convex-hull vertices, ascending
  std::vector<int> concave;      ///< concave-hull (alpha shape boundary) vertices, ascending
};

/// Convex and concave hull vertices of @p positions_world [m]; hulls are skipped below min_keyframes_*.
///
/// hull_mode "dlio" (as DLIO, src/dlio/odom.cc, OdomNode::computeConvexHull / computeConcaveHull): the positions
/// as float world coordinates, pcl::ConvexHull and pcl::ConcaveHull (alpha, keep information) with
/// setDimension(3) whatever the layout; dimension is 3. Where qhull fails (a flat or collinear layout) that hull
/// is empty. (DlioSubmapPolicy keeps its hull objects between calls as DLIO does, so there a failed hull repeats
/// the previous call's vertices; this stateless function starts afresh each call.)
///
/// hull_mode "layout_aware": the layout's affine dimension comes from the eigenvalues l1 >= l2 >= l3 of the
/// position covariance: l2 < flat_ratio l1 is a line, l3 < flat_ratio l1 a plane. 3-D: pcl::ConvexHull and
/// pcl::ConcaveHull (dimension 3). Plane: positions projected onto the best-fit plane; the convex hull by Andrew's
/// monotone chain (PCL's 2-D hull picks its projection from three sample points and can fall back to rand()),
/// the concave hull by pcl::ConcaveHull (dimension 2). Line: convex hull = the two extreme points, no concave
/// hull. A point: nothing.
///
/// Neither mode prints: PCL's console is silenced and qhull's error stream (it writes to stderr) is sent to
/// /dev/null while a hull is computed (file descriptor 2 is redirected for that time, under a process-wide lock,
/// so another thread's writes to stderr during a hull computation are lost).
/// Throws std::invalid_argument for an unknown hull_mode.
KeyframeHulls keyframe_hulls(const std::vector<Vec3d>& positions_world, const DlioSubmapConfig& config);

/// DLIO's submap (src/dlio/odom.cc, OdomNode::buildSubmap): the union of the knn keyframes nearest to the scan
/// position, the convex_knn nearest convex-hull vertices and the concave_knn nearest concave-hull vertices,
/// sorted and unique. Distances are Euclidean in 3-D, in float as DLIO's; every keyframe tied at the k-th
/// distance is kept (include_ties) and fewer than k candidates are all kept.
///
/// hull_mode "dlio" reproduces DLIO's state: the policy owns one pcl::ConvexHull and one pcl::ConcaveHull (as
/// DLIO's OdomNode does) and the last hull vertex lists. Below min_keyframes_* a hull is not recomputed and the
/// previous list stays (DLIO's early return); where qhull fails, PCL leaves the hull object's indices of its
/// last success, so the previous hull's vertices are used again (none if there was no success yet). Vertex
/// lists are used as PCL returns them (qhull order, duplicates kept), as DLIO does. DLIO's keyframe list only
/// grows; if a call passes fewer keyframes than the stored vertices refer to, the out-of-range ones are ignored.
class DlioSubmapPolicy final : public SubmapPolicy {
 public:
  /// Throws std::invalid_argument naming hull_mode when it is not one of kDlioHullModeNames.
  explicit DlioSubmapPolicy(const DlioSubmapConfig& config = {});
  ~DlioSubmapPolicy() override;
  DlioSubmapPolicy(DlioSubmapPolicy&&) noexcept;
  DlioSubmapPolicy& operator=(DlioSubmapPolicy&&) noexcept;
  /// DLIO builds the submap from the latest estimate (query.T_world_sensor_latest), before the scan is seen.
  SubmapSelection select(const SubmapQuery& query, const KeyframeStore& store) override;
  /// The rule itself, from a position and the keyframes' poses (hull_mode "dlio": depends on earlier calls).
  std::vector<int> select(const Iso3d& T_world_sensor, const std::vector<KeyframeInfo>& keyframes);
  static constexpr const char* kName = "dlio";
  const char* name() const override { return kName; }
  /// Sets the concave-hull alpha [m] (DLIO couples it to the adaptive keyframe threshold).
  void set_concave_alpha(double alpha_m) { config_.concave_alpha_m = alpha_m; }
  /// Hull vertices used by the last select call (keyframe ids, ascending, unique), for reports and tests;
  /// dimension as in keyframe_hulls.
  const KeyframeHulls& last_hulls() const { return hulls_; }

 private:
  struct DlioHulls;  // the pcl hull objects and DLIO's keyframe_convex / keyframe_concave
  DlioSubmapConfig config_;
  KeyframeHulls hulls_;
  std::unique_ptr<DlioHulls> dlio_;
};

// ---------------------------------------------------------------------------------------------------------------
// the paper's Alg. 2

/// Alg. 2 as a submap policy: generate_submap for the scan about to be aligned, from its predicted pose. The
/// keyframes' bounds (SubmapGenerationCache) are kept across scans, each computed once (exact). With
/// config.keep_distance_m > 0 the keep rule applies (not exact, see SubmodularSubmapConfig): a kept submap is
/// the previous answer with stop_reason "kept" and no evaluations. One policy serves one KeyframeStore.
class SubmodularSubmapPolicy final : public SubmapPolicy {
 public:
  /// @p gicp gives the correspondence distance (the alignment's own); @p steady: the steady variant's defaults for
  /// the fields left at -1 (resolve_policy_defaults), else the paper's; throws std::invalid_argument on a bad config.
  SubmodularSubmapPolicy(const SubmodularSubmapConfig& config, const GicpConfig& gicp, bool steady = false);
  SubmapSelection select(const SubmapQuery& query, const KeyframeStore& store) override;
  static constexpr const char* kName = "submodular";
  static constexpr const char* kSteadyName = "submodular_steady";
  const char* name() const override { return steady_ ? kSteadyName : kName; }
  /// The configuration in use (policy defaults resolved).
  const SubmodularSubmapConfig& config() const { return config_; }
  /// Calls that ran generate_submap (the others kept the previous submap).
  std::size_t generations() const { return generations_; }

 private:
  // whether the keep rule lets the previous submap stand for a scan at @p T_world_sensor
  bool keeps(const Iso3d& T_world_sensor, const KeyframeStore& store) const;
  SubmodularSubmapConfig config_;
  GicpConfig gicp_;
  bool steady_;
  SubmapGenerationCache cache_;
  SubmapSelection last_;                   // the last generated answer
  Iso3d last_pose_ = Iso3d::Identity();    // the pose it was generated at
  std::size_t last_store_size_ = 0;        // keyframes then (0: nothing generated yet)
  std::size_t generations_ = 0;
};

// ---------------------------------------------------------------------------------------------------------------
// keyframe-free

/// FAST-LIO2's map rules with our registration (local_map.hpp): no keyframes; the odometry moves the cube with
/// the predicted pose, aligns the scan against the map and inserts the aligned scan (src/laserMapping.cpp's order:
/// lasermap_fov_segment, the update, map_incremental). select() is never asked and returns nothing. Use with
/// keyframe_policy "none".
class MovingCubeSubmapPolicy final : public SubmapPolicy {
 public:
  explicit MovingCubeSubmapPolicy(const MovingCubeMapConfig& config = {}) : map_(config) {}
  SubmapSelection select(const SubmapQuery&, const KeyframeStore&) override { return {}; }
  MovingCubeMap* local_map() override { return &map_; }
  static constexpr const char* kName = "moving_cube";
  const char* name() const override { return kName; }

 private:
  MovingCubeMap map_;
};

// ---------------------------------------------------------------------------------------------------------------
// the name table

/// Options of every submap policy.
struct SubmapPolicyConfigs {
  DlioSubmapConfig dlio;
  SubmodularSubmapConfig submodular;
  GicpConfig gicp;  ///< the alignment's settings (Alg. 2 matches points as GICP will)
  MovingCubeMapConfig moving_cube;
};

/// The submap policy table: name, description, options and factory of each (registry.hpp).
using SubmapPolicyRegistry = Registry<std::unique_ptr<SubmapPolicy>(const SubmapPolicyConfigs&)>;
/// The table, in order "dlio", "submodular", "submodular_steady", "moving_cube"; add() registers another policy (tests, extensions).
SubmapPolicyRegistry& submap_policies();
/// submap_policies().names().
const std::vector<std::string>& submap_policy_names();
/// Builds the named policy; throws std::invalid_argument naming @p key and the allowed names otherwise.
std::unique_ptr<SubmapPolicy> make_submap_policy(const std::string& name, const SubmapPolicyConfigs& configs,
                                                 const std::string& key = "submap_policy");

}  // namespace kf
