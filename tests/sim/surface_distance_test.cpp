// Distances to the true surfaces and map coverage (surface_distance.hpp) against analytic answers: the closest
// point on a triangle against dense sampling, a plane, a box at a known offset, and a map's accuracy and coverage
// on a plane.
#include "kf/sim/surface_distance.hpp"

#include "kf/core/random.hpp"
#include "kf/scenes/primitives.hpp"
#include "lidar_fixture.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace kf::sim {
namespace {

using test::scene_of;

Vec3d random_vec(CounterRng& rng, double half) {
  return half * Vec3d(2 * rng.uniform() - 1, 2 * rng.uniform() - 1, 2 * rng.uniform() - 1);
}

// the closest point is on the triangle and no sampled point of it is nearer
TEST(ClosestPointOnTriangle, NoSampleOfTheTriangleIsNearer) {
  CounterRng rng(1, stream_id("surface_distance_test/triangle"));
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3d a = random_vec(rng, 1), b = random_vec(rng, 1), c = random_vec(rng, 1), p = random_vec(rng, 2);
    const Vec3d q = closest_point_on_triangle(p, a, b, c);
    // q lies in the triangle's plane and inside it (barycentric coordinates in [0, 1])
    const Vec3d n = (b - a).cross(c - a);
    EXPECT_NEAR(n.normalized().dot(q - a), 0.0, 1e-12);
    double best = 1e9;
    constexpr int kSteps = 200;
    for (int i = 0; i <= kSteps; ++i)
      for (int j = 0; i + j <= kSteps; ++j) {
        const Vec3d s = a + (static_cast<double>(i) / kSteps) * (b - a) + (static_cast<double>(j) / kSteps) * (c - a);
        best = std::min(best, (s - p).norm());
      }
    EXPECT_LE((q - p).norm(), best + 1e-12) << trial;
    EXPECT_GT((q - p).norm(), best - 0.02) << trial;  // the samples are 1/200 of an edge apart
  }
  // degenerate triangles: a segment and a point
  EXPECT_TRUE(closest_point_on_triangle(Vec3d(0.5, 1, 0), Vec3d(0, 0, 0), Vec3d(1, 0, 0), Vec3d(2, 0, 0))
                  .isApprox(Vec3d(0.5, 0, 0), 1e-12));
  EXPECT_TRUE(closest_point_on_triangle(Vec3d(1, 1, 1), Vec3d(0, 0, 0), Vec3d(0, 0, 0), Vec3d(0, 0, 0)).isZero());
}

TEST(SurfaceDistance, PlaneAndItsEdges) {
  // the square z = 0, -10 <= x, y <= 10
  const scenes::Scene scene = scene_of({scenes::make_quad(Vec3d(-10, -10, 0), Vec3d(20, 0, 0), Vec3d(0, 20, 0))});
  const RayCaster caster(scene);
  const SurfaceDistance surfaces(scene, caster);
  EXPECT_NEAR(surfaces.distance(Vec3d(1, 2, 0.3), 5), 0.3, 1e-6);
  EXPECT_NEAR(surfaces.distance(Vec3d(-3, 7, -1.25), 5), 1.25, 1e-6);
  EXPECT_NEAR(surfaces.distance(Vec3d(13, 0, 4), 10), 5.0, 1e-6);  // beyond the edge x = 10: to the edge
  EXPECT_EQ(surfaces.distance(Vec3d(0, 0, 7), 5), 5.0);            // farther than the cap
}

TEST(SurfaceDistance, BoxAtAKnownOffset) {
  // a box 4 x 2 x 2 m centred at (10, -5, 1), yawed 30 degrees
  const Vec3d centre(10, -5, 1), half(2, 1, 1);
  const double yaw = M_PI / 6;
  const scenes::Scene scene = scene_of({scenes::make_box(centre, half, yaw)});
  const RayCaster caster(scene);
  const SurfaceDistance surfaces(scene, caster);
  const Eigen::Matrix2d R = Eigen::Rotation2Dd(yaw).toRotationMatrix();
  auto world = [&](double u, double v, double w) {
    const Eigen::Vector2d xy = R * Eigen::Vector2d(u, v);
    return Vec3d(centre.x() + xy.x(), centre.y() + xy.y(), centre.z() + w);
  };
  EXPECT_NEAR(surfaces.distance(world(2.7, 0.2, 0.1), 5), 0.7, 1e-5);       // off the +u face
  EXPECT_NEAR(surfaces.distance(world(0.3, -1.4, 0.0), 5), 0.4, 1e-5);      // off the -v face
  EXPECT_NEAR(surfaces.distance(world(0.5, 0.0, 1.9), 5), 0.9, 1e-5);       // above the top
  EXPECT_NEAR(surfaces.distance(world(3, 2, 1), 5), std::sqrt(2.0), 1e-5);  // off the edge at u = 2, v = 1
  EXPECT_NEAR(surfaces.distance(world(1.5, 0.2, 0.3), 5), 0.5, 1e-5);       // inside: to the nearest face (+u)
}

TEST(MapAccuracy, DistancesAndCoverageOnAPlane) {
  const scenes::Scene scene = scene_of({scenes::make_quad(Vec3d(-10, -10, 0), Vec3d(20, 0, 0), Vec3d(0, 20, 0))});
  const RayCaster caster(scene);
  const SurfaceDistance surfaces(scene, caster);
  // what the sensor saw: the plane's 1 m voxels over -4 <= x, y < 4 (64 voxels)
  VoxelSet seen(1.0);
  for (int i = -4; i < 4; ++i)
    for (int j = -4; j < 4; ++j) seen.insert(Vec3d(i + 0.5, j + 0.5, 0.0));
  ASSERT_EQ(seen.size(), 64u);
  // a map over half of it (x < 0), 100 points 0.1 m above the plane and 100 points 0.3 m above
  std::vector<Vec3d> map;
  for (int k = 0; k < 200; ++k)
    map.emplace_back(-4 + 4.0 * ((k % 20) + 0.5) / 20, -4 + 8.0 * ((k / 20) % 10 + 0.5) / 10, k < 100 ? 0.1 : 0.3);
  for (const int threads : {1, 3}) {
    const MapAccuracy a = map_accuracy(surfaces, map, seen, 5.0, threads);
    EXPECT_EQ(a.points, 200u);
    EXPECT_NEAR(a.mean_m, 0.2, 1e-6);
    EXPECT_NEAR(a.p95_m, 0.3, 1e-6);
    EXPECT_EQ(a.far_points, 0u);
    EXPECT_EQ(a.seen_voxels, 64u);
    EXPECT_EQ(a.covered_voxels, 32u);
    EXPECT_DOUBLE_EQ(a.coverage, 0.5);
  }
  // an empty map covers nothing
  EXPECT_EQ(map_accuracy(surfaces, {}, seen).coverage, 0.0);
}

}  // namespace
}  // namespace kf::sim
