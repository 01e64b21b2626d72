// Odometry on simulated scans (OS0-32, 1024 x 10 Hz, IMU with noise and bias as the scenario files set them):
// 15 s of the campus and forest loops (about 28 m each) with both keyframe baselines, and the effect of
// deskewing on the turning forest trail. One simulation feeds several odometry instances at once.
// Measured (Release, this machine): campus ATE 5-6 mm, drift 0.12-0.13 %; forest ATE 12-14 mm, drift 0.3 %;
// forest 10 s ATE 12 mm with deskewing, 31 mm without. Bounds below leave a wide margin.
#include "kf/core/metrics.hpp"
#include "kf/core/odometry.hpp"
#include "kf/scenes/scene.hpp"
#include "kf/sim/simulation.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

using namespace kf;

namespace {

// odometry settings for a Warthog-sized vehicle: crop its body, 0.4 m voxels, the extrinsic from the scenario
OdometryConfig sim_config(const sim::Scenario& scenario, const std::string& keyframe_policy, bool deskew) {
  OdometryConfig c;
  c.keyframe_policy = keyframe_policy;
  c.deskew = deskew;
  c.set_T_imu_sensor(scenario.vehicle.T_base_sensor());  // the IMU sits at the base origin
  c.preprocess.voxel_size_m = 0.4;
  c.preprocess.max_range_m = 60.0;
  c.preprocess.crop_footprint = true;
  c.preprocess.footprint_min_m = Vec3d(-1.3, -0.9, -1.2);
  c.preprocess.footprint_max_m = Vec3d(0.6, 0.9, 0.3);
  c.gicp.max_correspondence_distance_m = 1.0;
  return c;
}

struct RunResult {
  std::string name;
  AteResult ate;
  RpeResult rpe;
  std::size_t scans = 0, failed = 0, keyframes = 0, keyframe_bytes = 0;
  double mean_ms = 0.0, path_m = 0.0;
};

std::vector<RunResult> run(const sim::Scenario& scenario, const std::vector<std::pair<std::string, OdometryConfig>>& configs) {
  const scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
  std::vector<std::unique_ptr<Odometry>> odoms;
  for (const auto& [name, c] : configs) odoms.push_back(std::make_unique<Odometry>(c));
  std::vector<StampedPose> ground_truth;
  sim::run_simulation(scenario, scene, 0, [&](const sim::SimulationStep& step) {
    const OdometryScan scan = sim::to_odometry_scan(step.scan);
    for (auto& o : odoms) o->register_scan(scan, step.imu);
    ground_truth.push_back(StampedPose{step.scan.stamp, step.T_world_sensor});
  });
  std::vector<RunResult> out;
  for (std::size_t i = 0; i < odoms.size(); ++i) {
    RunResult r;
    r.name = configs[i].first;
    r.ate = absolute_trajectory_error(odoms[i]->trajectory(), ground_truth);
    r.rpe = relative_pose_error(odoms[i]->trajectory(), ground_truth, RpeConfig{5.0, 5.0, 3, 1, 0});
    r.scans = odoms[i]->records().size();
    for (const ScanRecord& rec : odoms[i]->records()) {
      r.failed += rec.ok() ? 0 : 1;
      r.mean_ms += rec.time.total_ms / static_cast<double>(r.scans);
    }
    for (std::size_t k = 1; k < ground_truth.size(); ++k)
      r.path_m += (ground_truth[k].T.translation() - ground_truth[k - 1].T.translation()).norm();
    r.keyframes = odoms[i]->keyframes().size();
    r.keyframe_bytes = odoms[i]->keyframe_bytes();
    std::printf("[ %s / %s ] %zu scans (%zu failed), %.1f m: ATE rmse %.3f m max %.3f m, drift %.2f %% %.4f deg/m, "
                "%zu keyframes (%.1f MB), %.1f ms/scan\n",
                scenario.name.c_str(), r.name.c_str(), r.scans, r.failed, r.path_m, r.ate.rmse_m, r.ate.max_m,
                r.rpe.translation_percent, r.rpe.rotation_deg_per_m, r.keyframes, r.keyframe_bytes / 1e6, r.mean_ms);
    out.push_back(r);
  }
  return out;
}

sim::Scenario short_scenario(const std::string& scene_type, double duration_s) {
  sim::Scenario s = sim::load_scenario(std::string(KF_SOURCE_DIR) + "/scenes/scenarios/" + scene_type + ".yaml");
  s.duration = duration_s;
  s.lidar.model = "os0-32";
  s.lidar.columns = 1024;
  s.lidar.rate_hz = 10;
  return s;
}

void check_baselines(const sim::Scenario& scenario, double max_ate_m, double max_drift_percent) {
  const std::vector<RunResult> r = run(scenario, {{"fixed", sim_config(scenario, "fixed", true)},
                                                  {"dlio_adaptive", sim_config(scenario, "dlio_adaptive", true)}});
  for (const RunResult& x : r) {
    EXPECT_EQ(x.failed, 0u) << x.name;
    EXPECT_LT(x.ate.rmse_m, max_ate_m) << x.name;
    EXPECT_LT(x.rpe.translation_percent, max_drift_percent) << x.name;
    EXPECT_GE(x.keyframes, 2u) << x.name;
  }
}

}  // namespace

TEST(OdometrySim, CampusLoopBothBaselines) { check_baselines(short_scenario("campus", 15.0), 0.05, 1.0); }

TEST(OdometrySim, ForestLoopBothBaselines) { check_baselines(short_scenario("forest", 15.0), 0.05, 1.0); }

// the forest loop turns continuously; without deskewing every scan is smeared by the turn
TEST(OdometrySim, DeskewLowersTheErrorWhileTurning) {
  const sim::Scenario scenario = short_scenario("forest", 10.0);
  const std::vector<RunResult> r = run(scenario, {{"deskew", sim_config(scenario, "dlio_adaptive", true)},
                                                  {"no_deskew", sim_config(scenario, "dlio_adaptive", false)}});
  EXPECT_LT(r[0].ate.rmse_m * 1.5, r[1].ate.rmse_m);
}
