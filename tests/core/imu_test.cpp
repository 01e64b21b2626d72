// IMU propagation against analytic trajectories with exact specific-force and gyro samples.
#include "kf/core/imu.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace kf {
namespace {

double angle_between(const Mat3d& A, const Mat3d& B) { return Eigen::AngleAxisd(A.transpose() * B).angle(); }

// a body accelerating along its own heading while turning at a constant yaw rate (a car in a widening spiral):
// speed v0 + a t, heading psi0 + w t, height constant. Position in closed form:
//   p(t) - p(0) = F(t) - F(0), F(t) = (v0 + a t) z(t) / (i w) + a z(t) / w^2, z(t) = exp(i (psi0 + w t)).
struct SpiralMotion {
  double v0 = 2.0, a = 0.5, w = 0.4, psi0 = 0.3;
  Vec3d p0{1.0, -2.0, 0.5};

  double psi(double t) const { return psi0 + w * t; }
  Vec3d F(double t) const {
    const double c = std::cos(psi(t)), s = std::sin(psi(t));
    const double sp = v0 + a * t;
    // (sp / (i w)) (c + i s) = (sp / w) (s - i c); (a / w^2) (c + i s)
    return Vec3d(sp / w * s + a / (w * w) * c, -sp / w * c + a / (w * w) * s, 0.0);
  }
  Vec3d position(double t) const { return p0 + F(t) - F(0.0); }
  Vec3d velocity(double t) const { return (v0 + a * t) * Vec3d(std::cos(psi(t)), std::sin(psi(t)), 0.0); }
  Mat3d rotation(double t) const { return Eigen::AngleAxisd(psi(t), Vec3d::UnitZ()).toRotationMatrix(); }
  // body frame: forward acceleration a, centripetal (v0 + a t) w to the left, gravity reaction +g up
  ImuSample sample(TimeNs t_ns) const {
    const double t = to_sec(t_ns);
    return ImuSample{t_ns, Vec3d(a, (v0 + a * t) * w, kStandardGravity), Vec3d(0.0, 0.0, w)};
  }
};

// constant world-frame acceleration (ballistic with thrust) while yawing at a constant rate, tilted by a fixed
// roll so that all gyro and accelerometer axes are exercised
struct BallisticYawMotion {
  Vec3d p0{-1.0, 0.5, 2.0}, v0{1.0, -0.5, 0.2}, a_world{0.3, 0.4, -0.2};
  double w = 0.6, roll = 0.2;

