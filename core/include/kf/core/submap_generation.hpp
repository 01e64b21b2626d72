#pragma once
/// @file submap_generation.hpp
/// The paper's Alg. 2 (DESIGN.md Sec. 5 "Alg. 2, submap generation"): pick at most N keyframes that maximise
/// lambda_min(H_tt(E, S)), the smallest eigenvalue of the translational GICP Hessian of the scan E against the
/// submap S, by greedy selection with sub-Hessians and eigenvalue-bound pruning.
///
/// Definitions (fixed for the whole file):
///  - Sample: scan point i is kept when CounterRng(seed, stream_id("submap_sample"), scan_index, i).uniform() <
///    the share f = sample_fraction (a seeded ~25% sample), or min(f, sample_budget / scan points) with a budget;
///    points with non-finite coordinates or covariances are skipped.
///  - Correspondence of a sampled point a with keyframe K: the nearest point b of K's cloud (K's own kd-tree,
///    sensor frame of K) to q = T_K_scan a, T_K_scan = T_world_K^-1 T_world_scan, within
///    gicp.max_correspondence_distance_m; weight M = (C_b + R C_a R^T)^-1 (gicp_factor), exactly as hessian_tt.
///  - Sums are taken in the world frame: a keyframe-frame sum H_K rotates as R_world_K H_K R_world_K^T. Units of
///    every Hessian and eigenvalue: 1/m^2.
///  - H_tt of an ordered submap (K_1, ..., K_n): each sampled point contributes the M of the first keyframe in
///    the list it corresponds to, and nothing for later ones (the paper's sub-Hessians dH[i] = H_tt(E - S_<i,
///    K_i), Assumption 1). submap_hessian evaluates it for any list; generate_submap's H_tt_world is the one of
///    its greedy order.
///  - Greedy: S = {}, H = 0, R = the sample. Each round, for every remaining candidate K, dH_K = H_tt(R, K) and
///    gain_K = lambda_min(H + dH_K) - lambda_min(H); the largest gain wins (ties: lower id); its dH is added to
///    H and its matched points leave R.
///  - Pruning (same answer as no pruning, bit for bit): gain_K <= lambda_max(H_K) ("weyl", the paper's bound),
///    or gain_K <= u^T H_K u with u the unit eigenvector of lambda_min(H) ("directional"; valid because
///    H_K - dH_K is positive semi-definite; in the first round H = 0, every unit u is such an eigenvector and
///    the bound becomes lambda_min(H_K) itself), or gain_K <= lambda_min(H + D_K) - lambda_min(H) ("loewner"):
///    D_K is the sub-Hessian of K from the latest round that evaluated it, or H_K if none did. The matched set
///    only grows, so dH_K <= D_K <= H_K in the Loewner order, and lambda_min is monotone in it; even with D_K = H_K it
///    is at least as tight as the directional bound (lambda_min(H + H_K) <= u^T (H + H_K) u); stale
///    sub-Hessians make it the lazy-greedy bound. It costs one 3x3 eigenvalue problem, no pass over points
///    (first round: also lambda_min(H_K)). Candidates are evaluated in decreasing bound order and the round
///    stops at the first bound below the best gain found so far (a bound equal to it is still evaluated, so
///    ties resolve as without pruning); bounds are widened by 1e-9 (lambda_max(H) + lambda_max(H_K)) so
///    eigen-solver rounding can never prune the winner.
/// Cost: one nearest-neighbour query per sampled point and candidate, done once per call (the correspondences
/// and their M are cached); an evaluation is then a masked sum over a candidate's cached correspondences and a
/// 3x3 eigenvalue problem, so pruning saves little time next to the search.
/// Bounds test (skip_outside_bounds, exact): a keyframe point within max_correspondence_distance_m of q lies in
/// the keyframe's axis-aligned bounding box (its own sensor frame) grown by that distance, so a q outside the
/// grown box has no correspondence and its query is skipped; a candidate whose grown box misses the sample's
/// bounding sphere is skipped whole. The boxes are per-keyframe structures, computed once per keyframe
/// (SubmapGenerationCache; without one, once per call). Same correspondences, so the same answer bit for bit.
/// Deterministic: the same input gives the same output; gicp.num_threads only spreads the per-candidate
/// correspondence search over threads and never changes the answer.

