// kfsim: one program, one subcommand per stage.
//   kfsim simulate [SCENARIO.yaml] [--out DIR] [--bag FILE.bag|.mcap] [--force] [--threads N]   a dataset, a bag
//   kfsim run      [SCENARIO.yaml] --out DIR [--force] [--threads N]   simulate, run the odometry, score it
//   kfsim run      [SCENARIO.yaml] --bag FILE.bag|.mcap --out DIR [--topics ..] [--extrinsic ..]   the same on a bag
//   kfsim scene    [SCENARIO.yaml] --out FILE.ply [--force]            export the scene's triangles and route
//   kfsim config   [SCENARIO.yaml]                                     print the resolved scenario as JSON
//   kfsim render   RUN_OR_DATASET --out FILE.png [--view top|oblique] [--size WxH] ...   off-screen map snapshot
//   kfsim score    DATASET_OR_BAG --estimate FILE --out DIR [--format ..] [--frame ..]   score another system
//   kfsim check    RUN --baseline FILE.json [--update | --junit FILE.xml --history FILE.jsonl]   against a baseline
//   kfsim summarize --in DIR (--keyframes K | --budget SIZE) --out OUT  summary map of a dataset or run folder
//   kfsim report   RUN_DIR [--no-snapshots]                            (re)write RUN_DIR/report.md and its figures
//   kfsim report   --history FILE.jsonl --out DIR [--force]            trend of the checked metrics over commits
//   kfsim sweep    SWEEP.yaml --out DIR [--local -j N | --slurm [--wait]] [--yes] [--max-runs N]   a grid of runs
//   kfsim sweep collect DIR                                             statistics over seeds: sweep.json, report.md
//   kfsim train-descriptor CONFIG.yaml --out DIR [--force]             train the learned descriptor on simulated scans
// Without a scenario file the built-in default scenario is used.

#include <CLI/CLI.hpp>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <optional>
#include <sstream>
#include <vector>

#include "kf/core/summarizer.hpp"
#include "kf/reports/bag_run.hpp"
#include "kf/reports/check.hpp"
#include "kf/reports/history.hpp"
#include "kf/reports/map_source.hpp"
#include "kf/reports/render.hpp"
#include "kf/reports/report.hpp"
#include "kf/reports/run.hpp"
#include "kf/reports/score.hpp"
#include "kf/io/scan_folder.hpp"
#include "kf/reports/summarize.hpp"
#include "kf/reports/sweep.hpp"
#include "kf/sim/bag_writer.hpp"
#include "kf/reports/train_descriptor.hpp"
#include "kf/sim/dataset.hpp"
#include "kf/io/output.hpp"
#include "kf/sim/scenario.hpp"
#include "kf/sim/simulation.hpp"
#include "kf/sim/vehicle.hpp"

namespace fs = std::filesystem;
using namespace kf;

namespace {

/// One line that redraws itself on a terminal; silent otherwise.
class ProgressBar {
 public:
  ProgressBar() : tty_(::isatty(STDERR_FILENO) != 0) {}
  void update(int done, int total, double sim_s, double wall_s) {
    if (!tty_ || total <= 0) return;
    constexpr int kWidth = 30;
    const int filled = done * kWidth / total;
    const double speed = wall_s > 0 ? sim_s / wall_s : 0.0;
    const double eta = speed > 0 ? (total - done) * (sim_s / std::max(done, 1)) / speed : 0.0;
    std::fprintf(stderr, "\r[%s%s] %d/%d scans  %.1fx real time  ETA %.0f s ", std::string(filled, '#').c_str(),
                 std::string(kWidth - filled, ' ').c_str(), done, total, speed, eta);
    if (done == total) std::fprintf(stderr, "\n");
  }

 private:
  bool tty_;
};

/// One name table (registry.hpp) for --help: the key, then per entry its name, description and options (wrapped
/// at 118 columns).
template <class Table> std::string choices_help(const std::string& key, const Table& table) {
  constexpr std::size_t kColumn = 18, kWidth = 118;
  const std::string indent(4 + kColumn, ' ');
  std::string out = "  " + key + ":\n";
  for (const auto& entry : table.entries()) {
    out += "    " + entry.name + std::string(entry.name.size() < kColumn ? kColumn - entry.name.size() : 1, ' ') +
           entry.doc + "\n";
    if (entry.options.empty()) continue;
    std::string line = indent + "options";
    std::istringstream words(entry.options);
    for (std::string word; words >> word;) {
      if (line.size() + 1 + word.size() > kWidth) out += line + "\n", line = indent + " ";
      line += " " + word;
    }
    out += line + "\n";
  }
  return out;
}

/// The choices a scenario file names, from their tables, for the help of simulate (scene and sensor only), run
/// and config.
std::string scenario_choices_help(bool odometry) {
  std::string out = "\nChoices in scenario files (each from its table in the source):\n" +
                    choices_help("scene.type", scenes::scene_types()) + choices_help("lidar.model", sim::lidar_models());
  if (odometry)
    out += choices_help("odometry.front_end", front_ends()) +
           choices_help("odometry.keyframe_policy", keyframe_policies()) +
           choices_help("odometry.submap_policy", submap_policies()) +
           choices_help("odometry.descriptor.type", descriptors());
  return out;
}

sim::Scenario scenario_from(const std::string& path) {
  return path.empty() ? sim::Scenario{} : sim::load_scenario(path);
}

/// The scene of a scenario, checked against it (custom route on the terrain, by the user's waypoint index).
scenes::Scene checked_scene(const sim::Scenario& scenario, const std::string& path) {
  scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
  sim::check_scene(scenario, scene, path.empty() ? "<built-in scenario>" : path);
  return scene;
}

int cmd_simulate(const std::string& scenario_path, const std::string& out, const std::string& bag, bool force,
                 int threads) {
  const sim::Scenario scenario = scenario_from(scenario_path);
  if (out.empty() && bag.empty())
    throw std::invalid_argument("simulate: give --out DIR, --bag FILE.bag or both (--bag FILE.mcap: ROS 2)");
  if (!out.empty()) sim::check_output_dir(out, force);  // fail before any work is done
  if (!bag.empty()) sim::check_output_bag(bag, force, out);

  // build the world, then stream scans into the dataset and the bag (one simulation feeds both)
  const scenes::Scene scene = checked_scene(scenario, scenario_path);
  const sim::SensorIntrinsics intrinsics = sim::make_intrinsics(scenario.lidar);
  std::optional<sim::DatasetWriter> writer;
  std::optional<sim::BagDatasetWriter> bag_writer;
  if (!out.empty()) writer.emplace(out, force, scenario, intrinsics, scene);
  if (!bag.empty()) bag_writer.emplace(bag, force, scenario, intrinsics);
  ProgressBar bar;
  const auto start = std::chrono::steady_clock::now();
  const sim::SimulationSummary summary =
      sim::run_simulation(scenario, scene, threads, [&](const sim::SimulationStep& step) {
        if (writer) writer->write(step);  // throws Interrupted once SIGINT or SIGTERM arrived
        if (bag_writer) bag_writer->write(step);
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        bar.update(step.scan.index + 1, step.scan_count,
                   to_sec(step.scan.stamp) + 1.0 / scenario.lidar.rate_hz, wall);
      });
  const std::string hash = writer ? writer->commit(summary) : "";
  if (bag_writer) bag_writer->commit();

  std::printf("%s: %d scans, %zu points, %.2f s simulated in %.2f s (%.1fx real time)%s%s\n",
              out.empty() ? bag.c_str() : out.c_str(), summary.scans, summary.points, summary.sim_seconds,
              summary.wall_seconds, summary.sim_seconds / std::max(summary.wall_seconds, 1e-9),
              hash.empty() ? "" : (", content hash " + hash).c_str(),
              out.empty() || bag.empty() ? "" : (", bag " + bag).c_str());
  // a drive that left the route or got stuck is reported, and fails the command
  if (summary.vehicle.off_route || summary.vehicle.stuck) {
    std::fprintf(stderr, "kfsim: vehicle %s: %s\n", summary.vehicle.stuck ? "stuck" : "left the route",
                 summary.vehicle.message.c_str());
    return 3;
  }
  return 0;
}

// a number with its unit (in the format), or n/a without one when the metric has no data (null)
std::string fixed_or_na(const std::optional<double>& value, const char* format) {
  if (!value) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, *value);
  return buf;
}

