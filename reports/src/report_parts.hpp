#pragma once
// The parts of report.md's writer (report.hpp), shared by its three files:
//   report_input.cpp    reads the run folder: metrics.json, ground truth, each strategy's scans.csv and estimate
//   report_figures.cpp  the gnuplot figures and the OSMesa snapshots
//   report.cpp          write_report itself and report.md's text
// Internal to kf_reports; not installed.

#include <nlohmann/json.hpp>

#include <Eigen/Geometry>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "kf/core/geometry.hpp"
#include "kf/io/output.hpp"
#include "kf/io/run_metrics.hpp"
#include "kf/reports/plot.hpp"
#include "kf/reports/report.hpp"

namespace kf::reports::report_parts {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The scans.csv columns the report uses, one entry per row (NaN for an empty cell).
struct ScanTable {
  std::vector<double> t_s;              ///< since the first scan [s]
  std::vector<std::string> status;
  std::vector<double> total_ms, submap_keyframes, lambda_min_tt, position_error_m;
  std::vector<double> map_mb;           ///< the map after the scan [MB] (NaN: not recorded)
  std::vector<int> degenerate, correspondences, keyframe_added;
  std::vector<TimeNs> stamp_ns;

  /// A scan aligned against a submap (ok and not the first keyframe): the figures' samples.
  bool aligned(std::size_t i) const { return status[i] == "ok" && correspondences[i] > 0; }
};

/// memory.csv: the process's resident memory after each scan (empty for a run without the file).
struct MemoryTable {
  std::vector<double> t_s;     ///< since the first scan [s]
  std::vector<double> rss_mb;  ///< [MB] (NaN: not measured)
};

/// One strategy as the report sees it.
struct StrategyData {
  std::string name;
  io::StrategyMetrics metrics;
  ScanTable scans;
  std::vector<StampedPose> estimate;
  Iso3d T_gt_est = Iso3d::Identity();  ///< position + yaw alignment of the estimate to ground truth
  std::string color;
};

/// Everything the report reads from a run folder.
struct RunData {
  io::RunMetrics metrics;                 ///< DIR/metrics.json
  nlohmann::json scenario;                ///< its scenario (sim's JSON; {name} for a bag)
  std::vector<std::string> failures;      ///< its failures
  std::vector<StampedPose> ground_truth;  ///< DIR/groundtruth_tum.txt
  std::vector<StrategyData> strategies;   ///< in metrics.json's order, each with its palette colour
  MemoryTable memory;                     ///< DIR/memory.csv
};

/// Reads every input of the report; throws std::runtime_error naming the file that is missing or unreadable.
RunData read_run(const std::filesystem::path& run_dir);

/// Where a report file goes: a new file in the output folder, never written through a link into an older run.
class ReportFiles {
 public:
  explicit ReportFiles(const std::filesystem::path& dir) : dir_(dir) {}
  std::filesystem::path path(const std::filesystem::path& relative) const {
    return io::fresh_output_file(dir_ / relative);
  }

 private:
  std::filesystem::path dir_;
};

// ---- numbers in the text

/// @p value formatted with @p fmt; "n/a" when not finite.
std::string format(const char* fmt, double value);
/// The number at @p pointer of @p j, scaled and formatted; "n/a" when missing or null.
std::string cell(const nlohmann::json& j, const char* pointer, const char* fmt, double scale = 1.0);
/// @p value scaled and formatted; "n/a" without one (or when not finite).
std::string cell(const std::optional<double>& value, const char* fmt, double scale = 1.0);
/// The value at @p pointer of @p j as text (strings as they are, others as JSON); @p fallback when missing or null.
std::string text_at(const nlohmann::json& j, const char* pointer, const std::string& fallback = "n/a");

/// Count, mean, extremes and 95th percentile of the finite values of a sample (NaN for none).
struct Stat {
  int n = 0;
  double mean = kNaN, min = kNaN, max = kNaN, p95 = kNaN;
};
Stat stat_of(std::vector<double> v);

/// The column's values on aligned scans, NaN elsewhere (the line breaks there).
std::vector<double> on_aligned(const ScanTable& t, const std::vector<double>& column);
/// Time per scan, NaN on the scans of the IMU calibration (they are not processed).
std::vector<double> processed_total_ms(const ScanTable& t);
/// Runs of consecutive degenerate scans, each widened by half a scan period on both sides [s].
std::vector<Interval> degenerate_stretches(const ScanTable& t);

// ---- figures (report_figures.cpp), each written through @p files

/// report_submap.png: keyframes per submap, lambda_min per correspondence, time per scan.
void draw_submap_figure(const RunData& run, const PlotOptions& plot, const ReportFiles& files);
/// report_memory.png: each strategy's map bytes and the process's resident memory over the run.
void draw_memory_figure(const RunData& run, const PlotOptions& plot, const ReportFiles& files);
/// report_trajectory.png: ground truth and every aligned estimate from above; returns the xy box of the tracks.
Eigen::AlignedBox2d draw_trajectory_figure(const RunData& run, const PlotOptions& plot, const ReportFiles& files);
/// report_error.png: the 4-DoF position error along the run, degenerate stretches shaded.
void draw_error_figure(const RunData& run, const PlotOptions& plot, const ReportFiles& files);
/// One snapshot image (its path in the run folder) and what it shows, in words.
struct Snapshot {
  std::string file;
  std::string caption;
};
/// NAME/snapshot.png (top view) for every strategy, framing @p xy_box; where the run kept the strategy's map
/// (NAME/keyframes/) also NAME/snapshot_oblique.png (perspective) and NAME/snapshot_summary_K.png for each Alg. 3
/// summary it wrote (NAME/keyframes/summary_K.txt: those keyframe clouds only). Returns each strategy's snapshots.
std::vector<std::vector<Snapshot>> draw_snapshots(const std::filesystem::path& run_dir, const RunData& run,
                                                  const ReportOptions& options, const Eigen::AlignedBox2d& xy_box,
                                                  const ReportFiles& files);

}  // namespace kf::reports::report_parts
