#pragma once
/// @file gicp.hpp
/// Plane-to-plane GICP (Segal et al. 2009), source to target, and the translational Hessian H_tt used by the
/// submap generator (paper Alg. 2).
///
/// Conventions (fixed for the whole file):
///  - T_target_source maps source-frame points into the target frame: q = R a + t.
///  - Residual of a correspondence (a in source, b in target): e = b - (R a + t), weight
///    M = (C_b + R C_a R^T)^-1, cost = sum over correspondences of e^T M e.
///  - Update: LEFT perturbation in the target frame with increment delta = [omega; v] (rotation first):
///    T <- [Exp(omega) | v] * T, i.e. q' = Exp(omega) q + v. Its Jacobian is de/d(delta) = [ [q]x , -I ].
///  - Hessian ordering is [rotation (rad), translation (m)]: H = sum J^T M J (6x6). H is the Gauss-Newton
///    approximation of half the Hessian of the cost; its translational block H_tt = H.block<3,3>(3,3) equals
///    sum of M exactly (the translation Jacobian is -I), in the target frame, units 1/m^2.
///  - M is treated as constant during differentiation (standard GICP).
/// Correspondences: nearest target point of q within max_correspondence_distance, searched again at every
/// iterate with the target's kd-tree (or, for a list of KeyframeTargets, with every keyframe's own kd-tree). Levenberg-Marquardt (optional) accepts a step when it lowers the cost of
/// the current correspondences, then relinearises.
/// Threads: source points are cut into fixed blocks of block_size; partial sums are added in block order, so
/// every result is bit-identical for any num_threads.
///
/// Degenerate directions (solution remapping, optional): where the scan does not constrain the pose (a featureless
/// corridor along its axis), Gauss-Newton's update in that direction is noise, and with a map it snaps the pose back
/// to the map. With remap_threshold > 0 the directions that carry too little information keep the initial guess
/// (the motion prediction) and the others are solved as usual: Zhang, Kaess and Singh, "On degeneracy of
/// optimization-based state estimation problems", ICRA 2016; LIO-SAM does it in TixiaoShan/LIO-SAM 0be1fbe,
/// src/mapOptmization.cpp l. 1229-1258, from the eigen-decomposition of the normal matrix with an absolute
/// threshold of 100). Three changes:
///  - the directions are chosen at every linearisation, not once at the first (LIO-SAM's iterCount == 0): from a
///    guess farther off than the correspondence distance, a well-constrained direction can look degenerate;
///  - the system is rewritten about the sensor, delta' = [omega; v'] with q' = Exp(omega) (q - t) + t + v', so
///    that v' is the sensor's own displacement and omega a rotation about the sensor (not about the world origin);
///  - rotation and translation are decomposed separately (their units differ; X-ICP, Tuna et al., T-RO 2023,
///    Sec. IV-A), and a direction is degenerate when the information ratio of its block, (trace / 3) / lambda_i,
///    reaches remap_threshold: the same dimensionless measure as the degeneracy d (degeneracy.hpp). Rotations are
///    off by default: their ratio grows with the lever arms, so in a long square corridor the well-constrained
///    roll scores 87 against the yaw and pitch that 15 m of wall pin down (gicp_test, GicpRemap).
/// The step is then the unconstrained Gauss-Newton step with its components along the held directions removed,
/// delta' = (I - D D^T) H'^+ (-g') (D an orthonormal basis of the held directions): Zhang's projection of the
/// solution. Minimising over the solved directions with the held ones fixed instead would let a held direction's
/// residuals (a corridor's open ends seen from a position that has drifted along it) pull the others: in the
/// featureless corridor that tilted the estimate by 0.3 deg over 30 s, and gravity then accelerated it along the
/// axis. Without a degenerate direction the iteration is the plain one, bit for bit. Remapping trusts the guess: from a guess beyond the
/// correspondence distance, the few correspondences found can make a direction look degenerate at every
/// iteration, and it is then held where plain GICP might have pulled it in.

