#include "kf/core/odometry.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <stdexcept>
#include <string>
#include <utility>

namespace kf {

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// CPU time of the calling thread [ms]: what a scan cost, whatever else the machine runs
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

double rotation_angle_rad(const Mat3d& R) { return Eigen::AngleAxisd(R).angle(); }

Vec3d clamp_norm(const Vec3d& v, double max_norm) {
  const double n = v.norm();
  return n > max_norm && n > 0.0 ? Vec3d(v * (max_norm / n)) : v;
}

constexpr std::uint32_t kNoPose = 0xffffffffu;  // empty slot of the deskew pose table

bool is_valid_point(const Vec3d& p) { return p.allFinite() && !(p.x() == 0.0 && p.y() == 0.0 && p.z() == 0.0); }

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// configuration and names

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

// ---------------------------------------------------------------------------------------------------------------
// deskewing and motion models

std::vector<Vec3d> deskew_points(std::span<const Vec3d> points_sensor, std::span<const std::uint32_t> t_offset_ns,
                                 const RelativePoseAt& T_stamp_sensor_at) {
  std::vector<Vec3d> out(points_sensor.begin(), points_sensor.end());
  if (t_offset_ns.size() != points_sensor.size() || points_sensor.empty()) return out;

  // one relative pose per distinct time offset (a spinning lidar has one per column): an open-addressing table
  // from offset to pose, grown at half load; the pose of an offset does not depend on the order it is first met
  std::size_t bits = 10;
  std::vector<std::uint32_t> keys(std::size_t{1} << bits), slot(std::size_t{1} << bits, kNoPose);
  std::vector<Iso3d> poses;
  const auto home = [&bits](std::uint32_t t) {
    return static_cast<std::size_t>((static_cast<std::uint64_t>(t) * 0x9E3779B97F4A7C15ULL) >> (64 - bits));
  };
  const auto find = [&](std::uint32_t t) {
    const std::size_t mask = keys.size() - 1;
    std::size_t h = home(t);
    while (slot[h] != kNoPose && keys[h] != t) h = (h + 1) & mask;
    return h;
  };
  std::uint32_t last_t = 0;
  std::size_t last_pose = kNoPose;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const std::uint32_t t = t_offset_ns[i];
    if (t != last_t || last_pose == kNoPose) {
      std::size_t h = find(t);
      if (slot[h] == kNoPose) {
        // a new offset: its pose, then the table regrown if it is half full
        slot[h] = static_cast<std::uint32_t>(poses.size());
        keys[h] = t;
        poses.push_back(T_stamp_sensor_at(static_cast<TimeNs>(t)));
        if (2 * poses.size() > keys.size()) {
          const std::vector<std::uint32_t> old_keys = std::move(keys), old_slot = std::move(slot);
          ++bits;
          keys.assign(std::size_t{1} << bits, 0);
          slot.assign(std::size_t{1} << bits, kNoPose);
          for (std::size_t j = 0; j < old_keys.size(); ++j)
            if (old_slot[j] != kNoPose) {
              const std::size_t g = find(old_keys[j]);
              keys[g] = old_keys[j];
              slot[g] = old_slot[j];
            }
          h = find(t);
        }
      }
      last_t = t;
      last_pose = slot[h];
    }
    // move the point with the pose of its own time
    out[i] = poses[last_pose] * out[i];
  }
  return out;
}

Iso3d ConstantVelocity::extrapolate(const Iso3d& T0, double dt_s) const {
  Iso3d T = Iso3d::Identity();
  T.linear() = T0.linear() * so3_exp(w_body * dt_s);
  T.translation() = T0.translation() + v_world * dt_s;
  return T;
}

ConstantVelocity ConstantVelocity::between(const Iso3d& T0, const Iso3d& T1, double dt_s) {
  ConstantVelocity m;
  if (!(dt_s > 0.0)) return m;
  m.v_world = (T1.translation() - T0.translation()) / dt_s;
  m.w_body = so3_log(T0.linear().transpose() * T1.linear()) / dt_s;
  return m;
}

// ---------------------------------------------------------------------------------------------------------------
// the odometry

