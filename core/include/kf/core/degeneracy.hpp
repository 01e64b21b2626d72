#pragma once
/// @file degeneracy.hpp
/// Degeneracy of a scan alignment (DLIOM; paper Alg. 1): d = m^2 / (lambda_min * sqrt(z)), with m the smoothed
/// spaciousness (median horizontal range of the scan) and z the smoothed density (mean squared distance of the
/// scan's points to their nearest neighbours). lambda_min is the smallest eigenvalue of the alignment's H_tt
/// (GicpResult::lambda_min_tt, 1/m^2), so d has units m^3 and grows as the alignment gets less constrained.

#include "kf/core/geometry.hpp"

#include <vector>

namespace kf {

/// Median horizontal range sqrt(x^2 + y^2) of @p points_sensor [m] (sensor frame); 0 for an empty input.
/// Non-finite points are ignored.
double spaciousness(const std::vector<Vec3d>& points_sensor);

/// Smoothing options.
struct DegeneracyConfig {
  double smoothing = 0.95;  ///< weight of the previous value: m_k = s m_{k-1} + (1 - s) M_k (same for z)

  template <class V> void fields(V& v) { v.num("smoothing", smoothing, 0.0, 1.0, ""); }
};

/// Smoothed spaciousness and density, and the degeneracy they give. The first update takes the raw values.
struct DegeneracyTracker {
  DegeneracyConfig config;
  double spaciousness_m = 0.0;  ///< smoothed m [m]
  double density_m2 = 0.0;      ///< smoothed z [m^2]
  bool initialized = false;

  /// Folds in one scan's spaciousness M_k [m] and density z_k [m^2] (e.g. PreprocessStats::mean_nn_sq_dist_m2).
  /// Non-finite or negative inputs are ignored.
  void update(double scan_spaciousness_m, double scan_density_m2);
  /// d = m^2 / (lambda_min * sqrt(z)) [m^3]; +inf when lambda_min <= 0 or z <= 0 (fully degenerate / unknown).
  double degeneracy(double lambda_min_tt) const;
};

}  // namespace kf