  Vec3d position(double t) const { return p0 + v0 * t + 0.5 * a_world * t * t; }
  Vec3d velocity(double t) const { return v0 + a_world * t; }
  // R(t) = Rz(w t) Rx(roll): body rate is Rx(roll)^T (0, 0, w)
  Mat3d rotation(double t) const {
    return (Eigen::AngleAxisd(w * t, Vec3d::UnitZ()) * Eigen::AngleAxisd(roll, Vec3d::UnitX())).toRotationMatrix();
  }
  ImuSample sample(TimeNs t_ns) const {
    const double t = to_sec(t_ns);
    const Mat3d R = rotation(t);
    const Vec3d f = R.transpose() * (a_world - gravity_world());
    const Vec3d gyro = Eigen::AngleAxisd(roll, Vec3d::UnitX()).toRotationMatrix().transpose() * Vec3d(0, 0, w);
    return ImuSample{t_ns, f, gyro};
  }
};

template <class Motion>
std::vector<ImuSample> make_samples(const Motion& m, double rate_hz, double duration_s, const ImuBias& bias = {}) {
  std::vector<ImuSample> out;
  const TimeNs dt = to_ns(1.0 / rate_hz);
  for (TimeNs t = 0; t <= to_ns(duration_s); t += dt) {
    ImuSample s = m.sample(t);
    s.acc += bias.acc;
    s.gyro += bias.gyro;
    out.push_back(s);
  }
  return out;
}

template <class Motion>
ImuState true_state(const Motion& m, double t) {
  ImuState s;
  s.t = to_ns(t);
  s.T_world_imu.linear() = m.rotation(t);
  s.T_world_imu.translation() = m.position(t);
  s.v_world = m.velocity(t);
  return s;
}

TEST(So3, ExpLogRoundTrip) {
  for (const Vec3d& w : {Vec3d(0.1, -0.2, 0.3), Vec3d(1e-9, 0, 0), Vec3d(0, 3.0, 0.1), Vec3d::Zero().eval()}) {
    const Mat3d R = so3_exp(w);
    EXPECT_NEAR((R.transpose() * R - Mat3d::Identity()).norm(), 0.0, 1e-14);
    EXPECT_NEAR((so3_log(R) - w).norm(), 0.0, 1e-12) << w.transpose();
    EXPECT_NEAR((R - Eigen::AngleAxisd(w.norm(), w.norm() > 0 ? w.normalized() : Vec3d::UnitX().eval())
                         .toRotationMatrix())
                    .norm(),
                0.0, 1e-14);
  }
}

TEST(InterpolateImu, LinearInsideHeldOutsideBiasRemoved) {
  const std::vector<ImuSample> s = {{100, Vec3d(1, 0, 9), Vec3d(0, 0, 1)}, {200, Vec3d(3, 0, 9), Vec3d(0, 0, 3)}};
  const ImuBias bias{Vec3d(0.5, 0, 0), Vec3d(0, 0, 0.5)};
  EXPECT_NEAR(interpolate_imu(s, 150, bias).acc.x(), 1.5, 1e-15);
  EXPECT_NEAR(interpolate_imu(s, 150, bias).gyro.z(), 1.5, 1e-15);
  EXPECT_NEAR(interpolate_imu(s, 0).acc.x(), 1.0, 0.0);
  EXPECT_NEAR(interpolate_imu(s, 999).gyro.z(), 3.0, 0.0);
  EXPECT_NEAR(interpolate_imu({}, 5).acc.z(), kStandardGravity, 0.0);
}

// the specific force of this motion is linear in time and the rate constant, so sample interpolation is exact
// and only the Simpson quadrature of the rotating acceleration is approximate (h^4 error): micrometres after 20 s
TEST(ImuTrajectory, SpiralMatchesAnalyticPose) {
  const SpiralMotion m;
  const std::vector<ImuSample> samples = make_samples(m, 200.0, 21.0);
  const ImuTrajectory traj(true_state(m, 0.0), samples, to_ns(20.0));
  for (double t : {0.0, 0.0123456, 1.0, 3.3333333, 7.5, 12.0000001, 19.99, 20.0}) {
    const ImuState s = traj.state_at(to_ns(t));
    EXPECT_NEAR((s.T_world_imu.translation() - m.position(t)).norm(), 0.0, 2e-6) << "t = " << t;
    EXPECT_NEAR((s.v_world - m.velocity(t)).norm(), 0.0, 5e-7) << "t = " << t;
    EXPECT_NEAR(angle_between(s.T_world_imu.linear(), m.rotation(t)), 0.0, 1e-10) << "t = " << t;
  }
  // the end state equals propagate_imu and the analytic state
  const ImuState end = propagate_imu(true_state(m, 0.0), samples, to_ns(20.0));
  EXPECT_EQ(end.t, to_ns(20.0));
  EXPECT_NEAR((end.T_world_imu.translation() - m.position(20.0)).norm(), 0.0, 2e-6);
}

// here the body-frame specific force rotates between samples, so linear interpolation of the samples costs
// O(h^2 w^2 |f|): about 0.1 mm after 5 s at 200 Hz, 16x less at 800 Hz
TEST(ImuTrajectory, ConstantWorldAccelerationWithYawRate) {
  const BallisticYawMotion m;
  for (double rate : {200.0, 800.0}) {
    const std::vector<ImuSample> samples = make_samples(m, rate, 6.0);
    const ImuTrajectory traj(true_state(m, 0.0), samples, to_ns(5.0));
    const double tol_p = rate < 400 ? 5e-4 : 5e-5;
    for (double t : {0.5, 2.22222, 5.0}) {
      const ImuState s = traj.state_at(to_ns(t));
      EXPECT_NEAR((s.T_world_imu.translation() - m.position(t)).norm(), 0.0, tol_p) << rate << " Hz, t = " << t;
      EXPECT_NEAR((s.v_world - m.velocity(t)).norm(), 0.0, 4 * tol_p) << rate << " Hz, t = " << t;
      EXPECT_NEAR(angle_between(s.T_world_imu.linear(), m.rotation(t)), 0.0, 1e-10) << rate << " Hz, t = " << t;
    }
  }
}

// a known bias in the state cancels the same bias in the samples
TEST(ImuTrajectory, BiasInStateCancelsBiasInSamples) {
  const SpiralMotion m;
  const ImuBias bias{Vec3d(0.05, -0.03, 0.02), Vec3d(0.002, -0.001, 0.003)};
  const std::vector<ImuSample> samples = make_samples(m, 200.0, 3.0, bias);
  ImuState start = true_state(m, 0.0);
  const ImuState without = propagate_imu(start, samples, to_ns(2.5));
  start.bias = bias;
  const ImuState with = propagate_imu(start, samples, to_ns(2.5));
  EXPECT_NEAR((with.T_world_imu.translation() - m.position(2.5)).norm(), 0.0, 2e-6);
  EXPECT_GT((without.T_world_imu.translation() - m.position(2.5)).norm(), 0.05);
}

// poses queried between knots agree with knots of a trajectory integrated to that time
TEST(ImuTrajectory, QueriesAreConsistentWithKnotsAndClamped) {
  const SpiralMotion m;
  const std::vector<ImuSample> samples = make_samples(m, 100.0, 2.0);
  const ImuState start = true_state(m, 0.3);  // start between samples
  const ImuTrajectory traj(start, samples, to_ns(1.7));
  EXPECT_EQ(traj.front().t, start.t);
  EXPECT_EQ(traj.back().t, to_ns(1.7));
  for (std::size_t k = 1; k < traj.knots().size(); ++k) {
    EXPECT_LT(traj.knots()[k - 1].t, traj.knots()[k].t);
    EXPECT_LE(traj.knots()[k].t - traj.knots()[k - 1].t, ImuIntegrationConfig{}.max_step_ns);
  }
  EXPECT_NEAR((traj.T_world_imu(to_ns(5.0)).translation() - traj.back().T_world_imu.translation()).norm(), 0.0, 0.0);
  EXPECT_NEAR((traj.T_world_imu(0).translation() - start.T_world_imu.translation()).norm(), 0.0, 0.0);
  EXPECT_NEAR((traj.T_world_imu(to_ns(1.2345)).translation() - m.position(1.2345)).norm(), 0.0, 2e-6);
}

// sparse samples are sub-stepped; no samples at all means "level and at rest" (gravity cancels)
TEST(ImuTrajectory, SubStepsAndNoSamples) {
  ImuState start;
  start.v_world = Vec3d(1.0, 0.0, 0.0);
  const ImuTrajectory traj(start, {}, to_ns(0.1));
  EXPECT_EQ(traj.knots().size(), 21u);  // 20 steps of 5 ms
  EXPECT_NEAR((traj.back().T_world_imu.translation() - Vec3d(0.1, 0, 0)).norm(), 0.0, 1e-12);
}

TEST(GravityAlignedOrientation, RecoversRollPitchWithZeroYaw) {
  const Mat3d R_true = (Eigen::AngleAxisd(1.0, Vec3d::UnitZ()) * Eigen::AngleAxisd(0.1, Vec3d::UnitY()) *
                        Eigen::AngleAxisd(-0.2, Vec3d::UnitX()))
                           .toRotationMatrix();
  const Vec3d f = R_true.transpose() * (-gravity_world());
  const std::vector<ImuSample> samples(10, ImuSample{0, f, Vec3d::Zero()});
  const Mat3d R = gravity_aligned_orientation(samples);
  EXPECT_NEAR((R * f.normalized() - Vec3d::UnitZ()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(std::atan2(R(1, 0), R(0, 0)), 0.0, 1e-12);
  // same roll and pitch as the truth: R = Rz(-1) R_true
  EXPECT_NEAR(angle_between(R, Eigen::AngleAxisd(-1.0, Vec3d::UnitZ()).toRotationMatrix() * R_true), 0.0, 1e-12);
  EXPECT_TRUE(gravity_aligned_orientation({}).isIdentity());
}

}  // namespace
}  // namespace kf