/// The predicted motion over one scan interval.
struct Odometry::Prediction {
  bool used_imu = false;
  ImuTrajectory imu;              // IMU mode: integrated from the previous stamp to the scan's end
  ImuState at_stamp;              // predicted IMU state at the scan stamp
  Iso3d T_world_sensor = Iso3d::Identity();  // predicted sensor pose at the stamp
  double dt_s = 0.0;              // since the previous stamp (0 for the first scan)
};

/// The outcome of step 3.
struct Odometry::Aligned {
  bool ok = false;
  Iso3d T_world_sensor = Iso3d::Identity();
};

Odometry::Odometry(const OdometryConfig& config) : config_(config), T_imu_sensor_(config.T_imu_sensor) {
  // the strategies, by name from their tables (these throw std::invalid_argument naming the key)
  descriptor_ = make_descriptor(config_.descriptor);
  keyframe_policy_ = make_keyframe_policy(config_.keyframe_policy, config_.keyframes, "odometry.keyframe_policy");
  SubmapPolicyConfigs submap_configs{config_.dlio_submap, config_.submodular_submap, config_.gicp};
  submap_policy_ = make_submap_policy(config_.submap_policy, submap_configs, "odometry.submap_policy");
  if (!T_imu_sensor_.matrix().allFinite())
    throw std::invalid_argument("odometry: the extrinsic T_imu_sensor is not finite");
  degeneracy_.config = config_.degeneracy;
  state_.bias = config_.initial_bias;
  // without a calibration window (or without imu) there is nothing to wait for
  calibration_.done = !config_.use_imu || !(config_.imu_calibration_s > 0.0);
}

Odometry::~Odometry() = default;

const ScanRecord& Odometry::register_scan(const OdometryScan& scan, std::span<const ImuSample> imu) {
  const Clock::time_point t_start = Clock::now();
  const double cpu_start_ms = thread_cpu_ms();
  ScanRecord& record = records_.emplace_back();
  record.index = static_cast<int>(records_.size()) - 1;
  record.stamp = scan.stamp;
  record.input_points = scan.points_sensor.size();
  const auto finish = [&]() -> const ScanRecord& {
    // CPU clock read inside the wall interval, so the CPU interval is the shorter one
    record.time.total_cpu_ms = thread_cpu_ms() - cpu_start_ms;
    record.time.total_ms = ms_since(t_start);
    return record;
  };

  // imu samples are kept even when the scan is dropped
  buffer_imu(imu);

  // scans before the static calibration window is complete are not processed (as DLIO)
  if (!calibration_.done) {
    record.status = ScanStatus::kImuCalibrating;
    record.message = "waiting for " + std::to_string(config_.imu_calibration_s) + " s of IMU samples at rest";
    return finish();
  }
  // a stamp that does not move forward cannot be integrated to: drop the scan
  if (initialized_ && scan.stamp <= state_.t) {
    record.status = ScanStatus::kNonIncreasingStamp;
    record.message = "stamp " + std::to_string(scan.stamp) + " ns is not after the previous " +
                     std::to_string(state_.t) + " ns; scan dropped";
    record.T_world_sensor = record.T_world_sensor_predicted = state_.T_world_imu * T_imu_sensor_;
    return finish();
  }

  // 1. predict the motion to the scan's end and deskew each point to the stamp
  Clock::time_point t0 = Clock::now();
  std::vector<Vec3d> points;
  std::vector<std::uint32_t> offsets;
  check_input(scan, &points, &offsets, record);
  const TimeNs t_end = scan.stamp + (offsets.empty() ? 0 : *std::max_element(offsets.begin(), offsets.end()));
  const Prediction prediction = predict(scan.stamp, t_end);
  record.used_imu = prediction.used_imu;
  record.T_world_sensor_predicted = prediction.T_world_sensor;
  if (config_.deskew) points = deskew(points, offsets, prediction);
  record.time.deskew_ms = ms_since(t0);

  // 2. preprocess: crop, voxel grid, kd-tree, covariances
  t0 = Clock::now();
  double scan_spaciousness_m = 0.0;
  PreparedCloud cloud;
  if (record.ok()) cloud = preprocess_checked(points, &scan_spaciousness_m, record);
  record.time.preprocess_ms = ms_since(t0);

  // 3. descriptor of the deskewed scan (of every scan with a pose, for summaries; an empty one has a fixed vector)
  t0 = Clock::now();
  std::vector<float> descriptor = descriptor_->compute(points);
  record.descriptor = descriptor;
  record.time.descriptor_ms = ms_since(t0);

  // 4. submap for this scan
  t0 = Clock::now();
  const PreparedCloud* submap = record.ok() ? select_submap(cloud, prediction, record) : nullptr;
  record.time.submap_ms = ms_since(t0);

  // 5. align scan-to-submap from the prediction; the first usable scan becomes the first keyframe
  t0 = Clock::now();
  Iso3d T_world_sensor = prediction.T_world_sensor;
  if (record.ok() && submap != nullptr) {
    const Aligned aligned = align(cloud, *submap, prediction.T_world_sensor, record);
    if (aligned.ok) T_world_sensor = aligned.T_world_sensor;
  } else if (record.ok() && store_.empty()) {
    record.message = "first keyframe";
  }
  record.time.alignment_ms = ms_since(t0);

  // 6. update pose, velocity and biases
  update_state(prediction, T_world_sensor, scan.stamp);
  record.T_world_sensor = T_world_sensor;
  record.v_world = state_.v_world;

  // 7. degeneracy and keyframe decision
  t0 = Clock::now();
  if (record.status == ScanStatus::kOk || record.status == ScanStatus::kAlignmentFailed ||
      record.status == ScanStatus::kAlignmentRejected)
    degeneracy_.update(scan_spaciousness_m, cloud.stats.density_m2);
  record.spaciousness_m = degeneracy_.spaciousness_m;
  record.density_m2 = degeneracy_.density_m2;
  record.degeneracy_m3 = degeneracy_.degeneracy(record.lambda_min_tt);
  record.degenerate = record.ok() && record.correspondences > 0 && degeneracy_.is_degenerate(record.lambda_min_tt);
  if (record.ok()) decide_keyframe(std::move(cloud), std::move(descriptor), T_world_sensor, record);
  record.time.keyframe_ms = ms_since(t0);

  trajectory_.push_back(StampedPose{scan.stamp, T_world_sensor});
  return finish();
}