// the mean time per scan [ms] (0 when the total was not timed)
double total_ms(const io::StrategyMetrics& m) {
  const io::TimeSummary* total = m.time("total");
  return total == nullptr ? 0.0 : total->mean;
}

// the strategies named in @p only, in the scenario's order (all when empty); a name not among them is an error
void keep_only(sim::Scenario* scenario, const std::vector<std::string>& only, const std::string& scenario_path) {
  if (only.empty()) return;
  std::string names;
  for (const sim::Strategy& s : scenario->strategies) names += (names.empty() ? "" : ", ") + s.name;
  for (const std::string& name : only)
    if (std::none_of(scenario->strategies.begin(), scenario->strategies.end(),
                     [&](const sim::Strategy& s) { return s.name == name; }))
      throw std::invalid_argument("--only: no strategy '" + name + "' in " +
                                  (scenario_path.empty() ? std::string("the built-in comparison") : scenario_path) +
                                  " (its strategies: " + names + ")");
  std::erase_if(scenario->strategies, [&](const sim::Strategy& s) {
    return std::find(only.begin(), only.end(), s.name) == only.end();
  });
}

int cmd_run(const std::string& scenario_path, const std::string& out, bool force, int threads,
            const std::vector<std::string>& only) {
  // without a scenario file: the built-in comparison of the paper's strategies
  sim::Scenario scenario = scenario_path.empty() ? sim::default_comparison_scenario() : scenario_from(scenario_path);
  keep_only(&scenario, only, scenario_path);
  const io::RunMetrics m = reports::run_experiment(scenario, out, force, threads);
  const io::VehicleMetrics& vehicle = *m.vehicle;  // a simulated run has its vehicle
  const std::string vehicle_status = vehicle.stuck       ? "STUCK"
                                     : vehicle.off_route ? "OFF ROUTE"
                                     : vehicle.finished  ? "route finished"
                                                         : "on route";
  std::printf("%s: vehicle %s (%.0f %% of the route), %.1f m driven\n", out.c_str(), vehicle_status.c_str(),
              100.0 * vehicle.route_fraction, m.path_length_m.value_or(0.0));
  for (const io::NamedStrategyMetrics& s : m.strategies) {
    const io::StrategyMetrics& sm = s.metrics;
    const io::AteBlock& ate = *sm.ate;  // a simulated run has ground truth
    std::printf("  %s: %zu scans (%d not ok, %d calibrating), ATE %.3f m 4-DoF (%.3f m SE(3), tilt %.2f deg rms), "
                "drift %s (short segments), %zu keyframes (%.1f MB; map %.1f MB), %s keyframes/submap, "
                "degenerate %d of %d, "
                "%.1f ms/scan mean%s\n",
                s.name.c_str(), sm.scans, sm.scans_not_ok, sm.scans_imu_calibrating, ate.position_yaw_aligned.rmse_m,
                ate.se3_aligned.rmse_m, ate.position_yaw_aligned.tilt_rmse_deg,
                fixed_or_na(sm.rpe->short_segments.translation_percent, "%.2f %%").c_str(), sm.keyframes.count,
                static_cast<double>(sm.keyframes.bytes) / 1e6, static_cast<double>(sm.odometry_map_bytes) / 1e6,
                fixed_or_na(sm.submap_keyframes.mean, "%.1f").c_str(),
                sm.degenerate.scans, sm.degenerate.scans_aligned, total_ms(sm), sm.estimate_frozen ? ", ESTIMATE FROZEN" : "");
  }
  std::printf("%s/report.md: the report (comparison.md: the table)\n", out.c_str());
  // failures are reported, and fail the command: 3 the vehicle, 4 the odometry
  for (const std::string& f : m.failures) std::fprintf(stderr, "kfsim: %s\n", f.c_str());
  return reports::run_exit_code(m);
}

