#pragma once
/// @file run.hpp
/// The experiment runner: simulate a scenario in memory, run the odometry on what the robot would see (scans,
/// IMU, extrinsic), and score it against the simulator's ground truth.
///   DIR/estimate_tum.txt, estimate_kitti.txt        estimated T_world_sensor per scan (TUM / KITTI)
///   DIR/groundtruth_tum.txt, groundtruth_kitti.txt  ground-truth T_world_sensor at the same stamps
///   DIR/scans.csv                                   one row per scan: status, time split, submap, lambda_min ...
///   DIR/metrics.json                                ATE, RPE, keyframes, bytes, peak RSS, timing statistics ...
/// Written under DIR.partial-PID and renamed when complete (metrics.json marks a complete run).

#include <nlohmann/json.hpp>

#include <filesystem>

#include "kf/sim/scenario.hpp"

namespace kf::reports {

/// Runs @p scenario and writes the folder @p out (replaced only with @p force, and only if it is a kfsim
/// output). @p threads overrides scenario.threads for the LiDAR when > 0. Returns the metrics that were written.
/// Throws std::runtime_error / std::invalid_argument with a message naming what is wrong.
nlohmann::json run_experiment(const sim::Scenario& scenario, const std::filesystem::path& out, bool force,
                              int threads);

/// Peak resident set size of this process so far [bytes].
std::size_t peak_rss_bytes();

}  // namespace kf::reports
