#pragma once
/// @file bag_run.hpp
/// `kfsim run --bag FILE.bag|FILE.mcap`: every strategy's odometry on a ROS 1 or ROS 2 bag (io/bag.hpp picks the
/// format by the extension), simulated (kfsim simulate --bag) or
/// recorded (an Ouster, or any sensor publishing PointCloud2 with per-point time), through the same runner and
/// scoring as the in-memory run (run.hpp StrategyRun), into the same folder layout. Ground truth on the truth
/// topic scores the run; without it ATE and RPE are null and no report.md is written, everything else (keyframes,
/// bytes, lambda_min, degeneracy, time) is reported.
///
/// What the odometry sees: each cloud's returns (io::read_bag) with the IMU samples stamped after the previous
/// cloud's stamp and up to the next cloud's stamp (the last cloud: the rest), as the in-memory run hands them
/// out (the vehicle steps to the end of each sweep). Times are relative to a time origin: the metadata's
/// kfsim.bag_time_offset_ns (a simulated bag: the simulation's own times), else the first cloud's stamp rounded
/// down to a whole second; metrics.json "input" records it. The extrinsic T_imu_sensor comes from --extrinsic,
/// else from /tf_static between the IMU messages' frame and the clouds' frame (identity when they are one).

#include <nlohmann/json.hpp>

#include <filesystem>
#include <optional>
#include <string>

#include "kf/core/geometry.hpp"
#include "kf/io/bag.hpp"
#include "kf/io/run_metrics.hpp"
#include "kf/sim/scenario.hpp"

namespace kf::reports {

/// What `kfsim run --bag` is given.
struct BagRunOptions {
  std::filesystem::path bag;               ///< the bag file
  std::filesystem::path out;               ///< the run folder
  bool force = false;                      ///< replace an existing run folder written by kfsim
  io::BagTopics topics;                    ///< --topics
  std::optional<Iso3d> T_imu_sensor;       ///< --extrinsic; none = from /tf_static
  std::string strategies_from;             ///< the scenario file the strategies came from ("" = built-in)
};

/// Parses --topics "points=/a,imu=/b,truth=/c,metadata=/d,tf_static=/e" (any subset; "truth=" turns scoring off)
/// over @p topics. Throws std::invalid_argument naming the bad entry.
io::BagTopics parse_bag_topics(const std::string& text, io::BagTopics topics = {});

/// Parses --extrinsic "x,y,z,qx,qy,qz,qw" (T_imu_sensor: metres, unit quaternion). Throws std::invalid_argument.
Iso3d parse_extrinsic(const std::string& text);

/// Runs @p scenario's strategies (run_strategies) on the bag and writes the run folder. Returns the metrics
/// written. Throws io::BagError naming the file and topic, OutputError (also, before any work, when the bag and
/// the run folder are one path or one lies inside the other), std::invalid_argument.
io::RunMetrics run_bag(const sim::Scenario& scenario, const BagRunOptions& options);

}  // namespace kf::reports
