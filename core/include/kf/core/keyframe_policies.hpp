#pragma once
/// @file keyframe_policies.hpp
/// Keyframe policies: whether the current scan (already aligned) becomes a keyframe. The baselines the paper
/// compares against (DLIO/DLIOM-style, DESIGN.md Sec. 5 "Baselines") and the paper's Alg. 1, behind one
/// interface, chosen by name from one table (keyframe_policies(), registry.hpp). Adding a policy: its class (here
/// or in its own file) and its entry in that table; options go in a config struct with fields() and a member of
/// KeyframePolicyConfigs.
/// Units: m, rad inside (degrees only in config fields named *_deg).

#include "kf/core/geometry.hpp"
#include "kf/core/keyframe_store.hpp"
#include "kf/core/registry.hpp"

#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace kf {

// ---------------------------------------------------------------------------------------------------------------
// interface

/// What a keyframe policy may look at besides the pose. Fields a policy does not use may stay at their defaults.
struct ScanStats {
  TimeNs t = 0;                       ///< scan time stamp [ns]
  double spaciousness_m = 0.0;        ///< smoothed spaciousness m (median horizontal range) [m]
  double density_m2 = 0.0;            ///< smoothed density z (DLIO: mean squared distance to k neighbours) [m^2]
  double lambda_min_tt = 0.0;         ///< smallest eigenvalue of the alignment's H_tt per correspondence [1/m^2]
  double degeneracy = 0.0;            ///< d of this alignment (degeneracy.hpp; the metric's unit)
  std::span<const float> descriptor;  ///< unit descriptor phi(E) of the scan; empty when none was computed
  std::span<const Vec3d> points_sensor;  ///< the scan's preprocessed points [m], sensor frame (may be empty)
};

/// A keyframe policy's answer for one scan.
struct KeyframeDecision {
  bool add = false;
  const char* reason = "";  ///< why it was added: "first", "distance", "rotation", "descriptor", "degeneracy",
                             ///< "gap"
  /// Alg. 1: distance in descriptor space to the nearest keyframe (NaN for other policies / no keyframes)
  double descriptor_distance = std::numeric_limits<double>::quiet_NaN();
  double gamma = 0.0;       ///< Alg. 1: the suboptimality this keyframe adds, alpha - descriptor distance
};


/// Decides whether the current scan (pose T_world_sensor, already aligned) becomes a keyframe.
class KeyframePolicy {
 public:
  virtual ~KeyframePolicy() = default;
  /// Whether the scan should be added, and why. @p keyframes are the existing ones (none: always added).
  /// A policy may keep state (e.g. its last threshold); call once per scan, in scan order.
  virtual KeyframeDecision decide(const Iso3d& T_world_sensor, const ScanStats& stats,
                                  const std::vector<KeyframeInfo>& keyframes) = 0;
  /// decide(...).add.
  bool should_add(const Iso3d& T_world_sensor, const ScanStats& stats, const std::vector<KeyframeInfo>& keyframes) {
    return decide(T_world_sensor, stats, keyframes).add;
  }
  /// Name for reports and configuration (its entry's in keyframe_policies()).
  virtual const char* name() const = 0;
  /// The distance threshold in force after the last decide call [m]; 0 when the policy has none. DLIO couples
  /// its concave-hull alpha to it.
  virtual double distance_threshold_m() const { return 0.0; }
  /// Figures the policy keeps about its own run, by name, for reports (Alg. 1: its objective and bound).
  virtual std::vector<std::pair<std::string, double>> figures() const { return {}; }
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
  KeyframeDecision decide(const Iso3d& T_world_sensor, const ScanStats& stats,
                          const std::vector<KeyframeInfo>& keyframes) override;
  static constexpr const char* kName = "fixed";
  const char* name() const override { return kName; }
  double distance_threshold_m() const override { return config_.distance_m; }

 private:
  FixedDistanceKeyframeConfig config_;
};

/// No keyframes at all: for a keyframe-free map (the "moving_cube" submap policy, local_map.hpp), which keeps its
/// own map of every scan. The odometry refuses it with a submap policy that aligns against keyframes.
class NoKeyframePolicy final : public KeyframePolicy {
 public:
  KeyframeDecision decide(const Iso3d&, const ScanStats&, const std::vector<KeyframeInfo>&) override { return {}; }
  static constexpr const char* kName = "none";
  const char* name() const override { return kName; }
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
  KeyframeDecision decide(const Iso3d& T_world_sensor, const ScanStats& stats,
                          const std::vector<KeyframeInfo>& keyframes) override;
  static constexpr const char* kName = "dlio_adaptive";
  const char* name() const override { return kName; }
  /// Distance threshold D used by the last decide call [m] (DLIO also sets its concave-hull alpha to it).
  double distance_threshold_m() const override { return threshold_m_; }

