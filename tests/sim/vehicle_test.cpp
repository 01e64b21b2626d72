// Tests of the MuJoCo skid-steer vehicle: route following per mode and around sharp corners, speed, the still
// start, IMU truth against the pose, IMU noise statistics, determinism, impossible routes, getting stuck (blocked
// or circling). Scenes are built by hand (flat and sloped grids).

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <stdexcept>

#include <mujoco/mujoco.h>

#include "kf/core/random.hpp"
#include "kf/sim/vehicle.hpp"

namespace kf::sim {
namespace {

using scenes::RouteMode;
using scenes::Scene;

// ---- scene builders ----

// a grid of n x n samples, cell metres apart, centred on the origin; height z = slope_x * x
Scene flat_scene(int n = 101, double cell = 0.5, double slope_x = 0.0) {
  Scene s;
  s.type = "test";
  s.terrain.cell = cell;
  s.terrain.nx = s.terrain.ny = n;
  s.terrain.origin = Vec2d::Constant(-0.5 * (n - 1) * cell);
  s.terrain.z.resize(static_cast<size_t>(n * n));
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      s.terrain.z[static_cast<size_t>(j * n + i)] = static_cast<float>(slope_x * (s.terrain.origin.x() + i * cell));
  return s;
}

// waypoints every ~step metres along the polyline through corners (not closed)
std::vector<Vec2d> densify(const std::vector<Vec2d>& corners, double step = 1.0) {
  std::vector<Vec2d> out;
  for (size_t i = 0; i + 1 < corners.size(); ++i) {
    const Vec2d a = corners[i], b = corners[i + 1];
    const int k = std::max(1, static_cast<int>(std::ceil((b - a).norm() / step)));
    for (int j = 0; j < k; ++j) out.push_back(a + (b - a) * (static_cast<double>(j) / k));
  }
  out.push_back(corners.back());
  return out;
}

// a 20 m square loop (the closing leg is implicit)
Scene square_loop_scene() {
  Scene s = flat_scene();
  auto w = densify({{-10, -10}, {10, -10}, {10, 10}, {-10, 10}, {-10, -10}});
  w.pop_back();
  s.route.waypoints = w;
  s.route.mode = RouteMode::Loop;
  return s;
}

// a straight 30 m line along +x
Scene straight_scene(RouteMode mode, double slope_x = 0.0) {
  Scene s = flat_scene(101, 0.5, slope_x);
  s.route.waypoints = densify({{-15, 0}, {15, 0}});
  s.route.mode = mode;
  return s;
}

ImuConfig ideal_imu() {
  ImuConfig c;
  c.noise = false;
  return c;
}

// ---- fixture: mujoco warnings are failures ----

class VehicleTest : public ::testing::Test {
 protected:
  void SetUp() override { warnings_before_ = mujoco_warning_count(); }
  void TearDown() override {
    EXPECT_EQ(mujoco_warning_count(), warnings_before_) << "MuJoCo warning: " << mujoco_last_warning();
  }
  int warnings_before_ = 0;
};

struct Drive {
  std::vector<StampedPose> poses;
  std::vector<ImuSample> imu;
};

Drive drive(Vehicle& v, double seconds) {
  Drive r;
  v.advance_to(to_ns(seconds), r.poses, r.imu);
  EXPECT_EQ(v.warning_count(), 0);
  return r;
}

// horizontal speed between two pose samples [m/s]
double mean_speed(const std::vector<StampedPose>& poses, double t0, double t1) {
  const Iso3d a = interpolate_pose(poses, to_ns(t0)), b = interpolate_pose(poses, to_ns(t1));
  return (b.translation() - a.translation()).head<2>().norm() / (t1 - t0);
}

double angle_deg(const Mat3d& R) { return Eigen::AngleAxisd(R).angle() * 180.0 / M_PI; }

// ---- model and terrain ----

TEST_F(VehicleTest, MjcfHasTerrainObstaclesAndImu) {
  Scene s = straight_scene(RouteMode::Traverse, 0.05);
  s.boxes.push_back({Vec3d(0, 4.5, 1), Vec3d(1, 1, 1), 0.3});
  // kept up to max_cross_track (2 m) + the chassis corner's reach (1.03 m) + 0.25 m from the route
  s.cylinders.push_back({Vec3d(3, -3.5, 0), 0.3, 5.0});  // 3.2 m: kept
  s.cylinders.push_back({Vec3d(3, -3.7, 0), 0.3, 5.0});  // 3.4 m: left out
  Vehicle v(s, VehicleConfig{}, ideal_imu(), 1);
  const std::string& x = v.mjcf();
  EXPECT_NE(x.find("type=\"hfield\""), std::string::npos);
  EXPECT_NE(x.find("box_0"), std::string::npos);
  EXPECT_NE(x.find("cylinder_0"), std::string::npos);
  EXPECT_EQ(x.find("cylinder_1"), std::string::npos);
  // contacts: only the predefined pairs, the chassis with each obstacle kept and each wheel with the terrain
  EXPECT_NE(x.find("collision=\"predefined\""), std::string::npos);
  EXPECT_NE(x.find("<pair geom1=\"box_0\" geom2=\"chassis\"/>"), std::string::npos);
  EXPECT_NE(x.find("<pair geom1=\"cylinder_0\" geom2=\"chassis\"/>"), std::string::npos);
  for (const char* w : {"front_left", "rear_left", "front_right", "rear_right"})
    EXPECT_NE(x.find("<pair geom1=\"terrain\" geom2=\"wheel_" + std::string(w) + "\"/>"), std::string::npos) << w;
  EXPECT_NE(x.find("<accelerometer"), std::string::npos);
  EXPECT_NE(x.find("<gyro"), std::string::npos);
  EXPECT_NE(x.find("<velocity"), std::string::npos);
}

// mujoco's hfield reproduces Heightfield::height: exactly at samples, within the triangulation elsewhere
TEST_F(VehicleTest, HfieldHeightsMatchTerrain) {
  Scene s = flat_scene(41, 0.5);
  CounterRng rng(7, stream_id("test_terrain"));
  for (auto& z : s.terrain.z) z = static_cast<float>(3.0 + 0.4 * rng.uniform());
  s.route.waypoints = densify({{-5, 0}, {5, 0}});
  Vehicle v(s, VehicleConfig{}, ideal_imu(), 1);
  const auto& hf = s.terrain;
  for (int j = 1; j < hf.ny - 1; j += 3)
    for (int i = 1; i < hf.nx - 1; i += 3) {
      const double x = hf.origin.x() + i * hf.cell, y = hf.origin.y() + j * hf.cell;
      EXPECT_NEAR(v.ground_height(x, y), hf.height(x, y), 1e-5) << "sample " << i << ", " << j;
      // inside a cell the two triangulations differ by at most a quarter of the cell's twist
      const double xc = x + 0.3 * hf.cell, yc = y + 0.6 * hf.cell;
      auto at = [&](int a, int b) { return static_cast<double>(hf.z[static_cast<size_t>(b * hf.nx + a)]); };
      const double twist = std::abs(at(i, j) + at(i + 1, j + 1) - at(i + 1, j) - at(i, j + 1));
      EXPECT_NEAR(v.ground_height(xc, yc), hf.height(xc, yc), 0.5 * twist + 1e-5);
    }
  // a plane slope is exact everywhere
  Scene sl = straight_scene(RouteMode::Traverse, 0.1);
  Vehicle vs(sl, VehicleConfig{}, ideal_imu(), 1);
  for (double x = -20; x < 20; x += 1.37)
    EXPECT_NEAR(vs.ground_height(x, 0.77 * x), sl.terrain.height(x, 0.77 * x), 1e-5);
}

TEST_F(VehicleTest, SensorFrameFromConfig) {
  VehicleConfig c;
  c.sensor_xyz = Vec3d(0.1, 0.2, 0.7);
  c.sensor_rpy = Vec3d(0, 0, 90);
  const Iso3d T = c.T_base_sensor();
  EXPECT_TRUE(T.translation().isApprox(c.sensor_xyz));
  EXPECT_TRUE((T.linear() * Vec3d::UnitX()).isApprox(Vec3d::UnitY(), 1e-12));
}

// ---- route following, per mode (tolerances: cross-track RMS and the end point) ----

TEST_F(VehicleTest, SquareLoopWithinHalfMetreRms) {
  Scene s = square_loop_scene();  // 80 m, four sharp 90 degree corners
  Vehicle v(s, VehicleConfig{}, ideal_imu(), 1);
  Drive r = drive(v, 55.0);
  const auto& st = v.status();
  EXPECT_TRUE(st.finished) << "distance " << st.distance;
  EXPECT_FALSE(st.off_route) << st.message;
  EXPECT_FALSE(st.stuck) << st.message;
  EXPECT_GT(st.distance, s.route.length());
  EXPECT_LT(v.cross_track_rms(), 0.5);   // corner cutting of pure pursuit with a 3 m look-ahead
  EXPECT_LT(st.max_cross_track, 1.2);
  std::printf("square loop: cross-track rms %.3f m, max %.3f m\n", v.cross_track_rms(), st.max_cross_track);
  // keeps driving laps after the first
  const double lap_distance = st.distance;
  Drive r2 = drive(v, 65.0);
  EXPECT_GT(v.status().distance, lap_distance + 10.0);
}

TEST_F(VehicleTest, TraverseReachesSpeedAndStopsAtTheEnd) {
  Scene s = straight_scene(RouteMode::Traverse);
  VehicleConfig cfg;
  cfg.speed = 3.0;
  Vehicle v(s, cfg, ideal_imu(), 1);
  Drive r = drive(v, cfg.still_duration + 16.0);  // standing, then 3 s of the speed ramp, cruising, stopping
  const auto& st = v.status();
  EXPECT_TRUE(st.finished);
  EXPECT_FALSE(st.off_route || st.stuck) << st.message;
  EXPECT_LT(v.cross_track_rms(), 0.05);
  const double t0 = cfg.still_duration;
  EXPECT_NEAR(mean_speed(r.poses, t0 + 4.0, t0 + 8.0), 3.0, 0.03 * 3.0);  // within 3% of the target
  std::printf("traverse: speed %.4f m/s (target 3), cross-track rms %.4f m\n", mean_speed(r.poses, t0 + 4.0, t0 + 8.0),
              v.cross_track_rms());
  EXPECT_LT((v.T_world_base().translation().head<2>() - Vec2d(15, 0)).norm(), 0.5);
  EXPECT_LT(v.velocity_world().norm(), 0.05);
}

TEST_F(VehicleTest, OutAndBackTurnsAndReturns) {
  Scene s = straight_scene(RouteMode::Loop);  // overridden by the config
  VehicleConfig cfg;
  cfg.route_mode = "out_and_back";
  Vehicle v(s, cfg, ideal_imu(), 1);
  Drive r = drive(v, 45.0);
  const auto& st = v.status();
  EXPECT_TRUE(st.finished);
  EXPECT_FALSE(st.off_route || st.stuck) << st.message;
  EXPECT_LT(v.cross_track_rms(), 0.3);
  std::printf("out and back: cross-track rms %.3f m, max %.3f m\n", v.cross_track_rms(), st.max_cross_track);
  EXPECT_NEAR(st.distance, 60.0, 1.0);
  EXPECT_LT((v.T_world_base().translation().head<2>() - Vec2d(-15, 0)).norm(), 0.5);
  // heading reversed
  EXPECT_LT(v.T_world_base().linear().col(0).x(), -0.95);
}

TEST_F(VehicleTest, UphillTraverseOnSlope) {
  Scene s = straight_scene(RouteMode::Traverse, 0.15);  // 8.5 degrees uphill along +x
  const double t0 = VehicleConfig{}.still_duration;
  Vehicle v(s, VehicleConfig{}, ideal_imu(), 1);
  Drive r = drive(v, t0 + 20.0);
  const auto& st = v.status();
  EXPECT_TRUE(st.finished);
  EXPECT_FALSE(st.off_route || st.stuck) << st.message;
  EXPECT_LT(v.cross_track_rms(), 0.1);
  EXPECT_NEAR(mean_speed(r.poses, t0 + 4.0, t0 + 10.0), 2.0 * std::cos(std::atan(0.15)), 0.05 * 2.0);
  // the base rides at its rest height above the terrain, pitched with it
  const Iso3d T = v.T_world_base();
  EXPECT_NEAR(T.translation().z() - s.terrain.height(T.translation().x(), T.translation().y()), 0.54, 0.05);
  EXPECT_NEAR(std::asin(T.linear()(2, 0)), std::atan(0.15), 0.01);  // nose up
}

// a zig-zag on flat ground: 10 m legs joined by corners turning 118, 150, 150 and 118 degrees (headings 0, 118,
// -32, 118, 0 degrees); pure pursuit used to slide back onto the incoming leg at the sharp ones and circle
Scene zigzag_scene() {
  Scene s = flat_scene();
  std::vector<Vec2d> corners{{-20, -8}};
  for (const double heading_deg : {0.0, 118.0, -32.0, 118.0, 0.0}) {
    const double h = heading_deg * M_PI / 180.0;
    corners.push_back(corners.back() + 10.0 * Vec2d(std::cos(h), std::sin(h)));
  }
  s.route.waypoints = densify(corners);
  s.route.mode = RouteMode::Traverse;
  return s;
}

TEST_F(VehicleTest, ZigZagWithSharpCornersIsFinished) {
  Scene s = zigzag_scene();  // 50 m
  VehicleConfig cfg;
  cfg.max_cross_track = 50.0;  // a trapped drive must not hide behind a loose bound: the bound is checked below
  Vehicle v(s, cfg, ideal_imu(), 1);
  Drive r = drive(v, 60.0);
  const auto& st = v.status();
  std::printf("zig-zag: finished %d, distance %.1f m, cross-track rms %.3f m, max %.3f m\n", st.finished,
              st.distance, v.cross_track_rms(), st.max_cross_track);
  EXPECT_TRUE(st.finished) << st.message;
  EXPECT_GT(st.route_fraction, 0.99);
  EXPECT_FALSE(st.stuck) << st.message;
  EXPECT_LT(st.max_cross_track, 0.5);
  EXPECT_LT(v.cross_track_rms(), 0.15);
  EXPECT_LT((v.T_world_base().translation().head<2>() - s.route.waypoints.back()).norm(), 0.5);
}

// ---- imu ----

TEST_F(VehicleTest, ImuReadsGravityWhenLevel) {
  Scene s = straight_scene(RouteMode::Traverse);
  const double t0 = VehicleConfig{}.still_duration;
  Vehicle v(s, VehicleConfig{}, ideal_imu(), 1);
  Drive r = drive(v, t0 + 4.0);
  ASSERT_EQ(r.imu.size(), static_cast<size_t>(std::lround(200 * (t0 + 4.0))) + 1);  // 200 Hz from t = 0
  EXPECT_EQ(r.imu[1].t - r.imu[0].t, 5'000'000);
  // at rest from the first sample: the vehicle settled before t = 0
  EXPECT_NEAR(r.imu[0].acc.z(), kStandardGravity, 1e-4);  // the model's gravity is the core constant
  EXPECT_NEAR(r.imu[0].acc.x(), 0.0, 1e-4);
  EXPECT_NEAR(r.imu[0].acc.y(), 0.0, 1e-4);
  EXPECT_NEAR(r.imu[0].gyro.norm(), 0.0, 1e-4);
  Vec3d mean = Vec3d::Zero();
  int n = 0;
  for (const auto& m : r.imu)
    if (m.t > to_ns(t0 + 3.0)) mean += m.acc, ++n;  // cruising at constant speed
  mean /= n;
  EXPECT_NEAR(mean.z(), kStandardGravity, 0.02);
  EXPECT_NEAR(mean.x(), 0.0, 0.05);
  EXPECT_NEAR(mean.y(), 0.0, 0.02);
}

// the still start: braked at the route start, the base does not move and the ideal imu reads gravity in the base
// frame (what LIO systems calibrate gravity and gyro bias from), then the vehicle drives; level and uphill
TEST_F(VehicleTest, StillStartHoldsThenDrives) {
  for (const double slope : {0.0, 0.15}) {
    Scene s = straight_scene(RouteMode::Traverse, slope);
    VehicleConfig cfg;
    cfg.still_duration = 3.0;
    Vehicle v(s, cfg, ideal_imu(), 1);
    Drive r = drive(v, cfg.still_duration + 4.0);
    const Iso3d T0 = r.poses.front().T;
    double moved = 0.0, turned = 0.0;
    for (const auto& p : r.poses) {
      if (p.t > to_ns(cfg.still_duration)) break;
      moved = std::max(moved, (p.T.translation() - T0.translation()).norm());
      turned = std::max(turned, angle_deg(T0.linear().transpose() * p.T.linear()));
    }
    Vec3d acc = Vec3d::Zero(), gyro = Vec3d::Zero();
    int n = 0;
    for (const auto& m : r.imu)
      if (m.t <= to_ns(cfg.still_duration)) acc += m.acc, gyro += m.gyro, ++n;
    acc /= n;
    gyro /= n;
    const Vec3d expected = T0.linear().transpose() * Vec3d(0, 0, kStandardGravity);
    std::printf("still start, slope %.2f: moved %.2e m, turned %.2e deg, accel error %.2e m/s^2, gyro %.2e rad/s\n",
                slope, moved, turned, (acc - expected).norm(), gyro.norm());
    EXPECT_LT(moved, 1e-3) << "slope " << slope;
    EXPECT_LT(turned, 0.01) << "slope " << slope;
    EXPECT_LT((acc - expected).norm(), 1e-3) << "slope " << slope;
    EXPECT_LT(gyro.norm(), 1e-4) << "slope " << slope;
    // then it drives: 4 s of the 1 m/s^2 ramp to 2 m/s cover about 6 m
    EXPECT_GT(mean_speed(r.poses, cfg.still_duration + 3.0, cfg.still_duration + 4.0), 1.5) << "slope " << slope;
    EXPECT_FALSE(v.status().stuck || v.status().off_route) << v.status().message;
  }
}

// integrate 1 s windows of the ideal imu and compare with the ground-truth pose change
TEST_F(VehicleTest, ImuIntegratesToPoseChange) {
  Scene s = square_loop_scene();
  Vehicle v(s, VehicleConfig{}, ideal_imu(), 1);
  Drive r = drive(v, 30.0);
  const double P = 1.0 / 200.0;
  const TimeNs dt_ns = to_ns(VehicleConfig{}.time_step(200.0));
  auto velocity = [&](TimeNs t) {  // semi-implicit Euler: v(t) = (p(t) - p(t - dt)) / dt exactly
    return Vec3d((interpolate_pose(r.poses, t).translation() - interpolate_pose(r.poses, t - dt_ns).translation()) /
                 to_sec(dt_ns));
  };
  double worst_rot = 0.0, worst_vel = 0.0;
  for (double t0 = 2.0; t0 < 28.0; t0 += 1.0) {
    const TimeNs a = to_ns(t0), b = to_ns(t0 + 1.0);
    Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
    Vec3d dv = Vec3d::Zero();
    for (const auto& m : r.imu) {
      if (m.t <= a || m.t > b) continue;
      // rotation: body-frame rates; velocity: specific force rotated by the mid-period attitude, plus gravity
      const Vec3d w = m.gyro * P;
      const Mat3d R_mid = interpolate_pose(r.poses, m.t - to_ns(0.5 * P)).linear();
      dv += (R_mid * m.acc + gravity_world()) * P;
      if (w.norm() > 0) q = q * Eigen::Quaterniond(Eigen::AngleAxisd(w.norm(), w.normalized()));
    }
    const Mat3d R_true = interpolate_pose(r.poses, a).linear().transpose() * interpolate_pose(r.poses, b).linear();
    const double rot_err = angle_deg(q.toRotationMatrix().transpose() * R_true);
    const double vel_err = (dv - (velocity(b) - velocity(a))).norm();
    worst_rot = std::max(worst_rot, rot_err);
    worst_vel = std::max(worst_vel, vel_err);
  }
  EXPECT_LT(worst_rot, 0.5);   // [deg] over 1 s, including the corners
  // [m/s] over 1 s: straight driving agrees to 1e-4; skid-steer turns make the chassis chatter (roll/pitch and
  // vertical acceleration oscillating together within a sample period), which a period-averaged imu cannot
  // resolve (sculling); worst seen 0.05
  EXPECT_LT(worst_vel, 0.1);
  std::printf("imu integration over 1 s: worst rotation error %.4f deg, velocity error %.4f m/s\n", worst_rot,
              worst_vel);
}

// white noise std = density * sqrt(rate): noisy minus ideal (same poses), bias removed per window
TEST_F(VehicleTest, ImuNoiseMatchesDensity) {
  Scene s = straight_scene(RouteMode::Traverse);
  ImuConfig noisy;
  noisy.rate_hz = 400.0;
  ImuConfig ideal = ideal_imu();
  ideal.rate_hz = noisy.rate_hz;
  Vehicle v0(s, VehicleConfig{}, ideal, 3), v1(s, VehicleConfig{}, noisy, 3);
  Drive r0 = drive(v0, 5.0), r1 = drive(v1, 5.0);
  ASSERT_EQ(r0.imu.size(), r1.imu.size());
  ASSERT_EQ(r0.imu.size(), 2001u);
  Eigen::ArrayXXd da(3, r0.imu.size()), dg(3, r0.imu.size());
  for (size_t k = 0; k < r0.imu.size(); ++k) {
    da.col(static_cast<Eigen::Index>(k)) = r1.imu[k].acc - r0.imu[k].acc;
    dg.col(static_cast<Eigen::Index>(k)) = r1.imu[k].gyro - r0.imu[k].gyro;
  }
  auto sd = [](const Eigen::ArrayXXd& x) {
    const Eigen::ArrayXXd c = x.colwise() - x.rowwise().mean();  // the bias barely moves over 5 s
    return std::sqrt(c.square().sum() / static_cast<double>(c.size() - 3));
  };
  EXPECT_NEAR(sd(da), noisy.accel_noise_density * std::sqrt(400.0), 0.05 * noisy.accel_noise_density * 20.0);
  EXPECT_NEAR(sd(dg), noisy.gyro_noise_density * std::sqrt(400.0), 0.05 * noisy.gyro_noise_density * 20.0);
  // there is a bias, of the configured size
  EXPECT_GT(da.rowwise().mean().abs().maxCoeff(), 1e-4);
  EXPECT_LT(da.rowwise().mean().abs().maxCoeff(), 4.0 * noisy.accel_bias_sd);
}

// ---- determinism ----

TEST_F(VehicleTest, DeterministicPosesSeedOnlyChangesImuNoise) {
  Scene s = square_loop_scene();
  ImuConfig imu;
  Vehicle a(s, VehicleConfig{}, imu, 11), b(s, VehicleConfig{}, imu, 11), c(s, VehicleConfig{}, imu, 12);
  // uneven chunks must not matter either
  Drive ra = drive(a, 12.0);
  Drive rb;
  for (double t = 0.37; t < 12.0; t += 0.37) b.advance_to(to_ns(t), rb.poses, rb.imu);
  b.advance_to(to_ns(12.0), rb.poses, rb.imu);
  Drive rc = drive(c, 12.0);
  ASSERT_EQ(ra.poses.size(), rb.poses.size());
  ASSERT_EQ(ra.imu.size(), rb.imu.size());
  ASSERT_EQ(ra.poses.size(), rc.poses.size());
  bool imu_differs = false;
  for (size_t i = 0; i < ra.poses.size(); ++i) {
    ASSERT_EQ(ra.poses[i].t, rb.poses[i].t);
    ASSERT_TRUE(ra.poses[i].T.matrix() == rb.poses[i].T.matrix()) << "pose " << i;
    ASSERT_TRUE(ra.poses[i].T.matrix() == rc.poses[i].T.matrix()) << "pose " << i;
  }
  for (size_t i = 0; i < ra.imu.size(); ++i) {
    ASSERT_EQ(ra.imu[i].t, rb.imu[i].t);
    ASSERT_TRUE(ra.imu[i].acc == rb.imu[i].acc && ra.imu[i].gyro == rb.imu[i].gyro) << "imu " << i;
    imu_differs = imu_differs || ra.imu[i].acc != rc.imu[i].acc;
  }
  EXPECT_TRUE(imu_differs);
}

// ---- impossible routes and failures ----

TEST_F(VehicleTest, ImpossibleRoutesThrowNamingTheProblem) {
  auto message = [](const Scene& s) -> std::string {
    try {
      Vehicle v(s, VehicleConfig{}, ideal_imu(), 1);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  Scene one = straight_scene(RouteMode::Traverse);
  one.route.waypoints.resize(1);
  EXPECT_NE(message(one).find("at least 2 waypoints"), std::string::npos) << message(one);

  Scene off = straight_scene(RouteMode::Traverse);
  off.route.waypoints.push_back(Vec2d(40, 0));
  EXPECT_NE(message(off).find("outside the terrain grid"), std::string::npos) << message(off);
  EXPECT_NE(message(off).find("waypoints[31]"), std::string::npos) << message(off);

  Scene in_box = straight_scene(RouteMode::Traverse);
  in_box.boxes.push_back({Vec3d(3, 0, 1), Vec3d(0.5, 2, 1), 0.0});
  EXPECT_NE(message(in_box).find("inside obstacle box 0"), std::string::npos) << message(in_box);

  Scene in_cyl = straight_scene(RouteMode::Traverse);
  in_cyl.cylinders.push_back({Vec3d(-7.1, 0.1, 0), 0.3, 4.0});
  EXPECT_NE(message(in_cyl).find("inside obstacle cylinder 0"), std::string::npos) << message(in_cyl);

  // an obstacle overhead (a ceiling) is no problem
  Scene ceiling = straight_scene(RouteMode::Traverse);
  ceiling.boxes.push_back({Vec3d(0, 0, 3.1), Vec3d(20, 3, 0.1), 0.0});
  EXPECT_EQ(message(ceiling), "");
}

TEST_F(VehicleTest, MujocoErrorsThrowRuntimeError) {
  Scene s = straight_scene(RouteMode::Traverse);
  Vehicle v(s, VehicleConfig{}, ideal_imu(), 1);  // installs the handler
  EXPECT_THROW(mju_error("injected"), std::runtime_error);
}

TEST_F(VehicleTest, WallAcrossTheRouteGetsStuck) {
  Scene s = straight_scene(RouteMode::Traverse);
  s.boxes.push_back({Vec3d(0.5, 0, 1.0), Vec3d(0.2, 5, 1.0), 0.0});  // between waypoints x = 0 and x = 1
  VehicleConfig cfg;
  cfg.stuck_timeout = 2.0;
  Vehicle v(s, cfg, ideal_imu(), 1);
  Drive r = drive(v, 15.0);
  const auto& st = v.status();
  EXPECT_TRUE(st.stuck);
  EXPECT_FALSE(st.finished);
  EXPECT_NEAR(st.route_fraction, 15.0 / 30.0, 0.03);  // the wall is at x = 0.5 m of -15..15 m
  EXPECT_NE(st.message.find("stuck"), std::string::npos) << st.message;
  EXPECT_LT(v.T_world_base().translation().x(), 0.5 - 0.2 - 0.7);  // the chassis stopped at the wall
  std::printf("stuck message: %s\n", st.message.c_str());
}

// a loop smaller than the vehicle (radius 0.6 m, a 1.52 m long chassis) cannot be followed: the vehicle turns and
// shuffles about without making progress; moving is not progress, so it is stuck within stuck_timeout plus at
// most one revolution's time of turning on the spot (the old rule counted turning as moving and never fired)
TEST_F(VehicleTest, CirclingWithoutProgressGetsStuck) {
  Scene s = flat_scene();
  for (int k = 0; k < 8; ++k) s.route.waypoints.push_back(0.6 * Vec2d(std::cos(k * M_PI / 4), std::sin(k * M_PI / 4)));
  s.route.mode = RouteMode::Loop;
  VehicleConfig cfg;
  cfg.stuck_timeout = 3.0;
  cfg.max_cross_track = 50.0;
  Vehicle v(s, cfg, ideal_imu(), 1);
  Drive r;
  double t_stuck = -1.0;
  for (double t = 0.1; t < 30.0 && t_stuck < 0; t += 0.1) {
    v.advance_to(to_ns(t), r.poses, r.imu);
    if (v.status().stuck) t_stuck = t;
  }
  const auto& st = v.status();
  std::printf("circling: stuck at t = %.1f s, %.2f of the route; %s\n", t_stuck, st.route_fraction, st.message.c_str());
  ASSERT_TRUE(st.stuck);
  EXPECT_NE(st.message.find("stuck"), std::string::npos) << st.message;
  EXPECT_NE(st.message.find("progress"), std::string::npos) << st.message;
  EXPECT_FALSE(st.finished);
  EXPECT_LT(st.route_fraction, 0.1);
  const double t_drive = cfg.still_duration;
  EXPECT_GE(t_stuck, t_drive + cfg.stuck_timeout);
  EXPECT_LE(t_stuck, t_drive + cfg.stuck_timeout + 2.0 * M_PI / 1.0 + 0.2);  // one revolution at 1 rad/s
  // it was moving all along: travelled and turned more than the route asks for
  double path = 0.0, turned = 0.0;
  for (size_t i = 1; i < r.poses.size(); ++i) {
    path += (r.poses[i].T.translation() - r.poses[i - 1].T.translation()).head<2>().norm();
    turned += angle_deg(r.poses[i - 1].T.linear().transpose() * r.poses[i].T.linear());
  }
  EXPECT_GT(path, 1.0);
  EXPECT_GT(turned, 180.0);
  std::printf("circling: travelled %.2f m, turned %.0f deg\n", path, turned);
}

TEST_F(VehicleTest, OffRouteIsReported) {
  Scene s = square_loop_scene();
  VehicleConfig cfg;
  cfg.max_cross_track = 0.2;  // tighter than pure pursuit cuts the corners
  Vehicle v(s, cfg, ideal_imu(), 1);
  Drive r = drive(v, 15.0);
  EXPECT_TRUE(v.status().off_route);
  EXPECT_NE(v.status().message.find("off route"), std::string::npos) << v.status().message;
}

}  // namespace
}  // namespace kf::sim
