// kfsim: one program, one subcommand per stage.
//   kfsim simulate [SCENARIO.yaml] --out DIR [--force] [--threads N]   write a dataset
//   kfsim run      [SCENARIO.yaml] --out DIR [--force] [--threads N]   simulate, run the odometry, score it
//   kfsim scene    [SCENARIO.yaml] --out FILE.ply [--force]            export the scene's triangles and route
//   kfsim config   [SCENARIO.yaml]                                     print the resolved scenario as JSON
// Without a scenario file the built-in default scenario is used.

#include <CLI/CLI.hpp>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "kf/reports/run.hpp"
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
  const nlohmann::json m = reports::run_experiment(scenario, out, force, threads);
  const auto& vehicle = m["vehicle"];
  const std::string vehicle_status = vehicle["stuck"].get<bool>()       ? "STUCK"
                                     : vehicle["off_route"].get<bool>() ? "OFF ROUTE"
                                     : vehicle["finished"].get<bool>()  ? "route finished"
                                                                        : "on route";
  std::printf("%s: vehicle %s (%.0f %% of the route), %.1f m driven\n", out.c_str(), vehicle_status.c_str(),
              100.0 * vehicle["route_fraction"].get<double>(), m["path_length_m"].get<double>());
  for (const auto& s : m["strategies"]) {
    const auto& sm = s["metrics"];
    const auto& ate = sm["ate"];
    std::printf("  %s: %d scans (%d not ok, %d calibrating), ATE %.3f m 4-DoF (%.3f m SE(3), tilt %.2f deg rms), "
                "drift %s %% (short segments), %d keyframes (%.1f MB), %s keyframes/submap, degenerate %d of %d, "
                "%.1f ms/scan mean%s\n",
                s["name"].get<std::string>().c_str(), sm["scans"].get<int>(), sm["scans_not_ok"].get<int>(),
                sm["scans_imu_calibrating"].get<int>(), ate["position_yaw_aligned"]["rmse_m"].get<double>(),
                ate["se3_aligned"]["rmse_m"].get<double>(), ate["position_yaw_aligned"]["tilt_rmse_deg"].get<double>(),
                fixed_or_na(sm["rpe"]["short"]["translation_percent"], "%.2f").c_str(),
                sm["keyframes"]["count"].get<int>(), sm["keyframes"]["bytes"].get<double>() / 1e6,
                fixed_or_na(sm["submap_keyframes"]["mean"], "%.1f").c_str(), sm["degenerate"]["scans"].get<int>(),
                sm["degenerate"]["scans_aligned"].get<int>(), sm["time_ms"]["total"]["mean"].get<double>(),
                sm["estimate_frozen"].get<bool>() ? ", ESTIMATE FROZEN" : "");
  }
  std::printf("%s/comparison.md: the comparison table\n", out.c_str());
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

/// The subcommands, for the check that runs before CLI11 (which would show the main help for "kfsim simulat
/// --help" and exit 0).
constexpr const char* kSubcommands[] = {"simulate", "run", "scene", "config"};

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

  // usage errors exit 2 with CLI11's message; help exits 0; the first word that is not an option must name a
  // subcommand, also when --help follows it
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    if (word.empty() || word[0] == '-') continue;
    if (std::find(std::begin(kSubcommands), std::end(kSubcommands), word) == std::end(kSubcommands)) {
      std::fprintf(stderr, "kfsim: error: unknown subcommand '%s' (expected simulate, run, scene or config)\n%s",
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