 private:
  DlioKeyframeConfig config_;
  double threshold_m_ = 0.0;
};

// ---------------------------------------------------------------------------------------------------------------
// the paper's Alg. 1

/// Alg. 1 options. alpha and beta were chosen on simulated data by stated rules (reports/tradeoffs/unit_weight,
/// reports/degeneracy/README.md).
struct DescriptorKeyframeConfig {
  /// descriptor distance above which a scan is a keyframe [-] (unit descriptors: 0..2). With local_radius, the
  /// rule of reports/tradeoffs/unit_weight/README.md: of the candidates (descriptor weight, alpha, max_gap,
  /// local_radius) whose geometric-mean 4-DoF ATE ratio to DLIO over the calibration seeds is at most 1.1 in every
  /// calibration scene, the one with the fewest keyframes (tests/reports/tradeoff_rule_test.cpp;
  /// reports/tradeoffs/local_radius/README.md)
  double alpha = 0.22;
  double beta = 7.0;        ///< degeneracy d at or above which a scan is a keyframe (degeneracy.hpp) [-]
  /// "spaced" (default, beyond the paper): a degenerate scan is a keyframe only where the nearest keyframe is
  /// farther than DLIO's adaptive distance clamp(m, 0.5, 5) m; "paper": every degenerate scan is one (Alg. 1 as
  /// written; in a sparse hallway it keeps 186 of 240 scans and the ATE grows 18x, README "Degeneracy")
  std::string degeneracy_rule = "spaced";
  /// The novelty d_min of line 1. "descriptor" (the paper): the descriptor distance to the nearest keyframe.
  /// "overlap" (beyond the paper: what a descriptor trained on overlap approximates, computed from the aligned
  /// clouds): 1 - the largest 3-D Jaccard overlap of the scan's occupied voxels with a keyframe's (both in the
  /// world frame at their estimated poses; keyframes within overlap_radius), so alpha is then 1 - an overlap.
  std::string novelty = "descriptor";
  double overlap_voxel_m = 0.5;    ///< "overlap": voxel edge of the Jaccard overlap [m]
  double overlap_radius_m = 100.0; ///< "overlap": keyframes farther than this count as overlap 0 [m]
  /// Beyond the paper: a scan is also a keyframe where the nearest keyframe is farther than this [m] (0: off, the
  /// paper). A global descriptor saturates where a scene looks alike everywhere (a homogeneous forest: the distance
  /// stops growing beyond about 6 m of travel, reports/tradeoffs/unit_weight), so without it the gaps reach 30 m.
  double max_gap_m = 0.0;
  /// Beyond the paper (the default is on; 0 is the paper's rule): a scan is also a keyframe where its descriptor
  /// is farther than alpha from every keyframe within this distance of it [m] (none within it counts as far), even
  /// if a keyframe beyond it looks alike. A look-alike keyframe far away covers the scan only in descriptor space:
  /// on a held-out 600 m forest drive such aliasing left the route up to 11.8 m from its nearest keyframe and
  /// doubled the ATE (reports/tradeoffs/local_radius/README.md). Subsumes max_gap = local_radius. Chosen with
  /// alpha by the rule above.
  double local_radius_m = 6.0;

  template <class V> void fields(V& v) {
    v.num("alpha", alpha, 1e-6, 2.0, "");
    v.num("beta", beta, 0.0, 1e12, "");
    v.choice("degeneracy_rule", degeneracy_rule, {"spaced", "paper"});
    v.choice("novelty", novelty, {"descriptor", "overlap"});
    v.num("overlap_voxel", overlap_voxel_m, 0.01, 100.0, "m");
    v.num("overlap_radius", overlap_radius_m, 0.0, 1e6, "m");
    v.num("max_gap", max_gap_m, 0.0, 1e6, "m");
    v.num("local_radius", local_radius_m, 0.0, 1e6, "m");
  }
};

/// The occupied voxels (edge @p voxel_m) of @p points_sensor seen from @p T_world_sensor, as sorted unique keys
/// of floor(p_world / voxel_m) (21 bits per axis; points outside that range are left out).
std::vector<std::uint64_t> occupied_voxels(std::span<const Vec3d> points_sensor, const Iso3d& T_world_sensor,
                                           double voxel_m);
/// Jaccard overlap |A n B| / |A u B| of two sorted unique key sets; 0 when both are empty.
double jaccard(const std::vector<std::uint64_t>& a, const std::vector<std::uint64_t>& b);

