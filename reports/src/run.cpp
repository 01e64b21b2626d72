#include "kf/reports/run.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <sstream>

#include "kf/core/metrics.hpp"
#include "kf/core/odometry.hpp"
#include "kf/io/bag.hpp"
#include "kf/io/descriptor_file.hpp"
#include "kf/reports/report.hpp"
#include "kf/sim/dataset.hpp"
#include "kf/io/output.hpp"
#include "kf/sim/simulation.hpp"

namespace kf::reports {
namespace fs = std::filesystem;
namespace {

// an estimate whose path is shorter than this share of the true path (over at least kFrozenMinPath) is frozen
constexpr double kFrozenPathRatio = 0.5;
constexpr double kFrozenMinPathM = 1.0;

nlohmann::json to_json(const TimeStats& s) {
  return {{"count", s.count}, {"mean", s.mean}, {"median", s.median}, {"p95", s.p95}, {"max", s.max}};
}

nlohmann::json to_json(const AteResult& a) {
  return {{"matched", a.num_matched},
          {"rmse_m", a.rmse_m},
          {"mean_m", a.mean_m},
          {"median_m", a.median_m},
          {"max_m", a.max_m},
          {"rotation_rmse_deg", a.rotation_rmse_deg},
          {"tilt_rmse_deg", a.tilt_rmse_deg},
          {"tilt_max_deg", a.tilt_max_deg}};
}

// no segment means no number: null, never 0
nlohmann::json or_null(std::size_t segments, double value) { return segments > 0 ? nlohmann::json(value) : nullptr; }

nlohmann::json to_json(const RpeResult& r) {
  nlohmann::json lengths = nlohmann::json::array();
  for (const auto& l : r.per_length)
    lengths.push_back({{"length_m", l.length_m},
                       {"segments", l.num_segments},
                       {"translation_percent", or_null(l.num_segments, l.translation_percent)},
                       {"rotation_deg_per_m", or_null(l.num_segments, l.rotation_deg_per_m)}});
  return {{"segments", r.num_segments},
          {"translation_percent", or_null(r.num_segments, r.translation_percent)},
          {"rotation_deg_per_m", or_null(r.num_segments, r.rotation_deg_per_m)},
          {"per_length", lengths}};
}

// a mean over the scans that were aligned, with the count of those that were not beside it
nlohmann::json scan_mean(double sum, int used, int not_ok) {
  return {{"mean", used > 0 ? nlohmann::json(sum / used) : nlohmann::json(nullptr)},
          {"scans", used},
          {"scans_not_ok", not_ok}};
}

void write_trajectory(const fs::path& dir, const std::string& stem, const std::vector<StampedPose>& poses) {
  std::string error;
  if (!write_tum_file((dir / (stem + "_tum.txt")).string(), poses, &error) ||
      !write_kitti_file((dir / (stem + "_kitti.txt")).string(), poses, &error))
    throw std::runtime_error(error);
}

double path_length(const std::vector<StampedPose>& poses) {
  double length = 0.0;
  for (std::size_t i = 1; i < poses.size(); ++i)
    length += (poses[i].T.translation() - poses[i - 1].T.translation()).norm();
  return length;
}

// the ground truth at the estimate's stamps (the odometry drops scans it cannot process)
std::vector<StampedPose> at_stamps(const std::vector<StampedPose>& ground_truth,
                                   const std::vector<StampedPose>& estimate) {
  std::vector<StampedPose> out;
  for (const auto& [i_est, i_gt] : associate_by_time(estimate, ground_truth)) out.push_back(ground_truth[i_gt]);
  return out;
}

}  // namespace

std::size_t peak_rss_bytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<std::size_t>(usage.ru_maxrss) * 1024;  // Linux reports KiB
}

// ---------------------------------------------------------------------------------------------------------------
// scoring

