// The featureless corridor end to end: DLIO's front end freezes there (the alignment snaps the pose back along the
// axis), and the same strategy with GICP's solution remapping (gicp.remap_threshold, gicp.hpp) dead-reckons
// through it on the IMU, with the along-axis error within 10 % of the ~50 m driven; in a forest the remapping does
// not fire, so the estimate is the same. Scenes and seeds differ from those the threshold was chosen on
// (reports/degeneracy: seed 3), and from those max_plane_ratio was chosen on (seeds 1-5).
#include "kf/reports/run.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "kf/sim/scenario.hpp"

using namespace kf;
namespace fs = std::filesystem;

namespace {

const char* kStrategies = R"(
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: dlio_remap, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio,
                                  gicp: {remap_threshold: 7}}}
  - {name: dlio_planar, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio,
                                   preprocess: {max_plane_ratio: 0.1}}}
  - {name: dlio_remap_planar, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio,
                                         gicp: {remap_threshold: 7},
                                         preprocess: {max_plane_ratio: 0.1, plane_filter_while_remapped: true}}}
)";

io::RunMetrics run(const std::string& yaml, const std::string& name) {
  const sim::Scenario s = sim::parse_scenario(yaml + kStrategies, name);
  const fs::path out = fs::temp_directory_path() / ("kf_corridor_" + name + "_" + std::to_string(::getpid()));
  io::RunMetrics m = reports::run_experiment(s, out, true, 2);
  fs::remove_all(out);
  return m;
}

const io::StrategyMetrics& strategy(const io::RunMetrics& m, const std::string& name) {
  for (const auto& s : m.strategies)
    if (s.name == name) return s.metrics;
  throw std::runtime_error("no strategy " + name);
}

}  // namespace

TEST(CorridorSlow, RemappingDeadReckonsThroughTheFeaturelessCorridorWhereDlioFreezes) {
  // 2 s standing, then about 52 m at 2 m/s along a featureless 100 m corridor (seed 4, both ends open)
  const io::RunMetrics m = run(R"(
name: corridor_featureless
seed: 4
duration: 28
scene: {type: hallway, hallway: {length: 100, feature_density: 0.0}}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
)", "featureless");
  const io::StrategyMetrics& dlio = strategy(m, "dlio");
  const io::StrategyMetrics& remap = strategy(m, "dlio_remap");
  ASSERT_TRUE(dlio.corridor && remap.corridor && dlio.degenerate_stretches && remap.degenerate_stretches);
  ASSERT_GT(*m.path_length_m, 45.0);
  std::printf("path %.1f m; along drift dlio %.1f %%, dlio_remap %.1f %%; cross drift %.3f / %.3f %%\n",
              *m.path_length_m, dlio.corridor->along_drift_percent, remap.corridor->along_drift_percent,
              dlio.corridor->cross_drift_percent, remap.corridor->cross_drift_percent);
  // plain DLIO: frozen, and reported so
  EXPECT_TRUE(dlio.estimate_frozen);
  EXPECT_GT(dlio.corridor->along_drift_percent, 90.0);
  // remapped: not frozen, along-axis drift under 10 % of the distance, cross-axis drift under 1 %
  EXPECT_FALSE(remap.estimate_frozen);
  EXPECT_LT(remap.corridor->along_drift_percent, 10.0);
  EXPECT_LT(remap.corridor->cross_drift_percent, 1.0);
  // every aligned scan was degenerate and held the corridor's axis
  EXPECT_EQ(remap.degenerate_stretches->scans_remapped, remap.degenerate.scans_aligned);
  EXPECT_EQ(remap.scans_not_ok, 0);
}

// Bright walls (60 %) and an OS0-32: the plane fits of neighbourhoods that straddle the wall's edges lean, and
// the pitch they give drifts; the dead reckoning along the held axis then integrates gravity through the tilt
// (reports/sweep_corridor, "Bright walls"). Leaving non-planar neighbourhoods out of the plane fits
// (max_plane_ratio, chosen on seeds 1-5; only while a direction is held, plane_filter_while_remapped) keeps it
// within the bound on seed 7 of scenes/sweeps/corridor_base.yaml, held out: 4.3 %, where remapping alone drifted
// 16.9 % (the filter on every scan: 4.7 %).
TEST(CorridorSlow, RemappingWithPlaneFitsOnlyStaysWithinTenPercentBesideBrightWalls) {
  const io::RunMetrics m = run(R"(
name: corridor_bright
seed: 7
duration: 30
scene: {type: hallway, hallway: {length: 100, width: 3.0, height: 3.0, feature_density: 0.0, t_junction: false,
                                 closed_end: false, wall_reflectivity: 60}}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
)", "bright");
  const io::StrategyMetrics& planar = strategy(m, "dlio_remap_planar");
  ASSERT_TRUE(planar.corridor);
  ASSERT_GT(*m.path_length_m, 45.0);
  std::printf("along drift dlio_remap %.1f %%, dlio_remap_planar %.1f %%\n",
              strategy(m, "dlio_remap").corridor->along_drift_percent, planar.corridor->along_drift_percent);
  EXPECT_TRUE(strategy(m, "dlio_planar").estimate_frozen);  // the plane filter alone does not carry the axis
  EXPECT_FALSE(planar.estimate_frozen);
  EXPECT_LT(planar.corridor->along_drift_percent, 10.0);
  EXPECT_LT(planar.corridor->cross_drift_percent, 1.0);
}

TEST(CorridorSlow, RemappingLeavesAForestDriveAlone) {
  const io::RunMetrics m = run(R"(
name: forest_remap
seed: 9
duration: 40
scene: {type: forest, forest: {tree_density: 0.05}}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
)", "forest");
  const io::StrategyMetrics& dlio = strategy(m, "dlio");
  const io::StrategyMetrics& remap = strategy(m, "dlio_remap");
  ASSERT_TRUE(dlio.ate && remap.ate);
  EXPECT_FALSE(dlio.corridor.has_value());  // no degenerate axis in a forest
  const double a = dlio.ate->position_yaw_aligned.rmse_m, b = remap.ate->position_yaw_aligned.rmse_m;
  std::printf("ATE 4-DoF dlio %.4f m, dlio_remap %.4f m; %d of %d scans remapped\n", a, b,
              remap.degenerate_stretches->scans_remapped, remap.degenerate.scans_aligned);
  EXPECT_LT(std::abs(b - a), 0.05 * a) << a << " vs " << b;
  EXPECT_LE(remap.degenerate_stretches->scans_remapped, remap.degenerate.scans_aligned / 50);
  // the corridor strategy: its plane filter waits for a held direction, and none is held here, so it is DLIO's
  // estimate exactly (the filter on every scan moves it: reports/sweep_corridor, "Forest and campus")
  const io::StrategyMetrics& remap_planar = strategy(m, "dlio_remap_planar");
  const double d = remap_planar.ate->position_yaw_aligned.rmse_m;
  std::printf("ATE 4-DoF dlio_planar %.4f m, dlio_remap_planar %.4f m\n",
              strategy(m, "dlio_planar").ate->position_yaw_aligned.rmse_m, d);
  if (remap_planar.degenerate_stretches->scans_remapped == 0) {
    EXPECT_EQ(d, a);
  }
  EXPECT_LT(std::abs(d - a), 0.05 * a) << a << " vs " << d;
}
