// kfsim: one program, one subcommand per stage.
//   kfsim simulate [SCENARIO.yaml] --out DIR [--force] [--threads N]   write a dataset
//   kfsim run      [SCENARIO.yaml] --out DIR [--force] [--threads N]   simulate, run the odometry, score it
//   kfsim scene    [SCENARIO.yaml] --out FILE.ply [--force]            export the scene's triangles and route
//   kfsim config   [SCENARIO.yaml]                                     print the resolved scenario as JSON
//   kfsim summarize --in DIR (--keyframes K | --budget SIZE) --out OUT  summary map of a dataset or run folder
// Without a scenario file the built-in default scenario is used.

#include <CLI/CLI.hpp>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "kf/reports/run.hpp"
#include "kf/reports/summarize.hpp"
#include "kf/sim/dataset.hpp"
#include "kf/sim/output.hpp"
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

sim::Scenario scenario_from(const std::string& path) {
  return path.empty() ? sim::Scenario{} : sim::load_scenario(path);
}

/// The scene of a scenario, checked against it (custom route on the terrain, by the user's waypoint index).
scenes::Scene checked_scene(const sim::Scenario& scenario, const std::string& path) {
  scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
  sim::check_scene(scenario, scene, path.empty() ? "<built-in scenario>" : path);
  return scene;
}

int cmd_simulate(const std::string& scenario_path, const std::string& out, bool force, int threads) {
  const sim::Scenario scenario = scenario_from(scenario_path);
  sim::check_output_dir(out, force);  // fail before any work is done

  // build the world, then stream scans into the dataset
  const scenes::Scene scene = checked_scene(scenario, scenario_path);
  const sim::SensorIntrinsics intrinsics = sim::make_intrinsics(scenario.lidar);
  sim::DatasetWriter writer(out, force, scenario, intrinsics, scene);
  ProgressBar bar;
  const auto start = std::chrono::steady_clock::now();
  const sim::SimulationSummary summary =
      sim::run_simulation(scenario, scene, threads, [&](const sim::SimulationStep& step) {
        writer.write(step);  // throws Interrupted once SIGINT or SIGTERM arrived
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        bar.update(step.scan.index + 1, step.scan_count,
                   to_sec(step.scan.stamp) + 1.0 / scenario.lidar.rate_hz, wall);
      });
  const std::string hash = writer.commit(summary);

  std::printf("%s: %d scans, %zu points, %.2f s simulated in %.2f s (%.1fx real time), content hash %s\n",
              out.c_str(), summary.scans, summary.points, summary.sim_seconds, summary.wall_seconds,
              summary.sim_seconds / std::max(summary.wall_seconds, 1e-9), hash.c_str());
  // a drive that left the route or got stuck is reported, and fails the command
  if (summary.vehicle.off_route || summary.vehicle.stuck) {
    std::fprintf(stderr, "kfsim: vehicle %s: %s\n", summary.vehicle.stuck ? "stuck" : "left the route",
                 summary.vehicle.message.c_str());
    return 3;
  }
  return 0;
}

// a number, or n/a when the metric has no data (null)
std::string fixed_or_na(const nlohmann::json& value, const char* format) {
  if (value.is_null()) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, value.get<double>());
  return buf;
}