// the scan's valid points and their offsets; bad input gets a status that says what is wrong
void Odometry::check_input(const OdometryScan& scan, std::vector<Vec3d>* points, std::vector<std::uint32_t>* offsets,
                           ScanRecord& record) const {
  const bool offsets_ok = scan.t_offset_ns.empty() || scan.t_offset_ns.size() == scan.points_sensor.size();
  points->reserve(scan.points_sensor.size());
  if (offsets_ok) {
    offsets->reserve(scan.t_offset_ns.size());
    for (std::size_t i = 0; i < scan.points_sensor.size(); ++i) {
      if (!is_valid_point(scan.points_sensor[i])) continue;
      points->push_back(scan.points_sensor[i]);
      if (!scan.t_offset_ns.empty()) offsets->push_back(scan.t_offset_ns[i]);
    }
  }
  record.valid_points = points->size();
  if (scan.points_sensor.empty()) {
    record.status = ScanStatus::kEmptyScan;
    record.message = "scan has no points";
  } else if (!offsets_ok) {
    record.status = ScanStatus::kBadTimeOffsets;
    record.message = "t_offset_ns has " + std::to_string(scan.t_offset_ns.size()) + " entries for " +
                     std::to_string(scan.points_sensor.size()) + " points";
  } else if (points->empty()) {
    record.status = ScanStatus::kNoValidPoints;
    record.message = "all " + std::to_string(scan.points_sensor.size()) + " points are non-finite or zero";
  }
}

// preprocess and check that enough is left to align
PreparedCloud Odometry::preprocess_checked(const std::vector<Vec3d>& points, double* scan_spaciousness_m,
                                           ScanRecord& record) const {
  PreparedCloud cloud = preprocess_scan(points, scan_spaciousness_m);
  record.preprocessed_points = cloud.cloud.size();
  const std::size_t needed = static_cast<std::size_t>(std::max(config_.min_points, config_.gicp.min_correspondences));
  if (cloud.cloud.size() < needed) {
    record.status = ScanStatus::kTooFewPoints;
    record.message = std::to_string(cloud.cloud.size()) + " points after preprocessing (" +
                     std::to_string(record.valid_points) + " valid), need " + std::to_string(needed);
  }
  return cloud;
}

