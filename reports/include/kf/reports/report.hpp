#pragma once
/// @file report.hpp
/// report.md for a finished `kfsim run` folder (layout in run.hpp), with its figures beside it:
///   DIR/report.md                 failures first, the paper's end-to-end table per strategy, the time split, the
///                                 figures with their numbers in the text, the run's manifest
///   DIR/report_submap.png         three panels over the run: keyframes per submap, lambda_min per correspondence,
///                                 time per scan; one line per strategy (from DIR/NAME/scans.csv)
///   DIR/report_trajectory.png     top view: ground truth and each estimate, aligned by position + yaw (as the
///                                 4-DoF ATE)
///   DIR/report_error.png          4-DoF position error along the run, every strategy on one axis, shaded
///                                 where a strategy flagged its scan degenerate
///   DIR/NAME/snapshot.png         off-screen top view (OSMesa): the map, ground truth (black), strategy NAME's
///                                 aligned estimate (orange) and its keyframes (axes)
///   DIR/NAME/snapshot_oblique.png the same in perspective, where the run kept the strategy's map
///   DIR/NAME/snapshot_summary_K.png  top view of an Alg. 3 summary the run wrote (NAME/keyframes/summary_K.txt,
///                                 K = 75, 300): those keyframe clouds and axes only, framed as snapshot.png
/// The map of a snapshot is the strategy's keyframe clouds when DIR/NAME/keyframes/*.pcd exist (placed by their
/// PCD viewpoint, then aligned), else the scene itself, rebuilt from metrics.json's "scenario" and sampled on its
/// surfaces (canopy and ceilings left out so the top view shows the ground plan); the report says which.
///
/// Inputs: DIR/metrics.json ("strategies": [{name, metrics}], "failures", "scenario", "vehicle", ...),
/// DIR/groundtruth_tum.txt, DIR/NAME/{estimate_tum.txt, scans.csv}; all are read before anything is written.
/// The report is written into a staged folder and appears with it: kfsim run writes it into the run's staging
/// before the swap; kfsim report (update_report) stages the whole run folder, so a failure leaves the folder as
/// it was. The same run folder gives the same report.md and PNG bytes on one machine (no time stamps).

#include <filesystem>
#include <string>

namespace kf::reports {

/// What write_report needs beyond the run folder.
struct ReportOptions {
  /// git commit of the code that made the run; empty = the commit the build was configured at (KF_GIT_COMMIT,
  /// read by CMake with `git rev-parse HEAD` at configure time)
  std::string git_commit;
  int threads = 0;                  ///< LiDAR threads the run used (--threads); 0 = the scenario's value
  int plot_width = 900;             ///< figure width [px]
  int plot_height = 600;            ///< figure height [px] (the error figure grows with the strategy count)
  int snapshot_width = 700;         ///< snapshot width [px]
  int snapshot_height = 500;        ///< snapshot height [px]
  bool snapshots = true;            ///< render DIR/NAME/snapshot.png (OSMesa)
  bool scene_map = true;            ///< without keyframe clouds, draw the rebuilt scene as the snapshot's map
  std::string gnuplot = "gnuplot";  ///< plotting program (looked up on PATH)
};

/// Reads the finished run folder @p run_dir and writes report.md and its figures (see above) into @p out_dir
/// (empty: into @p run_dir itself, for a folder that is already staged, as kfsim run's own). Throws
/// std::runtime_error naming the file that is missing or unreadable (nothing is written then), or the figure
/// that could not be drawn (gnuplot, OSMesa).
void write_report(const std::filesystem::path& run_dir, const ReportOptions& options = {},
                  const std::filesystem::path& out_dir = {});

/// write_report() for a committed run folder (kfsim report): the folder is staged whole (its files hard-linked)
/// and swapped in only when the report is complete, so at every instant, signals and power cuts included, it
/// holds the old report or the new one, never a mix; a failure leaves it as it was. Throws std::runtime_error
/// (io::OutputError for the staging).
void update_report(const std::filesystem::path& run_dir, const ReportOptions& options = {});

}  // namespace kf::reports