RunScore score_run(const Odometry& odometry, const std::vector<StampedPose>& ground_truth) {
  RunScore score;
  const std::vector<StampedPose>& estimate = odometry.trajectory();
  const std::vector<ScanRecord>& records = odometry.records();

  // ate three ways: SE(3)-aligned, position + yaw aligned (4-DoF), and with only the first poses coinciding;
  // rpe over the KITTI lengths and short segments; none of them without ground truth
  const bool has_truth = !ground_truth.empty();
  AteConfig se3, four_dof, none;
  four_dof.alignment = AteAlignment::kPositionYaw;
  none.alignment = AteAlignment::kNone;
  AteResult ate, ate_4dof, ate_origin;
  RpeResult rpe_kitti, rpe_short;
  if (has_truth) {
    ate = absolute_trajectory_error(estimate, ground_truth, se3);
    ate_4dof = absolute_trajectory_error(estimate, ground_truth, four_dof, &score.pose_errors);
    std::vector<StampedPose> ground_truth_at_origin = ground_truth;
    if (!estimate.empty()) {
      const std::vector<StampedPose> gt_matched = at_stamps(ground_truth, estimate);
      if (!gt_matched.empty()) {
        const Iso3d T_est_gt = estimate.front().T * gt_matched.front().T.inverse();
        for (StampedPose& p : ground_truth_at_origin) p.T = T_est_gt * p.T;
      }
    }
    ate_origin = absolute_trajectory_error(estimate, ground_truth_at_origin, none);
    rpe_kitti = relative_pose_error(estimate, ground_truth, RpeConfig{});
    rpe_short = relative_pose_error(estimate, ground_truth, RpeConfig::short_segments());
  }

  // per-scan statistics; means are over aligned scans (not the first keyframe), with the others counted; the
  // time split is every column of the record in ms
  std::vector<std::pair<const ScanColumn*, std::vector<double>>> times_ms;
  for (const ScanColumn& c : scan_record_columns())
    if (std::string_view(c.unit) == "ms") times_ms.push_back({&c, {}});
  std::map<std::string, int> statuses, stop_reasons, keyframe_reasons;
  double lambda_sum = 0.0, submap_sum = 0.0;
  std::size_t evaluations = 0, pruned = 0;
  int aligned = 0, not_ok = 0, calibrating = 0, degenerate = 0;
  for (const ScanRecord& r : records) {
    ++statuses[to_string(r.status)];
    if (r.status == ScanStatus::kImuCalibrating) {
      ++calibrating;
      continue;
    }
    for (auto& [column, values] : times_ms) values.push_back(std::get<double>(column->get(r)));
    if (r.keyframe_added) ++keyframe_reasons[r.keyframe_reason];
    if (!r.submap_stop_reason.empty()) ++stop_reasons[r.submap_stop_reason];
    evaluations += r.submap_evaluations;
    pruned += r.submap_evaluations_pruned;
    if (!r.ok()) {
      ++not_ok;
      continue;
    }
    if (r.correspondences == 0) continue;  // the first keyframe: nothing to align against
    lambda_sum += r.lambda_min_tt;
    submap_sum += r.submap_keyframes;
    degenerate += r.degenerate ? 1 : 0;
    ++aligned;
  }
  score.scans_not_ok = not_ok;
  score.scans_calibrating = calibrating;
  score.scans_degenerate = degenerate;
  score.scans_aligned = aligned;

  // a frozen estimate: it barely moved while the vehicle drove
  const double gt_path = has_truth ? path_length(at_stamps(ground_truth, estimate)) : 0.0;
  const double est_path = path_length(estimate);
  score.frozen = has_truth && gt_path > kFrozenMinPathM && est_path < kFrozenPathRatio * gt_path;

  nlohmann::json& m = score.metrics;
  m["scans"] = records.size();
  m["status_counts"] = statuses;
  m["scans_not_ok"] = not_ok;
  m["scans_imu_calibrating"] = calibrating;
  m["path_length_m"] = has_truth ? nlohmann::json(path_length(ground_truth)) : nlohmann::json(nullptr);
  m["estimate_path_length_m"] = est_path;
  m["estimate_frozen"] = score.frozen;
  m["ate"] = nullptr;
  m["rpe"] = nullptr;
  if (has_truth) {
    m["ate"] = {{"se3_aligned", to_json(ate)}, {"position_yaw_aligned", to_json(ate_4dof)},
                {"origin_aligned", to_json(ate_origin)}};
    m["rpe"] = {{"kitti", to_json(rpe_kitti)}, {"short", to_json(rpe_short)}};
  }
  nlohmann::json policy_figures = nlohmann::json::object();
  for (const auto& [name, value] : odometry.keyframe_policy().figures()) policy_figures[name] = value;
  m["odometry_map_bytes"] = odometry.map_bytes();  // the odometry's own map, apart from the simulator's memory
  m["keyframes"] = {{"count", odometry.keyframes().size()},
                    {"bytes", odometry.keyframe_bytes()},
                    {"policy", odometry.keyframe_policy().name()},
                    {"reasons", keyframe_reasons},
                    {"policy_figures", policy_figures}};
  m["submap"] = {{"policy", odometry.submap_policy().name()},
                 {"stop_reasons", stop_reasons},
                 {"evaluations", evaluations},
                 {"evaluations_pruned", pruned},
                 {"pruned_share", evaluations + pruned > 0
                                      ? nlohmann::json(static_cast<double>(pruned) / (evaluations + pruned))
                                      : nlohmann::json(nullptr)}};
  // each timing column by its name without "_ms"
  m["time_ms"] = nlohmann::json::object();
  for (const auto& [column, values] : times_ms) {
    const std::string_view name(column->name);
    m["time_ms"][std::string(name.substr(0, name.size() - 3))] = to_json(time_stats(values));
  }
  m["submap_keyframes"] = scan_mean(submap_sum, aligned, not_ok);
  m["lambda_min_tt_per_correspondence"] = scan_mean(lambda_sum, aligned, not_ok);
  m["degenerate"] = {{"scans", degenerate},
                     {"share", aligned > 0 ? nlohmann::json(static_cast<double>(degenerate) / aligned)
                                           : nlohmann::json(nullptr)},
                     {"scans_aligned", aligned},
                     {"scans_not_ok", not_ok},
                     {"flag_lambda", odometry.config().degeneracy.flag_lambda}};
  return score;
}