// keep finite, time-ordered samples; drop what the next integration no longer needs
void Odometry::buffer_imu(std::span<const ImuSample> imu) {
  if (!config_.use_imu) return;
  for (const ImuSample& s : imu) {
    if (!s.acc.allFinite() || !s.gyro.allFinite()) continue;
    if (!imu_buffer_.empty() && s.t <= imu_buffer_.back().t) continue;
    if (!calibration_.done) calibrate_imu(s);
    imu_buffer_.push_back(s);
  }
}

// static calibration over the first imu_calibration_s (DLIO: src/dlio/odom.cc, OdomNode::callbackImu, the
// "IMU calibration procedure" block: average gyro and accel over the window, gravity-align the orientation from
// the mean accel, gyro bias = mean gyro, optionally accel bias = mean accel - gravity along it)
void Odometry::calibrate_imu(const ImuSample& s) {
  Calibration& c = calibration_;
  if (c.count == 0) c.t_first = s.t;
  if (to_sec(s.t - c.t_first) < config_.imu_calibration_s) {
    c.acc_sum += s.acc;
    c.gyro_sum += s.gyro;
    ++c.count;
    return;
  }
  // the window is complete: this sample is the first after it
  const Vec3d acc_mean = c.acc_sum / c.count - config_.initial_bias.acc;
  const ImuSample mean{0, acc_mean, Vec3d::Zero()};
  c.R_world_imu = gravity_aligned_orientation(std::span<const ImuSample>(&mean, 1));
  if (config_.calibrate_gyro_bias) state_.bias.gyro = c.gyro_sum / c.count;
  if (config_.calibrate_acc_bias)
    state_.bias.acc = config_.initial_bias.acc + acc_mean - acc_mean.normalized() * config_.imu.gravity_mps2;
  c.done = true;
}

Odometry::Prediction Odometry::predict(TimeNs stamp, TimeNs t_end) {
  Prediction p;
  const std::span<const ImuSample> samples(imu_buffer_);
  const bool have_imu = config_.use_imu && !samples.empty();

  // first scan: gravity-aligned orientation with zero yaw at the origin, at rest
  if (!initialized_) {
    state_.t = stamp;
    state_.T_world_imu = Iso3d::Identity();
    if (have_imu && config_.imu_calibration_s > 0.0) {
      // from the static calibration window
      state_.T_world_imu.linear() = calibration_.R_world_imu;
    } else if (have_imu) {
      // no window: the samples of the first sweep (or the first one) give the up direction; assumes a start at rest
      std::size_t n = 0;
      while (n < samples.size() && samples[n].t <= t_end) ++n;
      state_.T_world_imu.linear() = gravity_aligned_orientation(samples.first(std::max<std::size_t>(n, 1)));
    }
    state_.v_world.setZero();
    initialized_ = true;
  }
  p.dt_s = to_sec(stamp - state_.t);

  // imu mode when the samples cover the interval from the previous stamp to the scan's end
  const TimeNs gap = config_.max_imu_gap_ns;
  if (have_imu && samples.front().t <= state_.t + gap && samples.back().t >= t_end - gap) {
    p.used_imu = true;
    p.imu = ImuTrajectory(state_, samples, t_end, config_.imu);
    p.at_stamp = p.imu.state_at(stamp);
  } else {
    // constant velocity of the body from the last two estimates
    p.at_stamp = state_;
    p.at_stamp.t = stamp;
    p.at_stamp.T_world_imu = motion_.extrapolate(state_.T_world_imu, p.dt_s);
    p.at_stamp.v_world = motion_.v_world;
  }
  p.T_world_sensor = p.at_stamp.T_world_imu * T_imu_sensor_;
  return p;
}

