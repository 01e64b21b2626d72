#include "kf/sim/simulation.hpp"

#include <chrono>
#include <cmath>
#include <thread>

namespace kf::sim {

int resolve_threads(int requested) {
  if (requested > 0) return requested;
  return std::max(1u, std::thread::hardware_concurrency());
}

OdometryConfig odometry_config(const Scenario& scenario) { return odometry_config(scenario, scenario.odometry); }

OdometryConfig odometry_config(const Scenario& scenario, const OdometryConfig& odometry) {
  OdometryConfig config = odometry;
  config.T_imu_sensor = scenario.vehicle.T_base_sensor();
  return config;
}

std::vector<Strategy> run_strategies(const Scenario& scenario) {
  if (!scenario.strategies.empty()) return scenario.strategies;
  return {Strategy{"default", scenario.odometry}};
}

OdometryScan to_odometry_scan(const Scan& scan) {
  OdometryScan out;
  out.stamp = scan.stamp;
  out.points_sensor.reserve(scan.valid_count());
  out.t_offset_ns.reserve(scan.valid_count());
  for (const LidarPoint& p : scan.points) {
    if (p.range == 0) continue;  // no return
    out.points_sensor.emplace_back(p.x, p.y, p.z);
    out.t_offset_ns.push_back(p.t);
  }
  return out;
}

SimulationSummary run_simulation(const Scenario& scenario, const scenes::Scene& scene, int threads,
                                 const std::function<void(const SimulationStep&)>& on_step) {
  const auto wall_start = std::chrono::steady_clock::now();
  const int workers = resolve_threads(threads > 0 ? threads : scenario.threads);

  // set up the sensor (fails early on a bad mode), the ray caster and the vehicle
  const SensorIntrinsics intrinsics = make_intrinsics(scenario.lidar);
  const RayCaster caster(scene);
  const LidarSimulator lidar(caster, intrinsics, scenario.lidar, scenario.seed);
  Vehicle vehicle(scene, scenario.vehicle, scenario.imu, scenario.seed);
  const Iso3d T_base_sensor = scenario.vehicle.T_base_sensor();

  const TimeNs period = intrinsics.scan_period_ns();
  const int scan_count = std::max(1, static_cast<int>(std::floor(scenario.duration * intrinsics.rate_hz + 1e-9)));

  SimulationSummary summary;
  std::vector<StampedPose> pose_window;  // physics-rate base poses covering the current sweep
  std::vector<StampedPose> new_poses;
  std::vector<ImuSample> new_imu;
  Scan scan;
  pose_window.push_back(StampedPose{vehicle.time(), vehicle.T_world_base()});
  for (int k = 0; k < scan_count; ++k) {
    // drive the vehicle through this sweep (a little past its end, so every column time is bracketed)
    const TimeNs stamp = static_cast<TimeNs>(k) * period;
    new_poses.clear();
    new_imu.clear();
    vehicle.advance_to(stamp + period, new_poses, new_imu);

    // keep only the poses this sweep needs, so memory stays flat
    std::size_t first_needed = 0;
    while (first_needed + 1 < pose_window.size() && pose_window[first_needed + 1].t <= stamp) ++first_needed;
    pose_window.erase(pose_window.begin(), pose_window.begin() + static_cast<std::ptrdiff_t>(first_needed));
    pose_window.insert(pose_window.end(), new_poses.begin(), new_poses.end());

    // cast the sweep from the sensor pose at each column's time
    const PoseAt T_world_sensor_at = [&](TimeNs t) { return interpolate_pose(pose_window, t) * T_base_sensor; };
    lidar.simulate(k, stamp, T_world_sensor_at, workers, scan);
    const Iso3d T_world_sensor = T_world_sensor_at(stamp);

    summary.points += scan.valid_count();
    summary.scans = k + 1;
    on_step(SimulationStep{scan, T_world_sensor, new_imu, new_poses, vehicle.status(), scan_count});
  }
  summary.sim_seconds = to_sec(static_cast<TimeNs>(scan_count) * period);
  summary.vehicle = vehicle.status();
  summary.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return summary;
}

}  // namespace kf::sim