io::DescriptorFile run_descriptors(const Odometry& odometry) {
  // one row per estimated pose, in trajectory order (the summarizer pairs them with estimate_tum.txt); a scan's
  // bytes are its returns as float32 x y z, as the summarizer counts dataset scans
  io::DescriptorFile file;
  for (const ScanRecord& r : odometry.records()) {
    if (r.descriptor.empty()) continue;
    file.append(r.stamp, 12u * r.valid_points, r.descriptor);
  }
  return file;
}

std::string scans_csv(const Odometry& odometry, const std::vector<PoseErrorSample>& pose_errors) {
  // pose errors (4-DoF aligned) by stamp
  std::map<TimeNs, PoseErrorSample> error_at;
  for (const PoseErrorSample& e : pose_errors) error_at[e.t] = e;
  // the header: the record's columns, then the errors against ground truth
  const std::span<const ScanColumn> columns = scan_record_columns();
  std::string csv;
  for (const ScanColumn& c : columns) csv += std::string(c.name) + ",";
  csv += "position_error_m,tilt_error_deg\n";
  // one row per record; a text cell never holds the separator or a line break
  for (const ScanRecord& r : odometry.records()) {
    for (const ScanColumn& c : columns) {
      std::string cell = c.text(r);
      for (char& ch : cell)
        if (ch == ',' || ch == '\n') ch = ';';
      csv += cell + ",";
    }
    const auto e = error_at.find(r.stamp);
    if (e != error_at.end() && r.status != ScanStatus::kNonIncreasingStamp) {
      char buf[64];
      std::snprintf(buf, sizeof(buf), "%.4f,%.4f", e->second.position_m, e->second.tilt_deg);
      csv += buf;
    } else {
      csv += ",";
    }
    csv += "\n";
  }
  return csv;
}

// ---------------------------------------------------------------------------------------------------------------
// the experiment

namespace {

// one comparison row, from a strategy's metrics; "n/a" for a figure without data
std::string table_cell(const nlohmann::json& value, const char* format, double scale = 1.0) {
  if (value.is_null()) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, value.get<double>() * scale);
  return buf;
}

struct Column {
  const char* title;
  const char* pointer;  // JSON pointer into a strategy's metrics
  const char* format;
  double scale;
};