/// kfsim run --bag: the strategies of the scenario file (else the built-in comparison) on a bag.
int cmd_run_bag(const std::string& scenario_path, reports::BagRunOptions options, const std::string& topics,
                const std::string& extrinsic, const std::vector<std::string>& only) {
  sim::Scenario scenario = scenario_path.empty() ? sim::default_comparison_scenario() : scenario_from(scenario_path);
  keep_only(&scenario, only, scenario_path);
  options.topics = reports::parse_bag_topics(topics);
  if (!extrinsic.empty()) options.T_imu_sensor = reports::parse_extrinsic(extrinsic);
  options.strategies_from = scenario_path;
  const io::RunMetrics m = reports::run_bag(scenario, options);
  const nlohmann::json& in = *m.input;  // a bag run says what it read
  std::printf("%s: %s: %zu scans, %zu IMU samples, %s; extrinsic from %s\n", options.out.c_str(),
              options.bag.c_str(), in["scans"].get<std::size_t>(), in["imu_samples"].get<std::size_t>(),
              in["ground_truth_poses"].get<std::size_t>() > 0 ? "scored against its ground truth" : "no ground truth",
              in["extrinsic_source"].get<std::string>().c_str());
  for (const io::NamedStrategyMetrics& s : m.strategies) {
    const io::StrategyMetrics& sm = s.metrics;
    const std::optional<double> ate = sm.ate ? std::optional<double>(sm.ate->position_yaw_aligned.rmse_m) : std::nullopt;
    std::printf("  %s: %zu scans (%d not ok), ATE %s 4-DoF, %zu keyframes (%.1f MB), lambda_min %s, degenerate %d of "
                "%d, %.1f ms/scan mean\n",
                s.name.c_str(), sm.scans, sm.scans_not_ok, fixed_or_na(ate, "%.3f m").c_str(), sm.keyframes.count,
                static_cast<double>(sm.keyframes.bytes) / 1e6,
                fixed_or_na(sm.lambda_min_tt_per_correspondence.mean, "%.1f").c_str(), sm.degenerate.scans,
                sm.degenerate.scans_aligned, total_ms(sm));
  }
  for (const std::string& f : m.failures) std::fprintf(stderr, "kfsim: %s\n", f.c_str());
  return m.failures.empty() ? 0 : 4;
}

int cmd_scene(const std::string& scenario_path, const std::string& out, bool force) {
  const sim::Scenario scenario = scenario_from(scenario_path);
  // the dataset rules for one file: replaced only with --force, and only if kfsim wrote it
  io::check_output(io::normalise_output_path(out), force, io::OutputKind::File, sim::kPlyMarker);
  const scenes::Scene scene = checked_scene(scenario, scenario_path);
  sim::export_scene_ply(scene, out, force);
  std::printf("%s: %s scene, %zu objects, %zu triangles, route %.1f m\n", out.c_str(), scene.type.c_str(),
              scene.objects.size(), scene.triangle_count(), scene.route.length());
  return 0;
}

/// kfsim render: what the folder holds, drawn off-screen, staged and swapped into place as one PNG.
struct RenderArgs {
  std::string input, out, size = "1024x768", bounds;
  bool force = false;
  reports::RenderOptions render;
  reports::MapSourceOptions source;
};

int cmd_render(RenderArgs a) {
  // the options first, then the output, before any loading
  int w = 0, h = 0;
  char tail = 0;
  if (std::sscanf(a.size.c_str(), "%dx%d%c", &w, &h, &tail) != 2 || w < 16 || h < 16 || w > 8192 || h > 8192)
    throw std::invalid_argument("--size '" + a.size + "': expected WxH, each 16..8192 px (e.g. 1024x768)");
  a.render.width = w;
  a.render.height = h;
  if (!a.bounds.empty()) {
    double b[6];
    if (std::sscanf(a.bounds.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf%c", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5],
                    &tail) != 6 ||
        !(b[0] < b[3] && b[1] < b[4] && b[2] <= b[5]))
      throw std::invalid_argument("--bounds '" + a.bounds +
                                  "': expected xmin,ymin,zmin,xmax,ymax,zmax [m] with min < max");
    a.render.bounds_min = Vec3d(b[0], b[1], b[2]);
    a.render.bounds_max = Vec3d(b[3], b[4], b[5]);
  }
  io::check_output(io::normalise_output_path(a.out), a.force, io::OutputKind::File, reports::kPngMarker);

  // points as wide as the map's voxels, so a filtered surface shows no gaps
  a.render.point_size_m = a.source.voxel_size_m;

  // load, render, write under FILE.partial-PID, swap into place
  const reports::MapSource source = reports::load_map_source(a.input, a.source);
  const reports::Image image = reports::render_map(source.input, a.render);
  io::StagedOutput staged(a.out, a.force, io::OutputKind::File, reports::kPngMarker);
  reports::write_png(staged.staging(), image);
  staged.commit();
  std::printf("%s: %s %s, map of %d of %d %s (%zu points), %zu keyframes, %s view %dx%d\n", a.out.c_str(),
              source.kind.c_str(), a.input.c_str(), source.scans_used, source.scans_total,
              source.kind == "dataset" ? "scans" : "keyframe clouds", source.points,
              source.input.keyframes_T_world_sensor.size(), a.render.view.c_str(), w, h);
  return 0;
}

/// What kfsim check reads and writes.
struct CheckArgs {
  std::string run, baseline;
  bool update = false;
  std::string junit;    ///< JUnit XML to write ("" = none)
  std::string history;  ///< history to append to ("" = none)
  std::string commit;   ///< the commit to record ("" = git rev-parse HEAD)
  bool force = false;   ///< replace an existing JUnit file that kfsim wrote
};

