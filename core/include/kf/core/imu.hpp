#pragma once
/// @file imu.hpp
/// IMU samples and strapdown propagation for the odometry's prior and deskewing.
///
/// Frames: "imu" is the IMU's body frame, "world" is gravity aligned (gravity along -z). T_world_imu maps
/// IMU-frame points into the world frame (geometry.hpp). Units: m, s, rad; time stamps in ns.
///
/// Model: a sample measures specific force f = R_world_imu^T (a_world - g_world) + b_acc and angular rate
/// w = w_true + b_gyro, with g_world = (0, 0, -gravity) (a level IMU at rest reads f = (0, 0, +9.80665)).
///
/// Integration scheme (one step from t_k to t_k + h, knots at every sample time and at the interval ends, steps
/// no longer than max_step_ns):
///  - measurements between samples are interpolated linearly (held constant before the first and after the last
///    sample), bias-corrected;
///  - rotation: R(t_k + s) = R_k Exp(w_mean s) with w_mean the mean of the rates at both step ends (exact for a
///    constant rate);
///  - world acceleration a(s) = R(s) f(s) + g_world is evaluated at s = 0, h/2, h and integrated with Simpson's
///    rule: v += h/6 (a0 + 4 a_mid + a1), p += v h + h^2/6 (a0 + 2 a_mid). This is exact for accelerations up to
///    quadratic in time (constant world acceleration, constant yaw rate) and 4th-order accurate otherwise.
/// A pose at any time inside the integrated interval is one partial step from the knot before it, with the same
/// scheme, so queries and knots agree.

#include "kf/core/geometry.hpp"

#include <cstddef>
#include <span>
#include <vector>

namespace kf {

/// One IMU sample in the IMU frame.
struct ImuSample {
  TimeNs t = 0;                ///< [ns]
  Vec3d acc = Vec3d::Zero();   ///< specific force [m/s^2], IMU frame (reads +9.81 z at rest, level)
  Vec3d gyro = Vec3d::Zero();  ///< angular rate [rad/s], IMU frame
};

/// Standard gravity [m/s^2].
inline constexpr double kStandardGravity = 9.80665;

/// Gravity vector of the world frame: (0, 0, -@p gravity_mps2) [m/s^2].
inline Vec3d gravity_world(double gravity_mps2 = kStandardGravity) { return Vec3d(0.0, 0.0, -gravity_mps2); }

/// Additive IMU biases (measured = true + bias).
struct ImuBias {
  Vec3d acc = Vec3d::Zero();   ///< [m/s^2]
  Vec3d gyro = Vec3d::Zero();  ///< [rad/s]
};

/// Navigation state of the IMU at time t.
struct ImuState {
  TimeNs t = 0;                          ///< [ns]
  Iso3d T_world_imu = Iso3d::Identity();  ///< pose
  Vec3d v_world = Vec3d::Zero();         ///< velocity of the IMU origin, world frame [m/s]
  ImuBias bias;                          ///< biases, held constant while integrating
};

/// Integration options.
struct ImuIntegrationConfig {
  double gravity_mps2 = kStandardGravity;  ///< magnitude of gravity, along -z world [m/s^2]
  TimeNs max_step_ns = 5'000'000;          ///< longest integration step [ns] (sparse samples are sub-stepped)

  template <class V> void fields(V& v) {
    v.num("gravity", gravity_mps2, 0.0, 100.0, "m/s^2");
    v.num("max_step", max_step_ns, 1e3, 1e9, "ns");
  }
};

/// SO(3) exponential of a rotation vector [rad].
Mat3d so3_exp(const Vec3d& omega);
/// SO(3) logarithm: the rotation vector [rad] of @p R (angle in [0, pi]).
Vec3d so3_log(const Mat3d& R);

/// Bias-corrected measurement at @p t, linearly interpolated between the time-sorted @p samples (held before the
/// first and after the last). Empty samples give zero rate and the specific force of a level IMU at rest.
ImuSample interpolate_imu(std::span<const ImuSample> samples, TimeNs t, const ImuBias& bias = {},
                          double gravity_mps2 = kStandardGravity);

/// The IMU trajectory integrated over [start.t, t_end]: states at the knots, poses at any time inside.
/// Owns a copy of the samples it integrated.
class ImuTrajectory {
 public:
  ImuTrajectory() = default;
  /// Integrates from @p start to @p t_end (>= start.t; an earlier t_end integrates nothing) through the
  /// time-sorted @p samples. Samples outside the interval are used only for interpolation at its ends.
  ImuTrajectory(const ImuState& start, std::span<const ImuSample> samples, TimeNs t_end,
                const ImuIntegrationConfig& config = {});

  /// State at @p t (clamped to the interval): one partial step from the last knot at or before t.
  ImuState state_at(TimeNs t) const;
  /// Pose T_world_imu at @p t (clamped to the interval).
  Iso3d T_world_imu(TimeNs t) const { return state_at(t).T_world_imu; }
  /// State at the start / end of the interval.
  const ImuState& front() const { return knots_.front(); }
  const ImuState& back() const { return knots_.back(); }
  /// Knot states (interval start, sample times inside, sub-steps, interval end), time-sorted.
  const std::vector<ImuState>& knots() const { return knots_; }
  bool empty() const { return knots_.empty(); }

 private:
  ImuState step(const ImuState& from, TimeNs t_to) const;

  ImuIntegrationConfig config_;
  std::vector<ImuSample> samples_;
  std::vector<ImuState> knots_;
};

/// Convenience: the state at @p t_end integrated from @p start (ImuTrajectory(...).back()).
ImuState propagate_imu(const ImuState& start, std::span<const ImuSample> samples, TimeNs t_end,
                       const ImuIntegrationConfig& config = {});

/// Gravity-aligned orientation with zero yaw from the mean specific force of an IMU at (or near) rest:
/// the rotation R_world_imu that maps the measured "up" (mean of @p samples' acc) onto +z world, with its yaw
/// removed. Identity when @p samples is empty or the mean force is ~0.
Mat3d gravity_aligned_orientation(std::span<const ImuSample> samples);

}  // namespace kf
