#pragma once
// The simulated forest drive the submap benchmarks share: keyframes from the first part of the drive, query scans
// from the rest, all preprocessed the way the odometry preprocesses them, with their true poses.
//
// Data: the forest scene (make_scene defaults, seed 1), OS1-128 1024x10, vehicle at 5 m/s, motion distortion off
// so SimulationStep::T_world_sensor is the exact pose of every point. During the first keyframe_seconds a scan
// becomes a keyframe when it is more than 5 m from the previous one (the paper's fixed spacing); every second scan
// of the remaining time is a query scan, so every keyframe lies in the query's past. What the benchmarks assume is
// checked once the drive is simulated (it moved: at least kMinKeyframes keyframes; there are query scans; every
// scan sees at least kMinPoints points after preprocessing); a drive that does not aborts with a message.
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "kf/core/gicp.hpp"
#include "kf/core/keyframe_store.hpp"
#include "kf/sim/simulation.hpp"

namespace kf::bench {

/// A scan's returns (sensor frame, no-return points dropped), as the odometry receives them.
inline std::vector<Vec3d> returns_of(const sim::Scan& scan) {
  std::vector<Vec3d> out;
  out.reserve(scan.valid_count());
  for (const sim::LidarPoint& p : scan.points)
    if (p.range != 0) out.emplace_back(p.x, p.y, p.z);
  return out;
}

inline constexpr std::size_t kMinKeyframes = 3;   ///< the paper's submap size N: fewer, and there is no choice
inline constexpr std::size_t kMinPoints = 1000;   ///< per keyframe and query scan, after preprocessing

/// Aborts with @p what unless @p ok: a benchmark on input that breaks its assumptions measures nothing.
inline void require(bool ok, const char* what, std::size_t value, std::size_t needed) {
  if (ok) return;
  std::fprintf(stderr, "forest_drive: %s: %zu, need at least %zu\n", what, value, needed);
  std::abort();
}

/// Keyframes and query scans of one simulated drive.
struct ForestDrive {
  KeyframeStore store;              ///< keyframes at their true poses
  std::vector<PointCloud> scans;    ///< query scans: preprocessed, sensor frame, with covariances
  std::vector<Iso3d> T_world_scan;  ///< their true poses
  PreprocessConfig preprocess;      ///< the scenario's odometry preprocessing
  GicpConfig gicp;                  ///< the scenario's GICP settings, one thread
};

/// The drive of @p duration_s seconds whose first @p keyframe_seconds give the keyframes; simulated once per
/// argument pair and cached.
inline const ForestDrive& forest_drive(double duration_s, double keyframe_seconds) {
  static std::map<std::pair<double, double>, std::unique_ptr<ForestDrive>> cache;
  std::unique_ptr<ForestDrive>& cached = cache[{duration_s, keyframe_seconds}];
  if (cached) return *cached;
  cached = std::make_unique<ForestDrive>();
  ForestDrive& d = *cached;
  sim::Scenario scenario;
  scenario.seed = 1;
  scenario.duration = duration_s;
  scenario.scene.type = "forest";
  scenario.vehicle.speed = 5.0;
  scenario.lidar.model = "os1-128";
  scenario.lidar.columns = 1024;
  scenario.lidar.rate_hz = 10;
  scenario.lidar.motion_distortion = false;
  d.preprocess = scenario.odometry.preprocess;
  d.gicp = scenario.odometry.gicp;
  d.gicp.num_threads = 1;
  const scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
  constexpr double kKeyframeSpacing = 5.0;  // [m]
  Vec3d last_keyframe(1e9, 1e9, 1e9);
  sim::run_simulation(scenario, scene, 0, [&](const sim::SimulationStep& step) {
    const double t = to_sec(step.scan.stamp);
    const Vec3d p = step.T_world_sensor.translation();
    if (t < keyframe_seconds) {
      if ((p - last_keyframe).norm() <= kKeyframeSpacing) return;
      d.store.add(step.scan.stamp, step.T_world_sensor, preprocess(returns_of(step.scan), d.preprocess));
      last_keyframe = p;
    } else if (step.scan.index % 2 == 0) {
      d.scans.push_back(preprocess(returns_of(step.scan), d.preprocess).cloud);
      d.T_world_scan.push_back(step.T_world_sensor);
    }
  });
  // the vehicle moved (keyframes are 5 m apart), there is something to query, every scan sees something
  require(d.store.size() >= kMinKeyframes, "keyframes in the drive's first part", d.store.size(), kMinKeyframes);
  require(!d.scans.empty(), "query scans", d.scans.size(), 1);
  for (int id = 0; id < static_cast<int>(d.store.size()); ++id) {
    const std::size_t points = d.store[id].cloud.cloud.size();
    require(points >= kMinPoints, "points in a keyframe", points, kMinPoints);
  }
  for (const PointCloud& scan : d.scans) require(scan.size() >= kMinPoints, "points in a query scan", scan.size(),
                                                 kMinPoints);
  return d;
}

}  // namespace kf::bench