/// kfsim check: 0 pass, 1 a regression or a metric without data, 2 bad input (see check.hpp).
int cmd_check(const CheckArgs& a) {
  const std::string& run_dir = a.run;
  const std::string& baseline_file = a.baseline;
  const bool update = a.update;
  const reports::Baseline baseline = reports::load_baseline(baseline_file);
  const nlohmann::json metrics = reports::load_run_metrics(run_dir);
  const std::vector<reports::CheckRow> rows = reports::check_metrics(baseline, metrics);
  const int failed = reports::count_failures(rows);
  // the CI outputs, whatever the outcome: a broken history or an unwritable JUnit file fails first (exit 2)
  if (!a.history.empty()) (void)reports::read_history(a.history);
  if (!a.junit.empty()) {
    io::StagedOutput staged(a.junit, a.force, io::OutputKind::File, reports::kJunitMarker);
    io::write_file(staged.staging(), reports::junit_report(baseline, rows, run_dir));
    staged.commit();
  }
  if (!a.history.empty())
    reports::append_history(a.history, reports::history_line(baseline, rows, run_dir,
                                                             reports::history_commit(a.commit),
                                                             reports::utc_time_now()));
  if (update) {
    // a metric without data cannot become a baseline: refuse, leave the file as it is
    int no_data = 0;
    for (const reports::CheckRow& r : rows)
      if (r.status == reports::CheckStatus::kNoData) {
        std::fprintf(stderr, "kfsim: check: %s: no data: %s\n", r.name.c_str(), r.note.c_str());
        ++no_data;
      }
    if (no_data > 0) {
      std::fprintf(stderr, "kfsim: check: %s not updated (%d metrics without data)\n", baseline_file.c_str(),
                   no_data);
      return 1;
    }
    std::vector<std::string> changes;
    const std::string text = reports::updated_baseline(baseline, metrics, &changes);
    io::StagedOutput staged(baseline_file, true, io::OutputKind::File, reports::kBaselineMarker);
    io::write_file(staged.staging(), text);
    staged.commit();
    std::printf("%s: updated from %s/metrics.json, %zu of %zu values changed\n", baseline_file.c_str(),
                run_dir.c_str(), changes.size(), rows.size());
    for (const std::string& c : changes) std::printf("  %s\n", c.c_str());
    return 0;
  }
  std::fputs(reports::format_check_table(rows).c_str(), stdout);
  if (failed == 0) {
    std::printf("%s: %zu metrics within tolerance of %s\n", run_dir.c_str(), rows.size(), baseline_file.c_str());
    return 0;
  }
  for (const reports::CheckRow& r : rows)
    if (r.failed())
      std::fprintf(stderr, "kfsim: check: %s %s: %s\n", r.name.c_str(), reports::to_string(r.status),
                   r.note.c_str());
  std::fprintf(stderr, "kfsim: check: %d of %zu metrics failed against %s\n", failed, rows.size(),
               baseline_file.c_str());
  return 1;
}

int cmd_summarize(const reports::SummarizeOptions& options) {
  const nlohmann::json j = reports::summarize_folder(options);
  const auto& r = j["result"];
  std::printf("%s: %d of %d scans (%.1f MB of %.1f MB) by %s, objective %.4f, loss %.4f (%s loss over %d scans), "
              "%llu gain evaluations, %.3f s\n",
              options.out.c_str(), r["keyframes"].get<int>(), j["input"]["scans"].get<int>(),
              r["bytes"].get<double>() / 1e6, j["input"]["bytes_all_scans"].get<double>() / 1e6,
              r["method"].get<std::string>().c_str(), r["objective"].get<double>(), r["loss"].get<double>(),
              j["loss"]["mode"].get<std::string>().c_str(), r["loss_ground_scans"].get<int>(),
              r["gain_evaluations"].get<unsigned long long>(), r["seconds"].get<double>());
  if (!j["greedy"].is_null())
    std::printf("  greedy: objective %.4f, loss %.4f, %llu gain evaluations, %.3f s\n",
                j["greedy"]["objective"].get<double>(), j["greedy"]["loss"].get<double>(),
                j["greedy"]["gain_evaluations"].get<unsigned long long>(), j["greedy"]["seconds"].get<double>());
  if (j["summary_map"]["file"].is_null())
    std::printf("  no summary map: %s\n", j["summary_map"]["reason"].get<std::string>().c_str());
  else
    std::printf("  summary map: %zu points (voxel %.2f m, world frame)\n", j["summary_map"]["points"].get<std::size_t>(),
                j["summary_map"]["voxel_m"].get<double>());
  return 0;
}

/// The subcommands, for the check that runs before CLI11 (which would show the main help for "kfsim simulat
/// --help" and exit 0).
constexpr const char* kSubcommands[] = {"simulate", "run",    "scene",  "config",           "render",
                                        "score",    "check",    "summarize", "report", "sweep", "train-descriptor"};

// ---------------------------------------------------------------------------------------------------------------
// the subcommands: each declares its options (declare) and runs once they are parsed (execute)

/// A declared subcommand: its CLI11 app, how to run it, and the scenario file it was given (an error message
/// names it for context; empty for subcommands without one).
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> execute;
  const std::string* scenario_path = nullptr;
};

/// kfsim simulate: a dataset folder, a bag, or both.
struct SimulateCommand {
  std::string scenario_path, out, bag;
  bool force = false;
  int threads = 0;
  Command declare(CLI::App& app);
  int execute() const { return cmd_simulate(scenario_path, out, bag, force, threads); }
};

Command SimulateCommand::declare(CLI::App& app) {
  auto* simulate = app.add_subcommand("simulate", "simulate a scenario and write a dataset folder");
  simulate->add_option("scenario", scenario_path, "scenario YAML file (default: built-in default scenario)")
      ->check(CLI::ExistingFile);
  simulate->add_option("--out,-o", out, "output dataset folder");
  simulate->add_option("--bag", bag, "output bag: FILE.bag ROS 1, FILE.mcap ROS 2 (Ouster driver topics and frames; "
                       "beside or instead of --out)");
  simulate->add_flag("--force", force, "replace an existing dataset folder or bag written by kfsim");
  simulate->add_option("--threads,-j", threads, "LiDAR threads (0 = scenario's value or all cores)")
      ->check(CLI::Range(0, 256));
  simulate->footer(scenario_choices_help(false));
  return {simulate, [this] { return execute(); }, &scenario_path};
}

