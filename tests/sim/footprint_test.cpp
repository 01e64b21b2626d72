// Tests of the beam footprint and dual returns (footprint.hpp, LidarConfig::footprint) against analytic answers:
// the pattern's weights against the Gaussian's energy in its cells, the share of two-return pixels at a step edge
// against the footprint's width, a flat wall against the scan without a footprint, merging closer than
// min_separation, and bit-identical scans for 1 and 2 threads and both kernels.
#include "kf/io/bag.hpp"
#include "kf/sim/bag_writer.hpp"
#include "kf/sim/footprint.hpp"
#include "kf/sim/lidar.hpp"
#include "kf/sim/scenario.hpp"

#include "lidar_fixture.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <numbers>
#include <stdexcept>
#include <string>

#include "kf/scenes/primitives.hpp"
#include "kf/scenes/scene.hpp"

namespace kf::sim {
namespace {

using test::fixed_pose;
using test::scene_of;

constexpr double kDeg = std::numbers::pi / 180.0;

// ---- the pattern ----

TEST(FootprintPattern, WeightsAreTheGaussiansEnergyInEachCell) {
  for (int count : {7, 19}) {
    const std::vector<SubRay>& pattern = footprint_pattern(count);
    ASSERT_EQ(pattern.size(), static_cast<size_t>(count));
    EXPECT_EQ(pattern[0].x, 0.0);
    EXPECT_EQ(pattern[0].y, 0.0);
    double total = 0.0, outermost = 0.0;
    for (const SubRay& s : pattern) {
      total += s.weight;
      outermost = std::max(outermost, std::hypot(s.x, s.y));
    }
    EXPECT_NEAR(total, 1.0, 1e-9);
    EXPECT_NEAR(outermost, 2.0, 1e-12);  // the outer ring at the 1/e^2 radius
  }
  // 7 sub-rays: the centre's cell is the hexagon {|p . u| <= 1} for u at 0, 60, 120 deg (half-way to the ring at
  // 2 sigma); its energy under the standard 2-D Gaussian integrated here on a fine grid, the ring sharing the rest
  constexpr int kSteps = 2400;
  constexpr double kHalf = 1.2;
  const double h = 2.0 * kHalf / kSteps;
  double centre = 0.0;
  for (int a = 0; a < kSteps; ++a)
    for (int b = 0; b < kSteps; ++b) {
      const double x = -kHalf + (a + 0.5) * h, y = -kHalf + (b + 0.5) * h;
      bool inside = true;
      for (double angle : {0.0, 60.0, 120.0})
        inside &= std::abs(x * std::cos(angle * kDeg) + y * std::sin(angle * kDeg)) <= 1.0;
      if (inside) centre += std::exp(-0.5 * (x * x + y * y)) * h * h / (2.0 * std::numbers::pi);
    }
  const std::vector<SubRay>& seven = footprint_pattern(7);
  EXPECT_NEAR(seven[0].weight, centre, 1e-3);
  for (int k = 1; k < 7; ++k) EXPECT_NEAR(seven[static_cast<size_t>(k)].weight, (1.0 - centre) / 6.0, 1e-3);
  EXPECT_THROW(footprint_pattern(8), std::invalid_argument);
}

TEST(FormReturns, PeaksApartAreTwoReturnsStrongestFirstAndCloseOnesMerge) {
  // two surfaces 5 m apart: the nearer (4x the signal per weight at half the range) is the stronger
  SubRayHit hits[] = {{20.0f, 0.5f, 50.0f, 1.0f, 1}, {10.0f, 0.3f, 50.0f, 1.0f, 2}, {20.0f, 0.2f, 50.0f, 1.0f, 0}};
  FootprintReturn r[2];
  ASSERT_EQ(form_returns(hits, 1.0, r), 2);
  EXPECT_FLOAT_EQ(static_cast<float>(r[0].range), 10.0f);
  EXPECT_NEAR(r[0].weight, 0.3, 1e-6);
  EXPECT_NEAR(r[0].reflectivity, 15.0, 1e-5);
  EXPECT_FLOAT_EQ(static_cast<float>(r[1].range), 20.0f);
  EXPECT_NEAR(r[1].weight, 0.7, 1e-6);
  EXPECT_EQ(hits[r[1].dominant].sub_ray, 1);  // the larger share of the far peak's signal
  // within min_separation: one mixed return at the signal-weighted range
  SubRayHit close[] = {{10.0f, 0.5f, 50.0f, 1.0f, 0}, {10.5f, 0.5f, 50.0f, 1.0f, 1}};
  ASSERT_EQ(form_returns(close, 1.0, r), 1);
  const double s0 = 0.5 / 100.0, s1 = 0.5 / (10.5 * 10.5);
  EXPECT_NEAR(r[0].range, (s0 * 10.0 + s1 * 10.5) / (s0 + s1), 1e-5);
  EXPECT_NEAR(r[0].weight, 1.0, 1e-6);
  // three peaks: the two strongest kept; none at all for no hits
  SubRayHit three[] = {{5.0f, 0.1f, 10.0f, 1.0f, 0}, {15.0f, 0.6f, 80.0f, 1.0f, 1}, {30.0f, 0.3f, 80.0f, 1.0f, 2}};
  ASSERT_EQ(form_returns(three, 1.0, r), 2);
  EXPECT_FLOAT_EQ(static_cast<float>(r[0].range), 15.0f);  // 0.6 * 80 / 225 = 0.213
  EXPECT_FLOAT_EQ(static_cast<float>(r[1].range), 5.0f);   // 0.1 * 10 / 25 = 0.04 > 0.3 * 80 / 900 = 0.027
  EXPECT_EQ(form_returns(std::span<SubRayHit>(), 1.0, r), 0);
}

// ---- scans ----

LidarConfig quiet_os1() {
  LidarConfig config;
  config.model = "os1-128";
  config.rate_hz = 10;
  config.noise = false;
  config.dropouts = false;
  return config;
}

/// The sensor at the origin turned by @p yaw [rad] about z.
PoseAt yawed(double yaw) {
  Iso3d T = Iso3d::Identity();
  T.rotate(Eigen::AngleAxisd(yaw, Vec3d::UnitZ()));
  return fixed_pose(T);
}

/// A wall at x = @p near [m] covering y >= 0 in front of a wall at x = @p far covering everything the beams see.
scenes::Scene step_edge(double near, double far) {
  return scene_of({scenes::make_quad(Vec3d(near, 0.0, -10.0), Vec3d(0.0, 0.0, 20.0), Vec3d(0.0, 30.0, 0.0)),
                   scenes::make_quad(Vec3d(far, -40.0, -20.0), Vec3d(0.0, 0.0, 40.0), Vec3d(0.0, 80.0, 0.0))});
}

/// The step edge test for @p sub_rays sub-rays (both patterns' outermost sub-rays lie at +-2 sigma on e_h).
void check_step_edge(int sub_rays) {
  // a wall at 10 m half-covering the beams in front of one at 20 m: a pixel has two returns where its pattern
  // straddles the edge, i.e. where the edge lies within the outermost sub-rays' +-2 sigma(R) of its centre along
  // the beam's horizontal axis, sigma(R) = sigma_a + R sigma_d from the aperture and the divergence FWHM
  constexpr double kNear = 10.0, kFar = 20.0;
  const scenes::Scene scene = step_edge(kNear, kFar);
  const RayCaster caster(scene);
  LidarConfig config = quiet_os1();
  config.footprint = FootprintConfig{.sub_rays = sub_rays};  // the OS1's 0.18 deg, 10 mm, dual returns
  const SensorIntrinsics in = make_intrinsics(config);
  const LidarSimulator sim(caster, in, config, 5);

  // the prediction per row, averaged over the edge's phase against the columns: the pattern's width at the near
  // wall, 2 * 2 sigma(R_i) with R_i = D / cos(altitude_i) the slant range, over the column spacing D dpsi there
  const double sigma_a = 0.010 / 2.3548200450309493, sigma_d = 0.18 * kDeg / 2.3548200450309493;
  const double dpsi = 2.0 * std::numbers::pi / in.columns;
  double predicted = 0.0;
  for (int i = 0; i < in.rows(); ++i) {
    const double slant = kNear / std::cos(in.altitude_rad[static_cast<size_t>(i)]);
    predicted += 4.0 * (sigma_a + slant * sigma_d) / (kNear * dpsi);
  }

  // the measured count over kPhases yaws spread evenly over one column
  constexpr int kPhases = 32;
  double measured = 0.0;
  std::size_t two_return_pixels = 0, near_wall_returns = 0, window = 0;
  for (int j = 0; j < kPhases; ++j) {
    Scan scan;
    sim.simulate(j, 0, yawed((j + 0.5) * dpsi / kPhases), 2, scan);
    ASSERT_EQ(scan.points2.size(), scan.points.size());
    for (size_t px = 0; px < scan.points.size(); ++px) {
      const LidarPoint& q = scan.points[px];
      if (q.range == 0 || q.x < 5.0 || std::abs(q.y) > 1.0) continue;
      ++window;  // pixels within 1 m of the edge
      if (scan.points2[px].range == 0) continue;
      ++two_return_pixels;
      // one return from each wall, the far one at twice the near one's range along the beam; the stronger is the
      // near wall (4x the signal per weight) unless it holds little of the beam
      near_wall_returns += scan.truth[px].object_id == 1;
      EXPECT_EQ(scan.truth[px].object_id + scan.truth2[px].object_id, 3u);
      const float near = std::min(scan.truth[px].range, scan.truth2[px].range);
      EXPECT_NEAR(std::max(scan.truth[px].range, scan.truth2[px].range) / near, kFar / kNear, 0.01);
    }
  }
  measured = static_cast<double>(two_return_pixels) / kPhases;
  const double share = static_cast<double>(two_return_pixels) / static_cast<double>(window);
  const double predicted_share = predicted * kPhases / static_cast<double>(window);
  std::printf("%d sub-rays: two-return pixels per scan: %.2f measured, %.2f predicted (ratio %.4f); share %.4f of %zu pixels "
              "within 1 m of the edge (predicted %.4f); first return on the near wall %zu of %zu\n",
              sub_rays, measured, predicted, measured / predicted, share, window, predicted_share, near_wall_returns,
              two_return_pixels);
  EXPECT_NEAR(measured / predicted, 1.0, 0.05);
  EXPECT_GT(near_wall_returns, two_return_pixels / 2);
}

TEST(Footprint, StepEdgeGivesTheShareOfTwoReturnPixelsTheFootprintPredicts) {
  check_step_edge(7);
  check_step_edge(19);
}

TEST(Footprint, AFlatWallGivesSingleReturnsAtTodaysRange) {
  // a wall at 10 m, noise and dropouts on: the first return uses the pixel's own words, so its range is today's
  // but for the footprint's mean over the wall (well under a mm here), and there is no second return
  const scenes::Scene scene = scene_of({scenes::make_quad(Vec3d(10.0, -30.0, -20.0), Vec3d(0.0, 0.0, 40.0),
                                                          Vec3d(0.0, 60.0, 0.0))});
  const RayCaster caster(scene);
  LidarConfig config;
  config.rate_hz = 10;
  const SensorIntrinsics in = make_intrinsics(config);
  const LidarSimulator plain(caster, in, config, 9);
  config.footprint = FootprintConfig{};
  const LidarSimulator footprint(caster, make_intrinsics(config), config, 9);
  Scan a, b;
  plain.simulate(0, 0, yawed(0.0), 2, a);
  footprint.simulate(0, 0, yawed(0.0), 2, b);
  std::size_t both = 0, detection_differs = 0, second = 0;
  double worst = 0.0;
  for (size_t px = 0; px < a.points.size(); ++px) {
    if (a.truth[px].object_id == 0) continue;
    // pixels whose footprint lies wholly on the wall: 2 m inside its side edges, where the beams meet it at 70 deg
    // and their +-2 sigma (10 cm at 33 m) spreads over 0.3 m of it (its top and bottom are out of view)
    const int i = static_cast<int>(px) / in.columns, m = static_cast<int>(px) % in.columns;
    const Vec3d d = in.T_sensor_lidar.linear() * beam_ray(in, m, i).direction;
    if (d.x() <= 0.0 || std::abs(10.0 * d.y() / d.x()) > 28.0) continue;
    second += b.points2[px].range != 0;
    if ((a.points[px].range != 0) != (b.points[px].range != 0)) ++detection_differs;
    if (a.points[px].range == 0 || b.points[px].range == 0) continue;
    ++both;
    worst = std::max(worst, std::abs(static_cast<double>(a.points[px].range) - b.points[px].range));
    EXPECT_EQ(a.truth[px].object_id, b.truth[px].object_id);
  }
  std::printf("flat wall: %zu pixels with both returns, largest range difference %.0f mm, detection differs in %zu\n",
              both, worst, detection_differs);
  EXPECT_GT(both, 10000u);
  EXPECT_LE(worst, 2.0);
  EXPECT_EQ(second, 0u);
  EXPECT_LE(detection_differs, both / 1000);
}

TEST(Footprint, SurfacesCloserThanMinSeparationMergeIntoMixedPoints) {
  // a step of 0.5 m: one mixed return between the walls at min_separation 1 m, two returns at 0.3 m (within 2 m of
  // the edge: the near wall's other edge, at 72 deg, lies 1.6 m in front of the far wall along the beams)
  const scenes::Scene scene = step_edge(10.0, 10.5);
  const RayCaster caster(scene);
  LidarConfig config = quiet_os1();
  config.footprint = FootprintConfig{};
  const LidarSimulator merged(caster, make_intrinsics(config), config, 5);
  config.footprint->min_separation_m = 0.3;
  const LidarSimulator split(caster, make_intrinsics(config), config, 5);
  Scan a, b;
  merged.simulate(0, 0, yawed(0.0), 2, a);
  split.simulate(0, 0, yawed(0.0), 2, b);
  std::size_t mixed = 0, dual_merged = 0, dual_split = 0;
  for (size_t px = 0; px < a.points.size(); ++px) {
    if (a.points[px].range == 0 || std::abs(a.points[px].y) > 2.0f) continue;
    // a mixed point lies between the walls (noise off: x is exact to the 1 mm quantisation)
    mixed += a.points[px].range != 0 && a.points[px].x > 10.01f && a.points[px].x < 10.49f;
    dual_merged += a.points2[px].range != 0;
    if (b.points2[px].range == 0) continue;
    ++dual_split;
    EXPECT_GT(std::abs(b.truth2[px].range - b.truth[px].range), 0.3f);
  }
  std::printf("0.5 m step: %zu mixed points, %zu dual at min_separation 1 m, %zu at 0.3 m\n", mixed, dual_merged,
              dual_split);
  EXPECT_EQ(dual_merged, 0u);
  EXPECT_GT(mixed, 50u);
  EXPECT_GT(dual_split, 50u);
}

TEST(Footprint, ForestScansAreBitIdenticalForOneAndTwoThreadsAndBothKernelsAndRespectMinSeparation) {
  scenes::ForestConfig forest;
  forest.extent = 60.0;
  forest.loop_radius = 15.0;
  forest.tree_density = 0.08;
  forest.crowns = scenes::CrownConfig{};
  forest.crowns->model = "porous";
  const scenes::Scene scene = scenes::make_forest(forest, 3);
  const RayCaster caster(scene);
  LidarConfig config;  // noise and dropouts on
  config.rate_hz = 10;
  config.footprint = FootprintConfig{};
  const SensorIntrinsics in = make_intrinsics(config);
  const LidarSimulator wide(caster, in, config, 11), baseline(caster, in, config, 11, LidarSimulator::Kernel::kBaseline);
  const Vec2d p = scene.route.waypoints[3];
  Iso3d T = Iso3d::Identity();
  T.translate(Vec3d(p.x(), p.y(), scene.terrain.height(p.x(), p.y()) + 1.0));
  Scan one, two, base;
  wide.simulate(4, 0, fixed_pose(T), 1, one);
  wide.simulate(4, 0, fixed_pose(T), 2, two);
  baseline.simulate(4, 0, fixed_pose(T), 2, base);
  auto same = [](const Scan& a, const Scan& b) {
    return a.points2.size() == a.points.size() && b.points2.size() == b.points.size() &&
           std::memcmp(a.points.data(), b.points.data(), a.points.size() * sizeof(LidarPoint)) == 0 &&
           std::memcmp(a.truth.data(), b.truth.data(), a.truth.size() * sizeof(PointTruth)) == 0 &&
           std::memcmp(a.points2.data(), b.points2.data(), a.points2.size() * sizeof(LidarPoint)) == 0 &&
           std::memcmp(a.truth2.data(), b.truth2.data(), a.truth2.size() * sizeof(PointTruth)) == 0;
  };
  EXPECT_TRUE(same(one, two));
  EXPECT_TRUE(same(one, base));
  // every second return lies more than min_separation (1 m) from the first, in truth and, but for the noise, as
  // measured
  std::size_t dual = 0, crown = 0;
  for (size_t px = 0; px < one.points.size(); ++px) {
    if (one.truth2[px].range == 0) continue;
    ++dual;
    crown += scene.objects[one.truth2[px].object_id - 1].volume.has_value();
    EXPECT_GT(std::abs(one.truth2[px].range - one.truth[px].range), 1.0f);
    if (one.points2[px].range != 0) {
      EXPECT_GT(std::abs(static_cast<double>(one.points2[px].range) - one.points[px].range), 900.0);
    }
  }
  std::printf("forest: %zu pixels with a second return (%zu of them from a porous crown)\n", dual, crown);
  EXPECT_GT(dual, 1000u);
}

TEST(Footprint, ABagCarriesTheSecondReturnsOnTheDriversPoints2Topic) {
  if (!io::bag_support()) GTEST_SKIP() << "built without ROS bag support";
  // one step-edge scan with dual returns, written as a bag and read back from /ouster/points2
  const scenes::Scene scene = step_edge(10.0, 20.0);
  const RayCaster caster(scene);
  Scenario scenario;
  scenario.lidar = quiet_os1();
  scenario.lidar.footprint = FootprintConfig{};
  const SensorIntrinsics in = make_intrinsics(scenario.lidar);
  const LidarSimulator sim(caster, in, scenario.lidar, 5);
  Scan scan;
  sim.simulate(0, 0, yawed(0.0), 2, scan);
  std::size_t second = 0;
  for (const LidarPoint& q : scan.points2) second += q.range != 0;
  ASSERT_GT(second, 100u);
  const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("footprint_" + std::to_string(::getpid()) + ".bag");
  const std::vector<ImuSample> imu = {ImuSample{0, Vec3d(0, 0, 9.81), Vec3d::Zero()},
                                      ImuSample{5'000'000, Vec3d(0, 0, 9.81), Vec3d::Zero()}};
  const std::vector<StampedPose> base;
  const VehicleStatus status;
  const Iso3d T = Iso3d::Identity();
  {
    BagDatasetWriter writer(file, false, scenario, in);
    writer.write(SimulationStep{scan, T, imu, base, status, 1});
    writer.commit();
  }
  io::BagTopics topics;
  topics.points = kBagPoints2Topic;
  topics.truth.clear();
  std::size_t read = 0, clouds = 0;
  io::read_bag(file, topics, {[&](const io::BagScan& s) { read += s.points.size(), ++clouds; }, {}, {}});
  std::filesystem::remove(file);
  EXPECT_EQ(clouds, 1u);
  EXPECT_EQ(read, second);
}

TEST(Footprint, OffLeavesNoSecondReturnsAndTheScenarioOptionParses) {
  const scenes::Scene scene = step_edge(10.0, 20.0);
  const RayCaster caster(scene);
  const LidarConfig config = quiet_os1();
  const LidarSimulator sim(caster, make_intrinsics(config), config, 5);
  Scan scan;
  sim.simulate(0, 0, yawed(0.0), 2, scan);
  EXPECT_TRUE(scan.points2.empty());
  EXPECT_TRUE(scan.truth2.empty());

  const Scenario s = parse_scenario("lidar: {model: os0-32, footprint: {sub_rays: 19, dual_returns: false}}\n", "t.yaml");
  ASSERT_TRUE(s.lidar.footprint.has_value());
  const SensorIntrinsics in = make_intrinsics(s.lidar);
  EXPECT_EQ(in.footprint_sub_rays, 19);
  EXPECT_NEAR(in.beam_divergence, 0.35 * kDeg, 1e-15);  // the OS0's own
  EXPECT_FALSE(in.dual_returns);
  EXPECT_EQ(to_json(s)["lidar"]["footprint"]["sub_rays"], 19);
  // left out: absent from the resolved JSON (the manifests of runs without it are unchanged)
  EXPECT_FALSE(to_json(parse_scenario("lidar: {model: os0-32}\n", "t.yaml"))["lidar"].contains("footprint"));
  try {
    parse_scenario("lidar: {footprint: {sub_rays: 8}}\n", "t.yaml");
    ADD_FAILURE() << "sub_rays 8 accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("sub_rays"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace kf::sim