/// The paper's Alg. 1 (DESIGN.md Sec. 5): with d_min the descriptor distance to the nearest keyframe,
///   no keyframes yet: add, gamma = 0;  d_min > alpha: add, gamma = 0;
///   else d = degeneracy >= beta (and, with degeneracy_rule "spaced", no keyframe within DLIO's adaptive
///   distance clamp(m, 0.5, 5) m): add, gamma = alpha - d_min;
///   else (local_radius > 0, beyond the paper) d_local > alpha, with d_local the descriptor distance to the nearest
///   keyframe within local_radius (infinite if none): add ("aliased"), gamma = alpha - d_min;
///   else (max_gap > 0, beyond the paper) the nearest keyframe farther than max_gap: add, gamma = alpha - d_min;
///   else: do not add.
/// It keeps f(K) = sum over keyframes of the descriptor distance to the nearest earlier one (the first counts 0,
/// f of one keyframe being 0) and sum gamma, so that f(K) >= (alpha / 2) f(K*) - sum gamma (the paper's
/// proposition) gives f(K*) <= 2 (f(K) + sum gamma) / alpha.
/// Scans without a descriptor never pass the descriptor rule (only the degeneracy rule can add them).
class DescriptorKeyframePolicy final : public KeyframePolicy {
 public:
  explicit DescriptorKeyframePolicy(const DescriptorKeyframeConfig& config = {}) : config_(config) {}
  KeyframeDecision decide(const Iso3d& T_world_sensor, const ScanStats& stats,
                          const std::vector<KeyframeInfo>& keyframes) override;
  static constexpr const char* kName = "descriptor";
  const char* name() const override { return kName; }
  /// objective f(K), gamma_sum, optimum_upper_bound, alpha, beta.
  std::vector<std::pair<std::string, double>> figures() const override {
    return {{"objective", objective_}, {"gamma_sum", gamma_sum_}, {"optimum_upper_bound", optimum_upper_bound()},
            {"alpha", config_.alpha}, {"beta", config_.beta}};
  }
  /// f(K) of the keyframes added so far.
  double objective() const { return objective_; }
  /// Sum of gamma over the keyframes added so far.
  double gamma_sum() const { return gamma_sum_; }
  /// The proposition's upper bound on the optimum: 2 (f(K) + sum gamma) / alpha.
  double optimum_upper_bound() const { return 2.0 * (objective_ + gamma_sum_) / config_.alpha; }
  const DescriptorKeyframeConfig& config() const { return config_; }

 private:
  bool degeneracy_keyframe_allowed(const Iso3d& T_world_sensor, const ScanStats& stats,
                                   const std::vector<KeyframeInfo>& keyframes) const;
  // d_min over all keyframes, and over those within local_radius (infinite where none is)
  struct Novelty {
    double all = std::numeric_limits<double>::infinity();
    double local = std::numeric_limits<double>::infinity();
  };
  Novelty novelty(const Iso3d& T_world_sensor, const ScanStats& stats, const std::vector<KeyframeInfo>& keyframes,
                  std::vector<std::uint64_t>& voxels) const;

  DescriptorKeyframeConfig config_;
  std::vector<std::vector<std::uint64_t>> keyframe_voxels_;  // "overlap": per keyframe, in keyframe order
  double objective_ = 0.0;
  double gamma_sum_ = 0.0;
};

/// f(K) = sum_i min_{j < i} |phi(K_i) - phi(K_j)| of descriptors in keyframe order (the first term is 0).
double keyframe_objective(const std::vector<std::span<const float>>& descriptors);

// ---------------------------------------------------------------------------------------------------------------
// the name table

/// Options of every keyframe policy (each policy reads its own block; OdometryConfig lists them through fields()).
struct KeyframePolicyConfigs {
  FixedDistanceKeyframeConfig fixed;
  DlioKeyframeConfig dlio;
  DescriptorKeyframeConfig descriptor;

  template <class V> void fields(V& v) {
    v.sub("fixed_keyframes", fixed);
    v.sub("dlio_keyframes", dlio);
    v.sub("descriptor_keyframes", descriptor);
  }
};

/// The keyframe policy table: name, description, options and factory of each (registry.hpp).
using KeyframePolicyRegistry = Registry<std::unique_ptr<KeyframePolicy>(const KeyframePolicyConfigs&)>;
/// The table, in order "fixed", "dlio_adaptive", "descriptor", "none"; add() registers another policy (tests,
/// extensions).
KeyframePolicyRegistry& keyframe_policies();
/// keyframe_policies().names().
const std::vector<std::string>& keyframe_policy_names();
/// Builds the named policy; throws std::invalid_argument naming @p key and the allowed names otherwise.
std::unique_ptr<KeyframePolicy> make_keyframe_policy(const std::string& name, const KeyframePolicyConfigs& configs,
                                                     const std::string& key = "keyframe_policy");

}  // namespace kf