/// kfsim run: the strategies on a simulation in memory, or on a bag (--bag).
struct RunCommand {
  std::string scenario_path, out;
  bool force = false;
  int threads = 0;
  std::vector<std::string> only;
  reports::BagRunOptions bag_run;
  std::string bag_topics, bag_extrinsic;
  CLI::Option* run_bag = nullptr;
  Command declare(CLI::App& app);
  int execute();
};

Command RunCommand::declare(CLI::App& app) {
  auto* run = app.add_subcommand("run", "simulate in memory, run the odometry and write trajectories and metrics");
  run->add_option("scenario", scenario_path,
                  "scenario YAML file (default: the built-in comparison, a 40 s campus drive with the paper's "
                  "strategies)")
      ->check(CLI::ExistingFile);
  run->add_option("--out,-o", out, "output folder")->required();
  run->add_flag("--force", force, "replace an existing run folder");
  run_bag = run->add_option("--bag", bag_run.bag, "run on this bag (FILE.bag ROS 1, FILE.mcap ROS 2) instead of "
                            "simulating (the scenario file, if given, supplies the strategies)");
  run->add_option("--topics", bag_topics, "with --bag: points=TOPIC,imu=TOPIC,truth=TOPIC (truth= : no scoring), "
                  "metadata=TOPIC,tf_static=TOPIC")->needs(run_bag);
  run->add_option("--extrinsic", bag_extrinsic, "with --bag: T_imu_sensor as x,y,z,qx,qy,qz,qw (default: from "
                  "/tf_static)")->needs(run_bag);
  run->add_option("--threads,-j", threads, "LiDAR threads (0 = scenario's value or all cores)")
      ->check(CLI::Range(0, 256));
  run->add_option("--only", only, "run only these of the scenario's strategies (comma-separated names; the same "
                  "scans and results as in the full run): one process per strategy, e.g. to compare resident "
                  "memory")->delimiter(',');
  run->footer(scenario_choices_help(true));
  return {run, [this] { return execute(); }, &scenario_path};
}

int RunCommand::execute() {
  if (run_bag->count() == 0) return cmd_run(scenario_path, out, force, threads, only);
  bag_run.out = out;
  bag_run.force = force;
  return cmd_run_bag(scenario_path, bag_run, bag_topics, bag_extrinsic, only);
}

/// kfsim scene: the scene's triangles and route as PLY.
struct SceneCommand {
  std::string scenario_path, out;
  bool force = false;
  Command declare(CLI::App& app);
  int execute() const { return cmd_scene(scenario_path, out, force); }
};

Command SceneCommand::declare(CLI::App& app) {
  auto* scene = app.add_subcommand("scene", "export the scene's triangles and route as PLY");
  scene->add_option("scenario", scenario_path, "scenario YAML file (default: built-in default scenario)")
      ->check(CLI::ExistingFile);
  scene->add_option("--out,-o", out, "output .ply file")->required();
  scene->add_flag("--force", force, "replace an existing file written by kfsim");
  return {scene, [this] { return execute(); }, &scenario_path};
}

/// kfsim config: the resolved scenario as JSON, after the checks simulate and run make before any work.
struct ConfigCommand {
  std::string scenario_path;
  Command declare(CLI::App& app);
  int execute() const;
};

Command ConfigCommand::declare(CLI::App& app) {
  auto* config = app.add_subcommand("config", "print the resolved scenario (defaults filled in) as JSON");
  config->add_option("scenario", scenario_path, "scenario YAML file")->check(CLI::ExistingFile);
  config->footer(scenario_choices_help(true));
  return {config, [this] { return execute(); }, &scenario_path};
}

int ConfigCommand::execute() const {
  // scene, route, sensor mode, vehicle
  const sim::Scenario scenario = scenario_from(scenario_path);
  const scenes::Scene world = checked_scene(scenario, scenario_path);
  (void)sim::make_intrinsics(scenario.lidar);
  const sim::Vehicle vehicle(world, scenario.vehicle, scenario.imu, scenario.seed);
  std::cout << sim::to_json(scenario).dump(2) << "\n";
  return 0;
}

/// kfsim render: an off-screen snapshot of a run's or a dataset's map.
struct RenderCommand {
  RenderArgs ra;
  Command declare(CLI::App& app);
  int execute() const { return cmd_render(ra); }
};

Command RenderCommand::declare(CLI::App& app) {
  auto* render = app.add_subcommand("render", "off-screen snapshot (OSMesa) of a run's or a dataset's map as PNG");
  render->add_option("input", ra.input, "run folder (kfsim run) or dataset folder (kfsim simulate)")->required();
  render->add_option("--out,-o", ra.out, "output .png file")->required();
  render->add_flag("--force", ra.force, "replace an existing PNG written by kfsim");
  render->add_option("--view", ra.render.view, "top (orthographic) or oblique (perspective)")
      ->check(CLI::IsMember({"top", "oblique"}))
      ->capture_default_str();
  render->add_option("--size", ra.size, "image size WxH [px]")->capture_default_str();
  render->add_option("--bounds", ra.bounds, "world box to frame: xmin,ymin,zmin,xmax,ymax,zmax [m] (default: all)");
  render->add_option("--azimuth", ra.render.azimuth_deg, "oblique: camera direction from +x toward +y [deg]")
      ->check(CLI::Range(-360.0, 360.0))
      ->capture_default_str();
  render->add_option("--elevation", ra.render.elevation_deg, "oblique: camera angle above the ground [deg]")
      ->check(CLI::Range(1.0, 90.0))
      ->capture_default_str();
  render->add_option("--point-size", ra.render.point_size_px, "point diameter [px], at least (else the voxel size)")
      ->check(CLI::Range(1.0, 64.0))
      ->capture_default_str();
  render->add_option("--max-keyframes", ra.source.max_keyframes, "dataset: at most this many scans in the map")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  render->add_option("--every", ra.source.every, "dataset: every k-th scan (0 = from --max-keyframes)")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  render->add_option("--voxel", ra.source.voxel_size_m, "voxel filter of the map [m] (0 = none)")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  render->add_option("--align", ra.source.align,
                     "run: align the estimate to ground truth as the 4-DoF ATE (yaw), the SE(3) ATE (se3), or none")
      ->check(CLI::IsMember({"yaw", "se3", "none"}))
      ->capture_default_str();
  return {render, [this] { return execute(); }, nullptr};
}

