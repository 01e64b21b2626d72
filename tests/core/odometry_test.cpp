// LiDAR-inertial odometry on synthetic sequences: a sensor moving through the analytic room of
// synthetic_clouds.hpp, every point measured from the pose at its own time, with exact analytic IMU samples.
#include "kf/core/odometry.hpp"

#include "kf/core/metrics.hpp"
#include "kf/core/submap_policies.hpp"
#include "synthetic_clouds.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace kf {
namespace {

// ---------------------------------------------------------------------------------------------------------------
// analytic motion and sensors

// f(t) = A (1 - cos(w t))^2 and its first two derivatives: starts at rest with zero acceleration, stays bounded
struct Bump {
  double A = 0.0, w = 1.0;
  double f(double t) const { return A * std::pow(1.0 - std::cos(w * t), 2); }
  double d1(double t) const { return 2.0 * A * w * (1.0 - std::cos(w * t)) * std::sin(w * t); }
  double d2(double t) const {
    const double c = std::cos(w * t), s = std::sin(w * t);
    return 2.0 * A * w * w * (s * s + c - c * c);
  }
};

// the IMU (body) frame's motion: position from three bumps, R = Rz(yaw) Ry(pitch) Rx(roll) with a steadily
// turning yaw (up to 1 rad/s) and small roll / pitch oscillations. The vehicle starts at rest.
struct RoomMotion {
  Vec3d p0{-3.0, -2.0, -0.6};
  Bump x{1.5, 0.5}, y{1.0, 0.7}, z{0.05, 1.3};
  double yaw_rate = 0.5, yaw_w = 0.8;  // yaw = yaw_rate (t - sin(yaw_w t) / yaw_w)
  double roll_a = 0.03, roll_w = 1.1, pitch_a = 0.02, pitch_w = 0.9, pitch_phase = 0.5;
  double still_s = 0.0;  // stands still (at its t = 0 pose, tilted by the pitch phase) this long first [s]

