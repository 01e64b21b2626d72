#include "kf/reports/run.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <map>

#include "kf/core/metrics.hpp"
#include "kf/core/odometry.hpp"
#include "kf/sim/dataset.hpp"
#include "kf/sim/output.hpp"
#include "kf/sim/simulation.hpp"

namespace kf::reports {
namespace fs = std::filesystem;
namespace {

nlohmann::json to_json(const TimeStats& s) {
  return {{"count", s.count}, {"mean", s.mean}, {"median", s.median}, {"p95", s.p95}, {"max", s.max}};
}

nlohmann::json to_json(const AteResult& a) {
  return {{"matched", a.num_matched}, {"rmse_m", a.rmse_m},   {"mean_m", a.mean_m},
          {"median_m", a.median_m},   {"max_m", a.max_m},     {"rotation_rmse_deg", a.rotation_rmse_deg}};
}

nlohmann::json to_json(const RpeResult& r) {
  nlohmann::json lengths = nlohmann::json::array();
  for (const auto& l : r.per_length)
    lengths.push_back({{"length_m", l.length_m}, {"segments", l.num_segments},
                       {"translation_percent", l.translation_percent}, {"rotation_deg_per_m", l.rotation_deg_per_m}});
  return {{"segments", r.num_segments}, {"translation_percent", r.translation_percent},
          {"rotation_deg_per_m", r.rotation_deg_per_m}, {"per_length", lengths}};
}

void write_trajectory(const fs::path& dir, const std::string& stem, const std::vector<StampedPose>& poses) {
  std::string error;
  if (!write_tum_file((dir / (stem + "_tum.txt")).string(), poses, &error) ||
      !write_kitti_file((dir / (stem + "_kitti.txt")).string(), poses, &error))
    throw std::runtime_error(error);
}

}  // namespace

std::size_t peak_rss_bytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<std::size_t>(usage.ru_maxrss) * 1024;  // Linux reports KiB
}