/// kfsim score: another SLAM system's trajectory against a dataset's or bag's ground truth (score.hpp).
struct ScoreCommand {
  reports::ScoreOptions o;
  std::string input, estimate, keyframes, out;
  bool no_snapshots = false;
  CLI::Option* map_bytes = nullptr;
  std::size_t map_bytes_value = 0;
  Command declare(CLI::App& app);
  int execute();
};

Command ScoreCommand::declare(CLI::App& app) {
  auto* score = app.add_subcommand("score", "score another SLAM system's trajectory against a dataset's or bag's "
                                   "ground truth with kfsim run's metrics, written as a run folder");
  score->add_option("input", input, "dataset folder (kfsim simulate --out) or bag (--bag) holding the ground truth")
      ->required();
  score->add_option("--estimate,-e", estimate, "the system's trajectory: TUM, KITTI (the dataset's scan times, the "
                    "last N scans) or a bag (--topic)")->required();
  score->add_option("--format", o.format, "tum, kitti, bag or auto (a bag by its header, else by the column count)")
      ->check(CLI::IsMember({"auto", "tum", "kitti", "bag"}))
      ->capture_default_str();
  score->add_option("--topic", o.topic, "the estimate bag's nav_msgs/Odometry or geometry_msgs/PoseStamped topic");
  score->add_option("--truth-topic", o.truth_topic, "a ground-truth bag's truth topic")->capture_default_str();
  score->add_option("--name", o.name, "the strategy's name in the output (default: the estimate's file stem)");
  score->add_option("--frame", o.frame, "the estimate's poses: sensor (T_world_sensor) or base (T_world_base, "
                    "composed with the dataset's T_base_sensor)")
      ->check(CLI::IsMember({"sensor", "base"}))
      ->capture_default_str();
  score->add_option("--keyframes", keyframes, "the system's keyframes: a TUM file of their poses or one stamp [s] "
                    "a line (their count, and scans.csv's keyframe_added)");
  map_bytes = score->add_option("--map-bytes", map_bytes_value, "the system's map size [B] (keyframes.bytes and "
                                "odometry_map_bytes)");
  score->add_option("--out,-o", out, "output folder (a run folder: kfsim check, report and sweep collect read it)")
      ->required();
  score->add_flag("--force", o.force, "replace an existing output folder written by kfsim");
  score->add_flag("--no-snapshots", no_snapshots, "skip the OSMesa snapshot in report.md");
  return {score, [this] { return execute(); }, nullptr};
}

int ScoreCommand::execute() {
  o.input = input;
  o.estimate = estimate;
  o.keyframes = keyframes;
  o.out = out;
  if (map_bytes->count() > 0) o.map_bytes = map_bytes_value;
  o.report_options.snapshots = !no_snapshots;
  const io::RunMetrics m = reports::score_external(o);
  const nlohmann::json& in = *m.input;
  const io::NamedStrategyMetrics& s = m.strategies.front();
  const io::AteBlock& ate = *s.metrics.ate;
  std::printf("%s: %s: %zu of %zu poses scored (%zu interpolated) against %s; ATE %.4f m 4-DoF (%.4f m SE(3), "
              "%.4f m origin-aligned, tilt %.2f deg rms), drift %s (short segments)%s\n",
              out.c_str(), estimate.c_str(), in["scored_poses"].get<std::size_t>(),
              in["estimate_poses"].get<std::size_t>(), in["interpolated_poses"].get<std::size_t>(), input.c_str(),
              ate.position_yaw_aligned.rmse_m, ate.se3_aligned.rmse_m, ate.origin_aligned.rmse_m,
              ate.position_yaw_aligned.tilt_rmse_deg,
              fixed_or_na(s.metrics.rpe->short_segments.translation_percent, "%.2f %%").c_str(),
              s.metrics.estimate_frozen ? ", ESTIMATE FROZEN" : "");
  for (const std::string& f : m.failures) std::fprintf(stderr, "kfsim: %s\n", f.c_str());
  return m.failures.empty() ? 0 : 4;
}

/// kfsim check: a run's metrics against a baseline.
struct CheckCommand {
  CheckArgs args;
  Command declare(CLI::App& app);
  int execute() const { return cmd_check(args); }
};

Command CheckCommand::declare(CLI::App& app) {
  auto* check = app.add_subcommand("check", "compare a run's metrics.json with a baseline; exit 1 on a regression");
  check->add_option("run", args.run, "run folder holding metrics.json")->required();
  check->add_option("--baseline,-b", args.baseline, "baseline JSON file (see reports/baselines/)")->required();
  auto* update = check->add_flag("--update", args.update, "rewrite the baseline's values from this run and print what changed");
  check->add_option("--junit", args.junit, "also write the result as JUnit XML (one test case per metric)")
      ->excludes(update);
  auto* history = check->add_option("--history", args.history,
                                    "append this check's metrics, commit and time as one line to FILE.jsonl")
                      ->excludes(update);
  check->add_option("--commit", args.commit, "commit to record with --history (default: git rev-parse HEAD here, "
                    "else unknown)")
      ->needs(history);
  check->add_flag("--force", args.force, "replace an existing --junit file that kfsim wrote");
  return {check, [this] { return execute(); }, nullptr};
}

/// kfsim summarize: the summary map of a folder of scans (paper Alg. 3).
struct SummarizeCommand {
  reports::SummarizeOptions summary;
  std::string summary_in, summary_out, summary_poses;
  CLI::Option* keyframes = nullptr;
  Command declare(CLI::App& app);
  int execute();
};