const std::vector<Column>& comparison_columns() {
  static const std::vector<Column> columns = {
      {"keyframes", "/keyframes/count", "%.0f", 1.0},
      {"keyframe MB", "/keyframes/bytes", "%.2f", 1e-6},
      {"ATE 4-DoF [m]", "/ate/position_yaw_aligned/rmse_m", "%.3f", 1.0},
      {"ATE SE(3) [m]", "/ate/se3_aligned/rmse_m", "%.3f", 1.0},
      {"tilt rms [deg]", "/ate/position_yaw_aligned/tilt_rmse_deg", "%.2f", 1.0},
      {"RPE 10-50 m [%]", "/rpe/short/translation_percent", "%.2f", 1.0},
      {"keyframes/submap", "/submap_keyframes/mean", "%.2f", 1.0},
      {"lambda_min [1/m^2]", "/lambda_min_tt_per_correspondence/mean", "%.1f", 1.0},
      {"ms/scan", "/time_ms/total/mean", "%.1f", 1.0},
      {"ms/scan p95", "/time_ms/total/p95", "%.1f", 1.0},
      {"submap ms", "/time_ms/submap/mean", "%.2f", 1.0},
      {"align ms", "/time_ms/alignment/mean", "%.1f", 1.0},
      {"not ok", "/scans_not_ok", "%.0f", 1.0},
      {"degenerate", "/degenerate/scans", "%.0f", 1.0},
  };
  return columns;
}

}  // namespace

std::string comparison_table(const nlohmann::json& strategies) {
  // appended piece by piece (GCC 12 warns falsely about chains of operator+ on strings)
  std::string md = "| strategy | keyframe policy | submap policy |", rule = "|---|---|---|";
  for (const Column& c : comparison_columns()) {
    md.append(" ").append(c.title).append(" |");
    rule.append("---|");
  }
  md.append("\n").append(rule).append("\n");
  for (const auto& s : strategies) {
    const nlohmann::json& m = s["metrics"];
    md.append("| ").append(s["name"].get<std::string>());
    md.append(" | ").append(m["keyframes"]["policy"].get<std::string>());
    md.append(" | ").append(m["submap"]["policy"].get<std::string>()).append(" |");
    for (const Column& c : comparison_columns()) {
      const nlohmann::json::json_pointer ptr(c.pointer);
      md.append(" ").append(m.contains(ptr) ? table_cell(m[ptr], c.format, c.scale) : "n/a").append(" |");
    }
    md.append("\n");
  }
  return md;
}

StrategyRun::StrategyRun(std::vector<sim::Strategy> strategies) : strategies_(std::move(strategies)) {
  for (const sim::Strategy& s : strategies_) odometries_.push_back(std::make_unique<Odometry>(s.odometry));
}

void StrategyRun::add_scan(const OdometryScan& scan, std::span<const ImuSample> imu) {
  for (auto& odometry : odometries_) odometry->register_scan(scan, imu);
}

nlohmann::json StrategyRun::write(const fs::path& out, bool force, nlohmann::json m,
                                  const ReportOptions* report) const {
  // score each strategy against ground truth; what went wrong, in words (empty: nothing)
  if (!m.contains("failures")) m["failures"] = nlohmann::json::array();
  nlohmann::json& failures = m["failures"];
  std::vector<RunScore> scores;
  nlohmann::json per_strategy = nlohmann::json::array();
  for (std::size_t i = 0; i < strategies_.size(); ++i) {
    scores.push_back(score_run(*odometries_[i], ground_truth_));
    const RunScore& score = scores.back();
    const std::string& name = strategies_[i].name;
    if (score.scans_not_ok > 0) failures.push_back(name + ": " + std::to_string(score.scans_not_ok) + " scans not ok");
    if (score.frozen) failures.push_back(name + ": estimate frozen: it moved less than half the true path");
    if (odometries_[i]->trajectory().empty()) failures.push_back(name + ": no estimate: every scan was dropped");
    per_strategy.push_back({{"name", name}, {"metrics", score.metrics}});
  }
  m["strategies"] = per_strategy;
  m["path_length_m"] = ground_truth_.empty() ? nlohmann::json(nullptr) : nlohmann::json(path_length(ground_truth_));
  // one process runs every strategy: its peak RSS covers all of them (keyframe bytes are per strategy, exact)
  m["peak_rss_bytes"] = peak_rss_bytes();

  // write everything under DIR.partial-PID (metrics.json last), then swap it into place:
  //   DIR/groundtruth_{tum,kitti}.txt, DIR/comparison.md, DIR/<strategy>/{estimate_*, scans.csv, metrics.json}
  io::StagedOutput staged(out, force, io::OutputKind::Folder, "run");
  const fs::path& tmp = staged.staging();
  if (!ground_truth_.empty()) write_trajectory(tmp, "groundtruth", ground_truth_);
  for (std::size_t i = 0; i < strategies_.size(); ++i) {
    const fs::path dir = tmp / strategies_[i].name;
    fs::create_directories(dir);
    write_trajectory(dir, "estimate", odometries_[i]->trajectory());
    io::write_file(dir / "scans.csv", scans_csv(*odometries_[i], scores[i].pose_errors));
    io::write_descriptors(dir / io::kDescriptorFileName, run_descriptors(*odometries_[i]));
    io::write_file(dir / "metrics.json", scores[i].metrics.dump(2) + "\n");
  }
  io::write_file(tmp / "comparison.md", comparison_table(per_strategy));
  io::write_file(tmp / "metrics.json", m.dump(2) + "\n");
  // report.md with its figures and snapshots, from the files just written (it needs ground truth)
  if (report != nullptr && !ground_truth_.empty()) write_report(tmp, *report);
  staged.commit();  // an older run is replaced only when forced, and never lost
  return m;
}

