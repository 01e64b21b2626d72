#pragma once
/// @file run.hpp
/// The experiment runner: simulate a scenario in memory once, run every strategy's odometry on what the robot
/// would see (scans, IMU, extrinsic), and score each against the simulator's ground truth.
///   DIR/groundtruth_tum.txt                         ground-truth T_world_sensor at the scan stamps
///   DIR/comparison.md                               one row per strategy: the paper's comparison
///   DIR/metrics.json                                per strategy its metrics, the vehicle status, "failures"
///   DIR/memory.csv                                  the process's resident memory after every scan
///   DIR/NAME/estimate_tum.txt, estimate_kitti.txt   strategy NAME's estimated T_world_sensor per scan
///   DIR/NAME/groundtruth_kitti.txt                  ground truth at the stamps of NAME/estimate_kitti.txt, line
///                                                   for line (not written when some have no ground truth)
///   DIR/NAME/scans.csv                              one row per scan: status, time split, lambda_min, flags ...
///   DIR/NAME/descriptors.bin                        per estimated pose its descriptor (kfsim summarize --in DIR/NAME)
///   DIR/NAME/metrics.json                           ATE (SE(3), 4-DoF, origin), RPE, keyframes, bytes, times ...
/// Written under DIR.partial-PID and swapped into place when complete (metrics.json marks a complete run).
/// DIR/comparison.md is comparison.hpp's table; report.md (report.hpp) is written into the staging before the swap.

#include <nlohmann/json.hpp>

#include <filesystem>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "kf/core/metrics.hpp"
#include "kf/core/odometry.hpp"
#include "kf/io/descriptor_file.hpp"
#include "kf/io/output.hpp"
#include "kf/io/run_metrics.hpp"
#include "kf/reports/report.hpp"
#include "kf/sim/scenario.hpp"

namespace kf::reports {

/// One odometry run scored against ground truth.
struct RunScore {
  io::StrategyMetrics metrics;     ///< scans, status counts, ATE (SE(3), 4-DoF, origin), RPE, keyframes, times ...
  std::vector<PoseErrorSample> pose_errors;  ///< per estimated pose, after position + yaw alignment
  int scans_not_ok = 0;            ///< processed scans whose status is not ok (calibration scans excluded)
  int scans_calibrating = 0;       ///< scans inside the static IMU calibration window
  int scans_aligned = 0;           ///< ok scans aligned against a submap
  int scans_degenerate = 0;        ///< of those, flagged degenerate
  bool frozen = false;             ///< the estimate moved less than half the true path
};

/// What scoring needs of a strategy's scan records, gathered one record at a time, so that a long run need not
/// keep them (StrategyRun writes each out as it comes): per estimate pose its degenerate flag, and the counts,
/// reasons, sums and every timing column. Means are over the aligned scans (not the first keyframe).
struct ScanTally {
  ScanTally();
  /// Adds one record (in register_scan order).
  void add(const ScanRecord& record);