int cmd_run(const std::string& scenario_path, const std::string& out, bool force, int threads) {
  const sim::Scenario scenario = scenario_from(scenario_path);
  sim::check_output_dir(out, force, "metrics.json");  // fail before any work is done
  if (!scenario.scene.route.empty()) (void)checked_scene(scenario, scenario_path);
  const nlohmann::json m = reports::run_experiment(scenario, out, force, threads);
  const auto& ate = m["ate"];
  const auto& vehicle = m["vehicle"];
  const std::string vehicle_status = vehicle["stuck"].get<bool>()       ? "STUCK"
                                     : vehicle["off_route"].get<bool>() ? "OFF ROUTE"
                                     : vehicle["finished"].get<bool>()  ? "route finished"
                                                                        : "on route";
  std::printf("%s: vehicle %s, %d scans (%d not ok, %d calibrating) over %.1f m, ATE %.3f m 4-DoF (%.3f m SE(3), "
              "tilt %.2f deg rms), drift %s %% (short segments), %d keyframes (%.1f MB), degenerate %d of %d, "
              "%.1f ms/scan mean%s\n",
              out.c_str(), vehicle_status.c_str(), m["scans"].get<int>(), m["scans_not_ok"].get<int>(),
              m["scans_imu_calibrating"].get<int>(), m["path_length_m"].get<double>(),
              ate["position_yaw_aligned"]["rmse_m"].get<double>(), ate["se3_aligned"]["rmse_m"].get<double>(),
              ate["position_yaw_aligned"]["tilt_rmse_deg"].get<double>(),
              fixed_or_na(m["rpe"]["short"]["translation_percent"], "%.2f").c_str(), m["keyframes"]["count"].get<int>(),
              m["keyframes"]["bytes"].get<double>() / 1e6, m["degenerate"]["scans"].get<int>(),
              m["degenerate"]["scans_aligned"].get<int>(), m["time_ms"]["total"]["mean"].get<double>(),
              m["estimate_frozen"].get<bool>() ? ", ESTIMATE FROZEN" : "");
  // failures are reported, and fail the command: 3 the vehicle, 4 the odometry
  for (const auto& f : m["failures"]) std::fprintf(stderr, "kfsim: %s\n", f.get<std::string>().c_str());
  if (vehicle["off_route"].get<bool>() || vehicle["stuck"].get<bool>()) return 3;
  if (!m["failures"].empty()) return 4;
  return 0;
}

int cmd_scene(const std::string& scenario_path, const std::string& out, bool force) {
  const sim::Scenario scenario = scenario_from(scenario_path);
  // the dataset rules for one file: replaced only with --force, and only if kfsim wrote it
  sim::check_output(sim::normalise_output_path(out), force, sim::OutputKind::File, sim::kPlyMarker);
  const scenes::Scene scene = checked_scene(scenario, scenario_path);
  sim::export_scene_ply(scene, out, force);
  std::printf("%s: %s scene, %zu objects, %zu triangles, route %.1f m\n", out.c_str(), scene.type.c_str(),
              scene.objects.size(), scene.triangle_count(), scene.route.length());
  return 0;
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
constexpr const char* kSubcommands[] = {"simulate", "run", "scene", "config", "summarize"};

}  // namespace