nlohmann::json run_experiment(const sim::Scenario& scenario, const fs::path& out, bool force, int threads) {
  sim::check_output_dir(out, force, "run");

  // every strategy's odometry sees what the robot would: scans, the imu and the extrinsic calibration
  std::vector<sim::Strategy> strategies = sim::run_strategies(scenario);
  for (sim::Strategy& s : strategies) s.odometry = sim::odometry_config(scenario, s.odometry);
  // a drive that ends inside the odometry's IMU calibration window leaves no scan to estimate: refuse it
  const double scan_period_s = 1.0 / scenario.lidar.rate_hz;
  for (const sim::Strategy& s : strategies)
    if (s.odometry.use_imu && s.odometry.imu_calibration_s > 0.0 &&
        scenario.duration < s.odometry.imu_calibration_s + 2.0 * scan_period_s) {
      std::ostringstream msg;
      msg << "scenario '" << scenario.name << "': duration " << scenario.duration << " s leaves strategy '" << s.name
          << "' no scan to estimate: it calibrates its IMU over the first " << s.odometry.imu_calibration_s
          << " s (odometry.imu_calibration) and needs two scans after that (" << 2.0 * scan_period_s
          << " s at lidar.rate_hz " << scenario.lidar.rate_hz << "); make duration at least "
          << s.odometry.imu_calibration_s + 2.0 * scan_period_s << " s";
      throw sim::ConfigError(msg.str());
    }
  StrategyRun run(std::move(strategies));

  // simulate once; every strategy estimates scan by scan on the same scans; keep the ground truth at the stamps
  // as a bag or pose file carries it (rotation through its quaternion: a run on the simulation's bag is scored
  // against bit-identical poses)
  const scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
  const sim::SimulationSummary sim_summary =
      sim::run_simulation(scenario, scene, threads, [&](const sim::SimulationStep& step) {
        run.add_scan(sim::to_odometry_scan(step.scan), step.imu);
        run.add_truth(StampedPose{step.scan.stamp, io::as_written_to_bag(step.T_world_sensor)});
      });

  // what the simulation adds to metrics.json: the scenario, the vehicle, its failure
  const sim::VehicleStatus& v = sim_summary.vehicle;
  nlohmann::json m;
  m["format"] = "kfsim-run-3";
  m["scenario"] = sim::to_json(scenario);
  m["vehicle"] = {{"finished", v.finished},
                  {"route_fraction", v.route_fraction},
                  {"off_route", v.off_route},
                  {"stuck", v.stuck},
                  {"max_cross_track_m", v.max_cross_track},
                  {"distance_m", v.distance},
                  {"message", v.message}};
  m["failures"] = nlohmann::json::array();
  if (v.off_route || v.stuck)
    m["failures"].push_back(std::string("vehicle ") + (v.stuck ? "stuck" : "off route") + ": " + v.message);
  m["wall_seconds"] = sim_summary.wall_seconds;
  ReportOptions report;
  report.threads = threads;
  return run.write(out, force, m, &report);
}

int run_exit_code(const nlohmann::json& metrics) {
  const nlohmann::json& vehicle = metrics["vehicle"];
  if (vehicle["off_route"].get<bool>() || vehicle["stuck"].get<bool>()) return 3;
  return metrics["failures"].empty() ? 0 : 4;
}

}  // namespace kf::reports