#include "kf/core/geometry.hpp"
#include "kf/core/gicp.hpp"
#include "kf/core/keyframe_store.hpp"
#include "kf/core/point_cloud.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace kf {

/// Pruning rule of the greedy rounds.
enum class SubmapPruning {
  kNone = 0,     ///< evaluate every remaining candidate
  kWeyl,         ///< bound gain_K <= lambda_max(H_K) (paper, Weyl's inequality)
  kDirectional,  ///< bound gain_K <= u^T H_K u, u the eigenvector of lambda_min(H) (tighter, also valid)
  kLoewner,      ///< bound gain_K <= lambda_min(H + D_K) - lambda_min(H), D_K = K's latest evaluated dH_K, else
                 ///< H_K (tightest, also valid)
};
/// The one name table of SubmapPruning (index = enum value); config values, errors and reports use it.
inline constexpr std::array<const char*, 4> kSubmapPruningNames = {"none", "weyl", "directional", "loewner"};

/// The objective's names: "translation" is the paper's lambda_min(H_tt); "pose" (beyond the paper) is
/// lambda_min of the 6x6 GICP pose Hessian of the scan with its rotation scaled by rotation_length_m (a rotation
/// counts as the displacement it gives a point that far away), so keyframes that fix the scan's rotation count
/// too. Sub-Hessians, masking, pruning bounds and stop rules are the same with 6x6 matrices (each bound holds for
/// any positive semi-definite sum), in units of 1/m^2.
inline constexpr std::array<const char*, 2> kSubmapObjectiveNames = {"translation", "pose"};

/// Options of Alg. 2.
struct SubmodularSubmapConfig {
  int max_keyframes = 3;            ///< N, the cardinality bound; at least 1 [-]
  double sensor_range_m = 50.0;     ///< sensor range; candidates lie within twice this of the scan [m]
  double sample_fraction = 0.25;    ///< share of scan points sampled for all Hessians, in (0, 1] [-]
  std::uint64_t seed = 0;           ///< seed of the point sample
  double min_relative_gain = 1e-3;  ///< stop when the best gain <= this * lambda_min(H) of the current submap [-]
                                    ///< (first round: stop only when the best gain <= 0)
  std::string pruning = "loewner";  ///< one of kSubmapPruningNames
  std::string objective = "translation";  ///< one of kSubmapObjectiveNames ("translation": the paper's)
  double rotation_length_m = 20.0;  ///< objective "pose": the length that turns rotation into displacement [m]
  bool skip_outside_bounds = true;  ///< skip queries outside a keyframe's grown bounding box (exact, see above)
  /// Keep rule (SubmodularSubmapPolicy; not exact, beyond the paper, 0 = off = the paper's loop): the previous
  /// submap is kept, without generation, while no keyframe was added since it was generated and the predicted
  /// pose lies within keep_distance_m of the pose it was generated at and within keep_angle_deg of its heading [m]
  double keep_distance_m = 0.0;
  double keep_angle_deg = 10.0;     ///< the keep rule's rotation limit [deg]
  /// Sample budget (beyond the paper; 0 = off = the paper's share; -1 = the policy's default, resolve_policy_defaults):
  /// at most about this many points are sampled; the share becomes min(sample_fraction, sample_budget / scan
  /// points), so the search costs the same for a 32-beam and a 128-beam scan [points]
  int sample_budget = -1;
  /// Steady rule (generate_submap with a cache; beyond the paper; 0 = off; -1 = the policy's default): the
  /// previous call's submap is kept when every keyframe of it is still a candidate and its objective on this
  /// scan's sample is at least (1 - steady_ratio) times the greedy's, so the merged submap is not rebuilt for a
  /// choice barely better [-]
  double steady_ratio = -1.0;