int main(int argc, char** argv) {
  sim::install_interrupt_handlers();
  CLI::App app{"kfsim: deterministic LiDAR simulation and keyframe test harness"};
  app.require_subcommand(1);
  std::string scenario_path, out;
  bool force = false;
  int threads = 0;

  auto* simulate = app.add_subcommand("simulate", "simulate a scenario and write a dataset folder");
  simulate->add_option("scenario", scenario_path, "scenario YAML file (default: built-in default scenario)")
      ->check(CLI::ExistingFile);
  simulate->add_option("--out,-o", out, "output dataset folder")->required();
  simulate->add_flag("--force", force, "replace an existing dataset folder");
  simulate->add_option("--threads,-j", threads, "LiDAR threads (0 = scenario's value or all cores)")
      ->check(CLI::Range(0, 256));

  auto* run = app.add_subcommand("run", "simulate in memory, run the odometry and write trajectories and metrics");
  run->add_option("scenario", scenario_path, "scenario YAML file (default: built-in default scenario)")
      ->check(CLI::ExistingFile);
  run->add_option("--out,-o", out, "output folder")->required();
  run->add_flag("--force", force, "replace an existing run folder");
  run->add_option("--threads,-j", threads, "LiDAR threads (0 = scenario's value or all cores)")
      ->check(CLI::Range(0, 256));

  auto* scene = app.add_subcommand("scene", "export the scene's triangles and route as PLY");
  scene->add_option("scenario", scenario_path, "scenario YAML file (default: built-in default scenario)")
      ->check(CLI::ExistingFile);
  scene->add_option("--out,-o", out, "output .ply file")->required();
  scene->add_flag("--force", force, "replace an existing file written by kfsim");

  auto* config = app.add_subcommand("config", "print the resolved scenario (defaults filled in) as JSON");
  config->add_option("scenario", scenario_path, "scenario YAML file")->check(CLI::ExistingFile);

  reports::SummarizeOptions summary;
  std::string summary_in, summary_out, summary_poses;
  auto* summarize = app.add_subcommand("summarize", "summary map of a dataset, run or PCD folder (paper Alg. 3)");
  summarize->add_option("--in,-i", summary_in, "input folder: kfsim dataset, kfsim run folder, or PCD scans")
      ->required();
  summarize->add_option("--out,-o", summary_out, "output folder (summary_map.pcd, keyframes.csv, summary.json)")
      ->required();
  auto* keyframes = summarize->add_option("--keyframes,-k", summary.keyframes, "number of keyframes K");
  summarize->add_option("--budget,-b", summary.budget, "byte budget, e.g. 100MB or 1.5GiB (12 B per point)")
      ->excludes(keyframes);
  summarize->add_option("--poses", summary_poses, "TUM pose file (default: DIR/poses_tum.txt, DIR/estimate_tum.txt)");
  summarize->add_option("--method", summary.method, "sieve_streaming (default), lazy_greedy or greedy");
  summarize->add_option("--epsilon", summary.epsilon, "sieve spacing (1+eps)^i, guarantee 1/2 - eps")
      ->check(CLI::Range(0.001, 0.5));
  summarize->add_option("--sample", summary.sample, "loss sample: auto, exact or a scan count");
  summarize->add_option("--seed", summary.seed, "loss sample seed");
  summarize->add_option("--voxel", summary.voxel_m, "voxel edge of the summary map [m] (default 0.2)");
  summarize->add_flag("--compare-greedy", summary.compare_greedy, "also run greedy on the same loss");
  summarize->add_flag("--force", summary.force, "replace an existing summary folder written by kfsim");

  // usage errors exit 2 with CLI11's message; help exits 0; the first word that is not an option must name a
  // subcommand, also when --help follows it
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    if (word.empty() || word[0] == '-') continue;
    if (std::find(std::begin(kSubcommands), std::end(kSubcommands), word) == std::end(kSubcommands)) {
      std::fprintf(stderr, "kfsim: error: unknown subcommand '%s' (expected simulate, run, scene, config or summarize)\n%s",
                   word.c_str(), app.help().c_str());
      return 2;
    }
    break;
  }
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

  try {
    if (simulate->parsed()) return cmd_simulate(scenario_path, out, force, threads);
    if (run->parsed()) return cmd_run(scenario_path, out, force, threads);
    if (scene->parsed()) return cmd_scene(scenario_path, out, force);
    if (summarize->parsed()) {
      if (keyframes->count() > 0 && summary.keyframes < 1)
        throw std::invalid_argument("--keyframes: need K >= 1, got " + std::to_string(summary.keyframes));
      summary.in = summary_in;
      summary.out = summary_out;
      summary.poses = summary_poses;
      return cmd_summarize(summary);
    }
    if (config->parsed()) {
      // the checks simulate and run make before any work: scene, route, sensor mode, vehicle
      const sim::Scenario scenario = scenario_from(scenario_path);
      const scenes::Scene world = checked_scene(scenario, scenario_path);
      (void)sim::make_intrinsics(scenario.lidar);
      const sim::Vehicle vehicle(world, scenario.vehicle, scenario.imu, scenario.seed);
      std::cout << sim::to_json(scenario).dump(2) << "\n";
      return 0;
    }
  } catch (const sim::Interrupted& e) {
    // the staged output was removed while the exception unwound
    std::fprintf(stderr, "kfsim: %s; unfinished output removed\n", e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    // config and output errors already name the file; others get the scenario file for context
    const bool named = dynamic_cast<const sim::ConfigError*>(&e) != nullptr ||
                       dynamic_cast<const sim::OutputError*>(&e) != nullptr;
    std::fprintf(stderr, "kfsim: error: %s%s\n", named || scenario_path.empty() ? "" : (scenario_path + ": ").c_str(),
                 e.what());
    return 2;
  }
  return 1;
}
