#pragma once
/// @file sweep.hpp
/// Sweeps: one `kfsim run` per point of a grid (seeds x scenario fields x base scenarios), executed by a local
/// process pool or as one Slurm job array, resumable, and collected into statistics over seeds.
///
/// The sweep file (YAML; unknown keys are errors):
///   name: corridor_stress                 free text (default: the file's stem)
///   base: ../scenarios/hallway.yaml       the scenario every run starts from: a path (relative to the sweep
///                                         file) or an inline mapping
///   seeds: [1, 2, 3] | {from: 1, to: 5}   the scenario's `seed` per run (default: the base's seed)
///   axes:                                 scenario fields by dotted path, each with a list of values (scalars
///     scene.hallway.feature_density: [0, 0.1, 0.2]      or mappings, merged over the field); the special axis
///     lidar: [{model: os0-32}, {model: os1-128}]          `scenario` lists whole base scenarios (paths or
///     scenario: [../scenarios/forest.yaml, ...]          mappings) and replaces `base`
///   strategies: [...]                     replaces the base's strategy list (as in a scenario file)
///   reference: dlio                       the strategy the others are compared with (default: the first)
///   resources: {cpus: 1, mem_mb: 4000, time_min: 30, partition: ""}   per run (Slurm) and the run's --threads
///   bootstrap: {resamples: 4000, seed: 1}
/// Runs are numbered in grid order: the axes as listed (first outermost), seeds innermost. Each run's scenario is
/// the base with the axis values applied, checked by the scenario parser (an unknown field is an error naming
/// it), and written to DIR/runs/NNNN/scenario.yaml.
///
/// The sweep folder DIR:
///   DIR/plan.json                  the expanded grid (what collect reads); marks DIR as a sweep folder
///   DIR/runs/NNNN/scenario.yaml    the run's resolved scenario
///   DIR/runs/NNNN/run/             `kfsim run` output; run/metrics.json present = the run is done
///   DIR/runs/NNNN/attempt-K.log    output of attempt K; attempts.log: one line per start and per end
///   DIR/runs/NNNN/status.json      the last attempt: exit code, log, wall time
///   DIR/slurm/sweep-K.sbatch       the K-th job array script; DIR/slurm/task-JOB_TASK.log its tasks' output
///   DIR/sweep.json, DIR/report.md, DIR/plot_*.png    written by collect
/// Every file the sweep writes whole (plan.json, scenario.yaml, status.json, the sbatch scripts, sweep.json,
/// report.md, the figures) is staged as one file (io::StagedOutput) and swapped into place complete; the logs
/// (attempts.log, attempt-K.log, slurm/jobs.txt, the sbatch and task logs) grow as they are written.
/// A run is done once its run/metrics.json exists (kfsim run writes the folder staged, so it is complete); a
/// rerun of the sweep skips done runs and runs the others again (one lock per run makes a run execute once
/// even when two executors meet). A done run whose kfsim exited 3 (vehicle) or 4 (odometry) is kept: its
/// failed strategies are counted and left out of every statistic.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "kf/io/run_metrics.hpp"