nlohmann::json run_experiment(const sim::Scenario& scenario, const fs::path& out, bool force, int threads) {
  sim::check_output_dir(out, force, "metrics.json");

  // the robot knows its extrinsic calibration: the IMU sits at the base origin
  OdometryConfig config = scenario.odometry;
  config.set_T_imu_sensor(scenario.vehicle.T_base_sensor());
  Odometry odometry(config);

  // simulate and estimate scan by scan, keeping only the ground-truth poses at the scan stamps
  const scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
  std::vector<StampedPose> ground_truth;
  const sim::SimulationSummary sim_summary =
      sim::run_simulation(scenario, scene, threads, [&](const sim::SimulationStep& step) {
        odometry.register_scan(sim::to_odometry_scan(step.scan), step.imu);
        ground_truth.push_back(StampedPose{step.scan.stamp, step.T_world_sensor});
      });

  // score the estimate against ground truth
  const std::vector<StampedPose>& estimate = odometry.trajectory();
  // ATE after the best SE(3) alignment, and with only the first poses made to coincide (the odometry's world
  // frame is its own start: gravity-aligned, zero yaw)
  AteConfig aligned, unaligned;
  unaligned.align = false;
  const AteResult ate = absolute_trajectory_error(estimate, ground_truth, aligned);
  std::vector<StampedPose> ground_truth_at_origin = ground_truth;
  if (!estimate.empty() && !ground_truth.empty()) {
    const Iso3d T_est_gt = estimate.front().T * ground_truth.front().T.inverse();
    for (StampedPose& p : ground_truth_at_origin) p.T = T_est_gt * p.T;
  }
  const AteResult ate_raw = absolute_trajectory_error(estimate, ground_truth_at_origin, unaligned);
  const RpeResult rpe_kitti = relative_pose_error(estimate, ground_truth, RpeConfig{});
  const RpeResult rpe_short = relative_pose_error(estimate, ground_truth, RpeConfig::short_segments());

  // per-scan statistics
  std::vector<double> total, deskew, preprocess, alignment, submap;
  std::map<std::string, int> statuses;
  double lambda_sum = 0.0, submap_sum = 0.0;
  int ok = 0;
  for (const ScanRecord& r : odometry.records()) {
    total.push_back(r.time.total_ms);
    deskew.push_back(r.time.deskew_ms);
    preprocess.push_back(r.time.preprocess_ms);
    alignment.push_back(r.time.alignment_ms);
    submap.push_back(r.time.submap_ms);
    ++statuses[to_string(r.status)];
    if (r.ok() && r.index > 0) {
      lambda_sum += r.lambda_min_tt;
      submap_sum += r.submap_keyframes;
      ++ok;
    }
  }
  double path_m = 0.0;
  for (std::size_t i = 1; i < ground_truth.size(); ++i)
    path_m += (ground_truth[i].T.translation() - ground_truth[i - 1].T.translation()).norm();

  nlohmann::json m;
  m["format"] = "kfsim-run-1";
  m["scenario"] = sim::to_json(scenario);
  m["scans"] = odometry.records().size();
  m["status_counts"] = statuses;
  m["path_length_m"] = path_m;
  m["ate"] = {{"aligned", to_json(ate)}, {"origin_aligned", to_json(ate_raw)}};
  m["rpe"] = {{"kitti", to_json(rpe_kitti)}, {"short", to_json(rpe_short)}};
  m["keyframes"] = {{"count", odometry.keyframes().size()}, {"bytes", odometry.keyframe_bytes()},
                    {"policy", odometry.keyframe_policy_name()}};
  m["peak_rss_bytes"] = peak_rss_bytes();
  m["time_ms"] = {{"total", to_json(time_stats(total))},         {"deskew", to_json(time_stats(deskew))},
                  {"preprocess", to_json(time_stats(preprocess))}, {"alignment", to_json(time_stats(alignment))},
                  {"submap", to_json(time_stats(submap))}};
  m["submap_keyframes_mean"] = ok > 0 ? submap_sum / ok : 0.0;
  m["lambda_min_tt_mean"] = ok > 0 ? lambda_sum / ok : 0.0;
  m["vehicle"] = {{"off_route", sim_summary.vehicle.off_route}, {"stuck", sim_summary.vehicle.stuck},
                  {"message", sim_summary.vehicle.message}};
  m["wall_seconds"] = sim_summary.wall_seconds;

  // write everything under DIR.partial-PID (metrics.json last), then swap it into place
  sim::StagedOutput staged(out, force, sim::OutputKind::Folder, "metrics.json");
  const fs::path& tmp = staged.staging();
  {
    write_trajectory(tmp, "estimate", estimate);
    write_trajectory(tmp, "groundtruth", ground_truth);
    std::string csv =
        "index,stamp_ns,status,total_ms,deskew_ms,preprocess_ms,alignment_ms,submap_ms,points,preprocessed_points,"
        "submap_keyframes,lambda_min_tt,degeneracy_m3,spaciousness_m,correspondences,iterations,keyframe_added,"
        "correction_m,correction_deg,message\n";
    char row[512];
    for (const ScanRecord& r : odometry.records()) {
      std::snprintf(row, sizeof(row), "%d,%lld,%s,%.3f,%.3f,%.3f,%.3f,%.3f,%zu,%zu,%d,%.6g,%.6g,%.4f,%zu,%d,%d,%.4f,%.4f,",
                    r.index, static_cast<long long>(r.stamp), to_string(r.status), r.time.total_ms, r.time.deskew_ms,
                    r.time.preprocess_ms, r.time.alignment_ms, r.time.submap_ms, r.input_points,
                    r.preprocessed_points, r.submap_keyframes, r.lambda_min_tt, r.degeneracy_m3, r.spaciousness_m,
                    r.correspondences, r.gicp_iterations, r.keyframe_added ? 1 : 0, r.correction_m,
                    r.correction_deg);
      std::string message = r.message;
      for (char& c : message)
        if (c == ',' || c == '\n') c = ';';
      csv += row + message + "\n";
    }
    sim::write_file(tmp / "scans.csv", csv);
    sim::write_file(tmp / "metrics.json", m.dump(2) + "\n");
  }
  staged.commit();  // an older run is replaced only when forced, and never lost
  return m;
}

}  // namespace kf::reports
