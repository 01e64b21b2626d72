#include "kf/reports/report.hpp"

#include <embree3/rtcore_config.h>
#include <mujoco/mujoco.h>
#include <pcl/pcl_config.h>
#include <unistd.h>

#include <Eigen/Core>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "kf/io/output.hpp"
#include "kf/reports/comparison.hpp"
#include "report_parts.hpp"

// build facts, from CMake (reports/CMakeLists.txt); defaults for a build that does not set them
#ifndef KF_GIT_COMMIT
#define KF_GIT_COMMIT "unknown"
#endif
#ifndef KF_GIT_DIRTY
#define KF_GIT_DIRTY "unknown"
#endif
#ifndef KF_BUILD_TYPE
#define KF_BUILD_TYPE "unknown"
#endif
#ifndef KF_CXX_COMPILER
#define KF_CXX_COMPILER "unknown"
#endif
#ifndef KF_CXX_FLAGS
#define KF_CXX_FLAGS "unknown"
#endif
#ifndef KF_MESA_VERSION
#define KF_MESA_VERSION "unknown"
#endif
#ifndef KF_YAML_CPP_VERSION
#define KF_YAML_CPP_VERSION "unknown"
#endif

namespace kf::reports {
namespace fs = std::filesystem;
namespace {

using namespace report_parts;

// a run of `kfsim run --bag` (metrics.json's input block says so)
bool is_bag_run(const io::RunMetrics& m) { return m.input && text_at(*m.input, "/kind") == "bag"; }

// what a bag run read: scans, IMU samples, ground truth, extrinsic
std::string bag_input_summary(const io::RunMetrics& m) {
  const nlohmann::json& in = *m.input;
  const std::string truth = text_at(in, "/ground_truth_poses", "0");
  return text_at(in, "/scans") + " scans on " + text_at(in, "/topics/points") + ", " +
         text_at(in, "/imu_samples") + " IMU samples on " + text_at(in, "/topics/imu") + ", " +
         (truth == "0" ? std::string("no ground truth") : truth + " ground-truth poses on " +
                                                             text_at(in, "/topics/truth")) +
         ", extrinsic from " + text_at(in, "/extrinsic_source");
}

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0) {
      const std::size_t colon = line.find(':');
      if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
    }
  return "unknown (/proc/cpuinfo has no model name)";
}

std::string escape_cell(std::string s) {
  for (char& c : s)
    if (c == '|' || c == '\n') c = c == '|' ? '/' : ' ';
  return s;
}

// how far the vehicle drove, and whether it finished, got stuck or left the route
std::string vehicle_summary(const std::optional<io::VehicleMetrics>& v) {
  if (!v) return "n/a m driven, n/a % of the route";
  return format("%.1f", v->distance_m) + " m driven, " + format("%.0f", 100.0 * v->route_fraction) +
         " % of the route" + (v->finished ? ", route finished" : "") + (v->stuck ? ", **stuck**" : "") +
         (v->off_route ? ", **off route**" : "");
}

// the title, the failures (first, in bold), and what was run: the scenario and vehicle, or the bag
std::string md_summary(const RunData& run, const std::string& name) {
  const io::RunMetrics& m = run.metrics;
  const nlohmann::json& scenario = run.scenario;
  std::string md = "# kfsim run report: " + name + "\n\n";
  if (!run.failures.empty()) {
    md += "> **FAILURES (" + std::to_string(run.failures.size()) + "): this run did not go as it should.**\n>\n";
    for (const std::string& f : run.failures) md += "> - **" + f + "**\n";
    md += "\n";
  } else {
    md += "No failures: the vehicle stayed on its route, every strategy processed every scan and moved with it.\n\n";
  }
  const std::string runs = std::to_string(run.strategies.size()) + " strategies on the same scans; " +
                           format("%.1f", m.wall_seconds) + " s wall time.\n\n";
  if (is_bag_run(m)) {
    // a recorded bag: no scenario or vehicle, what was read instead
    md += "Input: bag **" + escape_cell(text_at(*m.input, "/bag")) + "**: " + bag_input_summary(m) + "; " + runs;
  } else {
    md += "Scenario **" + name + "**: " + text_at(scenario, "/scene/type") + " scene, " +
          text_at(scenario, "/lidar/model") + " " + text_at(scenario, "/lidar/columns") + "x" +
          text_at(scenario, "/lidar/rate_hz") + " Hz, " + cell(scenario, "/duration", "%.1f") +
          " s simulated, seed " + text_at(scenario, "/seed") + ". Vehicle: " + vehicle_summary(m.vehicle) + "; " + runs;
  }
  return md;
}