Command SummarizeCommand::declare(CLI::App& app) {
  auto* summarize = app.add_subcommand("summarize", "summary map of a dataset, run or PCD folder (paper Alg. 3)");
  summarize->add_option("--in,-i", summary_in, "input folder: kfsim dataset, kfsim run folder, or PCD scans")
      ->required();
  summarize->add_option("--out,-o", summary_out, "output folder (summary_map.pcd, keyframes.csv, summary.json)")
      ->required();
  keyframes = summarize->add_option("--keyframes,-k", summary.keyframes, "number of keyframes K");
  summarize->add_option("--budget,-b", summary.budget, "byte budget, e.g. 100MB or 1.5GiB (12 B per point)")
      ->excludes(keyframes);
  summarize->add_option("--poses", summary_poses, "TUM pose file (default: DIR/poses_tum.txt, DIR/estimate_tum.txt)");
  summarize->add_option("--method", summary.method, "summarizer method (default " + summarizer_names().front() + ")");
  summarize->add_option("--epsilon", summary.epsilon, "sieve spacing (1+eps)^i, guarantee 1/2 - eps")
      ->check(CLI::Range(0.001, 0.5));
  summarize->add_option("--sample", summary.sample, "loss sample: auto, exact or a scan count");
  summarize->add_option("--seed", summary.seed, "loss sample seed");
  summarize->add_option("--voxel", summary.voxel_m, "voxel edge of the summary map [m] (default 0.2)");
  summarize->add_flag("--compare-greedy", summary.compare_greedy, "also run greedy on the same loss");
  summarize->add_option("--threads,-j", summary.threads,
                        "sieve methods: threads computing distances ahead of the pass (0 = all cores; same result)")
      ->check(CLI::NonNegativeNumber);
  summarize->add_flag("--force", summary.force, "replace an existing summary folder written by kfsim");
  summarize->footer("\nMethods (each from its table in the source):\n" + choices_help("--method", summarizers()));
  return {summarize, [this] { return execute(); }, nullptr};
}

int SummarizeCommand::execute() {
  if (keyframes->count() > 0 && summary.keyframes < 1)
    throw std::invalid_argument("--keyframes: need K >= 1, got " + std::to_string(summary.keyframes));
  summary.in = summary_in;
  summary.out = summary_out;
  summary.poses = summary_poses;
  return cmd_summarize(summary);
}

/// kfsim report: report.md and its figures for a finished run folder (reports/include/kf/reports/report.hpp), or
/// the trend of a check history (history.hpp).
struct ReportCommand {
  std::string report_run, report_history, report_out;
  bool report_force = false;
  reports::ReportOptions report_options;
  bool report_no_snapshots = false;
  Command declare(CLI::App& app);
  int execute();
};

Command ReportCommand::declare(CLI::App& app) {
  auto* report = app.add_subcommand("report", "(re)write report.md and its figures for a finished run folder, or "
                                    "draw a check history's trend (--history)");
  auto* run = report->add_option("run", report_run, "run folder written by kfsim run (holds metrics.json)");
  auto* history = report->add_option("--history", report_history,
                                     "history written by kfsim check --history: draw each metric over the commits")
                      ->excludes(run);
  report->add_option("--out,-o", report_out, "with --history: folder for the figures, one BASELINE.png per baseline")
      ->needs(history);
  report->add_flag("--force", report_force, "with --history: replace an existing figure folder written by kfsim")
      ->needs(history);
  report->add_option("--threads,-j", report_options.threads, "LiDAR threads the run used, for the manifest")
      ->check(CLI::Range(0, 256));
  report->add_option("--commit", report_options.git_commit, "git commit to name in the manifest (default: the "
                     "commit the build was configured at)");
  report->add_flag("--no-snapshots", report_no_snapshots, "skip the OSMesa snapshots");
  return {report, [this] { return execute(); }, nullptr};
}

int ReportCommand::execute() {
  if (!report_history.empty()) {
    if (report_out.empty()) throw std::invalid_argument("report --history: give --out DIR for the figures");
    for (const fs::path& png : reports::plot_history(report_history, report_out, report_force))
      std::printf("%s: trend from %s\n", png.c_str(), report_history.c_str());
    return 0;
  }
  if (report_run.empty())
    throw std::invalid_argument("report: give a run folder (or --history FILE.jsonl --out DIR)");
  report_options.snapshots = !report_no_snapshots;
  reports::update_report(report_run, report_options);
  std::printf("%s/report.md: the report\n", report_run.c_str());
  return 0;
}

/// kfsim sweep: a grid of runs, locally or as a Slurm job array, and its collect and task subcommands
/// (reports/include/kf/reports/sweep.hpp).
struct SweepCommand {
  std::string sweep_file, sweep_dir;
  int sweep_index = -1;
  bool sweep_local = false;
  reports::SweepOptions sweep_options;
  CLI::Option* sweep_jobs = nullptr;
  CLI::App* sweep_collect = nullptr;
  CLI::App* sweep_task = nullptr;
  Command declare(CLI::App& app);
  int execute();
};

Command SweepCommand::declare(CLI::App& app) {
  auto* sweep = app.add_subcommand("sweep", "run a grid of scenarios (seeds x fields x strategies) locally or on Slurm");
  sweep->add_option("sweep_file", sweep_file, "sweep YAML file")->check(CLI::ExistingFile);
  sweep->add_option("--out,-o", sweep_options.out, "sweep folder (new, empty, or the same sweep to continue)");
  auto* sweep_local_flag = sweep->add_flag("--local", sweep_local, "run here, -j runs at once (the default)");
  auto* sweep_slurm_flag = sweep->add_flag("--slurm", sweep_options.slurm, "submit one Slurm job array via sbatch");
  sweep_local_flag->excludes(sweep_slurm_flag);
  sweep_jobs = sweep->add_option("--jobs,-j", sweep_options.jobs,
                                 "local: runs at once (default 1); slurm: most array tasks at once (default: "
                                 "no limit)")
                  ->check(CLI::Range(0, 1024));
  sweep->add_flag("--wait", sweep_options.wait, "slurm: follow the job to its end, then collect")->needs(sweep_slurm_flag);
  sweep->add_flag("--yes", sweep_options.yes, "allow more runs than --max-runs");
  sweep->add_option("--max-runs", sweep_options.max_runs, "refuse bigger sweeps without --yes")
      ->check(CLI::Range(1, 10000000))
      ->capture_default_str();
  sweep->add_option("--sbatch", sweep_options.sbatch, "the submit program")->capture_default_str();
  sweep_collect = sweep->add_subcommand("collect", "statistics of a sweep folder: sweep.json, report.md, plots");
  sweep_collect->add_option("dir", sweep_dir, "sweep folder")->required();
  sweep_task = sweep->add_subcommand("task", "execute one run of a sweep folder (what each Slurm task runs)");
  sweep_task->group("");  // hidden
  sweep_task->add_option("dir", sweep_dir, "sweep folder")->required();
  sweep_task->add_option("index", sweep_index, "run index")->required()->check(CLI::Range(0, 100000000));
  return {sweep, [this] { return execute(); }, nullptr};
}

