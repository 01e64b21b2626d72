#pragma once
/// @file scan_record.hpp
/// What the odometry reports for each scan (ScanRecord), and the one description of its figures:
/// scan_record_columns() gives each figure's column name, unit, meaning and accessor. scans.csv is written from
/// that table and metrics.json's per-scan time statistics are taken from it, so a figure added to ScanRecord and
/// to the table appears in both without a second list.
///
/// Frames and units as in odometry.hpp: T_world_sensor maps sensor-frame points into the world frame; m, s, rad
/// inside, degrees in fields named *_deg, time stamps int64 ns, durations in ms.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "kf/core/geometry.hpp"

namespace kf {

/// What happened to a scan. Anything but kOk means the pose is the prediction, not an alignment.
enum class ScanStatus {
  kOk = 0,
  kEmptyScan,            ///< no points at all
  kNoValidPoints,        ///< every point was non-finite or all-zero
  kBadTimeOffsets,       ///< t_offset_ns is neither empty nor one per point
  kTooFewPoints,         ///< fewer than min_points after preprocessing
  kAlignmentFailed,      ///< GICP returned an error, or the submap policy selected no keyframe (see message)
  kAlignmentRejected,    ///< GICP moved the prediction by more than max_correction_m / max_correction_deg
  kNonIncreasingStamp,   ///< stamp not after the previous scan's; the scan was dropped
  kImuCalibrating,       ///< the static IMU calibration window is not complete yet; the scan was not processed
};

/// Short name of a status ("ok", "empty_scan", ...).
const char* to_string(ScanStatus status);

/// Wall-clock time split of one register_scan call [ms] (std::chrono::steady_clock).
struct ScanTimings {
  double deskew_ms = 0.0;      ///< prediction (IMU integration) and deskewing
  double preprocess_ms = 0.0;  ///< filter, voxel, kd-tree, covariances
  double descriptor_ms = 0.0;  ///< phi(E)
  double submap_ms = 0.0;      ///< submap selection (submap_select_ms) and merged-cloud (re)build
  double submap_select_ms = 0.0;  ///< the submap policy alone (Alg. 2's generation, DLIO's knn + hulls)
  double alignment_ms = 0.0;   ///< GICP
  double keyframe_ms = 0.0;    ///< state update, degeneracy and keyframe decision (and storing a keyframe)
  double total_ms = 0.0;       ///< whole call
  double total_cpu_ms = 0.0;   ///< whole call, CPU time of the calling thread (robust to other load on the machine)
};

/// One scan's outcome, filled once from the values the pipeline's steps return.
struct ScanRecord {
  int index = 0;                              ///< scan number (register_scan calls, from 0)
  TimeNs stamp = 0;                           ///< [ns]
  ScanStatus status = ScanStatus::kOk;
  std::string message;                        ///< detail when status != kOk (or notes, e.g. "first keyframe")
  Iso3d T_world_sensor = Iso3d::Identity();   ///< estimate at the stamp (the prediction when not ok)
  Iso3d T_world_sensor_predicted = Iso3d::Identity();  ///< the prediction GICP started from
  Vec3d v_world = Vec3d::Zero();              ///< IMU velocity after the update [m/s]
  bool used_imu = false;                      ///< prediction from the IMU (else constant velocity)
  ScanTimings time;                           ///< [ms]
  std::size_t input_points = 0;               ///< points in the scan
  std::size_t valid_points = 0;               ///< finite, non-zero points
  std::size_t map_bytes = 0;                  ///< the map after this scan: keyframes and merged submap [B]
  std::vector<float> descriptor;              ///< phi(E) of the deskewed scan (empty when the scan was dropped)
  std::size_t preprocessed_points = 0;        ///< after crop and voxel grid
  int submap_keyframes = 0;                   ///< keyframes in the submap the scan was aligned against
  bool submap_rebuilt = false;                ///< step 4 rebuilt the merged submap
  std::string submap_stop_reason;             ///< Alg. 2: why its greedy stopped
  std::size_t submap_candidates = 0;          ///< Alg. 2: keyframes within its candidate radius
  std::size_t submap_evaluations = 0;         ///< Alg. 2: gain evaluations
  std::size_t submap_evaluations_pruned = 0;  ///< Alg. 2: evaluations saved by its bound
  double submap_lambda_min = 0.0;             ///< Alg. 2: lambda_min of its sub-Hessian objective [1/m^2]
  /// lambda_min(H_tt) / correspondences: the information per correspondence in the weakest translation
  /// direction [1/m^2] (so that it does not grow with the number of points; see degeneracy.hpp)
  double lambda_min_tt = 0.0;
  double lambda_min_tt_sum = 0.0;             ///< lambda_min(H_tt) itself, summed over correspondences [1/m^2]
  Vec3d weakest_direction_world = Vec3d::Zero();  ///< unit eigenvector of lambda_min(H_tt), world frame
  double degeneracy = 0.0;                    ///< d (degeneracy.hpp; the metric's unit; inf: none)
  bool degenerate = false;                    ///< the alignment is flagged degenerate (DegeneracyConfig)
  double spaciousness_m = 0.0;                ///< smoothed spaciousness [m]
  double density_m2 = 0.0;                    ///< smoothed density z [m^2]
  std::size_t correspondences = 0;            ///< GICP correspondences at the final pose
  int gicp_iterations = 0;                    ///< GICP's accepted pose updates
  bool gicp_converged = false;                ///< GICP's increments fell below its tolerances
  double correction_m = 0.0;                  ///< |translation| of T_predicted^-1 T_aligned [m]
  double correction_deg = 0.0;                ///< rotation angle of the same [deg]
  int remapped_translations = 0;              ///< translation directions GICP held at the prediction (remapping)
  int remapped_rotations = 0;                 ///< rotation directions held at the prediction
  Vec3d remapped_axis_world = Vec3d::Zero();  ///< the weakest held translation direction, world frame (0: none)
  bool keyframe_added = false;                ///< the scan became a keyframe
  int keyframe_id = -1;                       ///< id of the added keyframe, else -1
  std::string keyframe_reason;                ///< why it was added ("first", "distance", "descriptor", ...)
  /// Alg. 1: descriptor distance to the nearest keyframe (NaN: other policies, or no decision was made)
  double descriptor_distance = std::numeric_limits<double>::quiet_NaN();
  double keyframe_gamma = 0.0;                ///< Alg. 1: suboptimality added by this keyframe, alpha - distance
  /// ids of the submap's keyframes, ascending, separated by one space ("" before the first keyframe); with
  /// keyframe_id of the keyframe scans it tells which scans the submap was made of
  std::string submap_ids;
  std::size_t submap_queries = 0;             ///< Alg. 2: kd-tree searches for its correspondences (0: kept)

  bool ok() const { return status == ScanStatus::kOk; }
};

/// A per-scan figure: a count, id, stamp or flag (integer), a measure (double) or a text.
using ScanValue = std::variant<std::int64_t, double, std::string_view>;

/// One figure of ScanRecord as a column of a per-scan table.
struct ScanColumn {
  const char* name;    ///< column name (scans.csv header), unique; timings end in "_ms"
  const char* unit;    ///< "m", "deg", "ms", "1/m^2" ...; "" for counts, flags and text
  const char* doc;     ///< what it is, one line
  const char* format;  ///< printf format of a double value ("%.4f"); unused for integers and text
  ScanValue (*get)(const ScanRecord& record);  ///< the value in @p record (a text views the record or a literal)

  /// The value as text: a double through format, an integer in full, a text as it is.
  std::string text(const ScanRecord& record) const;
};

/// Every scalar figure of ScanRecord, in scans.csv order, the message last. A new figure goes before the message,
/// after the others, so that a reader counting columns keeps working. Not columns: descriptor (descriptors.bin)
/// and the poses T_world_sensor and T_world_sensor_predicted (estimate_*.txt holds the former).
std::span<const ScanColumn> scan_record_columns();

}  // namespace kf