std::vector<Vec3d> Odometry::deskew(const std::vector<Vec3d>& points_sensor,
                                    std::span<const std::uint32_t> t_offset_ns, const Prediction& prediction) const {
  // T_stamp_t = T_imu_sensor^-1 T_world_imu(stamp)^-1 T_world_imu(stamp + dt) T_imu_sensor
  const Iso3d T_sensor_imu = T_imu_sensor_.inverse();
  const Iso3d T_imu_world_stamp = prediction.at_stamp.T_world_imu.inverse();
  const TimeNs stamp = prediction.at_stamp.t;
  const RelativePoseAt T_stamp_sensor_at = [&](TimeNs dt_ns) -> Iso3d {
    const Iso3d T_world_imu_t = prediction.used_imu
                                    ? prediction.imu.T_world_imu(stamp + dt_ns)
                                    : motion_.extrapolate(prediction.at_stamp.T_world_imu, to_sec(dt_ns));
    return T_sensor_imu * T_imu_world_stamp * T_world_imu_t * T_imu_sensor_;
  };
  return deskew_points(points_sensor, t_offset_ns, T_stamp_sensor_at);
}

PreparedCloud Odometry::preprocess_scan(const std::vector<Vec3d>& points_sensor, double* scan_spaciousness_m) const {
  const PreprocessConfig& c = config_.preprocess;
  PreprocessStats stats;
  stats.input_points = points_sensor.size();
  // crop range and footprint; spaciousness from what is left
  std::vector<Vec3d> kept = filter_points(points_sensor, c, &stats);
  *scan_spaciousness_m = spaciousness(kept);
  // voxel grid, one kd-tree, covariances from it
  PreparedCloud out;
  out.cloud.points = voxel_downsample(kept, c.voxel_size_m, &stats);
  out.tree = KdTree(out.cloud.points);
  estimate_covariances(out.cloud, out.tree, c, &stats);
  stats.output_points = out.cloud.size();
  out.stats = stats;
  return out;
}

Odometry::Aligned Odometry::align(const PreparedCloud& scan, const PreparedCloud& submap,
                                  const Iso3d& T_world_sensor_predicted, ScanRecord& record) const {
  Aligned out;
  if (submap.cloud.empty()) {
    record.status = ScanStatus::kAlignmentFailed;
    record.message = "submap is empty";
    return out;
  }
  // gicp from the prediction
  const GicpResult r = align_gicp(scan.cloud, submap.cloud, submap.tree, T_world_sensor_predicted, config_.gicp);
  record.correspondences = r.num_correspondences;
  record.gicp_iterations = r.iterations;
  record.gicp_converged = r.converged;
  if (!r.ok()) {
    record.status = ScanStatus::kAlignmentFailed;
    record.message = std::string("gicp: ") + to_string(r.status) + (r.message.empty() ? "" : ": " + r.message);
    return out;
  }
  // information per correspondence, so that it does not scale with the point count
  record.lambda_min_tt_sum = r.lambda_min_tt;
  record.lambda_min_tt = r.num_correspondences > 0 ? r.lambda_min_tt / static_cast<double>(r.num_correspondences)
                                                   : 0.0;
  record.weakest_direction_world = r.lambda_min_tt_vector;

  // reject corrections larger than the prediction could plausibly be off
  const Iso3d correction = T_world_sensor_predicted.inverse() * r.T_target_source;
  record.correction_m = correction.translation().norm();
  record.correction_deg = rotation_angle_rad(correction.linear()) * 180.0 / M_PI;
  if (!r.T_target_source.matrix().allFinite() || record.correction_m > config_.max_correction_m ||
      record.correction_deg > config_.max_correction_deg) {
    record.status = ScanStatus::kAlignmentRejected;
    record.message = "gicp correction " + std::to_string(record.correction_m) + " m / " +
                     std::to_string(record.correction_deg) + " deg exceeds the bound " +
                     std::to_string(config_.max_correction_m) + " m / " +
                     std::to_string(config_.max_correction_deg) + " deg";
    return out;
  }
  if (!r.converged) record.message = "gicp hit the iteration limit";
  out.ok = true;
  out.T_world_sensor = r.T_target_source;
  return out;
}