// a timing column's mean (or p95) [ms], none when it was not timed
std::optional<double> time_of(const io::StrategyMetrics& m, const char* part, bool p95) {
  const io::TimeSummary* t = m.time(part);
  if (t == nullptr) return std::nullopt;
  return p95 ? t->p95 : t->mean;
}

// the end-to-end comparison, the time split and the scan and keyframe counts, one row per strategy
std::string md_tables(const RunData& run) {
  const io::RunMetrics& m = run.metrics;
  std::string md = "## End-to-end comparison\n\n" + comparison_table(m.strategies) + "\n";
  md += "Peak RSS " + format("%.0f", static_cast<double>(m.peak_rss_bytes) * 1e-6) +
        " MB (one process ran every strategy; keyframe bytes are per strategy).\n\n";
  md += "Time per scan and its split [ms, mean over processed scans]:\n\n"
        "| strategy | total | total p95 | deskew | preprocess | descriptor | submap | submap select | alignment | "
        "keyframe |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const StrategyData& d : run.strategies) {
    const io::StrategyMetrics& t = d.metrics;
    md += "| " + d.name + " | " + cell(time_of(t, "total", false), "%.2f") + " | " +
          cell(time_of(t, "total", true), "%.2f");
    for (const char* part : {"deskew", "preprocess", "descriptor", "submap", "submap_select", "alignment", "keyframe"})
      md += " | " + cell(time_of(t, part, false), "%.2f");
    md += " |\n";
  }
  md += "\nScans and keyframes:\n\n| strategy | scans | calibrating | not ok | aligned | degenerate | "
        "RPE KITTI 100-800 m [%] | RPE 10-50 m [deg/m] | keyframes added by reason |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  for (const StrategyData& d : run.strategies) {
    const io::StrategyMetrics& t = d.metrics;
    std::string reasons;
    for (const auto& [reason, count] : t.keyframes.reasons)
      reasons += (reasons.empty() ? "" : ", ") + reason + " " + std::to_string(count);
    const auto count = [](auto n) { return format("%.0f", static_cast<double>(n)); };
    md += "| " + d.name + " | " + count(t.scans) + " | " + count(t.scans_imu_calibrating) + " | " +
          count(t.scans_not_ok) + " | " + count(t.degenerate.scans_aligned) + " | " + count(t.degenerate.scans) +
          " (" + cell(t.degenerate.share, "%.0f", 100.0) + " %) | " +
          cell(t.rpe ? t.rpe->kitti.translation_percent : std::nullopt, "%.2f") + " | " +
          cell(t.rpe ? t.rpe->short_segments.rotation_deg_per_m : std::nullopt, "%.4f") +
          " | " + escape_cell(reasons.empty() ? "none" : reasons) + " |\n";
  }
  // does each strategy's descriptor tell how much two scans overlap (against the true voxel overlap)?
  std::string rho;
  for (const StrategyData& d : run.strategies)
    if (const auto& o = d.metrics.descriptor_overlap)
      rho += (rho.empty() ? "" : ", ") + d.name + " " + cell(o->spearman, "%.2f") + " (" +
             std::to_string(o->pairs) + " pairs of every " + std::to_string(o->every) + "th scan)";
  if (!rho.empty())
    md += "\nDescriptor against the true overlap (Spearman's rho between descriptor distance and the scans' voxel "
          "Jaccard overlap at their true poses; -1: closer descriptors wherever scans overlap more, 0: no relation): " +
          rho + ".\n";
  return md;
}

