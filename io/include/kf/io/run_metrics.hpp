#pragma once
/// @file run_metrics.hpp
/// The metrics of a `kfsim run` as types: StrategyMetrics is one strategy's DIR/NAME/metrics.json, RunMetrics the
/// run's DIR/metrics.json (the input, the vehicle, the failures and every strategy's metrics). Each block lists
/// its fields once (config_io.hpp's visitor calls), so writing and reading metrics.json happen here only:
/// JsonWriter writes them (nlohmann::json's sorted keys, its number format), JsonReader reads them back, and a file
/// read and written again is the same bytes. A figure without data (no RPE segment, no aligned scan, no ground
/// truth) is an empty optional, written as null.
/// Formats: kfsim-run-4 added each strategy's "degenerate_stretches" and "corridor", kfsim-run-5 its
/// "descriptor_overlap", kfsim-run-6 its "map_check"; an older file (and a strategy's file without them) is read
/// with the keys it lacks null.

#include <nlohmann/json.hpp>

#include <cstddef>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "kf/io/config_io.hpp"

namespace kf::io {

/// The format a run's metrics.json carries in "format".
inline constexpr const char* kRunMetricsFormat = "kfsim-run-6";

/// Summary of one per-scan time (core's TimeStats) [ms].
struct TimeSummary {
  std::size_t count = 0;  ///< scans timed
  double mean = 0.0;      ///< [ms]
  double median = 0.0;    ///< [ms]
  double p95 = 0.0;       ///< 95th percentile [ms]
  double max = 0.0;       ///< [ms]
  template <class V> void fields(V& v) {
    v.num("count", count, "");
    v.num("mean", mean, "ms");
    v.num("median", median, "ms");
    v.num("p95", p95, "ms");
    v.num("max", max, "ms");
  }
};

/// Absolute trajectory error under one alignment (core's AteResult).
struct AteMetrics {
  std::size_t matched = 0;          ///< associated pose pairs
  double rmse_m = 0.0;              ///< position error, root mean square [m]
  double mean_m = 0.0;              ///< [m]
  double median_m = 0.0;            ///< [m]
  double max_m = 0.0;               ///< [m]
  double rotation_rmse_deg = 0.0;   ///< rotation error, root mean square [deg]
  double tilt_rmse_deg = 0.0;       ///< roll/pitch error, root mean square [deg]
  double tilt_max_deg = 0.0;        ///< [deg]
  template <class V> void fields(V& v) {
    v.num("matched", matched, "");
    v.num("rmse_m", rmse_m, "m");
    v.num("mean_m", mean_m, "m");
    v.num("median_m", median_m, "m");
    v.num("max_m", max_m, "m");
    v.num("rotation_rmse_deg", rotation_rmse_deg, "deg");
    v.num("tilt_rmse_deg", tilt_rmse_deg, "deg");
    v.num("tilt_max_deg", tilt_max_deg, "deg");
  }
};

/// ATE three ways: SE(3)-aligned, position + yaw aligned (4-DoF), first poses coinciding.
struct AteBlock {
  AteMetrics se3_aligned, position_yaw_aligned, origin_aligned;
  template <class V> void fields(V& v) {
    v.sub("se3_aligned", se3_aligned);
    v.sub("position_yaw_aligned", position_yaw_aligned);
    v.sub("origin_aligned", origin_aligned);
  }
};

/// Drift over the segments of one length; the drift is empty when there is no segment.
struct RpeLengthMetrics {
  double length_m = 0.0;                           ///< nominal segment length [m]
  std::size_t segments = 0;                        ///< segments of this length
  std::optional<double> translation_percent;       ///< mean 100 |t_err| / L [%]
  std::optional<double> rotation_deg_per_m;        ///< mean angle(R_err) / L [deg/m]
  template <class V> void fields(V& v) {
    v.num("length_m", length_m, "m");
    v.num("segments", segments, "");
    v.opt("translation_percent", translation_percent, "%");
    v.opt("rotation_deg_per_m", rotation_deg_per_m, "deg/m");
  }
};

/// Relative pose error over a set of lengths (core's RpeResult): all segments together, then per length.
struct RpeMetrics {
  std::size_t segments = 0;                        ///< all segments of every length
  std::optional<double> translation_percent;       ///< [%]; empty without a segment
  std::optional<double> rotation_deg_per_m;        ///< [deg/m]; empty without a segment
  std::vector<RpeLengthMetrics> per_length;
  template <class V> void fields(V& v) {
    v.num("segments", segments, "");
    v.opt("translation_percent", translation_percent, "%");
    v.opt("rotation_deg_per_m", rotation_deg_per_m, "deg/m");
    v.list("per_length", per_length, RpeLengthMetrics{});
  }
};

/// RPE over the KITTI lengths (100-800 m) and over short segments (10-50 m).
struct RpeBlock {
  RpeMetrics kitti, short_segments;
  template <class V> void fields(V& v) {
    v.sub("kitti", kitti);
    v.sub("short", short_segments);
  }
};

/// The keyframes a strategy kept.
struct KeyframeMetrics {
  std::size_t count = 0;                           ///< keyframes at the end of the run
  std::size_t bytes = 0;                           ///< their stored bytes [B]
  std::string policy;                              ///< the keyframe policy's name
  std::map<std::string, int> reasons;              ///< keyframes added, by reason
  std::map<std::string, double> policy_figures;    ///< the policy's own figures, by name
  template <class V> void fields(V& v) {
    v.num("count", count, "");
    v.num("bytes", bytes, "B");
    v.text("policy", policy);
    v.counts("reasons", reasons, "");
    v.counts("policy_figures", policy_figures, "");
  }
};

/// The submap policy's work.
struct SubmapMetrics {
  std::string policy;                              ///< the submap policy's name
  std::map<std::string, int> stop_reasons;         ///< scans, by why the submap search stopped
  std::size_t evaluations = 0;                     ///< candidate evaluations done
  std::size_t evaluations_pruned = 0;              ///< evaluations skipped by pruning
  std::optional<double> pruned_share;              ///< pruned / (done + pruned); empty with none of either
  template <class V> void fields(V& v) {
    v.text("policy", policy);
    v.counts("stop_reasons", stop_reasons, "");
    v.num("evaluations", evaluations, "");
    v.num("evaluations_pruned", evaluations_pruned, "");
    v.opt("pruned_share", pruned_share, "");
  }
};

/// A mean over the aligned scans, with the count of scans that were not ok beside it.
struct ScanMean {
  std::optional<double> mean;                      ///< empty without an aligned scan
  int scans = 0;                                   ///< aligned scans averaged
  int scans_not_ok = 0;                            ///< scans left out: not ok
  template <class V> void fields(V& v) {
    v.opt("mean", mean, "");
    v.num("scans", scans, "");
    v.num("scans_not_ok", scans_not_ok, "");
  }
};

/// The aligned scans flagged degenerate (degeneracy d >= flag_threshold, kf/core/degeneracy.hpp).
struct DegenerateMetrics {
  int scans = 0;                                   ///< flagged scans
  std::optional<double> share;                     ///< of the aligned scans; empty without one
  int scans_aligned = 0;
  int scans_not_ok = 0;
  double flag_threshold = 0.0;                     ///< the threshold on d (the metric's unit)
  template <class V> void fields(V& v) {
    v.num("scans", scans, "");
    v.opt("share", share, "");
    v.num("scans_aligned", scans_aligned, "");
    v.num("scans_not_ok", scans_not_ok, "");
    v.num("flag_threshold", flag_threshold, "");
  }
};

/// Stretches of consecutive scans flagged degenerate and how the error grew inside them (origin-aligned errors,
/// kf/core/metrics.hpp degenerate_stretches), and the scans whose GICP held a direction at the prediction.
struct DegenerateStretchMetrics {
  int stretches = 0;                               ///< maximal runs of flagged scans
  int scans = 0;                                   ///< flagged scans matched with ground truth
  double time_s = 0.0;                             ///< time inside the stretches [s]
  double distance_m = 0.0;                         ///< true path inside them [m]
  std::optional<double> error_growth_percent;      ///< 100 sum |e_end - e_begin| / distance; empty: no distance
  double max_error_growth_m = 0.0;                 ///< the largest growth of one stretch [m]
  std::optional<double> along_growth_percent;      ///< the same along the degenerate axis; empty: no axis
  int scans_remapped = 0;                          ///< ok scans with a direction held at the prediction
  template <class V> void fields(V& v) {
    v.num("stretches", stretches, "");
    v.num("scans", scans, "");
    v.num("time_s", time_s, "s");
    v.num("distance_m", distance_m, "m");
    v.opt("error_growth_percent", error_growth_percent, "%");
    v.num("max_error_growth_m", max_error_growth_m, "m");
    v.opt("along_growth_percent", along_growth_percent, "%");
    v.num("scans_remapped", scans_remapped, "");
  }
};

/// Errors along and across the scene's degenerate axis (a corridor's), origin-aligned (kf/core/metrics.hpp
/// axis_errors); drift is the final error per metre of true path.
struct CorridorMetrics {
  double along_final_m = 0.0;                      ///< [m]
  double along_max_m = 0.0;                        ///< [m]
  double along_rms_m = 0.0;                        ///< [m]
  double along_drift_percent = 0.0;                ///< [%]
  double cross_final_m = 0.0;                      ///< [m]
  double cross_max_m = 0.0;                        ///< [m]
  double cross_rms_m = 0.0;                        ///< [m]
  double cross_drift_percent = 0.0;                ///< [%]
  template <class V> void fields(V& v) {
    v.num("along_final_m", along_final_m, "m");
    v.num("along_max_m", along_max_m, "m");
    v.num("along_rms_m", along_rms_m, "m");
    v.num("along_drift_percent", along_drift_percent, "%");
    v.num("cross_final_m", cross_final_m, "m");
    v.num("cross_max_m", cross_max_m, "m");
    v.num("cross_rms_m", cross_rms_m, "m");
    v.num("cross_drift_percent", cross_drift_percent, "%");
  }
};

/// Does the strategy's scan descriptor tell overlap? Spearman's rho between the descriptor distance of two scans
/// and their true overlap (Jaccard index of the scans' voxels in the world frame, each return at its true pose),
/// over every pair of the sampled scans (every k-th scan with a pose). Negative is right: the more two scans
/// overlap, the closer their descriptors; -1 orders every pair as the true overlap does.
struct DescriptorOverlapMetrics {
  int scans = 0;                                   ///< sampled scans with a descriptor
  std::size_t pairs = 0;                           ///< scan pairs ranked
  int every = 0;                                   ///< every k-th scan of the drive was sampled
  double voxel_m = 0.0;                            ///< voxel edge of the overlap [m]
  std::optional<double> spearman;                  ///< rho(overlap, descriptor distance); empty under 3 pairs
  template <class V> void fields(V& v) {
    v.num("scans", scans, "");
    v.num("pairs", pairs, "");
    v.num("every", every, "");
    v.num("voxel_m", voxel_m, "m");
    v.opt("spearman", spearman, "");
  }
};

/// One map judged on the true scene (sim/surface_distance.hpp): its points' distance to the true surfaces and its
/// share of the voxels the sensor saw.
struct MapAccuracyEntry {
  int keyframes = 0;                               ///< keyframes in the map (0: a keyframe-free map)
  std::size_t points = 0;                          ///< map points judged
  std::size_t bytes = 0;                           ///< what the map holds (its keyframes' bytes, or the map's) [B]
  double mean_m = 0.0;                             ///< mean distance to the nearest true surface (capped) [m]
  double p95_m = 0.0;                              ///< its 95th percentile [m]
  std::size_t far_points = 0;                      ///< points at or beyond the cap
  std::size_t covered_voxels = 0;                  ///< seen voxels holding a map point
  double coverage = 0.0;                           ///< covered / seen voxels
  double seconds = 0.0;                            ///< summaries: the summarizer's wall time [s] (0 for the dense map)
  /// summaries: the chosen keyframe ids, ascending. Not in metrics.json: a run that keeps its clouds writes them
  /// as NAME/keyframes/summary_K.txt beside the keyframes' PCDs (kf/reports/run.hpp)
  std::vector<int> ids;
  template <class V> void fields(V& v) {
    v.num("keyframes", keyframes, "");
    v.num("points", points, "");
    v.num("bytes", bytes, "B");
    v.num("mean_m", mean_m, "m");
    v.num("p95_m", p95_m, "m");
    v.num("far_points", far_points, "");
    v.num("covered_voxels", covered_voxels, "");
    v.num("coverage", coverage, "");
    v.num("seconds", seconds, "s");
  }
};

/// The strategy's map against the true scene (scenario map_check): the dense map (every keyframe at its estimated
/// pose, or a keyframe-free map's points) and, where there are more keyframes, Alg. 3 summaries of 75 and 300.
struct MapCheckMetrics {
  double voxel_m = 0.0;                            ///< coverage voxel edge [m]
  double max_m = 0.0;                              ///< distance cap [m]
  std::size_t seen_voxels = 0;                     ///< voxels holding a true return of any scan
  std::string summarizer;                          ///< the summaries' method
  MapAccuracyEntry dense;
  std::optional<MapAccuracyEntry> summary_75;      ///< empty with 75 keyframes or fewer
  std::optional<MapAccuracyEntry> summary_300;     ///< empty with 300 keyframes or fewer
  template <class V> void fields(V& v) {
    v.num("voxel_m", voxel_m, "m");
    v.num("max_m", max_m, "m");
    v.num("seen_voxels", seen_voxels, "");
    v.text("summarizer", summarizer);
    v.sub("dense", dense);
    v.opt_sub("summary_75", summary_75);
    v.opt_sub("summary_300", summary_300);
  }
};

/// One strategy's run scored against ground truth: DIR/NAME/metrics.json.
struct StrategyMetrics {
  std::optional<AteBlock> ate;                     ///< empty without ground truth
  std::optional<RpeBlock> rpe;                     ///< empty without ground truth
  std::size_t scans = 0;                           ///< register_scan calls
  std::map<std::string, int> status_counts;        ///< scans by status
  int scans_not_ok = 0;                            ///< processed scans not ok (calibration scans apart)
  int scans_imu_calibrating = 0;                   ///< scans inside the IMU calibration window
  std::optional<double> path_length_m;             ///< the true path [m]; empty without ground truth
  double estimate_path_length_m = 0.0;             ///< the estimated path [m]
  bool estimate_frozen = false;                    ///< it moved less than half the true path
  std::size_t odometry_map_bytes = 0;              ///< the odometry's map: keyframes and merged submap [B]
  KeyframeMetrics keyframes;
  SubmapMetrics submap;
  std::map<std::string, TimeSummary> time_ms;      ///< per timing column (its name without "_ms") [ms]
  ScanMean submap_keyframes;                       ///< keyframes per submap
  ScanMean lambda_min_tt_per_correspondence;       ///< [1/m^2]
  DegenerateMetrics degenerate;
  std::optional<DegenerateStretchMetrics> degenerate_stretches;  ///< empty without ground truth
  std::optional<CorridorMetrics> corridor;         ///< empty without ground truth or a degenerate axis
  std::optional<DescriptorOverlapMetrics> descriptor_overlap;  ///< empty without the simulation's true scans
  std::optional<MapCheckMetrics> map_check;        ///< empty unless the scenario's map_check is on (a simulation)