void Odometry::update_state(const Prediction& prediction, const Iso3d& T_world_sensor, TimeNs stamp) {
  const Iso3d T_world_imu = T_world_sensor * T_imu_sensor_.inverse();
  const Iso3d& T_world_imu_predicted = prediction.at_stamp.T_world_imu;
  const double dt = prediction.dt_s;
  ImuState next = prediction.at_stamp;
  if (dt > 0.0) {
    // observer: the correction of the prediction over the interval corrects the velocity (imu or constant-velocity
    // model) and, in imu mode and with non-zero gains, the biases
    const Vec3d e_p = T_world_imu.translation() - T_world_imu_predicted.translation();
    const Vec3d e_R = so3_log(T_world_imu_predicted.linear().transpose() * T_world_imu.linear());
    const double g = config_.velocity_gain;
    next.v_world += g * e_p / dt;
    if (prediction.used_imu) {
      const Mat3d& R = T_world_imu.linear();
      next.bias.acc = clamp_norm(next.bias.acc - config_.acc_bias_gain * R.transpose() * e_p / (dt * dt),
                                 config_.max_acc_bias);
      next.bias.gyro = clamp_norm(next.bias.gyro - config_.gyro_bias_gain * e_R / dt, config_.max_gyro_bias);
      // the fallback model if the imu drops out: this velocity and the interval's mean rate
      motion_.w_body = ConstantVelocity::between(state_.T_world_imu, T_world_imu, dt).w_body;
    } else {
      motion_.w_body += g * e_R / dt;
    }
    motion_.v_world = next.v_world;
  }
  next.T_world_imu = T_world_imu;
  next.t = stamp;
  state_ = next;

  // the buffer keeps one sample at or before the new state time for interpolation
  auto first_after = std::upper_bound(imu_buffer_.begin(), imu_buffer_.end(), stamp,
                                      [](TimeNs t, const ImuSample& s) { return t < s.t; });
  if (first_after != imu_buffer_.begin()) imu_buffer_.erase(imu_buffer_.begin(), first_after - 1);
}

const PreparedCloud* Odometry::select_submap(const PreparedCloud& scan, const Prediction& prediction,
                                             ScanRecord& record) {
  if (store_.empty()) return nullptr;
  // the policy picks keyframes for this scan; merge and index them only when the set changed
  const Clock::time_point t0 = Clock::now();
  const SubmapQuery query{scan.cloud, prediction.T_world_sensor, trajectory_.empty() ? prediction.T_world_sensor
                                                                                     : trajectory_.back().T,
                          static_cast<std::uint64_t>(record.index), keyframe_policy_->distance_threshold_m()};
  const SubmapSelection selection = submap_policy_->select(query, store_);
  record.time.submap_select_ms = ms_since(t0);
  record.submap_keyframes = static_cast<int>(selection.ids.size());
  record.submap_stop_reason = selection.stop_reason;
  record.submap_evaluations = selection.evaluations;
  record.submap_evaluations_pruned = selection.evaluations_pruned;
  if (selection.ids.empty()) {
    record.status = ScanStatus::kAlignmentFailed;
    record.message = std::string("submap policy '") + submap_policy_->name() + "' selected no keyframe" +
                     (selection.stop_reason[0] != 0 ? std::string(" (") + selection.stop_reason + ")" : "");
    return nullptr;
  }
  const PreparedCloud* submap = &submap_builder_.build(selection.ids, store_);
  record.submap_rebuilt = submap_builder_.rebuilt();
  return submap;
}

void Odometry::decide_keyframe(PreparedCloud&& scan, std::vector<float>&& descriptor, const Iso3d& T_world_sensor,
                               ScanRecord& record) {
  // the policy sees the smoothed spaciousness and density, this alignment's degeneracy and the descriptor
  ScanStats stats;
  stats.t = record.stamp;
  stats.spaciousness_m = degeneracy_.spaciousness_m;
  stats.density_m2 = degeneracy_.density_m2;
  stats.lambda_min_tt = record.lambda_min_tt;
  stats.degeneracy_m3 = record.degeneracy_m3;
  stats.descriptor = descriptor;
  const KeyframeDecision decision = keyframe_policy_->decide(T_world_sensor, stats, store_.infos());
  record.descriptor_distance = decision.descriptor_distance;
  record.keyframe_gamma = decision.gamma;
  if (!decision.add) return;
  record.keyframe_added = true;
  record.keyframe_reason = decision.reason;
  record.keyframe_id = store_.add(record.stamp, T_world_sensor, std::move(scan), std::move(descriptor));
}

}  // namespace kf