// the submap figure and its numbers per strategy: keyframes per submap, lambda_min, time per scan
std::string md_submaps(const RunData& run) {
  std::string md = "\n## Submaps over the run\n\n![keyframes per submap, lambda_min, time per scan](report_submap.png)\n\n";
  for (const StrategyData& d : run.strategies) {
    const Stat k = stat_of(on_aligned(d.scans, d.scans.submap_keyframes));
    const Stat l = stat_of(on_aligned(d.scans, d.scans.lambda_min_tt));
    const Stat t = stat_of(processed_total_ms(d.scans));
    if (!d.metrics.submap_keyframes.mean) {  // a keyframe-free map: no keyframes per submap
      md += "- **" + d.name + "** (" + d.metrics.submap.policy + " map, no keyframes): lambda_min per correspondence "
            "mean " + format("%.1f", l.mean) + " 1/m^2 (min " + format("%.1f", l.min) + "); " +
            format("%.2f", t.mean) + " ms per scan (p95 " + format("%.2f", t.p95) + ", max " + format("%.2f", t.max) +
            ").\n";
      continue;
    }
    md += "- **" + d.name + "** (" + d.metrics.keyframes.policy + " keyframes, " +
          d.metrics.submap.policy + " submaps): " + format("%.2f", k.mean) + " keyframes per submap (" +
          format("%.0f", k.min) + " to " + format("%.0f", k.max) + ") over " + std::to_string(k.n) +
          " aligned scans; lambda_min per correspondence mean " + format("%.1f", l.mean) + " 1/m^2 (min " +
          format("%.1f", l.min) + "); " + format("%.2f", t.mean) + " ms per scan (p95 " + format("%.2f", t.p95) +
          ", max " + format("%.2f", t.max) + ").\n";
  }
  return md;
}

// the first and the last finite value of @p v (NaN where there is none)
std::pair<double, double> finite_ends(const std::vector<double>& v) {
  double first = kNaN, last = kNaN;
  for (double x : v) {
    if (!std::isfinite(x)) continue;
    if (!std::isfinite(first)) first = x;
    last = x;
  }
  return {first, last};
}

// the memory figure: each strategy's map at the end and at its largest, the process's RSS at the start and end
std::string md_memory(const RunData& run) {
  std::string md = "\n## Memory over the run\n\n![map bytes per strategy, resident memory](report_memory.png)\n\n";
  bool any = false;
  for (const StrategyData& d : run.strategies) {
    const Stat m = stat_of(d.scans.map_mb);
    if (m.n == 0) continue;
    any = true;
    md += "- **" + d.name + "**: map " + format("%.1f", finite_ends(d.scans.map_mb).second) +
          " MB after the last scan (largest " + format("%.1f", m.max) + " MB).\n";
  }
  const Stat r = stat_of(run.memory.rss_mb);
  if (r.n > 0) {
    any = true;
    const auto [first, last] = finite_ends(run.memory.rss_mb);
    md += "- Resident memory of the process (all strategies in one process): " + format("%.0f", first) +
          " MB after the first scan, " + format("%.0f", last) + " MB after the last (largest " +
          format("%.0f", r.max) + " MB). One process per strategy (`kfsim run --only NAME`) gives each its own.\n";
  }
  if (!any) md += "Not recorded in this run (it predates scans.csv's map_bytes and memory.csv).\n";
  return md;
}

