// The vehicle on the generated default scenes and on the shipped scenarios (scenes/scenarios/*.yaml, for their
// whole duration): it follows their routes without leaving them, getting stuck or raising MuJoCo warnings.

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <limits>

#include "kf/sim/scenario.hpp"
#include "kf/sim/vehicle.hpp"

namespace kf::sim {
namespace {

struct SceneCase {
  const char* name;
  scenes::Scene (*make)();
};

scenes::Scene hallway() { return scenes::make_hallway(scenes::HallwayConfig{}, 1); }
scenes::Scene campus() { return scenes::make_campus(scenes::CampusConfig{}, 1); }
scenes::Scene forest() { return scenes::make_forest(scenes::ForestConfig{}, 1); }

class VehicleOnScene : public ::testing::TestWithParam<SceneCase> {
 protected:
  void SetUp() override { warnings_before_ = mujoco_warning_count(); }
  void TearDown() override {
    EXPECT_EQ(mujoco_warning_count(), warnings_before_) << "MuJoCo warning: " << mujoco_last_warning();
  }
  int warnings_before_ = 0;
};

TEST_P(VehicleOnScene, FollowsTheRouteFor30s) {
  const scenes::Scene scene = GetParam().make();
  ImuConfig imu;
  Vehicle v(scene, VehicleConfig{}, imu, 1);
  std::vector<StampedPose> poses;
  std::vector<ImuSample> samples;
  v.advance_to(to_ns(30.0), poses, samples);
  // the still start holds on the scene's terrain
  double moved = 0.0;
  for (const auto& p : poses)
    if (p.t <= to_ns(VehicleConfig{}.still_duration))
      moved = std::max(moved, (p.T.translation() - poses.front().T.translation()).norm());
  EXPECT_LT(moved, 1e-3);
  const auto& st = v.status();
  EXPECT_FALSE(st.off_route) << st.message;
  EXPECT_FALSE(st.stuck) << st.message;
  EXPECT_LT(v.cross_track_rms(), 0.5);
  EXPECT_GT(st.distance, 30.0);
  EXPECT_EQ(v.warning_count(), 0);
  std::printf("%s: distance %.1f m, cross-track rms %.3f m, max %.3f m, still start moved %.2e m\n",
              GetParam().name, st.distance, v.cross_track_rms(), st.max_cross_track, moved);
}

INSTANTIATE_TEST_SUITE_P(Defaults, VehicleOnScene,
                         ::testing::Values(SceneCase{"hallway", hallway}, SceneCase{"campus", campus},
                                           SceneCase{"forest", forest}),
                         [](const ::testing::TestParamInfo<SceneCase>& p) { return std::string(p.param.name); });

// the shipped scenarios, vehicle only (no LiDAR), for their whole duration with their own vehicle and imu blocks
class VehicleOnScenario : public VehicleOnScene {};

TEST_P(VehicleOnScenario, DrivesTheWholeDuration) {
  const Scenario sc = load_scenario(std::string(KF_SOURCE_DIR) + "/scenes/scenarios/" + GetParam().name + ".yaml");
  const scenes::Scene scene = scenes::make_scene(sc.scene, sc.seed);
  Vehicle v(scene, sc.vehicle, sc.imu, sc.seed);
  std::vector<StampedPose> poses;
  std::vector<ImuSample> samples;
  v.advance_to(to_ns(sc.duration), poses, samples);
  const auto& st = v.status();
  EXPECT_FALSE(st.off_route) << st.message;
  EXPECT_FALSE(st.stuck) << st.message;
  EXPECT_LT(v.cross_track_rms(), 0.5);
  EXPECT_EQ(v.warning_count(), 0);
  // legs joined at corners: the chassis (1.52 x 1.38 m, its outline every 4 cm) keeps clear of every wall box
  if (scene.degenerate_axis && scene.degenerate_axis->centre_line.size() > 2) {
    std::vector<Vec2d> outline;
    for (int k = 0; k <= 38; ++k) {
      const double x = -0.76 + 1.52 * k / 38.0, y = -0.69 + 1.38 * k / 38.0;
      for (double s : {-1.0, 1.0}) {
        outline.emplace_back(x, s * 0.69);
        outline.emplace_back(s * 0.76, y);
      }
    }
    double nearest = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < poses.size(); i += 10)
      for (const Vec2d& o : outline) {
        const Vec3d p = poses[i].T * Vec3d(o.x(), o.y(), 0.0);
        for (const scenes::CollisionBox& b : scene.boxes) {  // the corridor's boxes are axis-aligned
          const Vec2d d = (p.head<2>() - b.center.head<2>()).cwiseAbs() - b.half_extents.head<2>();
          nearest = std::min(nearest, d.cwiseMax(0.0).norm());
        }
      }
    EXPECT_GT(nearest, 0.1) << "the chassis came within " << nearest << " m of a wall";
    std::printf("%s: the chassis keeps %.3f m from the walls\n", GetParam().name, nearest);
  }
  std::printf("%s (%.0f s): distance %.1f m (%.2f of the route, finished %d), cross-track rms %.3f m, max %.3f m\n",
              GetParam().name, sc.duration, st.distance, st.route_fraction, st.finished, v.cross_track_rms(),
              st.max_cross_track);
}

INSTANTIATE_TEST_SUITE_P(Shipped, VehicleOnScenario,
                         ::testing::Values(SceneCase{"campus", nullptr}, SceneCase{"forest", nullptr},
                                           SceneCase{"forest_long", nullptr}, SceneCase{"hallway", nullptr},
                                           SceneCase{"hallway_featureless", nullptr},
                                           SceneCase{"hallway_bend", nullptr},
                                           SceneCase{"hallway_corners", nullptr},
                                           SceneCase{"hallway_glass", nullptr}),
                         [](const ::testing::TestParamInfo<SceneCase>& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace kf::sim