namespace kf::reports {

/// A sweep problem (bad sweep file, bad folder, sbatch missing or failing); the message names the file or program.
class SweepError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One axis: a scenario field by dotted path (or `scenario`) and its values.
struct SweepAxis {
  /// e.g. "scene.hallway.feature_density"; "scenario" = base scenarios; "set" = values that each set several
  /// fields together ({label: NAME, dotted.field: value, ...}, labelled NAME)
  std::string field;
  /// each value as text: scalars as written; mappings by their values without the keys ("os0-32 1024 10"),
  /// unless two would read the same (then flow YAML); files: stem
  std::vector<std::string> labels;
  std::vector<std::string> values_yaml;  ///< each value as YAML text (a scenario axis: the scenario's YAML)
  bool numeric = false;                  ///< every value is a number (plots put it on a numeric x axis)
  std::vector<double> numbers;           ///< the values when numeric
};

/// What one run may use.
struct SweepResources {
  int cpus = 1;           ///< CPUs per run: Slurm --cpus-per-task and the run's --threads
  int mem_mb = 4000;      ///< memory per run [MB]: Slurm --mem
  int time_min = 30;      ///< time limit per run [min]: Slurm --time
  std::string partition;  ///< Slurm partition; empty = the cluster's default
  /// The sweep file's resources block (io/config_io.hpp's visitors).
  template <class V> void fields(V& v) {
    v.num("cpus", cpus, 1, 256, "");
    v.num("mem_mb", mem_mb, 64, 4 * 1024 * 1024, "MB");
    v.num("time_min", time_min, 1, 60 * 24 * 30, "min");
    v.text("partition", partition);
  }
};

/// One point of the grid.
struct SweepRun {
  int index = 0;                ///< position in grid order; names DIR/runs/NNNN and the Slurm array task
  std::uint64_t seed = 0;
  std::vector<int> value_index; ///< per axis, the index of its value
  std::string scenario_yaml;    ///< the resolved scenario (checked by the scenario parser)
};

/// An expanded sweep.
struct Sweep {
  std::string name;
  std::filesystem::path file;
  std::vector<std::uint64_t> seeds;
  std::vector<SweepAxis> axes;
  std::vector<std::string> strategies;  ///< names, in the scenario's order
  std::string reference;                ///< compared against the others in the paired statistics
  SweepResources resources;
  int bootstrap_resamples = 4000;
  std::uint64_t bootstrap_seed = 1;
  std::vector<SweepRun> runs;
};

/// Reads and expands @p file. Throws SweepError or sim::ConfigError naming the file, key and value.
Sweep load_sweep(const std::filesystem::path& file);

/// How to execute a sweep.
struct SweepOptions {
  std::filesystem::path out;     ///< the sweep folder
  bool slurm = false;            ///< submit a job array through sbatch instead of the local pool
  bool wait = false;             ///< slurm: follow the job to its end (sbatch --wait), then collect
  int jobs = 1;                  ///< local: runs at once; slurm: array throttle (0 = none)
  bool yes = false;              ///< allow more than max_runs runs
  int max_runs = 200;            ///< refuse bigger sweeps without yes
  std::string sbatch = "sbatch"; ///< the submit program (looked up on PATH)
  std::filesystem::path kfsim;   ///< the kfsim that runs each point (empty: this program, /proc/self/exe)
};

/// Expands the sweep, prepares DIR and executes the runs that are not done; afterwards (local, or slurm with
/// wait) collects. Returns 0 when every run is done and none failed, 1 when some failed or are not done,
/// 128 + signal when SIGINT/SIGTERM stopped it (running runs are stopped and run again next time).
/// Throws SweepError / sim::ConfigError for bad input (before any run starts).
int run_sweep(const std::filesystem::path& sweep_file, const SweepOptions& options);

/// Executes run @p index of the sweep in @p dir (what each Slurm array task calls): takes the run's lock, skips
/// it when done, else runs `kfsim run` and records the attempt. Returns 0 when the attempt was recorded (the
/// run's own exit code is in its status.json), 2 for a bad folder or index, 128 + signal when interrupted.
int run_sweep_task(const std::filesystem::path& dir, int index, const std::filesystem::path& kfsim = {});

/// Reads every run of @p dir and writes DIR/sweep.json, DIR/report.md and DIR/plot_*.png; returns sweep.json.
/// Statistics are over seeds, per cell (a combination of axis values) and strategy; only strategies that did
/// not fail enter them; paired differences use the runs where both strategies did not fail. Fields that hold
/// timings are listed in sweep.json's "timing_fields". Throws SweepError for a folder that is not a sweep.
nlohmann::json collect_sweep(const std::filesystem::path& dir);

/// The metrics collect summarises: key in sweep.json, the figure of a strategy's metrics (none without data),
/// scale, title.
struct SweepMetric {
  const char* key;
  std::optional<double> (*figure)(const io::StrategyMetrics&);
  double scale;
  const char* title;
  bool timing;  ///< a measured time: differs between machines and runs (left out of bit-for-bit comparisons)
};
const std::vector<SweepMetric>& sweep_metrics();

}  // namespace kf::reports