// the trajectory figure and each strategy's ATE, last error and path length
std::string md_trajectory(const RunData& run) {
  std::string md = "\n## Trajectory\n\n![trajectory from above](report_trajectory.png)\n\n";
  for (const StrategyData& d : run.strategies) {
    const Stat e = stat_of(d.scans.position_error_m);
    double final_error = kNaN;
    for (double v : d.scans.position_error_m)
      if (std::isfinite(v)) final_error = v;
    const std::optional<io::AteBlock>& ate = d.metrics.ate;
    const auto ate_cell = [&](double io::AteMetrics::*field, bool se3) {
      return ate ? format("%.3f", (se3 ? ate->se3_aligned : ate->position_yaw_aligned).*field) : "n/a";
    };
    md += "- **" + d.name + "**: ATE 4-DoF " + ate_cell(&io::AteMetrics::rmse_m, false) + " m rms (max " +
          ate_cell(&io::AteMetrics::max_m, false) + " m), SE(3) " + ate_cell(&io::AteMetrics::rmse_m, true) +
          " m; error at the last pose " + format("%.3f", final_error) + " m; estimated path " +
          format("%.1f", d.metrics.estimate_path_length_m) + " m of " + cell(d.metrics.path_length_m, "%.1f") + " m" +
          (e.n == 0 ? " (no error samples)" : "") +
          ".\n";
  }
  return md;
}

// the error figure and each strategy's degenerate stretches with the error inside and outside them
std::string md_error(const RunData& run) {
  std::string md = "\n## Position error along the run\n\n![position error, degenerate scans shaded](report_error.png)\n\n";
  for (const StrategyData& d : run.strategies) {
    const std::vector<Interval> stretches = degenerate_stretches(d.scans);
    double seconds = 0.0;
    for (const Interval& iv : stretches) seconds += iv.end - iv.begin;
    std::vector<double> inside, outside;
    for (std::size_t i = 0; i < d.scans.position_error_m.size(); ++i)
      (d.scans.degenerate[i] ? inside : outside).push_back(d.scans.position_error_m[i]);
    md += "- **" + d.name + "**: " + std::to_string(stretches.size()) + " degenerate stretches, " +
          format("%.1f", seconds) + " s in all; mean position error " + format("%.3f", stat_of(inside).mean) +
          " m on degenerate scans, " + format("%.3f", stat_of(outside).mean) + " m on the others; largest " +
          format("%.3f", stat_of(d.scans.position_error_m).max) + " m.\n";
  }
  return md;
}

// the snapshots, each with what its map is
std::string md_snapshots(const RunData& run, const std::vector<std::vector<Snapshot>>& snapshots) {
  std::string md = "\n## Snapshots\n\nRendered off-screen (OSMesa): ground truth black, the strategy's estimate "
                   "orange (aligned by position + yaw), its keyframes as small axes, the map coloured by height.\n\n";
  for (std::size_t i = 0; i < run.strategies.size(); ++i)
    for (const Snapshot& s : snapshots[i])
      md += "**" + run.strategies[i].name + "** (" + s.caption + ")\n\n![" + run.strategies[i].name + " snapshot](" +
            s.file + ")\n\n";
  return md;
}