  std::size_t records = 0;                     ///< records added
  std::vector<bool> flagged;                   ///< per estimate pose: its scan was ok and flagged degenerate
  int remapped = 0;                            ///< ok scans with a direction held at the prediction
  /// every column of the record in ms (scan_record_columns()), with its values over the scans
  std::vector<std::pair<const ScanColumn*, std::vector<double>>> times_ms;
  std::map<std::string, int> statuses, stop_reasons, keyframe_reasons;
  double lambda_sum = 0.0, submap_sum = 0.0;
  std::size_t evaluations = 0, pruned = 0;
  int aligned = 0, not_ok = 0, calibrating = 0, degenerate = 0;
};

/// Scores @p odometry's trajectory and records against @p ground_truth (T_world_sensor at the scan stamps).
/// Means over scans are over the aligned ones and carry the count of scans that were not ok; a figure without
/// data (no RPE segment, no aligned scan) is null. Without ground truth (empty) ATE, RPE and the path lengths are
/// null and the estimate is not judged frozen; everything else is reported. With @p degenerate_axis (the scene's
/// ground-truth degenerate direction, a corridor's axis) the errors along and across it are scored too.
RunScore score_run(const Odometry& odometry, const std::vector<StampedPose>& ground_truth,
                   const AxisField* degenerate_axis = nullptr);
/// The same with the records already tallied (@p tally holds every record of the run, in order; the odometry's
/// own records() are not read).
RunScore score_run(const Odometry& odometry, const ScanTally& tally, const std::vector<StampedPose>& ground_truth,
                   const AxisField* degenerate_axis = nullptr);

/// The part of score_run that needs only the trajectory, for an estimate from any system (kfsim score, score.hpp):
/// ATE (SE(3), 4-DoF, origin), RPE, path lengths, the frozen-estimate judgement, degenerate stretches over
/// @p flagged (one entry per estimate pose: its scan was flagged degenerate) with @p scans_remapped recorded, and
/// with @p degenerate_axis the errors along and across it. Fills those fields of metrics, pose_errors and frozen;
/// the per-scan fields stay at their defaults. Poses are associated with @p ground_truth by exact stamps.
RunScore score_trajectory(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& ground_truth,
                          const std::vector<bool>& flagged, int scans_remapped,
                          const AxisField* degenerate_axis = nullptr);

/// Length of the path through @p poses' positions [m].
double path_length(const std::vector<StampedPose>& poses);

/// scans.csv: one row per register_scan call, one column per entry of scan_record_columns() (scan_record.hpp:
/// status, time split, lambda_min per correspondence, degenerate flag, weakest direction in the world frame,
/// Alg. 1's descriptor distance and gamma, Alg. 2's evaluations and pruning ...), then the 4-DoF position and tilt
/// error against ground truth (position_error_m [m], tilt_error_deg [deg]; empty without a matched pose).
/// The header line, and one record's cells up to the error cells (each followed by a comma; a text cell never
/// holds the separator or a line break).
std::string scans_csv_header();
std::string scans_csv_cells(const ScanRecord& record);

/// scans.csv's last two cells for one pose, position_error_m and tilt_error_deg ("%.4f,%.4f"), or two empty cells
/// (",") where it has no matched pose (@p e null).
std::string pose_error_cells(const PoseErrorSample* e);

/// The process's resident set size now, from /proc/self/statm [B]; 0 where it cannot be read.
std::size_t current_rss_bytes();

/// One sampled scan's true occupancy for the descriptor-overlap check: its voxels in the world frame.
struct OverlapSample {
  TimeNs stamp = 0;                ///< the scan's stamp [ns]
  std::vector<VoxelKey> voxels;    ///< sorted unique voxels of its returns at their true poses
};

/// The voxel edge of the descriptor-overlap check [m] (the learned descriptor's grading uses the same).
inline constexpr double kOverlapVoxelM = 0.5;

/// How many scans apart the overlap check samples a drive of @p scans: every 5th, or sparser so that at most 250
/// are kept (31,125 pairs at most, whatever the drive's length).
int overlap_sample_every(std::size_t scans);

/// Spearman's rho between @p descriptors' distances and the Jaccard overlap of @p samples over every pair of the
/// samples that have a descriptor (matched by stamp); the fields of io::DescriptorOverlapMetrics.
io::DescriptorOverlapMetrics descriptor_overlap(const io::DescriptorFile& descriptors,
                                                std::span<const OverlapSample> samples, int every, double voxel_m);

/// Every strategy's odometry over one stream of scans (with the IMU samples since the previous scan) and the
/// ground truth when there is one: the one runner `kfsim run` uses for a simulation in memory and for a bag
/// (bag_run.hpp), so both are scored and written by the same code.
///
/// Memory stays flat over a long run: the staging folder DIR.partial-PID is made at the start and each scan's
/// records go to it as they come (NAME/scans.csv's cells, NAME/descriptors.bin's record, memory.csv's row), so
/// what grows per scan beyond the strategies' maps is per strategy its pose (136 B), its timing columns (8 B
/// each), a flag, and per scan the ground-truth pose. A SIGINT or SIGTERM ends the run at the next scan
/// (io::Interrupted) with the staging removed and DIR untouched.
class StrategyRun {
 public:
  /// @p strategies with their odometry configuration as run (extrinsic set), written to @p out (replaced only with
  /// @p force, and only if it is a kfsim output; checked here, before any work); up to @p threads of them
  /// register each scan at once (1: one after another; <= 0: all hardware threads). Exact for any count: a
  /// strategy's estimate depends on its own state only; only the measured times change. Throws io::OutputError.
  StrategyRun(std::vector<sim::Strategy> strategies, const std::filesystem::path& out, bool force, int threads = 1);
  ~StrategyRun();
  StrategyRun(const StrategyRun&) = delete;
  StrategyRun& operator=(const StrategyRun&) = delete;

