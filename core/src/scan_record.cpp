#include "kf/core/scan_record.hpp"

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

}  // namespace kf