// what made the run: input, code, build, machine, libraries, content hash
std::string md_manifest(const RunData& run, const ReportOptions& options, const std::string& name) {
  const io::RunMetrics& m = run.metrics;
  const nlohmann::json& scenario = run.scenario;
  const int threads = options.threads > 0 ? options.threads : scenario.value("threads", 0);
  const std::string commit = options.git_commit.empty()
                                 ? std::string(KF_GIT_COMMIT) + " (read when the build was configured; tree " +
                                       KF_GIT_DIRTY + ")"
                                 : options.git_commit;
  std::string md = "## Manifest\n\n| | |\n|---|---|\n";
  if (is_bag_run(m)) {
    md += "| input | bag " + escape_cell(text_at(*m.input, "/bag")) + ": " + escape_cell(bag_input_summary(m)) + " |\n";
    md += "| strategies from | " + escape_cell(text_at(*m.input, "/strategies_from")) + " |\n";
  } else {
    md += "| scenario | " + escape_cell(name) + ": " + text_at(scenario, "/scene/type") + ", " +
          text_at(scenario, "/lidar/model") + " " + text_at(scenario, "/lidar/columns") + "x" +
          text_at(scenario, "/lidar/rate_hz") + ", " + cell(scenario, "/duration", "%.1f") +
          " s (full scenario in metrics.json) |\n";
    md += "| seed | " + text_at(scenario, "/seed") + " |\n";
  }
  md += "| run format | " + m.format + " |\n";
  md += "| git commit | " + escape_cell(commit) + " |\n";
  md += "| build | " + std::string(KF_BUILD_TYPE) + ", " + KF_CXX_COMPILER + ", flags `" + KF_CXX_FLAGS + "` |\n";
  md += "| CPU | " + escape_cell(cpu_model()) + ", " + std::to_string(std::thread::hardware_concurrency()) +
        " hardware threads |\n";
  md += "| LiDAR threads | " +
        (threads > 0 ? std::to_string(threads) : "all hardware threads (" +
                                                      std::to_string(std::thread::hardware_concurrency()) + ")") +
        "; odometry: one thread per strategy, strategies one after another |\n";
  md += "| libraries | Embree " RTC_VERSION_STRING ", MuJoCo " + std::string(mj_versionString()) +
        ", PCL " PCL_VERSION_PRETTY ", Eigen " + std::to_string(EIGEN_WORLD_VERSION) + "." +
        std::to_string(EIGEN_MAJOR_VERSION) + "." + std::to_string(EIGEN_MINOR_VERSION) + ", nlohmann_json " +
        std::to_string(NLOHMANN_JSON_VERSION_MAJOR) + "." + std::to_string(NLOHMANN_JSON_VERSION_MINOR) + "." +
        std::to_string(NLOHMANN_JSON_VERSION_PATCH) + ", yaml-cpp " KF_YAML_CPP_VERSION ", Mesa (OSMesa) "
        KF_MESA_VERSION " |\n";
  // kfsim run simulates in memory: only `kfsim simulate` hashes the scans it writes (manifest.json)
  md += "| content hash of the simulated scans | not computed |\n";
  return md;
}

}  // namespace

void write_report(const fs::path& run_dir, const ReportOptions& options, const fs::path& out_dir) {
  // every input first: a missing or broken file is named before anything is written
  const RunData run = read_run(run_dir);

  // the figures, then the snapshots (they frame the trajectories' box)
  const ReportFiles files(out_dir.empty() ? run_dir : out_dir);
  PlotOptions plot;
  plot.width = options.plot_width;
  plot.height = options.plot_height;
  plot.gnuplot = options.gnuplot;
  draw_submap_figure(run, plot, files);
  draw_memory_figure(run, plot, files);
  const Eigen::AlignedBox2d xy_box = draw_trajectory_figure(run, plot, files);
  draw_error_figure(run, plot, files);
  std::vector<std::vector<Snapshot>> snapshots(run.strategies.size());
  if (options.snapshots) snapshots = draw_snapshots(run_dir, run, options, xy_box, files);

  // report.md last, the figures' numbers in words
  const std::string name = text_at(run.scenario, "/name", run_dir.filename().string());
  std::string md = md_summary(run, name) + md_tables(run) + md_submaps(run) + md_memory(run) + md_trajectory(run) +
                   md_error(run);
  if (options.snapshots) md += md_snapshots(run, snapshots);
  md += md_manifest(run, options, name);
  io::write_file(files.path("report.md"), md);
}

void update_report(const fs::path& run_dir, const ReportOptions& options) {
  // the whole run folder staged (its files linked, not copied) and swapped in once the report is complete
  io::StagedOutput staged(run_dir, true, io::OutputKind::Folder, "run");
  staged.start_from_target();
  write_report(staged.target(), options, staged.staging());
  staged.commit();
}

}  // namespace kf::reports