int SweepCommand::execute() {
  if (sweep_collect->parsed()) {
    const nlohmann::json j = reports::collect_sweep(sweep_dir);
    const auto& c = j["counts"];
    std::printf("%s/report.md: %d runs, %d ok, %d failed, %d not done\n", sweep_dir.c_str(), c["runs"].get<int>(),
                c["ok"].get<int>(), c["failed"].get<int>(), c["not_done"].get<int>());
    return 0;
  }
  if (sweep_task->parsed()) return reports::run_sweep_task(sweep_dir, sweep_index);
  if (sweep_file.empty() || sweep_options.out.empty())
    throw std::invalid_argument("sweep: give SWEEP.yaml and --out DIR (or: kfsim sweep collect DIR)");
  if (sweep_options.slurm && sweep_jobs->count() == 0) sweep_options.jobs = 0;  // no throttle
  return reports::run_sweep(sweep_file, sweep_options);
}

/// kfsim train-descriptor: the learned descriptor (reports/include/kf/reports/train_descriptor.hpp).
struct TrainCommand {
  std::string train_config, train_out;
  bool train_force = false;
  Command declare(CLI::App& app);
  int execute() const;
};

Command TrainCommand::declare(CLI::App& app) {
  auto* train = app.add_subcommand("train-descriptor", "train the learned descriptor on simulated scans (libtorch)");
  train->add_option("config", train_config, "training config YAML")->required()->check(CLI::ExistingFile);
  train->add_option("--out,-o", train_out, "output folder (weights, training log, loss plot)")->required();
  train->add_flag("--force", train_force, "replace an existing training folder written by kfsim");
  return {train, [this] { return execute(); }, nullptr};
}

int TrainCommand::execute() const {
  const nlohmann::json t = reports::train_descriptor(reports::load_train_config(train_config), train_out, train_force);
  std::printf("%s: weights, training_log.csv, loss.png (%d epochs, %.1f s per epoch, final validation Spearman "
              "%.3f)\n", train_out.c_str(), t["epochs"].get<int>(), t["epoch_seconds_mean"].get<double>(),
              t["final"]["validation_spearman"].get<double>());
  return 0;
}

// ---------------------------------------------------------------------------------------------------------------
// parsing and errors

/// The first word that is not an option must name a subcommand, also when --help follows it: else exit 2 with
/// the main help (0: it does, or there is none).
int refuse_unknown_subcommand(int argc, char** argv, CLI::App& app) {
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    if (word.empty() || word[0] == '-') continue;
    if (std::find(std::begin(kSubcommands), std::end(kSubcommands), word) == std::end(kSubcommands)) {
      std::fprintf(stderr,
                   "kfsim: error: unknown subcommand '%s' (expected simulate, run, scene, config, render, score, check, "
                   "summarize, report, sweep or train-descriptor)\n%s",
                   word.c_str(), app.help().c_str());
      return 2;
    }
    break;
  }
  return 0;
}

/// Parses the command line: none when a subcommand is to run, else the exit code (help 0, usage errors 2 with
/// CLI11's message).
std::optional<int> parse(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);  // prints CLI11's message
    return 2;
  }
  return std::nullopt;
}

/// Runs @p command; an interrupted run exits 128 + signal, any other error 2 with its message on stderr.
int execute_reporting_errors(const Command& command) {
  const std::string scenario_path = command.scenario_path != nullptr ? *command.scenario_path : std::string();
  try {
    return command.execute();
  } catch (const io::Interrupted& e) {
    // the staged output was removed while the exception unwound
    std::fprintf(stderr, "kfsim: %s; unfinished output removed\n", e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    // config and output errors already name the file; others get the scenario file for context
    const bool named = dynamic_cast<const sim::ConfigError*>(&e) != nullptr ||
                       dynamic_cast<const io::OutputError*>(&e) != nullptr ||
                       dynamic_cast<const reports::SweepError*>(&e) != nullptr ||
                       dynamic_cast<const io::BagError*>(&e) != nullptr ||
                       dynamic_cast<const io::InputError*>(&e) != nullptr;
    std::fprintf(stderr, "kfsim: error: %s%s\n", named || scenario_path.empty() ? "" : (scenario_path + ": ").c_str(),
                 e.what());
    return 2;
  }
}

}  // namespace

int main(int argc, char** argv) {
  io::install_interrupt_handlers();
  CLI::App app{"kfsim: deterministic LiDAR simulation and keyframe test harness"};
  app.require_subcommand(1);
  // declared in this order, which --help shows (a braced list is evaluated from left to right)
  SimulateCommand simulate;
  RunCommand run;
  SceneCommand scene;
  ConfigCommand config;
  RenderCommand render;
  ScoreCommand score;
  CheckCommand check;
  SummarizeCommand summarize;
  ReportCommand report;
  SweepCommand sweep;
  TrainCommand train;
  const std::vector<Command> commands = {simulate.declare(app), run.declare(app),    scene.declare(app),
                                         config.declare(app),   render.declare(app), score.declare(app),  check.declare(app),
                                         summarize.declare(app), report.declare(app), sweep.declare(app),
                                         train.declare(app)};

  if (const int code = refuse_unknown_subcommand(argc, argv, app); code != 0) return code;
  if (const std::optional<int> code = parse(app, argc, argv)) return *code;
  for (const Command& command : commands)
    if (command.app->parsed()) return execute_reporting_errors(command);
  return 1;
}
