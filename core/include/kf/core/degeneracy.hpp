#pragma once
/// @file degeneracy.hpp
/// Degeneracy of a scan alignment (paper Alg. 1, after DLIOM): how weakly the alignment constrains its weakest
/// translation direction, in a form that means the same whatever the scan's size.
///
/// The paper writes d = m^2 / (lambda_min(H) sqrt(z)) with m the spaciousness (median horizontal range), z the
/// density (DLIO's mean squared distance of the points to their k neighbours) and lambda_min the smallest
/// eigenvalue of the alignment's Hessian. With an absolute lambda_min that figure scales with the number of
/// correspondences N (33,000 in our corridor, 530,000 in our forest), so on its own it is not comparable between
/// scans. Its m^2 / sqrt(z) is an implicit point-count normalisation: a voxelised scan holds N ~ m^2 / z points
/// (the surface seen within the spaciousness radius over the area per point), so with lambda_min = N lambda
/// d ~ sqrt(z) / lambda. We compute that form explicitly:
///
///   lambda = lambda_min(H_tt) / N           information per correspondence in the weakest direction [1/m^2]
///   d      = sqrt(z) / lambda               [m^3], z smoothed as DLIO smooths it
///
/// lambda is GicpResult::lambda_min_tt / num_correspondences. With plane-regularised covariances (eigenvalues
/// eps, 1, 1) a correspondence gives up to 1 / (2 eps) along its surface normal and 1 / 2 along its plane, so a
/// direction no surface faces sits near 0.5 1/m^2 and well-constrained directions at tens to hundreds.
///
/// The degenerate flag is lambda < DegeneracyConfig::flag_lambda, not a threshold on d: d's sqrt(z) makes a sparse
/// sensor look more degenerate than a dense one in the same place (the OS0-32's z is about 3x the OS1-128's at
/// 0.4 m voxels), while lambda per correspondence is nearly the same for both. Calibration on the simulator
/// (16 s drives of the shipped scenarios, `kfsim run`; 1st / 50th / 95th percentiles of lambda [1/m^2]):
///   forest OS1-128 19 / 26 / 95, OS0-32 19 / 28 / 73; campus OS1-128 63 / 78 / 87, OS0-32 26 / 44 / 58;
///   hallway with doors and pillars OS1-128 12 / 20 / 27, OS0-32 1.4 / 3.4 / 14;
///   featureless corridor OS1-128 0.8 / 8.4 / 9.7 (its open mouth and far-field ring arcs give the ~8),
///   OS0-32 1.4 / 1.6 / 2.3.
/// flag_lambda = 12 flags every featureless-corridor scan and no forest or campus scan. d, used by Alg. 1's beta
/// rule: forest 0.004-0.030 m^3, campus 0.004-0.022, featureless corridor 0.03-0.4 (5th-95th percentiles).

#include "kf/core/geometry.hpp"

#include <vector>

namespace kf {

/// Median horizontal range sqrt(x^2 + y^2) of @p points_sensor [m] (sensor frame); 0 for an empty input.
/// Non-finite points are ignored.
double spaciousness(const std::vector<Vec3d>& points_sensor);

/// Smoothing and flag options.
struct DegeneracyConfig {
  double smoothing = 0.95;  ///< weight of the previous value: m_k = s m_{k-1} + (1 - s) M_k (same for z)
  double flag_lambda = 12.0;  ///< an alignment with lambda per correspondence below this is degenerate [1/m^2]

  template <class V> void fields(V& v) {
    v.num("smoothing", smoothing, 0.0, 1.0, "");
    v.num("flag_lambda", flag_lambda, 0.0, 1e6, "1/m^2");
  }
};

/// Smoothed spaciousness and density, and the degeneracy they give. The first update takes the raw values.
struct DegeneracyTracker {
  DegeneracyConfig config;
  double spaciousness_m = 0.0;  ///< smoothed m [m]
  double density_m2 = 0.0;      ///< smoothed z [m^2]
  bool initialized = false;

  /// Folds in one scan's spaciousness M_k [m] and density z_k [m^2] (PreprocessStats::density_m2).
  /// Non-finite or negative inputs are ignored.
  void update(double scan_spaciousness_m, double scan_density_m2);
  /// d = sqrt(z) / lambda [m^3] with lambda = lambda_min(H_tt) per correspondence [1/m^2]; +inf when
  /// lambda <= 0 or z <= 0 (fully degenerate / unknown).
  double degeneracy(double lambda_min_per_correspondence) const;
  /// The degenerate flag: lambda per correspondence < config.flag_lambda.
  bool is_degenerate(double lambda_min_per_correspondence) const {
    return lambda_min_per_correspondence < config.flag_lambda;
  }
};

}  // namespace kf
