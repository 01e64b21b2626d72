#pragma once
/// @file simulation.hpp
/// The simulation loop: vehicle (MuJoCo) -> sensor poses -> LiDAR scans (Embree), streamed scan by scan so
/// memory stays flat however long the run.

#include <functional>
#include <vector>

#include "kf/core/odometry.hpp"
#include "kf/scenes/scene.hpp"
#include "kf/sim/lidar.hpp"
#include "kf/sim/scenario.hpp"
#include "kf/sim/vehicle.hpp"

namespace kf::sim {

/// What one step of the loop hands to its consumer. Views are valid only during the callback.
struct SimulationStep {
  const Scan& scan;                              ///< the scan, with per-column ground-truth poses
  const Iso3d& T_world_sensor;                   ///< ground-truth sensor pose at the scan stamp
  const std::vector<ImuSample>& imu;             ///< IMU samples since the previous step, in time order
  const std::vector<StampedPose>& base_poses;    ///< ground-truth T_world_base at the physics rate, since the previous step
  const VehicleStatus& vehicle;                  ///< how the drive is going
  int scan_count;                                ///< total scans in the run
};

/// Summary of a finished run.
struct SimulationSummary {
  int scans = 0;
  std::size_t points = 0;        ///< returns over all scans
  double sim_seconds = 0.0;      ///< simulated time [s]
  double wall_seconds = 0.0;     ///< wall-clock time of the loop [s]
  VehicleStatus vehicle;         ///< final vehicle status (off-route / stuck are reported here)
};

/// Runs the scenario in @p scene: one scan every 1/rate_hz from t = 0 for scenario.duration. Calls @p on_step
/// after each scan. @p threads overrides scenario.threads when > 0. Throws std::invalid_argument for bad
/// sensor modes or impossible routes.
SimulationSummary run_simulation(const Scenario& scenario, const scenes::Scene& scene, int threads,
                                 const std::function<void(const SimulationStep&)>& on_step);

/// The odometry configuration of @p scenario as the robot runs it: scenario.odometry with the extrinsic
/// calibration T_imu_sensor taken from the vehicle (the IMU sits at the base origin, so T_imu_sensor =
/// T_base_sensor). The one place the extrinsic is set for kfsim run, the benchmarks and the tests.
OdometryConfig odometry_config(const Scenario& scenario);
/// The same for one of the scenario's strategies (or any odometry block): @p odometry with the vehicle's extrinsic.
OdometryConfig odometry_config(const Scenario& scenario, const OdometryConfig& odometry);
/// The strategies `kfsim run` compares: scenario.strategies, or one named "default" from scenario.odometry.
std::vector<Strategy> run_strategies(const Scenario& scenario);

/// What the robot sees of a scan: its returns (sensor frame) with their time offsets, nothing of the truth.
OdometryScan to_odometry_scan(const Scan& scan);

/// Number of hardware threads to use for a requested count (0 = all).
int resolve_threads(int requested);

}  // namespace kf::sim