  /// Every strategy registers @p scan with @p imu (samples since the previous scan, time order); their records go
  /// to the staging. Throws io::Interrupted once SIGINT or SIGTERM arrived, io::OutputError when a write fails.
  void add_scan(const OdometryScan& scan, std::span<const ImuSample> imu);
  /// Ground-truth T_world_sensor at a scan stamp (none at all: the run is reported without ATE and RPE).
  void add_truth(const StampedPose& T_world_sensor) { ground_truth_.push_back(T_world_sensor); }
  const std::vector<StampedPose>& ground_truth() const { return ground_truth_; }
  /// The scene's degenerate direction field (a corridor's axis): each strategy is also scored along and across it.
  void set_degenerate_axis(AxisField axis_at) { degenerate_axis_ = std::move(axis_at); }
  /// A scan's true occupancy (a simulation knows it), given before add_scan of that scan: every strategy's
  /// descriptor is checked against the true overlap of these samples (metrics descriptor_overlap), taken every
  /// @p every scans.
  void add_overlap_sample(OverlapSample sample, int every) {
    overlap_.push_back(std::move(sample));
    overlap_every_ = every;
  }

  /// Judges every strategy's map with @p check when writing (metrics map_check; a simulation with map_check on).
  /// check gets T_truth_estimate, which places the estimate's world frame in the true one by the first scan with
  /// both (the map as the robot built it, started at its true pose: drift shows as map error).
  using MapCheck = std::function<io::MapCheckMetrics(const Odometry&, const Iso3d& T_truth_estimate)>;
  void set_map_check(MapCheck check) { map_check_ = std::move(check); }
  /// Writes each strategy's map as DIR/NAME/keyframes/*.pcd (sim::MapCheckConfig::keep_clouds), and with the map
  /// check its summaries as DIR/NAME/keyframes/summary_75.txt and summary_300.txt (the chosen ids, one per line,
  /// ascending; the NNNNNN of the PCDs).
  void keep_map_clouds(bool keep) { keep_clouds_ = keep; }

  /// Scores every strategy, finishes the files (layout above) and swaps the staging into place; call once, after
  /// the last scan. @p header holds what the input adds to metrics.json (format, scenario, vehicle, input,
  /// failures so far, wall_seconds); this adds the strategies, path_length_m, peak_rss_bytes and each strategy's
  /// failures. report.md is written when @p report is given and there is ground truth. Returns the metrics
  /// written.
  io::RunMetrics write(io::RunMetrics header, const ReportOptions* report);

 private:
  struct Spool;  // one strategy's records on their way to the staging, and their tally
  std::vector<sim::Strategy> strategies_;
  std::vector<std::unique_ptr<Odometry>> odometries_;
  int threads_ = 1;  // strategies registering a scan at once
  std::unique_ptr<io::StagedOutput> staged_;
  std::vector<std::unique_ptr<Spool>> spools_;  // per strategy
  io::OutFile memory_;  // memory.csv: index,stamp_ns,rss_bytes after every scan
  std::size_t scans_ = 0;
  std::vector<StampedPose> ground_truth_;
  AxisField degenerate_axis_;  // empty: the scene has none
  std::vector<OverlapSample> overlap_;  // empty: no descriptor_overlap (a bag has no true scans)
  int overlap_every_ = 0;
  MapCheck map_check_;  // empty: no map check
  bool keep_clouds_ = false;
};

/// Runs @p scenario and writes the folder @p out (replaced only with @p force, and only if it is a kfsim
/// output). @p threads overrides scenario.threads for the LiDAR when > 0. Returns the metrics that were written.
/// Throws std::runtime_error / std::invalid_argument with a message naming what is wrong.
io::RunMetrics run_experiment(const sim::Scenario& scenario, const std::filesystem::path& out, bool force,
                              int threads);

/// The exit status `kfsim run` gives for a finished run's @p metrics (DIR/metrics.json): 3 when the vehicle went off
/// its route or got stuck, 4 when a strategy failed (metrics.failures not empty), else 0.
int run_exit_code(const io::RunMetrics& metrics);

/// Peak resident set size of this process so far [bytes].
std::size_t peak_rss_bytes();

}  // namespace kf::reports