  Vec3d position(double t) const {
    t = std::max(0.0, t - still_s);
    return p0 + Vec3d(x.f(t), y.f(t), z.f(t));
  }
  Vec3d acceleration(double t) const {
    t = std::max(0.0, t - still_s);
    return Vec3d(x.d2(t), y.d2(t), z.d2(t));
  }
  void euler(double t, double& r, double& p, double& yw, double& dr, double& dp, double& dyw) const {
    const bool still = t < still_s;
    t = std::max(0.0, t - still_s);
    r = roll_a * std::sin(roll_w * t);
    dr = roll_a * roll_w * std::cos(roll_w * t);
    p = pitch_a * std::sin(pitch_w * t + pitch_phase);
    dp = pitch_a * pitch_w * std::cos(pitch_w * t + pitch_phase);
    yw = yaw_rate * (t - std::sin(yaw_w * t) / yaw_w);
    dyw = yaw_rate * (1.0 - std::cos(yaw_w * t));
    if (still) dr = dp = dyw = 0.0;
  }
  Iso3d T_world_imu(double t) const {
    double r, p, yw, dr, dp, dyw;
    euler(t, r, p, yw, dr, dp, dyw);
    Iso3d T = Iso3d::Identity();
    T.linear() = (Eigen::AngleAxisd(yw, Vec3d::UnitZ()) * Eigen::AngleAxisd(p, Vec3d::UnitY()) *
                  Eigen::AngleAxisd(r, Vec3d::UnitX()))
                     .toRotationMatrix();
    T.translation() = position(t);
    return T;
  }
  // exact measurements: f = R^T (a - g), body rate of the z-y-x Euler angles
  ImuSample sample(TimeNs t_ns) const {
    const double t = to_sec(t_ns);
    double r, p, yw, dr, dp, dyw;
    euler(t, r, p, yw, dr, dp, dyw);
    const Vec3d gyro(dr - dyw * std::sin(p), dp * std::cos(r) + dyw * std::cos(p) * std::sin(r),
                     -dp * std::sin(r) + dyw * std::cos(p) * std::cos(r));
    const Vec3d f = T_world_imu(t).linear().transpose() * (acceleration(t) - gravity_world());
    return ImuSample{t_ns, f, gyro};
  }
};

constexpr TimeNs kScanPeriod = 100'000'000;  // 10 Hz
constexpr TimeNs kImuPeriod = 5'000'000;     // 200 Hz
constexpr int kColumns = 1024;

// the lidar mounted on the vehicle: 0.3 m ahead, 0.6 m above the IMU, slightly rotated
Iso3d test_T_imu_sensor() { return test::make_pose(1.0, -2.0, 3.0, Vec3d(0.3, 0.0, 0.6)); }

Iso3d T_world_sensor_at(const RoomMotion& m, TimeNs t) { return m.T_world_imu(to_sec(t)) * test_T_imu_sensor(); }

// samples in (t_from, t_to]
std::vector<ImuSample> imu_between(const RoomMotion& m, TimeNs t_from, TimeNs t_to) {
  std::vector<ImuSample> out;
  for (TimeNs t = (t_from / kImuPeriod + 1) * kImuPeriod; t <= t_to; t += kImuPeriod) out.push_back(m.sample(t));
  return out;
}

// one sweep: every world point gets the time of its azimuth column (as seen at the stamp) and is measured from
// the sensor pose at that time, with 1 cm range noise
OdometryScan make_scan(const std::vector<Vec3d>& points_world, const std::function<Iso3d(TimeNs)>& T_world_sensor,
                       TimeNs stamp, std::uint64_t scan_index) {
  OdometryScan scan;
  scan.stamp = stamp;
  const Iso3d T_sensor_world_stamp = T_world_sensor(stamp).inverse();
  std::vector<Iso3d> T_sensor_world_column(kColumns);
  for (int c = 0; c < kColumns; ++c)
    T_sensor_world_column[c] = T_world_sensor(stamp + c * kScanPeriod / kColumns).inverse();
  for (std::size_t i = 0; i < points_world.size(); ++i) {
    const Vec3d q = T_sensor_world_stamp * points_world[i];
    const double frac = (M_PI - std::atan2(q.y(), q.x())) / (2.0 * M_PI);
    const int column = std::min(kColumns - 1, static_cast<int>(frac * kColumns));
    Vec3d p = T_sensor_world_column[column] * points_world[i];
    const double range = p.norm();
    if (range < 0.5 || range > 40.0) continue;
    CounterRng rng(7, stream_id("odometry_test_noise"), scan_index, i);
    p *= (range + 0.01 * rng.normal()) / range;
    scan.points_sensor.push_back(p);
    scan.t_offset_ns.push_back(static_cast<std::uint32_t>(column * kScanPeriod / kColumns));
  }
  return scan;
}

OdometryConfig test_config(const std::string& keyframe_policy) {
  OdometryConfig c;
  c.keyframe_policy = keyframe_policy;
  c.keyframes.fixed.distance_m = 2.0;  // the room is 16 x 10 m
  c.preprocess = PreprocessConfig{};   // no vehicle body to crop
  c.preprocess.voxel_size_m = 0.3;
  c.preprocess.min_range_m = 0.5;
  c.T_imu_sensor = test_T_imu_sensor();
  c.imu_calibration_s = 0.0;  // the room motion starts at once (StaticInitialisation tests the window)
  return c;
}

// ---------------------------------------------------------------------------------------------------------------
// running a sequence

struct SequenceResult {
  std::vector<ScanRecord> records;
  std::vector<StampedPose> estimate, ground_truth;  // associated by stamp
  AteResult ate;
  std::size_t keyframes = 0, keyframe_bytes = 0;
  double mean_total_ms = 0.0;
};

// the scan for index k, or a modified one (bad input); returns false to use the normal scan
using ScanHook = std::function<bool(int k, OdometryScan& scan)>;

SequenceResult run_sequence(const OdometryConfig& config, int num_scans, const ScanHook& hook = {},
                            bool print = false, const ImuBias& imu_bias = {}, ImuBias* final_bias = nullptr) {
  const RoomMotion motion;
  Odometry odom(config);
  SequenceResult out;
  const auto T_ws = [&](TimeNs t) { return T_world_sensor_at(motion, t); };
  TimeNs imu_until = -1;
  for (int k = 0; k < num_scans; ++k) {
    const TimeNs stamp = k * kScanPeriod;
    // like the simulator: the IMU up to the end of this sweep arrives with the scan
    std::vector<ImuSample> imu = imu_between(motion, imu_until, stamp + kScanPeriod);
    for (ImuSample& s : imu) s.acc += imu_bias.acc, s.gyro += imu_bias.gyro;
    imu_until = stamp + kScanPeriod;
    OdometryScan scan;
    if (!hook || !hook(k, scan)) scan = make_scan(test::room_points(100 + k, 0.2), T_ws, stamp, k);
    odom.register_scan(scan, config.use_imu ? std::span<const ImuSample>(imu) : std::span<const ImuSample>());
  }
  out.records = odom.records();
  if (final_bias) *final_bias = odom.imu_state().bias;
  out.estimate = odom.trajectory();
  for (const StampedPose& p : out.estimate) out.ground_truth.push_back(StampedPose{p.t, T_ws(p.t)});
  out.ate = absolute_trajectory_error(out.estimate, out.ground_truth);
  out.keyframes = odom.keyframes().size();
  out.keyframe_bytes = odom.keyframe_bytes();
  for (const ScanRecord& r : out.records) out.mean_total_ms += r.time.total_ms / out.records.size();
  if (print)
    std::printf("[ %s ] %d scans: ATE rmse %.4f m, max %.4f m, rot %.3f deg; %zu keyframes, %zu B; %.1f ms/scan\n",
                odom.keyframe_policy().name(), num_scans, out.ate.rmse_m, out.ate.max_m, out.ate.rotation_rmse_deg,
                out.keyframes, out.keyframe_bytes, out.mean_total_ms);
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// the synthetic generator itself

// the analytic IMU samples integrate to the analytic pose (checks the Euler-rate formula and the generator)
TEST(SyntheticMotion, ImuSamplesIntegrateToTheAnalyticPose) {
  const RoomMotion m;
  std::vector<ImuSample> samples = imu_between(m, -1, to_ns(3.0));
  ImuState start;
  start.T_world_imu = m.T_world_imu(0.0);
  const ImuTrajectory traj(start, samples, to_ns(2.0));
  const Iso3d T = traj.T_world_imu(to_ns(2.0));
  EXPECT_NEAR((T.translation() - m.position(2.0)).norm(), 0.0, 1e-4);
  EXPECT_NEAR(Eigen::AngleAxisd(T.linear().transpose() * m.T_world_imu(2.0).linear()).angle(), 0.0, 1e-5);
}

// ---------------------------------------------------------------------------------------------------------------
// deskewing

struct DeskewResidual {
  double none = 0.0, exact = 0.0, imu = 0.0;  // mean |T_world_sensor(stamp) p - p_world| [m]
};

// one sweep at t = 4 s (about 1 m/s and 0.6 rad/s), without range noise effects: compare the deskewed points,
// put into the world with the stamp pose, with where they really are
TEST(Deskew, RestoresTheStaticRoom) {
  const RoomMotion motion;
  const auto T_ws = [&](TimeNs t) { return T_world_sensor_at(motion, t); };
  const TimeNs stamp = to_ns(4.0);
  const std::vector<Vec3d> world = test::room_points(3, 0.25);
  const OdometryScan scan = make_scan(world, T_ws, stamp, 0);
  ASSERT_GT(scan.points_sensor.size(), 5000u);

  // ground truth of each measured point: the world point it came from, i.e. the measurement mapped with the
  // pose at its own time (noise included, so only motion differs between the variants)
  const Iso3d T_world_stamp = T_ws(stamp);
  std::vector<Vec3d> truth_world;
  for (std::size_t i = 0; i < scan.points_sensor.size(); ++i)
    truth_world.push_back(T_ws(stamp + scan.t_offset_ns[i]) * scan.points_sensor[i]);
  const auto residual = [&](const std::vector<Vec3d>& points_stamp) {
    double sum = 0.0;
    for (std::size_t i = 0; i < points_stamp.size(); ++i) sum += (T_world_stamp * points_stamp[i] - truth_world[i]).norm();
    return sum / points_stamp.size();
  };

  // exact relative poses, and the poses an IMU integration from the true state at the stamp gives
  DeskewResidual r;
  r.none = residual(scan.points_sensor);
  r.exact = residual(deskew_points(scan.points_sensor, scan.t_offset_ns, [&](TimeNs dt) {
    return T_world_stamp.inverse() * T_ws(stamp + dt);
  }));
  ImuState start;
  start.t = stamp;
  start.T_world_imu = motion.T_world_imu(to_sec(stamp));
  const double h = 1e-6;
  start.v_world = (motion.position(to_sec(stamp) + h) - motion.position(to_sec(stamp) - h)) / (2 * h);
  const std::vector<ImuSample> samples = imu_between(motion, stamp - kScanPeriod, stamp + 2 * kScanPeriod);
  const ImuTrajectory traj(start, samples, stamp + kScanPeriod);
  const Iso3d T_is = test_T_imu_sensor();
  r.imu = residual(deskew_points(scan.points_sensor, scan.t_offset_ns, [&](TimeNs dt) {
    return T_is.inverse() * traj.T_world_imu(stamp).inverse() * traj.T_world_imu(stamp + dt) * T_is;
  }));
  std::printf("deskew residual: none %.4f m, exact %.2e m, imu %.2e m\n", r.none, r.exact, r.imu);
  EXPECT_GT(r.none, 0.2);
  EXPECT_LT(r.exact, 1e-9);
  EXPECT_LT(r.imu, 1e-4);
  EXPECT_LT(r.imu, r.none / 1000.0);
}

TEST(Deskew, ConstantVelocityModel) {
  const Iso3d T0 = test::make_pose(5, -3, 40, Vec3d(1, 2, 3));
  const Iso3d T1 = test::make_pose(6, -2, 50, Vec3d(1.5, 2.2, 2.9));
  const ConstantVelocity m = ConstantVelocity::between(T0, T1, 0.1);
  const Iso3d T = m.extrapolate(T0, 0.1);
  EXPECT_NEAR((T.matrix() - T1.matrix()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((m.extrapolate(T0, 0.0).matrix() - T0.matrix()).norm(), 0.0, 0.0);
  // no offsets: points unchanged
  const std::vector<Vec3d> pts = {Vec3d(1, 2, 3)};
  EXPECT_EQ(deskew_points(pts, {}, [](TimeNs) { return Iso3d(Eigen::Translation3d(1, 1, 1)); })[0], pts[0]);
}

// the pose table: every point moved with exactly T(t_i) (bits equal to the per-point product), T evaluated once
// per distinct offset, for offsets in any order and more distinct offsets than the table starts with (it regrows)
TEST(Deskew, PoseTableEqualsPerPointPosesAndEvaluatesEachOffsetOnce) {
  std::vector<Vec3d> points;
  std::vector<std::uint32_t> offsets;
  for (int row = 0; row < 8; ++row)
    for (int column = 0; column < 3000; ++column) {
      // 3000 column times (a 100 ms sweep) met row by row, a few rows right to left, one shared offset 0
      const int c = row % 3 == 1 ? 2999 - column : column;
      offsets.push_back(static_cast<std::uint32_t>(c) * 33'333u);
      points.emplace_back(0.01 * column - 10.0, 0.3 * row + 0.001 * column, 1.0 + 0.0001 * c);
    }
  int calls = 0;
  const RelativePoseAt T_at = [&calls](TimeNs dt) {
    ++calls;
    return test::make_pose(1e-7 * static_cast<double>(dt), -2e-7 * static_cast<double>(dt), 3e-7 * static_cast<double>(dt),
                           Vec3d(1e-9, 2e-9, -1e-9) * static_cast<double>(dt));
  };
  const std::vector<Vec3d> out = deskew_points(points, offsets, T_at);
  EXPECT_EQ(calls, 3000);
  ASSERT_EQ(out.size(), points.size());
  int not_equal = 0;
  for (std::size_t i = 0; i < points.size(); ++i)
    if (out[i] != T_at(static_cast<TimeNs>(offsets[i])) * points[i]) ++not_equal;
  EXPECT_EQ(not_equal, 0);
}

// ---------------------------------------------------------------------------------------------------------------
// odometry on the synthetic sequence

class OdometryPolicies : public ::testing::TestWithParam<const char*> {};

// 8 s, about 12 m of travel and 3 rad of yaw at up to 1 rad/s through the room
TEST_P(OdometryPolicies, TracksTheSyntheticRoomSequence) {
  const SequenceResult r = run_sequence(test_config(GetParam()), 80, {}, true);
  ASSERT_EQ(r.estimate.size(), 80u);
  for (const ScanRecord& rec : r.records) {
    EXPECT_TRUE(rec.ok()) << rec.index << ": " << to_string(rec.status) << " " << rec.message;
    EXPECT_TRUE(rec.used_imu);
    EXPECT_GE(rec.time.total_ms, rec.time.alignment_ms);
    // the calling thread's CPU time: some, and no more than the wall time it ran within. The two are different
    // clocks (the scheduler's and CLOCK_MONOTONIC) and can disagree by a fraction of a percent, so the bound
    // has room: it catches a CPU time summed over threads or stages, not clock skew
    EXPECT_GT(rec.time.total_cpu_ms, 0.0);
    EXPECT_LE(rec.time.total_cpu_ms, 1.05 * rec.time.total_ms + 0.5);
    if (rec.index > 0) {
      EXPECT_GT(rec.lambda_min_tt, 0.0);
      EXPECT_GT(rec.correspondences, 100u);
      EXPECT_GE(rec.submap_keyframes, 1);
      EXPECT_LT(rec.correction_m, 0.05);  // the IMU prediction is good to a few cm
    }
  }
  EXPECT_TRUE(r.records[0].keyframe_added);
  EXPECT_GE(r.keyframes, std::string(GetParam()) == "fixed" ? 5u : 2u);
  EXPECT_GT(r.keyframe_bytes, 0u);
  EXPECT_LT(r.ate.rmse_m, 0.005);
  EXPECT_LT(r.ate.max_m, 0.01);
  EXPECT_LT(r.ate.rotation_rmse_deg, 0.05);
}

INSTANTIATE_TEST_SUITE_P(Baselines, OdometryPolicies, ::testing::Values("fixed", "dlio_adaptive"));

// the keyframe-free map (FAST-LIO2's rules, local_map.hpp): no keyframes, the map grows with the scans, the
// estimate as good as with keyframes; a cube small enough to move inside the room deletes what it leaves
TEST(OdometryMovingCube, TracksTheSyntheticRoomSequenceWithoutKeyframes) {
  for (const double cube_side : {1000.0, 14.0}) {
    OdometryConfig c = test_config("none");
    c.submap_policy = "moving_cube";
    c.moving_cube_map.voxel_m = 0.3;
    c.moving_cube_map.cube_side_m = cube_side;
    c.moving_cube_map.detection_range_m = 3.0;  // small cube: it moves when the sensor is 4.5 m from a face
    const SequenceResult r = run_sequence(c, 80, {}, true);
    for (const ScanRecord& rec : r.records) {
      EXPECT_TRUE(rec.ok()) << rec.index << ": " << to_string(rec.status) << " " << rec.message;
      EXPECT_FALSE(rec.keyframe_added);
      EXPECT_EQ(rec.submap_keyframes, 0);
      EXPECT_GT(rec.map_bytes, 0u);
      if (rec.index > 0) {
        EXPECT_GT(rec.correspondences, 100u);
      }
    }
    EXPECT_EQ(r.keyframes, 0u);
    // every scan goes into the map at its estimate, so the map carries the estimate's own error (measured:
    // 1.4 mm; 4.3 mm with the small cube, which deletes the far walls as it moves)
    EXPECT_LT(r.ate.rmse_m, cube_side > 100 ? 0.005 : 0.01) << cube_side;
    EXPECT_LT(r.ate.rotation_rmse_deg, 0.05) << cube_side;
    // the map's bytes grow as it fills
    EXPECT_GT(r.records.back().map_bytes, r.records.front().map_bytes);
  }
}

TEST(OdometryMovingCube, NoKeyframesNeedsAPolicyWithItsOwnMap) {
  OdometryConfig c = test_config("none");
  c.submap_policy = "dlio";
  try {
    Odometry odom(c);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("odometry.keyframe_policy: 'none'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("moving_cube"), std::string::npos) << e.what();
  }
}

// deskewing matters at 1 rad/s: without it the error grows several times
TEST(Odometry, DeskewLowersTheError) {
  OdometryConfig c = test_config("dlio_adaptive");
  const SequenceResult with = run_sequence(c, 30);
  c.deskew = false;
  const SequenceResult without = run_sequence(c, 30);
  std::printf("ATE rmse with deskew %.4f m, without %.4f m\n", with.ate.rmse_m, without.ate.rmse_m);
  EXPECT_LT(with.ate.rmse_m * 2.0, without.ate.rmse_m);
}

// no IMU: constant-velocity prediction from the last two estimates
TEST(Odometry, ConstantVelocityWithoutImu) {
  OdometryConfig c = test_config("fixed");
  c.use_imu = false;
  const SequenceResult r = run_sequence(c, 40, {}, true);
  for (const ScanRecord& rec : r.records) {
    EXPECT_TRUE(rec.ok()) << rec.index << ": " << to_string(rec.status) << " " << rec.message;
    EXPECT_FALSE(rec.used_imu);
  }
  EXPECT_LT(r.ate.rmse_m, 0.05);
}

// a biased IMU (about 5x the simulator's 1-sigma biases): the scan alignment absorbs it, and with non-zero
// gains the observer estimates it
TEST(Odometry, BiasedImu) {
  const ImuBias bias{Vec3d(0.1, -0.08, 0.05), Vec3d(0.004, -0.003, 0.005)};
  OdometryConfig c = test_config("fixed");
  ImuBias estimated;
  const SequenceResult held = run_sequence(c, 40, {}, true, bias, &estimated);
  EXPECT_LT(held.ate.rmse_m, 0.01);
  c.acc_bias_gain = 0.05;
  c.gyro_bias_gain = 0.05;
  const SequenceResult est = run_sequence(c, 40, {}, true, bias, &estimated);
  std::printf("bias estimate acc %.3f %.3f %.3f (true %.3f %.3f %.3f), gyro %.4f %.4f %.4f (true %.4f %.4f %.4f)\n",
              estimated.acc.x(), estimated.acc.y(), estimated.acc.z(), bias.acc.x(), bias.acc.y(), bias.acc.z(),
              estimated.gyro.x(), estimated.gyro.y(), estimated.gyro.z(), bias.gyro.x(), bias.gyro.y(),
              bias.gyro.z());
  EXPECT_LT(est.ate.rmse_m, 0.01);
}

// a still start: scans inside the calibration window are not processed, the window gives the (tilted) start
// orientation and the gyro bias exactly (noise-free samples), and the run then tracks the room
TEST(Odometry, StaticInitialisationEstimatesUpAndGyroBias) {
  RoomMotion motion;
  motion.still_s = 1.5;
  motion.pitch_phase = 1.2;  // start pitched by 0.02 sin(1.2) rad = 1.07 deg
  const Vec3d gyro_bias(0.004, -0.003, 0.005);
  OdometryConfig c = test_config("fixed");
  c.imu_calibration_s = 1.0;
  Odometry odom(c);
  const auto T_ws = [&](TimeNs t) { return motion.T_world_imu(to_sec(t)) * test_T_imu_sensor(); };
  TimeNs imu_until = -1;
  for (int k = 0; k < 30; ++k) {
    const TimeNs stamp = k * kScanPeriod;
    std::vector<ImuSample> imu;
    for (TimeNs t = (imu_until / kImuPeriod + 1) * kImuPeriod; t <= stamp + kScanPeriod; t += kImuPeriod) {
      ImuSample s = motion.sample(t);
      s.gyro += gyro_bias;
      imu.push_back(s);
    }
    imu_until = stamp + kScanPeriod;
    odom.register_scan(make_scan(test::room_points(100 + k, 0.2), T_ws, stamp, k), imu);
  }
  // the window closes with the first sample after 1 s: scans whose sweep ends before that wait
  const std::vector<ScanRecord>& records = odom.records();
  int calibrating = 0;
  for (const ScanRecord& r : records) calibrating += r.status == ScanStatus::kImuCalibrating ? 1 : 0;
  EXPECT_EQ(calibrating, 10);
  EXPECT_TRUE(odom.imu_calibrated());
  for (int k = calibrating; k < 30; ++k) EXPECT_TRUE(records[k].ok()) << k << ": " << records[k].message;
  ASSERT_EQ(odom.trajectory().size(), 30u - calibrating);
  EXPECT_NEAR((odom.imu_state().bias.gyro - gyro_bias).norm(), 0.0, 1e-9);
  // the first estimate is gravity aligned like the truth: same up seen from the body
  const Iso3d& T0 = odom.trajectory().front().T;
  const Iso3d T0_gt = T_ws(odom.trajectory().front().t);
  const Vec3d up_est = T0.linear().transpose() * Vec3d::UnitZ(), up_gt = T0_gt.linear().transpose() * Vec3d::UnitZ();
  EXPECT_LT(std::acos(std::min(1.0, up_est.dot(up_gt))), 1e-6);
  // and the whole run, aligned by position and yaw only, keeps that up
  std::vector<StampedPose> gt;
  for (const StampedPose& p : odom.trajectory()) gt.push_back(StampedPose{p.t, T_ws(p.t)});
  AteConfig four_dof;
  four_dof.alignment = AteAlignment::kPositionYaw;
  const AteResult ate = absolute_trajectory_error(odom.trajectory(), gt, four_dof);
  EXPECT_LT(ate.tilt_max_deg, 0.2);
  EXPECT_LT(ate.rmse_m, 0.02);
}

// ---------------------------------------------------------------------------------------------------------------
// bad input

TEST(Odometry, BadScansAreReportedAndTheNextGoodScanRecovers) {
  OdometryConfig c = test_config("dlio_adaptive");
  c.max_correction_m = 0.1;
  const RoomMotion motion;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const ScanHook hook = [&](int k, OdometryScan& scan) {
    scan.stamp = k * kScanPeriod;
    switch (k) {
      case 4:  // empty
        return true;
      case 7:  // only NaN
        scan.points_sensor.assign(500, Vec3d(nan, 1.0, 2.0));
        return true;
      case 10:  // only all-zero "no return" points
        scan.points_sensor.assign(500, Vec3d::Zero());
        scan.t_offset_ns.assign(500, 0);
        return true;
      case 13:  // a handful of points
        scan.points_sensor = {Vec3d(1, 0, 0), Vec3d(0, 2, 0), Vec3d(0, 0, 3), Vec3d(4, 4, 0)};
        return true;
      case 16:  // per-point times that do not match the points
        scan = make_scan(test::room_points(100 + k, 0.2), [&](TimeNs t) { return T_world_sensor_at(motion, t); },
                         scan.stamp, k);
        scan.t_offset_ns.resize(3);
        return true;
      case 19:  // measured from a pose 0.4 m off: gicp converges there, the correction bound rejects it
        scan = make_scan(test::room_points(100 + k, 0.2),
                         [&](TimeNs t) { return Eigen::Translation3d(0.4, 0.0, 0.0) * T_world_sensor_at(motion, t); },
                         scan.stamp, k);
        return true;
      default:
        return false;
    }
  };
  const SequenceResult r = run_sequence(c, 30, hook, true);
  ASSERT_EQ(r.records.size(), 30u);
  ASSERT_EQ(r.estimate.size(), 30u);
  const auto expect_status = [&](int k, ScanStatus s) {
    EXPECT_EQ(r.records[k].status, s) << k << ": " << to_string(r.records[k].status) << " " << r.records[k].message;
    EXPECT_FALSE(r.records[k].message.empty());
    EXPECT_FALSE(r.records[k].keyframe_added);
    EXPECT_TRUE(r.records[k].T_world_sensor.matrix().allFinite());
  };
  expect_status(4, ScanStatus::kEmptyScan);
  expect_status(7, ScanStatus::kNoValidPoints);
  expect_status(10, ScanStatus::kNoValidPoints);
  expect_status(13, ScanStatus::kTooFewPoints);
  expect_status(16, ScanStatus::kBadTimeOffsets);
  expect_status(19, ScanStatus::kAlignmentRejected);
  EXPECT_GT(r.records[19].correction_m, 0.3);
  for (int k : {0, 1, 2, 3, 5, 6, 8, 9, 11, 12, 14, 15, 17, 18, 20, 21, 22, 29})
    EXPECT_TRUE(r.records[k].ok()) << k << ": " << to_string(r.records[k].status) << " " << r.records[k].message;
  // failed scans carry the IMU prediction, so the whole trajectory stays close to the truth
  EXPECT_LT(r.ate.rmse_m, 0.005);
  EXPECT_LT(r.ate.max_m, 0.01);
}

TEST(Odometry, NonIncreasingStampIsDroppedAndMissingImuFallsBackToConstantVelocity) {
  const RoomMotion motion;
  const auto T_ws = [&](TimeNs t) { return T_world_sensor_at(motion, t); };
  Odometry odom(test_config("fixed"));
  std::vector<ImuSample> imu = imu_between(motion, -1, kScanPeriod);
  EXPECT_TRUE(odom.register_scan(make_scan(test::room_points(1, 0.2), T_ws, 0, 0), imu).ok());
  imu = imu_between(motion, kScanPeriod, 2 * kScanPeriod);
  EXPECT_TRUE(odom.register_scan(make_scan(test::room_points(2, 0.2), T_ws, kScanPeriod, 1), imu).ok());
  // the same stamp again
  const ScanRecord& dup = odom.register_scan(make_scan(test::room_points(3, 0.2), T_ws, kScanPeriod, 2), {});
  EXPECT_EQ(dup.status, ScanStatus::kNonIncreasingStamp);
  EXPECT_EQ(odom.trajectory().size(), 2u);
  // no IMU for half a second: constant velocity
  const ScanRecord& later = odom.register_scan(make_scan(test::room_points(4, 0.2), T_ws, 6 * kScanPeriod, 3), {});
  EXPECT_FALSE(later.used_imu);
  EXPECT_TRUE(later.ok()) << later.message;
  EXPECT_EQ(odom.trajectory().size(), 3u);
  EXPECT_EQ(odom.records().size(), 4u);
}

// Alg. 1 keyframes and Alg. 2 submaps: the record holds what each step returned
TEST(Odometry, RecordHoldsEachStepsValues) {
  OdometryConfig c = test_config("descriptor");
  c.submap_policy = "submodular";
  const ScanHook empty_scan = [](int k, OdometryScan& scan) {
    scan.stamp = k * kScanPeriod;
    return k == 5;
  };
  const SequenceResult r = run_sequence(c, 12, empty_scan);
  ASSERT_EQ(r.records.size(), 12u);
  // the first scan: the first keyframe, nothing to align against
  const ScanRecord& first = r.records[0];
  EXPECT_TRUE(first.ok()) << first.message;
  EXPECT_EQ(first.message, "first keyframe");
  EXPECT_TRUE(first.keyframe_added);
  EXPECT_EQ(first.keyframe_id, 0);
  EXPECT_EQ(first.keyframe_reason, "first");
  EXPECT_EQ(first.correspondences, 0u);
  EXPECT_EQ(first.submap_keyframes, 0);
  // aligned scans: submap, alignment and keyframe figures
  int next_id = 1;
  std::size_t evaluations = 0;
  for (int k : {1, 2, 3, 4, 6, 7, 8, 9, 10, 11}) {
    const ScanRecord& rec = r.records[k];
    ASSERT_TRUE(rec.ok()) << k << ": " << rec.message;
    EXPECT_EQ(rec.valid_points, rec.input_points) << k;
    EXPECT_GT(rec.preprocessed_points, 100u) << k;
    EXPECT_EQ(rec.descriptor.size(), r.records[0].descriptor.size()) << k;
    EXPECT_GE(rec.submap_keyframes, 1) << k;
    EXPECT_GE(rec.submap_candidates, static_cast<std::size_t>(rec.submap_keyframes)) << k;
    EXPECT_FALSE(rec.submap_stop_reason.empty()) << k;
    EXPECT_GT(rec.submap_lambda_min, 0.0) << k;
    evaluations += rec.submap_evaluations;
    EXPECT_GT(rec.correspondences, 100u) << k;
    EXPECT_GT(rec.lambda_min_tt, 0.0) << k;
    EXPECT_NEAR(rec.lambda_min_tt * static_cast<double>(rec.correspondences), rec.lambda_min_tt_sum,
                1e-9 * rec.lambda_min_tt_sum) << k;
    EXPECT_NEAR(rec.weakest_direction_world.norm(), 1.0, 1e-9) << k;
    EXPECT_TRUE(std::isfinite(rec.degeneracy)) << k;
    // alg. 1 saw at least one keyframe: a distance; gamma = alpha - distance for a keyframe added at d <= alpha
    EXPECT_TRUE(std::isfinite(rec.descriptor_distance)) << k;
    EXPECT_GE(rec.descriptor_distance, 0.0) << k;
    const double alpha = c.keyframes.descriptor.alpha;
    if (rec.keyframe_added) {
      EXPECT_EQ(rec.keyframe_id, next_id++) << k;
      EXPECT_FALSE(rec.keyframe_reason.empty()) << k;
      EXPECT_NEAR(rec.keyframe_gamma, rec.descriptor_distance > alpha ? 0.0 : alpha - rec.descriptor_distance,
                  1e-12) << k;
    } else {
      EXPECT_EQ(rec.keyframe_id, -1) << k;
      EXPECT_TRUE(rec.keyframe_reason.empty()) << k;
      EXPECT_EQ(rec.keyframe_gamma, 0.0) << k;
    }
  }
  EXPECT_GT(evaluations, 0u);
  EXPECT_EQ(static_cast<std::size_t>(next_id), r.keyframes);
  // a scan that fails before alignment: no decision, the prediction as its pose
  const ScanRecord& empty = r.records[5];
  EXPECT_EQ(empty.status, ScanStatus::kEmptyScan);
  EXPECT_TRUE(std::isnan(empty.descriptor_distance));
  EXPECT_EQ(empty.keyframe_id, -1);
  EXPECT_EQ(empty.correspondences, 0u);
  EXPECT_EQ(empty.T_world_sensor.matrix(), empty.T_world_sensor_predicted.matrix());
}

TEST(Odometry, SameInputSameOutput) {
  const SequenceResult a = run_sequence(test_config("dlio_adaptive"), 12);
  const SequenceResult b = run_sequence(test_config("dlio_adaptive"), 12);
  ASSERT_EQ(a.estimate.size(), b.estimate.size());
  for (std::size_t i = 0; i < a.estimate.size(); ++i) EXPECT_EQ(a.estimate[i].T.matrix(), b.estimate[i].T.matrix());
}

// ---------------------------------------------------------------------------------------------------------------
// alg. 2's amortisation over a drive

// the bounds test is exact: a drive with Alg. 2 gives the same submap (keyframe ids) per scan and the same poses
// with it and without it, with fewer kd-tree searches
TEST(OdometryAlg2, BoundsTestGivesTheSameSubmapsOverADrive) {
  OdometryConfig on = test_config("fixed");
  on.submap_policy = "submodular";
  // a room of 16 x 10 m seen to 5 m: keyframes see different parts of it, not every keyframe is a candidate
  on.preprocess.max_range_m = 5.0;
  on.submodular_submap.sensor_range_m = 4.0;
  on.keyframes.fixed.distance_m = 1.0;
  OdometryConfig off = on;
  off.submodular_submap.skip_outside_bounds = false;
  const SequenceResult a = run_sequence(off, 40), b = run_sequence(on, 40);
  ASSERT_EQ(a.records.size(), b.records.size());
  std::size_t queries_off = 0, queries_on = 0, compared = 0;
  for (std::size_t k = 0; k < a.records.size(); ++k) {
    EXPECT_EQ(a.records[k].submap_ids, b.records[k].submap_ids) << k;
    EXPECT_EQ(a.records[k].T_world_sensor.matrix(), b.records[k].T_world_sensor.matrix()) << k;
    queries_off += a.records[k].submap_queries, queries_on += b.records[k].submap_queries;
    compared += a.records[k].submap_ids.empty() ? 0 : 1;
  }
  std::printf("[ info ] %zu scans with a submap; kd-tree searches %zu without the bounds test, %zu with it\n",
              compared, queries_off, queries_on);
  EXPECT_GT(compared, 30u);
  EXPECT_GT(a.keyframes, 3u);
  EXPECT_LT(queries_on, queries_off);
}

// the keep rule (beyond the paper, off by default): a kept scan has the previous generated submap and no
// searches; no submap is kept across a new keyframe or beyond the distance; 0 gives the paper's loop
TEST(OdometryAlg2, KeepRuleKeepsOnlyWhileNoKeyframeWasAddedAndThePoseMovedLittle) {
  OdometryConfig c = test_config("fixed");
  c.submap_policy = "submodular";
  c.submodular_submap.keep_distance_m = 0.5;
  c.submodular_submap.keep_angle_deg = 10.0;
  const SequenceResult r = run_sequence(c, 40);
  const std::vector<ScanRecord>& rec = r.records;
  int kept = 0;
  std::size_t generated_at = 0;  // the last scan that generated its submap
  for (std::size_t k = 1; k < rec.size(); ++k) {
    if (rec[k].submap_stop_reason != "kept") {
      generated_at = k;
      continue;
    }
    ++kept;
    ASSERT_GT(generated_at, 0u) << k;
    EXPECT_EQ(rec[k].submap_ids, rec[generated_at].submap_ids) << k;
    EXPECT_EQ(rec[k].submap_queries, 0u) << k;
    // no keyframe added from the generating scan up to the one before this
    for (std::size_t j = generated_at; j < k; ++j) EXPECT_FALSE(rec[j].keyframe_added) << k << " " << j;
    // the predicted pose within the distance of the generating scan's prediction
    const double moved = (rec[k].T_world_sensor_predicted.translation() -
                          rec[generated_at].T_world_sensor_predicted.translation()).norm();
    EXPECT_LE(moved, 0.5) << k;
  }
  std::printf("[ info ] keep rule 0.5 m / 10 deg: %d of %zu scans kept their submap\n", kept, rec.size());
  EXPECT_GT(kept, 5);
  EXPECT_LT(r.ate.rmse_m, 0.05);
  // off: never kept
  c.submodular_submap.keep_distance_m = 0.0;
  for (const ScanRecord& x : run_sequence(c, 15).records) EXPECT_NE(x.submap_stop_reason, "kept");
}

// the steady variant (beyond the paper): a scan whose stop reason is "steady" has the previous scan's submap, so
// the merged submap changes on fewer scans than with the paper's loop on the same drive; its defaults resolve to
// the sample budget and ratio, and a value set in the block wins
TEST(OdometryAlg2, SteadyVariantKeepsThePreviousSubmapAndRebuildsLess) {
  OdometryConfig paper = test_config("fixed");
  paper.submap_policy = "submodular";
  paper.keyframes.fixed.distance_m = 0.5;
  OdometryConfig steady = paper;
  steady.submap_policy = "submodular_steady";
  const SequenceResult a = run_sequence(paper, 40), b = run_sequence(steady, 40);
  ASSERT_EQ(a.records.size(), b.records.size());
  int changes_paper = 0, changes_steady = 0, kept = 0;
  for (std::size_t k = 2; k < b.records.size(); ++k) {
    changes_paper += a.records[k].submap_rebuilt ? 1 : 0;
    changes_steady += b.records[k].submap_rebuilt ? 1 : 0;
    EXPECT_NE(a.records[k].submap_stop_reason, "steady") << k;
    if (b.records[k].submap_stop_reason != "steady") continue;
    ++kept;
    EXPECT_EQ(b.records[k].submap_ids, b.records[k - 1].submap_ids) << k;
  }
  std::printf("[ info ] merged submap rebuilt on %d scans (paper's loop) and %d (steady; %d kept)\n", changes_paper,
              changes_steady, kept);
  EXPECT_GT(a.keyframes, 3u);
  EXPECT_GT(kept, 0);
  EXPECT_LT(changes_steady, changes_paper);
  EXPECT_LT(b.ate.rmse_m, 0.05);

  SubmodularSubmapConfig c;
  EXPECT_EQ(SubmodularSubmapPolicy(c, {}).config().sample_budget, 0);
  EXPECT_EQ(SubmodularSubmapPolicy(c, {}).config().steady_ratio, 0.0);
  EXPECT_EQ(SubmodularSubmapPolicy(c, {}, true).config().sample_budget, kSteadySampleBudget);
  EXPECT_EQ(SubmodularSubmapPolicy(c, {}, true).config().steady_ratio, kSteadyRatio);
  EXPECT_STREQ(SubmodularSubmapPolicy(c, {}, true).name(), "submodular_steady");
  c.steady_ratio = 0.0;
  c.sample_budget = 50;
  EXPECT_EQ(SubmodularSubmapPolicy(c, {}, true).config().steady_ratio, 0.0);
  EXPECT_EQ(SubmodularSubmapPolicy(c, {}, true).config().sample_budget, 50);
}

// ---------------------------------------------------------------------------------------------------------------
// configuration

struct CountingVisitor {
  int count = 0;
  template <class T> void num(const char*, T&, double, double, const char*) { ++count; }
  void flag(const char*, bool&) { ++count; }
  void text(const char*, std::string&) { ++count; }
  template <class Choices = std::initializer_list<const char*>> void choice(const char*, std::string&, const Choices&) { ++count; }
  template <class Choices, class Apply> void preset(const char*, std::string&, const Choices&, Apply&&) { ++count; }
  void vec3(const char*, Vec3d&, const char*) { ++count; }
  template <class S> void sub(const char*, S& s) { s.fields(*this); }
};

TEST(OdometryConfig, FieldsAndBadPolicy) {
  OdometryConfig c;
  CountingVisitor v;
  c.fields(v);
  EXPECT_GT(v.count, 40);
  c.keyframe_policy = "every_scan";
  EXPECT_THROW(Odometry{c}, std::invalid_argument);
}

// DLIO's front end, transcribed from vectr-ucla/direct_lidar_inertial_odometry fc8d183f cfg/params.yaml
// (cropBoxFilter/size 1.0, voxelFilter/res 0.25, gicp: minNumPoints 64, kCorrespondences 16,
// maxCorrespondenceDistance 0.5 halved by setAdaptiveParams, maxIterations 32, epsilons 0.01, initLambdaFactor
// 1e-9; imu/calibration gyro and accel true) and src/dlio/odom.cc (no range filter, negative crop box in the
// LiDAR frame)
TEST(FrontEnd, DlioPresetIsDliosFrontEndAndTunedRestoresTheDefaults) {
  const OdometryConfig defaults;
  OdometryConfig c;
  front_ends().at("dlio").make(c);
  EXPECT_EQ(c.preprocess.voxel_size_m, 0.25);
  EXPECT_EQ(c.preprocess.min_range_m, 0.0);
  EXPECT_EQ(c.preprocess.max_range_m, 0.0);
  EXPECT_TRUE(c.preprocess.crop_footprint);
  EXPECT_EQ(c.preprocess.footprint_min_m, Vec3d(-1.0, -1.0, -1.0));
  EXPECT_EQ(c.preprocess.footprint_max_m, Vec3d(1.0, 1.0, 1.0));
  EXPECT_EQ(c.preprocess.num_neighbors, 16);
  EXPECT_EQ(c.gicp.max_correspondence_distance_m, 0.25);
  EXPECT_EQ(c.gicp.max_iterations, 32);
  EXPECT_EQ(c.gicp.translation_tolerance_m, 0.01);
  EXPECT_EQ(c.gicp.rotation_tolerance_rad, 0.01);
  EXPECT_EQ(c.gicp.lm_initial_lambda, 1e-9);
  EXPECT_EQ(c.min_points, 65);
  EXPECT_GE(c.max_correction_m, 1e4);  // getNextPose accepts every correction
  EXPECT_EQ(c.max_correction_deg, 180.0);
  EXPECT_TRUE(c.calibrate_gyro_bias);
  EXPECT_TRUE(c.calibrate_acc_bias);
  // the policies are not part of a front end
  EXPECT_EQ(c.keyframe_policy, defaults.keyframe_policy);
  EXPECT_EQ(c.submap_policy, defaults.submap_policy);

  front_ends().at("tuned").make(c);
  EXPECT_EQ(c.preprocess.voxel_size_m, defaults.preprocess.voxel_size_m);
  EXPECT_EQ(c.preprocess.max_range_m, defaults.preprocess.max_range_m);
  EXPECT_EQ(c.preprocess.footprint_min_m, defaults.preprocess.footprint_min_m);
  EXPECT_EQ(c.gicp.max_correspondence_distance_m, defaults.gicp.max_correspondence_distance_m);
  EXPECT_EQ(c.gicp.max_iterations, defaults.gicp.max_iterations);
  EXPECT_EQ(c.min_points, defaults.min_points);
  EXPECT_EQ(c.max_correction_m, defaults.max_correction_m);
  EXPECT_EQ(c.calibrate_acc_bias, defaults.calibrate_acc_bias);
  EXPECT_THROW(front_ends().at("dlio2"), std::invalid_argument);
}

}  // namespace
}  // namespace kf