#include "kf/core/geometry.hpp"
#include "kf/core/local_map.hpp"
#include "kf/core/point_cloud.hpp"

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace kf {

using Mat6d = Eigen::Matrix<double, 6, 6>;
using Vec6d = Eigen::Matrix<double, 6, 1>;

/// GICP and H_tt options.
struct GicpConfig {
  double max_correspondence_distance_m = 1.0;  ///< nearest neighbours farther than this are ignored [m]
  int max_iterations = 30;                     ///< upper bound on pose updates
  double translation_tolerance_m = 1e-4;       ///< converged when |v| is below this ... [m]
  double rotation_tolerance_rad = 1e-4;        ///< ... and |omega| below this [rad]
  int min_correspondences = 20;                ///< fewer correspondences is a failure
  double lm_initial_lambda = 0.0;              ///< Levenberg-Marquardt damping (H + lambda diag(H)); 0 = Gauss-Newton
  int lm_max_retries = 10;                     ///< LM: rejected steps per iteration before giving up
  int num_threads = 1;                         ///< <= 0 = all hardware threads; the answer never depends on it
  int block_size = 256;                        ///< source points per reduction block (fixes the summation order)
  bool relinearize_converged = false;          ///< Gauss-Newton: after the converging step, one more pass so that
                                               ///< H and cost are those of the returned pose; false: those of the
                                               ///< pose one (sub-tolerance) step before it, one pass less
  double remap_threshold = 0.0;                ///< solution remapping: directions whose information ratio exceeds
                                               ///< this keep the initial guess (see above); 0 = off
  bool remap_rotation = false;                 ///< remapping looks at rotations too (else translations only)

  template <class V> void fields(V& v) {
    v.num("max_correspondence_distance", max_correspondence_distance_m, 1e-3, 100.0, "m");
    v.num("max_iterations", max_iterations, 1, 1000, "");
    v.num("translation_tolerance", translation_tolerance_m, 0.0, 1.0, "m");
    v.num("rotation_tolerance", rotation_tolerance_rad, 0.0, 1.0, "rad");
    v.num("min_correspondences", min_correspondences, 1, 1000000, "");
    v.num("lm_initial_lambda", lm_initial_lambda, 0.0, 1e6, "");
    v.num("lm_max_retries", lm_max_retries, 0, 100, "");
    v.num("num_threads", num_threads, 0, 1024, "");
    v.num("block_size", block_size, 1, 1 << 20, "");
    v.flag("relinearize_converged", relinearize_converged);
    v.num("remap_threshold", remap_threshold, 0.0, 1e6, "");
    v.flag("remap_rotation", remap_rotation);
  }
};

/// DLIO's effective GICP settings, for baselines (src/dlio/odom.cc at vectr-ucla/direct_lidar_inertial_odometry
/// 1637f88c, cfg/params.yaml odom/gicp): maxCorrespondenceDistance 0.5 m, which OdomNode::setAdaptiveParams
/// halves to 0.25 m whenever the spaciousness is under 5 m; maxIterations 32; transformationEpsilon 0.01 ->
/// translation_tolerance_m, rotationEpsilon 0.01 -> rotation_tolerance_rad. DLIO (nano_gicp's
/// LsqRegistration::is_converged) stops when every |t_i| < transformationEpsilon and every |(dR - I)_ij| <
/// rotationEpsilon, i.e. max-norm tests (|(dR - I)_ij| ~ |omega_k| for small steps); ours tests the 2-norms
/// |v| and |omega|, so it is at most sqrt(3) stricter. DLIO's Levenberg-Marquardt (initLambdaFactor 1e-9: H +
/// 1e-9 max|diag H| I, a step kept only if it lowers the cost of the current correspondences) maps to
/// lm_initial_lambda = 1e-9 (ours damps H + lambda diag(H); at 1e-9 both are plain Gauss-Newton steps with the
/// same acceptance test). Not mapped: minNumPoints 64 (a scan-size gate, not a correspondence count) and
/// kCorrespondences 16 (covariance neighbours: PreprocessConfig::num_neighbors). Everything else is default.
GicpConfig dlio_gicp_preset();

/// Outcome of a registration call. Anything but kOk means the pose and Hessian must not be used.
enum class RegistrationStatus {
  kOk = 0,
  kEmptySource,            ///< source has no points
  kEmptyTarget,            ///< target has no points (or its tree is empty)
  kMissingCovariances,     ///< a cloud lacks one covariance per point
  kNonFiniteInput,         ///< NaN/inf in points, covariances or the initial guess
  kTooFewPoints,           ///< source smaller than min_correspondences
  kTooFewCorrespondences,  ///< fewer than min_correspondences matches at some iterate
  kSingularSystem,         ///< the 6x6 normal equations could not be solved
  kMaskSizeMismatch,       ///< the source mask is neither empty nor one entry per source point
};

/// Short name of a status ("ok", "empty_source", ...).
const char* to_string(RegistrationStatus status);

/// Smallest eigenvalue of a symmetric 3x3 matrix with its unit eigenvector (sign: largest |component| > 0).
struct MinEigen {
  double value = 0.0;
  Vec3d vector = Vec3d::UnitX();
};
MinEigen min_eigen(const Mat3d& H);
/// Largest eigenvalue of a symmetric 3x3 matrix.
double max_eigenvalue(const Mat3d& H);

/// Result of align_gicp. H, H_tt, cost and num_correspondences are evaluated at the returned pose (the loop
/// relinearises after every accepted step, so no extra pass is needed), except after a converging Gauss-Newton
/// step with relinearize_converged = false: then they are those of the pose one step before the returned one,
/// a step below the tolerances (the returned pose is the same either way). status == kOk with converged == false
/// means the iteration limit (or, with LM, the retry limit) was hit: the pose is usable but not settled.
struct GicpResult {
  RegistrationStatus status = RegistrationStatus::kOk;
  std::string message;                       ///< human-readable detail when status != kOk
  Iso3d T_target_source = Iso3d::Identity();  ///< maps source points into the target frame
  Mat6d H = Mat6d::Zero();                   ///< sum J^T M J, ordering [rotation, translation]
  Mat3d H_tt = Mat3d::Zero();                ///< translational block of H (= sum of M) [1/m^2]
  double lambda_min_tt = 0.0;                ///< smallest eigenvalue of H_tt [1/m^2]
  Vec3d lambda_min_tt_vector = Vec3d::UnitX();  ///< its unit eigenvector, target frame
  std::size_t num_correspondences = 0;
  int iterations = 0;                        ///< accepted pose updates
  bool converged = false;                    ///< increments fell below the tolerances
  double cost = 0.0;                         ///< sum e^T M e (dimensionless)
  int remapped_translations = 0;             ///< translation directions held at the last step (remap_threshold)
  int remapped_rotations = 0;                ///< rotation directions held at the last step
  Vec3d remapped_axis = Vec3d::Zero();       ///< the weakest held translation direction, target frame (0: none)

  bool ok() const { return status == RegistrationStatus::kOk; }
};

/// Aligns @p source (points and covariances in the source frame) to @p target (points and covariances in the
/// target frame, @p target_tree built over target.points), starting from @p T_target_source_guess.
/// Never throws on bad data: problems are reported through GicpResult::status.
GicpResult align_gicp(const PointCloud& source, const PointCloud& target, const KdTree& target_tree,
                      const Iso3d& T_target_source_guess, const GicpConfig& config = {});

/// One keyframe as a GICP target: its cloud (points and covariances in the keyframe's sensor frame), the kd-tree
/// built over those points, and the keyframe's pose. The pointers must stay valid for the call.
struct KeyframeTarget {
  const PointCloud* cloud = nullptr;
  const KdTree* tree = nullptr;
  Iso3d T_world_keyframe = Iso3d::Identity();  ///< maps keyframe-frame points into the world frame
};

/// Aligns @p source against several keyframes without merging them: each source point q_world = T a is looked up
/// in every keyframe's own tree at q_k = T_world_keyframe^-1 q_world, the nearest match over all keyframes within
/// max_correspondence_distance_m wins (ties: the earlier keyframe), and its point and covariance are used in the
/// world frame (b = T_k b_k, C_b = R_k C_b_k R_k^T). Same factor, reduction and iteration as the merged align_gicp
/// (so, with unique nearest distances, the same correspondences and pose as aligning against the merged cloud
/// of the same keyframes); bit-identical for any num_threads. The result's T_target_source is T_world_source.
/// Keyframes with empty clouds are skipped; no points in any is kEmptyTarget.
GicpResult align_gicp(const PointCloud& source, std::span<const KeyframeTarget> targets,
                      const Iso3d& T_world_source_guess, const GicpConfig& config = {});

/// Aligns @p source against the moving-cube map (local_map.hpp): each source point q_world = T a is matched to the
/// map's nearest live point within max_correspondence_distance_m, with the covariance it was inserted with. Same
/// factor, reduction and iteration as the merged align_gicp. An empty map is kEmptyTarget. The result's
/// T_target_source is T_world_source.
GicpResult align_gicp(const PointCloud& source, const MovingCubeMap& map, const Iso3d& T_world_source_guess,
                      const GicpConfig& config = {});

/// Result of hessian_tt.
struct HessianTtResult {
  RegistrationStatus status = RegistrationStatus::kOk;
  Mat3d H_tt = Mat3d::Zero();  ///< sum of M over correspondences, target frame [1/m^2]
  std::size_t num_correspondences = 0;
};

/// H_tt(source, target) at a fixed pose: the sum of M = (C_b + R C_a R^T)^-1 over the correspondences GICP would
/// use (nearest target point within config.max_correspondence_distance_m). Only source points whose
/// @p source_mask entry is non-zero are used (empty mask: all). If @p matched is given it is resized to the
/// source size and set to 1 for every used point that found a correspondence, 0 otherwise. Uses
/// config.num_threads and config.block_size (bit-identical for any thread count).
HessianTtResult hessian_tt(const PointCloud& source, const PointCloud& target, const KdTree& target_tree,
                           const Iso3d& T_target_source, const GicpConfig& config = {},
                           std::span<const std::uint8_t> source_mask = {},
                           std::vector<std::uint8_t>* matched = nullptr);

/// The per-correspondence factor, written once and used by GICP, hessian_tt and the tests.
struct GicpFactor {
  Vec3d q = Vec3d::Zero();  ///< R a + t, target frame [m]
  Vec3d e = Vec3d::Zero();  ///< b - q [m]
  Mat3d M = Mat3d::Zero();  ///< (C_b + R C_a R^T)^-1 [1/m^2]
};
/// Computes the factor of one correspondence; false when the combined covariance is not invertible.
bool gicp_factor(const Vec3d& a_source, const Mat3d& C_a, const Vec3d& b_target, const Mat3d& C_b,
                 const Iso3d& T_target_source, GicpFactor* factor);

/// Gauss-Newton system of a set of factors: H = sum J^T M J, g = sum J^T M e, cost = sum e^T M e.
struct GicpLinearSystem {
  Mat6d H = Mat6d::Zero();
  Vec6d g = Vec6d::Zero();
  double cost = 0.0;
  std::size_t num_correspondences = 0;
  /// Adds one factor (J = [ [q]x , -I ]).
  void add(const GicpFactor& f);
  GicpLinearSystem& operator+=(const GicpLinearSystem& other);
};

/// The left-perturbation retraction: [Exp(omega) | v] * T with delta = [omega; v].
Iso3d apply_left_increment(const Vec6d& delta, const Iso3d& T);

/// The directions solution remapping holds at the guess (see "Degenerate directions" above).
struct DegenerateDirections {
  Eigen::Matrix<double, 6, Eigen::Dynamic> held;    ///< orthonormal basis of the held directions (6 x m)
  int translations = 0;                             ///< translation directions held
  int rotations = 0;                                ///< rotation directions held
  Vec3d weakest_translation = Vec3d::Zero();        ///< the weakest held translation direction (0: none)
  bool any() const { return translations + rotations > 0; }
};

/// The system (H, g) rewritten about the sensor at @p t [m]: H' = B^T H B, g' = B^T g, where delta = B delta' and
/// B = [I 0; [t]x I] (to first order; the retraction sensor_centred_increment is exact).
void sensor_centred(const Mat6d& H, const Vec6d& g, const Vec3d& t, Mat6d* H_centred, Vec6d* g_centred);

/// The degenerate directions of a sensor-centred normal matrix @p H_centred: per block (rotation, translation),
/// the eigen-directions whose (trace / 3) / lambda_i is at or above @p threshold (as the degenerate flag,
/// degeneracy.hpp; a block without information holds all three); rotations only when @p rotation is true.
DegenerateDirections degenerate_directions(const Mat6d& H_centred, double threshold, bool rotation);

/// The remapped Gauss-Newton step of the sensor-centred system (@p H_centred, @p g_centred): the unconstrained
/// (minimum-norm) step without its components along @p directions' held ones. False when it is not finite.
bool remapped_step(const Mat6d& H_centred, const Vec6d& g_centred, const DegenerateDirections& directions,
                   Vec6d* delta_centred);

/// The retraction of a sensor-centred increment [omega; v']: R <- Exp(omega) R, t <- t + v' (exactly).
Iso3d sensor_centred_increment(const Vec6d& delta_centred, const Iso3d& T);

}  // namespace kf
