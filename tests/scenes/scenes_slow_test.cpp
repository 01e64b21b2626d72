// The largest forest the configuration allows (loop_radius 2000 m, a 12.6 km trail) stays within memory bounds.
#include "kf/scenes/scene.hpp"

#include <gtest/gtest.h>

namespace kf::scenes {
namespace {

TEST(ForestSlow, LargestLoopStaysBounded) {
  // measured: about 7.6 M triangles, 157 MB of meshes and terrain, 2 s on one core
  ForestConfig config;
  config.loop_radius = 2000.0;
  const Scene s = make_forest(config, 1);
  EXPECT_GE(s.route.length(), 2 * M_PI * config.loop_radius * 0.95);
  for (std::size_t i = 1; i < s.route.waypoints.size(); ++i)
    EXPECT_LE((s.route.waypoints[i] - s.route.waypoints[i - 1]).norm(), 2.0);
  // at most 2001 x 2001 terrain samples
  EXPECT_LE(s.terrain.nx, 2001);
  EXPECT_LE(s.terrain.ny, 2001);
  std::size_t bytes = s.terrain.z.size() * sizeof(float);
  for (const auto& o : s.objects)
    bytes += o.mesh.vertices.size() * sizeof(Vec3f) + o.mesh.triangles.size() * sizeof(Eigen::Vector3i);
  EXPECT_LT(bytes, std::size_t{256} << 20);
  EXPECT_LT(s.triangle_count(), 10'000'000u);
  // every waypoint lies on the terrain grid
  const Vec2d hi = s.terrain.origin + s.terrain.cell * Vec2d(s.terrain.nx - 1, s.terrain.ny - 1);
  for (const auto& w : s.route.waypoints) {
    EXPECT_TRUE(w.x() >= s.terrain.origin.x() && w.y() >= s.terrain.origin.y());
    EXPECT_TRUE(w.x() <= hi.x() && w.y() <= hi.y());
  }
}

}  // namespace
}  // namespace kf::scenes