  /// Timing column @p part's summary ("total", "alignment", ...; time_ms's key), or null when it was not timed.
  const TimeSummary* time(const std::string& part) const {
    const auto it = time_ms.find(part);
    return it == time_ms.end() ? nullptr : &it->second;
  }
  template <class V> void fields(V& v) {
    v.opt_sub("ate", ate);
    v.opt_sub("rpe", rpe);
    v.num("scans", scans, "");
    v.counts("status_counts", status_counts, "");
    v.num("scans_not_ok", scans_not_ok, "");
    v.num("scans_imu_calibrating", scans_imu_calibrating, "");
    v.opt("path_length_m", path_length_m, "m");
    v.num("estimate_path_length_m", estimate_path_length_m, "m");
    v.flag("estimate_frozen", estimate_frozen);
    v.num("odometry_map_bytes", odometry_map_bytes, "B");
    v.sub("keyframes", keyframes);
    v.sub("submap", submap);
    v.table("time_ms", time_ms);
    v.sub("submap_keyframes", submap_keyframes);
    v.sub("lambda_min_tt_per_correspondence", lambda_min_tt_per_correspondence);
    v.sub("degenerate", degenerate);
    v.opt_sub("degenerate_stretches", degenerate_stretches);
    v.opt_sub("corridor", corridor);
    v.opt_sub("descriptor_overlap", descriptor_overlap);
    v.opt_sub("map_check", map_check);
  }
};

/// One entry of a run's "strategies": the strategy's name and its metrics.
struct NamedStrategyMetrics {
  std::string name;
  StrategyMetrics metrics;
  template <class V> void fields(V& v) {
    v.text("name", name);
    v.sub("metrics", metrics);
  }
};

/// How the simulated vehicle drove.
struct VehicleMetrics {
  bool finished = false;                           ///< reached the end of its route
  double route_fraction = 0.0;                     ///< share of the route driven
  bool off_route = false;
  bool stuck = false;
  double max_cross_track_m = 0.0;                  ///< largest distance from the route [m]
  double distance_m = 0.0;                         ///< distance driven [m]
  std::string message;                             ///< why it went off route or got stuck ("" when neither)
  template <class V> void fields(V& v) {
    v.flag("finished", finished);
    v.num("route_fraction", route_fraction, "");
    v.flag("off_route", off_route);
    v.flag("stuck", stuck);
    v.num("max_cross_track_m", max_cross_track_m, "m");
    v.num("distance_m", distance_m, "m");
    v.text("message", message);
  }
};

/// A run: DIR/metrics.json.
struct RunMetrics {
  std::string format = kRunMetricsFormat;
  nlohmann::json scenario = nlohmann::json::object();  ///< the scenario as run (sim's JSON), or {name} for a bag
  std::optional<VehicleMetrics> vehicle;           ///< empty for a bag (no simulated vehicle)
  std::optional<nlohmann::json> input;             ///< what a bag run read (bag_run.hpp); absent for a simulation
  std::vector<std::string> failures;               ///< what went wrong, in words ("NAME: ..." for a strategy)
  double wall_seconds = 0.0;                       ///< the input's wall time (simulation or bag reading) [s]
  std::vector<NamedStrategyMetrics> strategies;
  std::optional<double> path_length_m;             ///< the true path [m]; empty without ground truth
  std::size_t peak_rss_bytes = 0;                  ///< the process's peak resident set [B]
  template <class V> void fields(V& v) {
    v.text("format", format);
    v.doc("scenario", scenario);
    v.opt_sub("vehicle", vehicle);
    v.opt_doc("input", input);
    v.texts("failures", failures);
    v.num("wall_seconds", wall_seconds, "s");
    v.list("strategies", strategies, NamedStrategyMetrics{});
    v.opt("path_length_m", path_length_m, "m");
    v.num("peak_rss_bytes", peak_rss_bytes, "B");
  }
};

/// @p metrics as JSON (JsonWriter over its fields).
nlohmann::json to_json(const StrategyMetrics& metrics);
/// @p metrics as JSON (JsonWriter over its fields).
nlohmann::json to_json(const RunMetrics& metrics);
/// A strategy's metrics from JSON (without the keys later formats added: read as null); @p source names it in
/// errors.
/// Throws ConfigError naming the key path.
StrategyMetrics strategy_metrics_from_json(const nlohmann::json& j, const std::string& source);
/// A run's metrics from JSON (an older document upgraded first); @p source names it in errors. Throws
/// ConfigError naming the key path.
RunMetrics run_metrics_from_json(const nlohmann::json& j, const std::string& source);
/// A kfsim-run-3, -4 or -5 document as the kfsim-run-6 one it reads as (format, and the added keys null);
/// any other document unchanged.
nlohmann::json upgraded_run_metrics(const nlohmann::json& j);

/// metrics.json's bytes: the JSON indented by 2, with a final line break.
std::string metrics_text(const nlohmann::json& j);

/// Writes @p metrics to @p file (metrics_text of its JSON; io::write_file's checked write). Throws OutputError.
void write_metrics(const std::filesystem::path& file, const StrategyMetrics& metrics);
/// Writes @p metrics to @p file (metrics_text of its JSON; io::write_file's checked write). Throws OutputError.
void write_metrics(const std::filesystem::path& file, const RunMetrics& metrics);

/// A metrics.json as JSON, any content: ConfigError "FILE: missing (...)" when there is no such file, "FILE: not
/// valid JSON (...)" when it does not parse, "FILE: expected a JSON object" for anything else.
nlohmann::json read_metrics_document(const std::filesystem::path& file);
/// A run's DIR/metrics.json; throws ConfigError naming the file and, for a field, its key path.
RunMetrics read_run_metrics(const std::filesystem::path& file);
/// A strategy's DIR/NAME/metrics.json; throws ConfigError naming the file and, for a field, its key path.
StrategyMetrics read_strategy_metrics(const std::filesystem::path& file);

}  // namespace kf::io
