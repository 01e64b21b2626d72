#pragma once
/// @file run.hpp
/// The experiment runner: simulate a scenario in memory once, run every strategy's odometry on what the robot
/// would see (scans, IMU, extrinsic), and score each against the simulator's ground truth.
///   DIR/groundtruth_tum.txt, groundtruth_kitti.txt  ground-truth T_world_sensor at the scan stamps
///   DIR/comparison.md                               one row per strategy: the paper's comparison
///   DIR/metrics.json                                per strategy its metrics, the vehicle status, "failures"
///   DIR/NAME/estimate_tum.txt, estimate_kitti.txt   strategy NAME's estimated T_world_sensor per scan
///   DIR/NAME/scans.csv                              one row per scan: status, time split, lambda_min, flags ...
///   DIR/NAME/descriptors.bin                        per estimated pose its descriptor (kfsim summarize --in DIR/NAME)
///   DIR/NAME/metrics.json                           ATE (SE(3), 4-DoF, origin), RPE, keyframes, bytes, times ...
/// Written under DIR.partial-PID and renamed when complete (metrics.json marks a complete run).

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "kf/core/metrics.hpp"
#include "kf/core/odometry.hpp"
#include "kf/io/descriptor_file.hpp"
#include "kf/sim/scenario.hpp"

namespace kf::reports {

/// One odometry run scored against ground truth.
struct RunScore {
  nlohmann::json metrics;          ///< scans, status counts, ATE (SE(3), 4-DoF, origin), RPE, keyframes, times ...
  std::vector<PoseErrorSample> pose_errors;  ///< per estimated pose, after position + yaw alignment
  int scans_not_ok = 0;            ///< processed scans whose status is not ok (calibration scans excluded)
  int scans_calibrating = 0;       ///< scans inside the static IMU calibration window
  int scans_aligned = 0;           ///< ok scans aligned against a submap
  int scans_degenerate = 0;        ///< of those, flagged degenerate
  bool frozen = false;             ///< the estimate moved less than half the true path
};

/// Scores @p odometry's trajectory and records against @p ground_truth (T_world_sensor at the scan stamps).
/// Means over scans are over the aligned ones and carry the count of scans that were not ok; a figure without
/// data (no RPE segment, no aligned scan) is null.
RunScore score_run(const Odometry& odometry, const std::vector<StampedPose>& ground_truth);

/// Per estimated pose its descriptor, stamp and scan bytes (DIR/NAME/descriptors.bin, read by kfsim summarize).
io::DescriptorFile run_descriptors(const Odometry& odometry);

/// The comparison table (Markdown) of per-strategy metrics [{name, metrics}, ...] as run_experiment writes them.
std::string comparison_table(const nlohmann::json& strategies);

/// scans.csv: one row per register_scan call (status, time split, lambda_min per correspondence, degenerate
/// flag, weakest direction in the world frame, 4-DoF position and tilt error ...).
std::string scans_csv(const Odometry& odometry, const std::vector<PoseErrorSample>& pose_errors);

/// Runs @p scenario and writes the folder @p out (replaced only with @p force, and only if it is a kfsim
/// output). @p threads overrides scenario.threads for the LiDAR when > 0. Returns the metrics that were written.
/// Throws std::runtime_error / std::invalid_argument with a message naming what is wrong.
nlohmann::json run_experiment(const sim::Scenario& scenario, const std::filesystem::path& out, bool force,
                              int threads);

/// The exit status `kfsim run` gives for a finished run's @p metrics (DIR/metrics.json): 3 when the vehicle went off
/// its route or got stuck, 4 when a strategy failed (metrics["failures"] not empty), else 0.
int run_exit_code(const nlohmann::json& metrics);

/// Peak resident set size of this process so far [bytes].
std::size_t peak_rss_bytes();

}  // namespace kf::reports
