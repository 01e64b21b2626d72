#pragma once
/// @file scenario.hpp
/// A scenario: everything that determines a simulated dataset (scene, vehicle, IMU, LiDAR, duration, seed).
/// Read from YAML field by field; unknown keys, duplicate keys, wrong types, out-of-range values (checked on the
/// parsed 64-bit value) and invalid UTF-8 in strings are errors that name the file, the key, the value and what
/// was expected.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "kf/core/odometry.hpp"
#include "kf/io/config_io.hpp"
#include "kf/scenes/scene.hpp"
#include "kf/sim/lidar.hpp"
#include "kf/sim/vehicle.hpp"

namespace kf::sim {

/// One odometry configuration of a comparison: `kfsim run` runs every strategy on the same simulated scans.
struct Strategy {
  std::string name;         ///< names its output folder and its row in the comparison table
  OdometryConfig odometry;  ///< the scenario's `odometry` block with this strategy's keys on top

  template <class V> void fields(V& v) {
    v.text("name", name);
    v.sub("odometry", odometry);
  }
};

/// `kfsim run`: judge every strategy's map on the true scene (reports/map_check.hpp, metrics map_check). Off by
/// default: it keeps the voxels of every true return (about 30 B per voxel) and builds the scene's BVH again.
struct MapCheckConfig {
  bool enabled = false;
  double voxel_m = 0.5;         ///< coverage voxel edge [m]
  double max_distance_m = 5.0;  ///< distances are capped here [m]
  /// Also keep each strategy's map in its run folder, as DIR/NAME/keyframes/*.pcd in the estimate's frame (one per
  /// keyframe, or the keyframe-free map as map.pcd; 12 B per point) and the map check's summaries' keyframe ids
  /// (summary_75.txt, summary_300.txt), so report.md's snapshots and `kfsim render` draw the map itself instead
  /// of the scene, and each summary alone
  bool keep_clouds = false;

  template <class V> void fields(V& v) {
    v.flag("enabled", enabled);
    v.num("voxel", voxel_m, 0.05, 10.0, "m");
    v.num("max_distance", max_distance_m, 0.1, 100.0, "m");
    v.flag("keep_clouds", keep_clouds);
  }
};

/// The top-level configuration; defaults are the built-in default scenario.
struct Scenario {
  std::string name = "default";  ///< free text, copied into the manifest
  std::uint64_t seed = 1;        ///< master seed for the scene, the vehicle's IMU and the LiDAR noise
  double duration = 5.0;         ///< simulated time [s]
  int threads = 0;               ///< LiDAR worker threads; 0 = all hardware threads (output does not depend on it)
  /// `kfsim run`: strategies run at once on each scan (0 = all hardware threads). 1, the default, runs them one
  /// after another, so each one's ms/scan is measured alone; more is exact (each strategy's estimate depends on
  /// its own state only, so every output but the timings is bit-identical) but their times then share the CPUs
  int strategy_threads = 1;
  scenes::SceneConfig scene;
  VehicleConfig vehicle;
  ImuConfig imu;
  LidarConfig lidar;
  OdometryConfig odometry;       ///< used by `kfsim run`; its IMU-sensor extrinsic is taken from `vehicle`
  /// `kfsim run` compares these (each starts from `odometry`); empty: one strategy, `odometry` itself
  std::vector<Strategy> strategies;
  MapCheckConfig map_check;      ///< `kfsim run`: each map judged on the true scene

  template <class V> void fields(V& v) {
    v.text("name", name);
    v.num("seed", seed, 0.0, 1.8e19, "");
    v.num("duration", duration, 0.05, 86400.0, "s");
    v.num("threads", threads, 0, 256, "");
    v.num("strategy_threads", strategy_threads, 0, 256, "");
    v.sub("scene", scene);
    v.sub("vehicle", vehicle);
    v.sub("imu", imu);
    v.sub("lidar", lidar);
    v.sub("odometry", odometry);
    v.list("strategies", strategies, Strategy{"", odometry});
    v.sub("map_check", map_check);
  }
};

/// A configuration problem, with the message ready for the user (kf_io's, so every config reader throws one type).
using ConfigError = io::ConfigError;

/// The built-in comparison `kfsim run` uses without a scenario file: a 40 s campus drive with an OS0-32 1024x10
/// and the paper's two experiments as strategies, all on DLIO's front end (odometry.front_end dlio): dlio
/// (dlio_adaptive + dlio), alg1 (descriptor + dlio), alg1_alg2 (descriptor + submodular_steady, the steady variant
/// of Alg. 2: reports/alg2_study/steady), and with keyframes every 5 m fixed5_dlio and fixed5_alg2 (the paper's
/// Alg. 2, submodular).
Scenario default_comparison_scenario();

/// Parses YAML text; @p source names it in messages (a file path or "<string>"). Throws ConfigError.
Scenario parse_scenario(const std::string& yaml_text, const std::string& source = "<string>");
/// Reads and parses a scenario file: a regular file of at most 1 MiB (a FIFO or device is refused, not read).
/// Throws ConfigError (also for an unreadable file).
Scenario load_scenario(const std::string& path);
/// The checks that need the built scene (scenes::make_scene of @p scenario): every waypoint of a custom route,
/// by the user's index (scene.route[i]), lies on the terrain grid. Throws ConfigError naming @p source.
void check_scene(const Scenario& scenario, const scenes::Scene& scene, const std::string& source);
/// Every field of the resolved scenario, defaults included.
nlohmann::json to_json(const Scenario& scenario);

}  // namespace kf::sim