  template <class V> void fields(V& v) {
    v.num("max_keyframes", max_keyframes, 1, 1000000, "");
    v.num("sensor_range", sensor_range_m, 0.0, 1e5, "m");
    v.num("sample_fraction", sample_fraction, 1e-6, 1.0, "");
    v.num("seed", seed, 0.0, 1.8e19, "");
    v.num("min_relative_gain", min_relative_gain, 0.0, 1e6, "");
    v.choice("pruning", pruning,
             {kSubmapPruningNames[0], kSubmapPruningNames[1], kSubmapPruningNames[2], kSubmapPruningNames[3]});
    v.choice("objective", objective, {kSubmapObjectiveNames[0], kSubmapObjectiveNames[1]});
    v.num("rotation_length", rotation_length_m, 1e-3, 1e5, "m");
    v.flag("skip_outside_bounds", skip_outside_bounds);
    v.num("keep_distance", keep_distance_m, 0.0, 1e5, "m");
    v.num("keep_angle", keep_angle_deg, 0.0, 180.0, "deg");
    v.num("sample_budget", sample_budget, -1, 100000000, "");
    v.num("steady_ratio", steady_ratio, -1.0, 0.999, "");
  }

  /// Radius around the scan position within which keyframes are candidates: 2 sensor_range_m [m].
  double candidate_radius_m() const { return 2.0 * sensor_range_m; }
};

/// The steady variant (submap policy "submodular_steady", beyond the paper): Alg. 2 with a sample budget and the
/// steady rule. Chosen in reports/alg2_study/steady/README.md: the largest budget of {200, 300, 500, 1000} whose
/// generation stays within 10 % of the scan time on both calibration drives, and the ratio of {0.05, 0.1, 0.2}
/// that keeps merged-submap rebuilds near 10 % of the scans without moving the ATE.
inline constexpr int kSteadySampleBudget = 300;   ///< [points]
inline constexpr double kSteadyRatio = 0.1;       ///< [-]
/// @p config with the fields left at -1 (the policy's default) resolved: off for the paper's Alg. 2 (@p steady
/// false), kSteadySampleBudget and kSteadyRatio for the steady variant.
SubmodularSubmapConfig resolve_policy_defaults(SubmodularSubmapConfig config, bool steady);

/// Checks @p config; throws std::invalid_argument naming the key and the bad value ("submap_generation.<key>").
void validate(const SubmodularSubmapConfig& config);
/// The pruning rule named by @p name; throws std::invalid_argument naming "submap_generation.pruning".
SubmapPruning parse_submap_pruning(const std::string& name);

/// Why the greedy loop ended.
enum class SubmapStopReason {
  kCardinality = 0,      ///< max_keyframes chosen
  kZeroGain,             ///< the best gain was <= min_relative_gain * lambda_min(H) (<= 0 in the first round)
  kNoCandidates,         ///< no keyframe within candidate_radius_m of the scan
  kCandidatesExhausted,  ///< every candidate was chosen
  kAllPointsMatched,     ///< every sampled point has a correspondence in the chosen keyframes
  kEmptySample,          ///< the sample is empty (scan without usable points)
  kSteady,               ///< the steady rule kept the previous call's submap
};
/// The one name table of SubmapStopReason (index = enum value).
inline constexpr std::array<const char*, 7> kSubmapStopReasonNames = {
    "cardinality", "zero_gain", "no_candidates", "candidates_exhausted", "all_points_matched", "empty_sample",
    "steady"};
/// Short name of a stop reason ("cardinality", ...).
const char* to_string(SubmapStopReason reason);

/// H_tt of an ordered submap (see the file comment), world frame.
struct SubmapHessian {
  Mat3d H_tt_world = Mat3d::Zero();             ///< [1/m^2]
  double lambda_min = 0.0;                      ///< smallest eigenvalue of H_tt_world [1/m^2]
  Vec3d lambda_min_vector = Vec3d::UnitX();     ///< its unit eigenvector (min_eigen's sign), world frame
  std::size_t sampled_points = 0;               ///< size of the sample
  std::size_t matched_points = 0;               ///< sampled points with a correspondence in the submap
};

