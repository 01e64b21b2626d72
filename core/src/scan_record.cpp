#include "kf/core/scan_record.hpp"

#include <cstdio>
#include <string>

namespace kf {

const char* to_string(ScanStatus status) {
  switch (status) {
    case ScanStatus::kOk: return "ok";
    case ScanStatus::kEmptyScan: return "empty_scan";
    case ScanStatus::kNoValidPoints: return "no_valid_points";
    case ScanStatus::kBadTimeOffsets: return "bad_time_offsets";
    case ScanStatus::kTooFewPoints: return "too_few_points";
    case ScanStatus::kAlignmentFailed: return "alignment_failed";
    case ScanStatus::kAlignmentRejected: return "alignment_rejected";
    case ScanStatus::kNonIncreasingStamp: return "non_increasing_stamp";
    case ScanStatus::kImuCalibrating: return "imu_calibrating";
  }
  return "unknown";
}

namespace {

// a record field as a value: counts, ids and flags as integers
ScanValue value(int v) { return std::int64_t{v}; }
ScanValue value(std::int64_t v) { return v; }
ScanValue value(std::size_t v) { return static_cast<std::int64_t>(v); }
ScanValue value(bool v) { return std::int64_t{v ? 1 : 0}; }
ScanValue value(double v) { return v; }
ScanValue value(const std::string& v) { return std::string_view(v); }

// accessors: a member, a timing, a vector component
template <auto Field> ScanValue field(const ScanRecord& r) { return value(r.*Field); }
template <auto Field> ScanValue timing(const ScanRecord& r) { return r.time.*Field; }
template <int Axis> ScanValue weakest(const ScanRecord& r) { return r.weakest_direction_world[Axis]; }
template <int Axis> ScanValue remapped_axis(const ScanRecord& r) { return r.remapped_axis_world[Axis]; }
template <int Axis> ScanValue velocity(const ScanRecord& r) { return r.v_world[Axis]; }
ScanValue status(const ScanRecord& r) { return std::string_view(to_string(r.status)); }

using R = ScanRecord;
using T = ScanTimings;

const ScanColumn kColumns[] = {
    {"index", "", "scan number (register_scan calls, from 0)", "", field<&R::index>},
    {"stamp_ns", "ns", "scan stamp", "", field<&R::stamp>},
    {"status", "", "ok, or what went wrong (pose = prediction)", "", status},
    {"total_ms", "ms", "whole register_scan call, wall clock", "%.3f", timing<&T::total_ms>},
    {"deskew_ms", "ms", "prediction and deskewing", "%.3f", timing<&T::deskew_ms>},
    {"preprocess_ms", "ms", "filter, voxel grid, kd-tree, covariances", "%.3f", timing<&T::preprocess_ms>},
    {"alignment_ms", "ms", "GICP", "%.3f", timing<&T::alignment_ms>},
    {"submap_ms", "ms", "submap selection and merged-cloud (re)build", "%.3f", timing<&T::submap_ms>},
    {"points", "", "points in the scan", "", field<&R::input_points>},
    {"preprocessed_points", "", "points after crop and voxel grid", "", field<&R::preprocessed_points>},
    {"submap_keyframes", "", "keyframes in the submap the scan was aligned against", "",
     field<&R::submap_keyframes>},
    {"lambda_min_tt", "1/m^2", "lambda_min(H_tt) per correspondence", "%.6g", field<&R::lambda_min_tt>},
    {"lambda_min_tt_sum", "1/m^2", "lambda_min(H_tt) over all correspondences", "%.6g",
     field<&R::lambda_min_tt_sum>},
    {"degenerate", "", "1: the alignment is flagged degenerate", "", field<&R::degenerate>},
    {"weakest_x", "", "unit eigenvector of lambda_min(H_tt), world x", "%.4f", weakest<0>},
    {"weakest_y", "", "unit eigenvector of lambda_min(H_tt), world y", "%.4f", weakest<1>},
    {"weakest_z", "", "unit eigenvector of lambda_min(H_tt), world z", "%.4f", weakest<2>},
    {"degeneracy", "", "degeneracy d (degeneracy.hpp; inf: not aligned)", "%.6g", field<&R::degeneracy>},
    {"spaciousness_m", "m", "smoothed spaciousness m", "%.4f", field<&R::spaciousness_m>},
    {"density_m2", "m^2", "smoothed density z", "%.6g", field<&R::density_m2>},
    {"correspondences", "", "GICP correspondences at the final pose", "", field<&R::correspondences>},
    {"iterations", "", "GICP's accepted pose updates", "", field<&R::gicp_iterations>},
    {"keyframe_added", "", "1: the scan became a keyframe", "", field<&R::keyframe_added>},
    {"correction_m", "m", "translation of T_predicted^-1 T_aligned", "%.4f", field<&R::correction_m>},
    {"correction_deg", "deg", "rotation angle of T_predicted^-1 T_aligned", "%.4f", field<&R::correction_deg>},
    {"descriptor_ms", "ms", "descriptor phi(E)", "%.3f", timing<&T::descriptor_ms>},
    {"submap_select_ms", "ms", "the submap policy alone", "%.3f", timing<&T::submap_select_ms>},
    {"keyframe_ms", "ms", "state update, degeneracy and keyframe decision", "%.3f", timing<&T::keyframe_ms>},
    {"total_cpu_ms", "ms", "whole register_scan call, CPU time of the calling thread", "%.3f",
     timing<&T::total_cpu_ms>},
    {"valid_points", "", "finite, non-zero points in the scan", "", field<&R::valid_points>},
    {"used_imu", "", "1: predicted from the IMU, 0: constant velocity", "", field<&R::used_imu>},
    {"v_world_x", "m/s", "IMU velocity after the update, world x", "%.4f", velocity<0>},
    {"v_world_y", "m/s", "IMU velocity after the update, world y", "%.4f", velocity<1>},
    {"v_world_z", "m/s", "IMU velocity after the update, world z", "%.4f", velocity<2>},
    {"submap_rebuilt", "", "1: the merged submap was rebuilt", "", field<&R::submap_rebuilt>},
    {"submap_stop_reason", "", "Alg. 2: why its greedy stopped", "", field<&R::submap_stop_reason>},
    {"submap_candidates", "", "Alg. 2: keyframes within its candidate radius", "", field<&R::submap_candidates>},
    {"submap_evaluations", "", "Alg. 2: gain evaluations", "", field<&R::submap_evaluations>},
    {"submap_evaluations_pruned", "", "Alg. 2: gain evaluations saved by its bound", "",
     field<&R::submap_evaluations_pruned>},
    {"submap_lambda_min", "1/m^2", "Alg. 2: lambda_min of its sub-Hessian objective", "%.6g",
     field<&R::submap_lambda_min>},
    {"gicp_converged", "", "1: GICP's increments fell below its tolerances", "", field<&R::gicp_converged>},
    {"keyframe_id", "", "id of the added keyframe, else -1", "", field<&R::keyframe_id>},
    {"keyframe_reason", "", "why the scan became a keyframe", "", field<&R::keyframe_reason>},
    {"descriptor_distance", "", "Alg. 1: descriptor distance to the nearest keyframe (nan: none)", "%.6g",
     field<&R::descriptor_distance>},
    {"keyframe_gamma", "", "Alg. 1: suboptimality gamma this keyframe adds", "%.6g", field<&R::keyframe_gamma>},
    {"submap_ids", "", "ids of the submap's keyframes, ascending, space-separated", "", field<&R::submap_ids>},
    {"submap_queries", "", "Alg. 2: kd-tree searches for its correspondences", "", field<&R::submap_queries>},
    {"remapped_translations", "", "translation directions GICP held at the prediction (remap_threshold)", "",
     field<&R::remapped_translations>},
    {"remapped_rotations", "", "rotation directions GICP held at the prediction", "",
     field<&R::remapped_rotations>},
    {"remapped_x", "", "weakest held translation direction, world x (0: none)", "%.4f", remapped_axis<0>},
    {"remapped_y", "", "weakest held translation direction, world y (0: none)", "%.4f", remapped_axis<1>},
    {"remapped_z", "", "weakest held translation direction, world z (0: none)", "%.4f", remapped_axis<2>},
    {"map_bytes", "B", "the map after this scan: keyframes and the merged submap (Odometry::map_bytes)", "",
     field<&R::map_bytes>},
    {"message", "", "why the status, or a note", "", field<&R::message>},
};

}  // namespace

std::span<const ScanColumn> scan_record_columns() { return kColumns; }

std::string ScanColumn::text(const ScanRecord& record) const {
  const ScanValue v = get(record);
  // integers in full, doubles through the column's format, text as it is
  if (const auto* i = std::get_if<std::int64_t>(&v)) return std::to_string(*i);
  if (const auto* d = std::get_if<double>(&v)) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), format, *d);
    return buf;
  }
  return std::string(std::get<std::string_view>(v));
}

}  // namespace kf