/// Result of generate_submap.
struct SubmapGeneration {
  std::vector<int> ids;                         ///< chosen keyframe ids, ascending
  std::vector<int> order;                       ///< the same ids in the order the greedy chose them
  std::vector<double> gains;                    ///< gain of each chosen keyframe, in order [1/m^2]
  Mat3d H_tt_world = Mat3d::Zero();             ///< H_tt of the chosen submap in greedy order [1/m^2]
  double lambda_min = 0.0;                      ///< the objective's value: lambda_min of H_tt_world (objective
                                                ///< "translation") or of the scaled 6x6 pose Hessian ("pose") [1/m^2]
  Vec3d lambda_min_vector = Vec3d::UnitX();     ///< unit eigenvector of lambda_min(H_tt_world), world frame
  SubmapStopReason stop_reason = SubmapStopReason::kNoCandidates;
  std::size_t candidates = 0;                   ///< keyframes within candidate_radius_m
  std::size_t sampled_points = 0;               ///< size of the sample
  std::size_t matched_points = 0;               ///< sampled points matched by the chosen keyframes
  std::size_t evaluations = 0;                  ///< sub-Hessians evaluated (gain computations), all rounds
  std::size_t evaluations_pruned = 0;           ///< candidates skipped by the bound, all rounds
  std::size_t queries = 0;                      ///< kd-tree searches made (sampled point x candidate)
  std::size_t queries_skipped = 0;              ///< searches the bounds test proved empty and skipped
};

/// Axis-aligned bounding box of a keyframe's points in its own sensor frame [m] (lo > hi: no points).
struct KeyframeBounds {
  Vec3d lo = Vec3d::Constant(1.0);   ///< [m]
  Vec3d hi = Vec3d::Constant(-1.0);  ///< [m]
};

/// The bounds of a cloud's finite points (lo > hi when it has none) [m].
KeyframeBounds bounds_of(const PointCloud& cloud);

/// What generate_submap reuses across scans: each keyframe's bounds, computed once when the keyframe is first
/// seen (stored keyframes never change and ids are never reused), and the last submap (for the steady rule).
/// For one KeyframeStore, which only grows; a store with fewer keyframes than the cache starts it afresh.
class SubmapGenerationCache {
 public:
  /// Computes the bounds of keyframes added to @p store since the last call; returns how many it computed.
  std::size_t update(const KeyframeStore& store);
  /// Bounds of keyframe @p id (update must have seen it).
  const KeyframeBounds& bounds(int id) const { return bounds_[static_cast<std::size_t>(id)]; }
  /// Keyframes whose bounds are held.
  std::size_t size() const { return bounds_.size(); }
  /// The last submap generate_submap returned with this cache, in its order (empty: none yet).
  std::vector<int> last_order;

 private:
  std::vector<KeyframeBounds> bounds_;
};

/// Alg. 2: the submap of at most config.max_keyframes keyframes of @p store for the scan @p scan_sensor (points
/// and covariances, sensor frame) at the predicted pose @p T_world_sensor. Correspondences follow
/// @p gicp.max_correspondence_distance_m; @p gicp.num_threads spreads the correspondence search (same answer for
/// any value). @p scan_index keys the seeded sample. Throws std::invalid_argument for a bad config (validate),
/// a scan whose covariances do not match its points, or a non-finite pose; never for data otherwise (an empty
/// scan gives stop_reason kEmptySample, an empty store kNoCandidates). @p cache (optional) holds the keyframes'
/// bounds across calls; it is updated from @p store here.
SubmapGeneration generate_submap(const PointCloud& scan_sensor, const Iso3d& T_world_sensor,
                                 const KeyframeStore& store, const SubmodularSubmapConfig& config,
                                 const GicpConfig& gicp, std::uint64_t scan_index,
                                 SubmapGenerationCache* cache = nullptr);

/// H_tt of the ordered submap @p ids_in_order (ids of @p store; a repeated id adds nothing) for the same scan,
/// pose, sample and correspondences as generate_submap (config.sample_fraction and config.seed; the other
/// fields are not used). For comparing any submap (e.g. the N nearest keyframes) on the same footing. Throws
/// std::invalid_argument for an id outside the store and as generate_submap.
SubmapHessian submap_hessian(const PointCloud& scan_sensor, const Iso3d& T_world_sensor,
                             const KeyframeStore& store, std::span<const int> ids_in_order,
                             const SubmodularSubmapConfig& config, const GicpConfig& gicp,
                             std::uint64_t scan_index);

}  // namespace kf
