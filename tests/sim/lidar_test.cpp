// Tests of the Ouster LiDAR simulator against analytic answers: ranges to planes, boxes, spheres and cylinders,
// beam angles and column times from the tables, the noise and dropout model, motion distortion, determinism.

#include "kf/sim/lidar.hpp"

#include "lidar_fixture.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "kf/scenes/primitives.hpp"

namespace kf::sim {
namespace {

using test::fixed_pose;
using test::for_each_hit;
using test::scene_of;

constexpr double kPi = std::numbers::pi;

LidarConfig clean_config(const std::string& model, int columns, int rate_hz) {
  LidarConfig config;
  config.model = model;
  config.columns = columns;
  config.rate_hz = rate_hz;
  config.noise = false;
  config.dropouts = false;
  return config;
}


// world ray of pixel (m, i) as the design states it, written independently of the simulator
struct WorldRay {
  Vec3d origin, direction;
};
WorldRay design_ray(const SensorIntrinsics& in, const Iso3d& T_world_sensor, int m, int i) {
  const double theta_e = 2 * kPi * (1.0 - static_cast<double>(m) / in.columns);
  const double theta_a = -in.azimuth_rad[static_cast<size_t>(i)];
  const double phi = in.altitude_rad[static_cast<size_t>(i)];
  const double n = in.beam_origin_offset;
  const Vec3d o(n * std::cos(theta_e), n * std::sin(theta_e), 0.0);
  const Vec3d d(std::cos(theta_e + theta_a) * std::cos(phi), std::sin(theta_e + theta_a) * std::cos(phi),
                std::sin(phi));
  const Iso3d T_world_lidar = T_world_sensor * in.T_sensor_lidar;
  return {T_world_lidar * o, T_world_lidar.linear() * d};
}

// smallest positive ray parameter where the ray enters a sphere, if it does
std::optional<double> ray_sphere(const WorldRay& ray, const Vec3d& c, double radius) {
  const Vec3d oc = ray.origin - c;
  const double b = oc.dot(ray.direction);
  const double disc = b * b - (oc.squaredNorm() - radius * radius);
  if (disc < 0) return std::nullopt;
  const double t = -b - std::sqrt(disc);
  if (t <= 0) return std::nullopt;
  return t;
}

// entry into an infinite vertical cylinder about (cx, cy)
std::optional<double> ray_cylinder(const WorldRay& ray, const Vec3d& base, double radius) {
  const Eigen::Vector2d o = ray.origin.head<2>() - base.head<2>();
  const Eigen::Vector2d d = ray.direction.head<2>();
  const double a = d.squaredNorm();
  const double b = o.dot(d);
  const double disc = b * b - a * (o.squaredNorm() - radius * radius);
  if (a < 1e-12 || disc < 0) return std::nullopt;
  const double t = (-b - std::sqrt(disc)) / a;
  if (t <= 0) return std::nullopt;
  return t;
}

// ray-box entry by slabs in the box frame
std::optional<double> ray_box(const WorldRay& ray, const Vec3d& center, const Vec3d& half, double yaw) {
  const Eigen::Matrix3d R_world_box = Eigen::AngleAxisd(yaw, Vec3d::UnitZ()).toRotationMatrix();
  const Vec3d o = R_world_box.transpose() * (ray.origin - center);
  const Vec3d d = R_world_box.transpose() * ray.direction;
  double t0 = -1e300, t1 = 1e300;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (std::abs(o[k]) > half[k]) return std::nullopt;
      continue;
    }
    double a = (-half[k] - o[k]) / d[k], b = (half[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  if (t0 > t1 || t0 <= 0) return std::nullopt;
  return t0;
}

// ---- intrinsics ----

TEST(LidarIntrinsics, BeamTablesAndGeometry) {
  const SensorIntrinsics os0 = make_intrinsics(clean_config("os0-32", 1024, 10));
  ASSERT_EQ(os0.rows(), 32);
  EXPECT_NEAR(os0.altitude_rad.front(), 43.88 * kPi / 180, 1e-12);
  EXPECT_NEAR(os0.altitude_rad.back(), -45.4 * kPi / 180, 1e-12);
  EXPECT_NEAR(os0.azimuth_rad.back(), -4.48 * kPi / 180, 1e-12);
  EXPECT_DOUBLE_EQ(os0.beam_origin_offset, 0.02767);
  EXPECT_NEAR(os0.T_sensor_lidar.translation().z(), 0.03618, 1e-12);

  const SensorIntrinsics os1 = make_intrinsics(clean_config("os1-128", 2048, 10));
  ASSERT_EQ(os1.rows(), 128);
  EXPECT_NEAR(os1.altitude_rad.front(), 20.47 * kPi / 180, 1e-12);
  EXPECT_NEAR(os1.altitude_rad.back(), -21.95 * kPi / 180, 1e-12);
  const double pattern[4] = {4.2, 1.4, -1.4, -4.2};
  for (int i = 0; i < 128; ++i) EXPECT_NEAR(os1.azimuth_rad[static_cast<size_t>(i)], pattern[i % 4] * kPi / 180, 1e-12);
  EXPECT_NEAR(os1.beam_origin_offset, 0.016721, 1e-12);
  // 180 deg about z plus the z offset
  const Vec3d p = os1.T_sensor_lidar * Vec3d(1, 2, 3);
  EXPECT_NEAR(p.x(), -1, 1e-15);
  EXPECT_NEAR(p.y(), -2, 1e-15);
  EXPECT_NEAR(p.z(), 3.038195, 1e-12);
  EXPECT_EQ(os1.column_period_ns(), 48828);
  EXPECT_EQ(os1.scan_period_ns(), 100'000'000);
  EXPECT_DOUBLE_EQ(os1.max_range, 200.0);
}

TEST(LidarIntrinsics, AcceptsOusterModes) {
  for (const char* model : {"os0-32", "os1-128"})
    for (auto [w, f] : {std::pair{512, 10}, {512, 20}, {1024, 10}, {1024, 20}, {2048, 10}})
      EXPECT_NO_THROW(make_intrinsics(clean_config(model, w, f))) << model << " " << w << "x" << f;
}

void expect_invalid(const LidarConfig& config, const std::string& needle) {
  try {
    make_intrinsics(config);
    ADD_FAILURE() << "no exception, expected one containing '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(LidarIntrinsics, RejectsBadModelAndMode) {
  expect_invalid(clean_config("os2-64", 1024, 10), "lidar.model: 'os2-64' is not one of \"os0-32\", \"os1-128\"");
  expect_invalid(clean_config("os1-128", 2048, 20), "lidar.columns/rate_hz: mode 2048x20 not offered by os1-128");
  expect_invalid(clean_config("os0-32", 2048, 20), "lidar.columns/rate_hz: mode 2048x20 not offered by os0-32");
  expect_invalid(clean_config("os0-32", 1000, 10), "lidar.columns/rate_hz: mode 1000x10");
  expect_invalid(clean_config("os0-32", 1024, 15), "lidar.columns/rate_hz: mode 1024x15");
  LidarConfig config = clean_config("os0-32", 1024, 10);
  config.min_range = -1;
  expect_invalid(config, "lidar.min_range");
  config.min_range = 2.0;
  config.max_range = 1.0;
  expect_invalid(config, "lidar.max_range");
}

// ---- the model table, every entry swept ----

class LidarModelEntry : public ::testing::TestWithParam<std::string> {};

TEST_P(LidarModelEntry, GivesConsistentIntrinsicsInEveryMode) {
  const LidarModelRegistry::Entry& entry = lidar_models().at(GetParam());
  EXPECT_FALSE(entry.doc.empty());
  for (auto [w, f] : {std::pair{512, 10}, {1024, 10}, {1024, 20}, {2048, 10}}) {
    const SensorIntrinsics in = make_intrinsics(clean_config(GetParam(), w, f));
    EXPECT_EQ(in.model, GetParam());
    EXPECT_FALSE(in.prod_line.empty());
    EXPECT_EQ(in.columns, w);
    ASSERT_GT(in.rows(), 0);
    EXPECT_EQ(in.azimuth_rad.size(), in.altitude_rad.size());
    for (int i = 1; i < in.rows(); ++i) EXPECT_LT(in.altitude_rad[i], in.altitude_rad[i - 1]) << "first beam highest";
    // the lidar frame: 180 deg about z, exactly, above the sensor frame's origin
    EXPECT_EQ(in.T_sensor_lidar.linear(), Vec3d(-1.0, -1.0, 1.0).asDiagonal().toDenseMatrix());
    EXPECT_EQ(in.T_sensor_lidar.translation().head<2>(), Vec2d::Zero());
    EXPECT_GT(in.T_sensor_lidar.translation().z(), 0.0);
    EXPECT_GT(in.max_range, in.range_80pct);
    EXPECT_GT(in.range_80pct, in.range_10pct);
    EXPECT_LT(in.sigma_min, in.sigma_max);
  }
}

INSTANTIATE_TEST_SUITE_P(Table, LidarModelEntry, ::testing::ValuesIn(lidar_model_names()),
                         [](const ::testing::TestParamInfo<std::string>& p) {
                           std::string name = p.param;
                           std::replace(name.begin(), name.end(), '-', '_');
                           return name;
                         });

TEST(LidarIntrinsics, RangeModelCalibration) {
  for (const char* model : {"os0-32", "os1-128"}) {
    const SensorIntrinsics in = make_intrinsics(clean_config(model, 1024, 10));
    // 90% detection at the datasheet ranges, head-on
    EXPECT_NEAR(detection_probability(in, in.range_10pct, 10.0, 1.0), 0.9, 2e-5) << model;
    EXPECT_NEAR(detection_probability(in, in.range_80pct, 80.0, 1.0), 0.9, 2e-5) << model;
    // the tabulated logistic against the formula
    for (double r = 0.0; r < 6 * in.range_10pct; r += 0.0371 * in.range_10pct) {
      const double u = r / in.range_10pct;
      EXPECT_NEAR(detection_probability(in, r, 10.0, 1.0), 1 / (1 + std::exp(std::log(9.0) / 0.25 * (u - 1.25))), 2e-5);
    }
    EXPECT_GT(detection_probability(in, 1.0, 10.0, 1.0), 0.999);
    // falls with range, rises with reflectivity and with cos(incidence)
    EXPECT_LT(detection_probability(in, 1.2 * in.range_10pct, 10.0, 1.0), 0.9);
    EXPECT_GT(detection_probability(in, in.range_10pct, 20.0, 1.0), 0.9);
    EXPECT_LT(detection_probability(in, in.range_10pct, 10.0, 0.5), 0.9);
    // precision between sigma_min and sigma_max, worse for far, dark and grazing
    EXPECT_NEAR(range_sigma(in, 0.5, 80.0, 1.0), in.sigma_min, 1e-3 * in.sigma_min + 1e-5);
    EXPECT_DOUBLE_EQ(range_sigma(in, 2 * in.range_80pct, 10.0, 0.1), in.sigma_max);
    EXPECT_LT(range_sigma(in, 10, 80.0, 1.0), range_sigma(in, 10, 10.0, 1.0));
    EXPECT_LT(range_sigma(in, 10, 50.0, 1.0), range_sigma(in, 20, 50.0, 1.0));
    EXPECT_LT(range_sigma(in, 10, 50.0, 1.0), range_sigma(in, 10, 50.0, 0.2));
  }
  // faster modes reach about 15% less far
  const SensorIntrinsics fast = make_intrinsics(clean_config("os1-128", 1024, 20));
  EXPECT_NEAR(fast.range_10pct, 0.85 * 90.0, 1e-9);
}

// ---- geometry against analytic answers ----

struct Fixture {
  SensorIntrinsics in;
  Scan scan;
};

Fixture simulate_clean(const scenes::Scene& scene, const std::string& model, int columns, int rate_hz,
                       const Iso3d& T_world_sensor, double min_range = 0.3) {
  LidarConfig config = clean_config(model, columns, rate_hz);
  config.min_range = min_range;
  Fixture f{make_intrinsics(config), {}};
  const RayCaster caster(scene);
  EXPECT_EQ(caster.errors(), "");
  const LidarSimulator sim(caster, f.in, config, 7);
  sim.simulate(0, 0, fixed_pose(T_world_sensor), 2, f.scan);
  return f;
}

Iso3d sensor_pose(const Vec3d& t, double yaw) {
  Iso3d T = Iso3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Vec3d::UnitZ()).toRotationMatrix();
  T.translation() = t;
  return T;
}

// expected range [mm] for a hit at ray parameter t (distance from the beam origin)
double expected_mm(const SensorIntrinsics& in, double t) { return 1000.0 * t + 1000.0 * in.beam_origin_offset; }

TEST(LidarGeometry, RangesToAPlane) {
  // a floor 1.2 m below the sensor, seen from a tilted, offset pose
  const scenes::Scene scene =
      scene_of({scenes::make_quad(Vec3d(-100, -100, -1.2), Vec3d(200, 0, 0), Vec3d(0, 200, 0))});
  for (const char* model : {"os0-32", "os1-128"}) {
    Iso3d T = sensor_pose(Vec3d(0.5, -0.3, 0.0), 0.3);
    T.linear() = T.linear() * Eigen::AngleAxisd(0.05, Vec3d::UnitX()).toRotationMatrix();
    const Fixture f = simulate_clean(scene, model, 1024, 10, T);
    int checked = 0;
    for (int i = 0; i < f.scan.rows; ++i)
      for (int m = 0; m < f.scan.columns; ++m) {
        const WorldRay ray = design_ray(f.in, T, m, i);
        const size_t px = static_cast<size_t>(i * f.scan.columns + m);
        const LidarPoint& p = f.scan.points[px];
        const double t = ray.direction.z() < 0 ? (-1.2 - ray.origin.z()) / ray.direction.z() : -1;
        const Vec3d hit = ray.origin + t * ray.direction;
        if (t > 0 && (std::abs(std::abs(hit.x()) - 100) < 0.01 || std::abs(std::abs(hit.y()) - 100) < 0.01 ||
                      std::abs(t + f.in.beam_origin_offset - f.in.max_range) < 0.01))
          continue;  // at the quad's edge or the range limit, round-off decides
        const bool expect_hit = t > 0 && t + f.in.beam_origin_offset < f.in.max_range &&
                                std::abs(hit.x()) < 100 && std::abs(hit.y()) < 100;
        ASSERT_EQ(p.range != 0, expect_hit) << model << " m=" << m << " i=" << i;
        if (!expect_hit) continue;
        // far grazing hits amplify float ray round-off; allow 1 mm plus that
        EXPECT_NEAR(p.range, expected_mm(f.in, t), 1.0 + 2e-6 * 1000.0 * t / std::abs(ray.direction.z()));
        EXPECT_EQ(f.scan.truth[px].object_id, 1u);
        EXPECT_NEAR(f.scan.truth[px].normal_world.z(), 1.0f, 1e-6f);  // facing the (downward) ray
        ++checked;
      }
    EXPECT_GT(checked, 1000);
  }
}

TEST(LidarGeometry, RangesToABox) {
  const Vec3d center(6.0, 2.0, 0.5), half(1.0, 1.5, 2.0);
  const double yaw = 0.4;
  const scenes::Scene scene = scene_of({scenes::make_box(center, half, yaw)});
  const Iso3d T = sensor_pose(Vec3d(0.2, 0.1, 0.0), -0.7);
  const Fixture f = simulate_clean(scene, "os1-128", 2048, 10, T);
  int hits = 0, disagreements = 0;
  for (int i = 0; i < f.scan.rows; ++i)
    for (int m = 0; m < f.scan.columns; ++m) {
      const WorldRay ray = design_ray(f.in, T, m, i);
      const LidarPoint& p = f.scan.points[static_cast<size_t>(i * f.scan.columns + m)];
      const auto t = ray_box(ray, center, half, yaw);
      if (t.has_value() != (p.range != 0)) {
        ++disagreements;  // rays through an edge, within float round-off
        continue;
      }
      if (!t) continue;
      EXPECT_NEAR(p.range, expected_mm(f.in, *t), 1.0) << "m=" << m << " i=" << i;
      ++hits;
    }
  EXPECT_GT(hits, 5000);
  EXPECT_LE(disagreements, hits / 500);
}

TEST(LidarGeometry, RangesInACorneredHallwayAreItsAnalyticWallsWithNoLeaks) {
  // two 20 m legs joined by a left corner at (20, 0), closed at the far end: in the plane, the inside is leg 0 with
  // the corner square, x in [0, 21.5], |y| <= 1.5, and leg 1 up to its end wall, x in [18.5, 21.5], y in [-1.5, 20];
  // floor at z = 0, ceiling at z = 3; open at x = 0
  scenes::HallwayConfig c;
  c.corners = 1;
  c.length = 40.0;
  c.closed_end = true;
  const scenes::Scene scene = scenes::make_hallway(c, 1);
  const double H = c.height;
  struct Rect {
    double lo[2], hi[2];
  };
  const Rect inside[2] = {{{0.0, -1.5}, {21.5, 1.5}}, {{18.5, -1.5}, {21.5, 20.0}}};
  // the walls' lines in the plane (the last one the open start), for telling edges apart
  const std::pair<Vec2d, Vec2d> walls[] = {{{0.0, 1.5}, {18.5, 1.5}},   {{0.0, -1.5}, {21.5, -1.5}},
                                           {{18.5, 1.5}, {18.5, 20.0}}, {{21.5, -1.5}, {21.5, 20.0}},
                                           {{18.5, 20.0}, {21.5, 20.0}}, {{0.0, -1.5}, {0.0, 1.5}}};
  auto to_segment = [](const Vec2d& p, const Vec2d& a, const Vec2d& b) {
    const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    return (p - (a + t * (b - a))).norm();
  };
  // a ray's parameter interval inside a rectangle (slabs), empty as (inf, -inf)
  auto interval = [](const Rect& r, const WorldRay& ray) {
    double a = 0.0, b = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 2; ++k) {
      const double o = ray.origin[k], d = ray.direction[k];
      if (d == 0.0) {
        if (o < r.lo[k] || o > r.hi[k]) return std::pair(b, -b);
        continue;
      }
      const double t0 = (r.lo[k] - o) / d, t1 = (r.hi[k] - o) / d;
      a = std::max(a, std::min(t0, t1));
      b = std::min(b, std::max(t0, t1));
    }
    return a <= b ? std::pair(a, b) : std::pair(std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity());
  };
  // in the corner square, on the approach to it and in the second leg
  const std::pair<Vec3d, double> poses[] = {{Vec3d(20.0, 0.2, 1.2), 0.3}, {Vec3d(14.0, -0.4, 1.0), 0.0},
                                            {Vec3d(20.3, 9.0, 1.6), 1.2}};
  for (const auto& [t_world, yaw] : poses) {
    const Iso3d T = sensor_pose(t_world, yaw);
    const Fixture f = simulate_clean(scene, "os1-128", 2048, 10, T);
    int hits = 0, misses = 0;
    for (int i = 0; i < f.scan.rows; ++i)
      for (int m = 0; m < f.scan.columns; ++m) {
        const WorldRay ray = design_ray(f.in, T, m, i);
        // where the ray leaves the inside in the plane: through the rectangles it is in, one after the other
        double t_out = 0.0;
        for (bool grew = true; grew;) {
          grew = false;
          for (const Rect& r : inside) {
            const auto [a, b] = interval(r, ray);
            if (a <= t_out + 1e-12 && b > t_out + 1e-12) {
              t_out = b;
              grew = true;
            }
          }
        }
        const double dz = ray.direction.z();
        const double t_z = dz < 0 ? -ray.origin.z() / dz : dz > 0 ? (H - ray.origin.z()) / dz
                                                              : std::numeric_limits<double>::infinity();
        const double t = std::min(t_out, t_z);
        const Vec3d hit = ray.origin + t * ray.direction;
        const Vec2d xy = hit.head<2>();
        // rays within 1 cm of an edge where two surfaces meet: round-off decides which one (seams inside the floor
        // and ceiling, between a leg and a corner square, are no edges: they are tested)
        double to_wall = std::numeric_limits<double>::infinity(), to_vertical_edge = to_wall;
        bool wall_along_x = false;  // the nearest wall's line runs along x (its normal is y)
        for (const auto& [a, b] : walls) {
          if (const double d = to_segment(xy, a, b); d < to_wall) {
            to_wall = d;
            wall_along_x = a.y() == b.y();
          }
          to_vertical_edge = std::min({to_vertical_edge, (xy - a).norm(), (xy - b).norm()});
        }
        const bool on_wall = t_out < t_z;
        if (on_wall ? (hit.z() < 0.01 || hit.z() > H - 0.01 || to_vertical_edge < 0.01) : to_wall < 0.01) continue;
        const LidarPoint& p = f.scan.points[static_cast<size_t>(i * f.scan.columns + m)];
        if (on_wall && std::abs(hit.x()) < 1e-6) {  // out through the open start: nothing there
          EXPECT_EQ(p.range, 0u) << "m=" << m << " i=" << i;
          ++misses;
          continue;
        }
        ASSERT_NE(p.range, 0u) << "a ray leaked at " << hit.transpose() << " (m=" << m << " i=" << i << ")";
        const double cos_incidence =
            std::abs(on_wall ? (wall_along_x ? ray.direction.y() : ray.direction.x()) : dz);
        // far grazing hits amplify float ray round-off; allow 1 mm plus that
        EXPECT_NEAR(p.range, expected_mm(f.in, t), 1.0 + 2e-6 * 1000.0 * t / std::max(cos_incidence, 1e-3))
            << "m=" << m << " i=" << i << " at " << hit.transpose();
        const scenes::SurfaceKind kind = scene.objects[f.scan.truth[static_cast<size_t>(i * f.scan.columns + m)].object_id - 1].kind;
        EXPECT_EQ(kind, on_wall ? scenes::SurfaceKind::Wall : dz < 0 ? scenes::SurfaceKind::Floor : scenes::SurfaceKind::Ceiling)
            << "m=" << m << " i=" << i << " at " << hit.transpose();
        ++hits;
      }
    EXPECT_GT(hits, 200000) << t_world.transpose();
    (void)misses;
  }
}

TEST(LidarGeometry, RangesToASphereWithinSagitta) {
  const Vec3d c(7.0, -3.0, 0.8);
  const double radius = 2.0;
  const TriangleMesh mesh = scenes::make_sphere(c, radius, 4);
  // largest gap between the sphere and a facet plane (the chord sagitta of the tessellation)
  double sagitta = 0;
  for (int k = 0; k < static_cast<int>(mesh.triangles.size()); ++k) {
    const Vec3d a = mesh.vertices[static_cast<size_t>(mesh.triangles[static_cast<size_t>(k)][0])].cast<double>();
    sagitta = std::max(sagitta, radius - std::abs((a - c).dot(triangle_normal(mesh, k).cast<double>())));
  }
  ASSERT_LT(sagitta, 0.01);
  const Iso3d T = sensor_pose(Vec3d(0, 0, 0.3), 0.1);
  const Fixture f = simulate_clean(scene_of({mesh}), "os0-32", 2048, 10, T);
  int checked = 0;
  for (int i = 0; i < f.scan.rows; ++i)
    for (int m = 0; m < f.scan.columns; ++m) {
      const WorldRay ray = design_ray(f.in, T, m, i);
      const LidarPoint& p = f.scan.points[static_cast<size_t>(i * f.scan.columns + m)];
      const auto t_outer = ray_sphere(ray, c, radius);
      const auto t_inner = ray_sphere(ray, c, radius - sagitta);
      if (t_inner) {
        ASSERT_NE(p.range, 0u) << "ray through the inscribed sphere missed";
      }
      if (!t_outer) {
        EXPECT_EQ(p.range, 0u);
        continue;
      }
      if (!t_inner) continue;  // grazing, between the spheres
      // the facets lie between the inscribed and the circumscribed sphere
      EXPECT_GE(p.range, expected_mm(f.in, *t_outer) - 1.0);
      EXPECT_LE(p.range, expected_mm(f.in, *t_inner) + 1.0);
      ++checked;
    }
  EXPECT_GT(checked, 500);
}

TEST(LidarGeometry, RangesToACylinderWithinSagitta) {
  const Vec3d base(-5.0, 4.0, -1.0);
  const double radius = 0.6, height = 3.0;
  const int segments = 48;
  const double inner = radius * std::cos(kPi / segments);  // facet planes are this far from the axis
  const Iso3d T = sensor_pose(Vec3d::Zero(), 0.0);
  const Fixture f = simulate_clean(scene_of({scenes::make_cylinder(base, radius, height, segments, true)}),
                                   "os1-128", 2048, 10, T);
  int checked = 0;
  for (int i = 0; i < f.scan.rows; ++i)
    for (int m = 0; m < f.scan.columns; ++m) {
      const WorldRay ray = design_ray(f.in, T, m, i);
      const LidarPoint& p = f.scan.points[static_cast<size_t>(i * f.scan.columns + m)];
      const auto t_outer = ray_cylinder(ray, base, radius);
      const auto t_inner = ray_cylinder(ray, base, inner);
      if (!t_outer || !t_inner) continue;
      // side hits only, away from the caps
      const double z_out = ray.origin.z() + *t_outer * ray.direction.z();
      const double z_in = ray.origin.z() + *t_inner * ray.direction.z();
      const double margin = 0.01;
      if (std::min(z_out, z_in) < base.z() + margin || std::max(z_out, z_in) > base.z() + height - margin) continue;
      ASSERT_NE(p.range, 0u);
      EXPECT_GE(p.range, expected_mm(f.in, *t_outer) - 1.0);
      EXPECT_LE(p.range, expected_mm(f.in, *t_inner) + 1.0);
      ++checked;
    }
  EXPECT_GT(checked, 500);
}

TEST(LidarGeometry, MinRangeDropsCloseHitsButKeepsTruth) {
  // a wall 0.25 m in front of the sensor (sensor +x = lidar -x)
  const scenes::Scene scene = scene_of({scenes::make_quad(Vec3d(0.25, -5, -5), Vec3d(0, 0, 10), Vec3d(0, 10, 0))});
  const Fixture f = simulate_clean(scene, "os0-32", 512, 10, Iso3d::Identity(), 0.3);
  int close = 0;
  for (size_t px = 0; px < f.scan.points.size(); ++px)
    if (f.scan.truth[px].object_id != 0 && f.scan.truth[px].range < 0.3f) {
      EXPECT_EQ(f.scan.points[px].range, 0u);
      ++close;
    }
  EXPECT_GT(close, 100);
}

// ---- beam angles and column times from the tables ----

TEST(LidarBeams, ElevationAndAzimuthMatchTables) {
  // a closed box room all around the sensor
  const scenes::Scene scene = scene_of({scenes::make_box(Vec3d(1, -2, 0.5), Vec3d(12, 9, 6), 0.2)});
  for (const char* model : {"os0-32", "os1-128"}) {
    const Fixture f = simulate_clean(scene, model, 1024, 10, Iso3d::Identity());
    const Iso3d T_lidar_sensor = f.in.T_sensor_lidar.inverse();
    const double n = f.in.beam_origin_offset;
    for (int i = 0; i < f.scan.rows; ++i)
      for (int m = 0; m < f.scan.columns; ++m) {
        const LidarPoint& p = f.scan.points[static_cast<size_t>(i * f.scan.columns + m)];
        ASSERT_NE(p.range, 0u);
        ASSERT_EQ(p.ring, i);
        // Ouster's xyz from range, written out from its formula
        const double theta_e = 2 * kPi * (1.0 - static_cast<double>(m) / f.in.columns);
        const double theta_a = -f.in.azimuth_rad[static_cast<size_t>(i)];
        const double phi = f.in.altitude_rad[static_cast<size_t>(i)];
        const double r = p.range * 1e-3;
        const Vec3d lidar((r - n) * std::cos(theta_e + theta_a) * std::cos(phi) + n * std::cos(theta_e),
                          (r - n) * std::sin(theta_e + theta_a) * std::cos(phi) + n * std::sin(theta_e),
                          (r - n) * std::sin(phi));
        const Vec3d sensor = f.in.T_sensor_lidar * lidar;
        const Vec3d xyz(p.x, p.y, p.z);
        ASSERT_LT((xyz - sensor).norm(), 2e-5) << model << " m=" << m << " i=" << i;
        // elevation and azimuth of the beam, recovered from the returned point
        const Vec3d d = (T_lidar_sensor * xyz - Vec3d(n * std::cos(theta_e), n * std::sin(theta_e), 0)).normalized();
        EXPECT_NEAR(std::asin(d.z()), phi, 2e-5);
        EXPECT_NEAR(std::remainder(std::atan2(d.y(), d.x()) - (theta_e + theta_a), 2 * kPi), 0.0, 2e-5);
      }
  }
}

TEST(LidarBeams, ColumnTimesAndPoses) {
  const scenes::Scene scene = scene_of({scenes::make_box(Vec3d(0, 0, 0), Vec3d(10, 10, 5), 0)});
  for (auto [w, f] : {std::pair{1024, 10}, {1024, 20}, {2048, 10}, {512, 20}}) {
    const SensorIntrinsics in = make_intrinsics(clean_config("os1-128", w, f));
    const RayCaster caster(scene);
    const LidarSimulator sim(caster, in, clean_config("os1-128", w, f), 1);
    const TimeNs stamp = 5'000'000'123;
    auto pose = [](TimeNs t) { return sensor_pose(Vec3d(1e-9 * static_cast<double>(t), 0, 0), 0.0); };
    Scan scan;
    sim.simulate(3, stamp, pose, 2, scan);
    EXPECT_EQ(scan.index, 3);
    EXPECT_EQ(scan.stamp, stamp);
    for (int m = 0; m < w; ++m) {
      const TimeNs expected = std::llround(m * 1e9 / (static_cast<double>(w) * f));
      EXPECT_EQ(column_time_ns(in, m), expected);
      for (int i = 0; i < in.rows(); i += 17) EXPECT_EQ(scan.points[static_cast<size_t>(i * w + m)].t, expected);
      EXPECT_TRUE(scan.T_world_sensor[static_cast<size_t>(m)].isApprox(pose(stamp + expected), 1e-15));
    }
    // 97.66 us / 48.83 us apart
    if (w == 1024 && f == 10) {
      EXPECT_NEAR(in.column_period_ns(), 97656, 1);
    }
    if (w == 1024 && f == 20) {
      EXPECT_NEAR(in.column_period_ns(), 48828, 1);
    }
  }
}

// ---- motion distortion ----

// a sensor turning at omega about z (through its own origin) while moving at v
struct Turning {
  double omega;
  Vec3d v;
  Iso3d operator()(TimeNs t) const {
    const double s = to_sec(t);
    return sensor_pose(Vec3d(0.0, 0.0, 0.5) + s * v, omega * s);
  }
};

TEST(LidarMotion, PointsMapToPerColumnPoses) {
  const Vec3d base(0, 0, -10);
  const double radius = 10.0;
  const int segments = 512;
  const scenes::Scene scene = scene_of({scenes::make_cylinder(base, radius, 20.0, segments, true)});
  LidarConfig config = clean_config("os1-128", 1024, 20);
  const SensorIntrinsics in = make_intrinsics(config);
  const RayCaster caster(scene);
  const LidarSimulator sim(caster, in, config, 3);
  const Turning pose{1.5, Vec3d(2.0, 1.0, 0.0)};
  const TimeNs stamp = 2 * kNsPerSec;
  Scan scan;
  sim.simulate(0, stamp, pose, 2, scan);
  const double n = in.beam_origin_offset;
  int checked = 0;
  for (int i = 0; i < scan.rows; i += 3)
    for (int m = 0; m < scan.columns; ++m) {
      const size_t px = static_cast<size_t>(i * scan.columns + m);
      const LidarPoint& p = scan.points[px];
      ASSERT_NE(p.range, 0u);
      // the point seen from the column's own pose, as the design states it
      const Iso3d T_world_sensor = pose(stamp + column_time_ns(in, m));
      ASSERT_TRUE(scan.T_world_sensor[static_cast<size_t>(m)].isApprox(T_world_sensor, 1e-15));
      const WorldRay ray = design_ray(in, T_world_sensor, m, i);
      const Vec3d expected = ray.origin + (p.range * 1e-3 - n) * ray.direction;
      const Vec3d world = T_world_sensor * Vec3d(p.x, p.y, p.z);
      EXPECT_LT((world - expected).norm(), 1e-4) << "m=" << m << " i=" << i;
      // and it lies on the cylinder (within sagitta and 1 mm)
      const double rho = (ray.origin + (scan.truth[px].range - n) * ray.direction).head<2>().norm();
      EXPECT_GT(rho, radius * std::cos(kPi / segments) - 2e-4);
      EXPECT_LT(rho, radius + 2e-4);
      ++checked;
    }
  EXPECT_GT(checked, 40000);
}

TEST(LidarMotion, DiffersFromInstantaneousScanByYawRateTimesColumnTime) {
  // a cylinder about the rotation axis: the turning scan sees the same ranges, shifted by omega * t_m
  const scenes::Scene scene = scene_of({scenes::make_cylinder(Vec3d(0, 0, -10), 10.0, 20.0, 720, true)});
  LidarConfig config = clean_config("os0-32", 1024, 10);
  const SensorIntrinsics in = make_intrinsics(config);
  const RayCaster caster(scene);
  const Turning pose{2.0, Vec3d::Zero()};
  const TimeNs stamp = kNsPerSec;
  Scan moving, still;
  LidarSimulator(caster, in, config, 3).simulate(0, stamp, pose, 1, moving);
  config.motion_distortion = false;
  LidarSimulator(caster, in, config, 3).simulate(0, stamp, pose, 1, still);
  double max_error = 0;
  for (int m = 0; m < in.columns; ++m) {
    // the instantaneous scan is cast from the stamp's pose, but keeps per-column times
    EXPECT_TRUE(still.T_world_sensor[static_cast<size_t>(m)].isApprox(pose(stamp), 1e-15));
    const double shift = pose.omega * to_sec(column_time_ns(in, m));
    for (int i = 0; i < in.rows(); ++i) {
      const size_t px = static_cast<size_t>(i * in.columns + m);
      EXPECT_EQ(still.points[px].t, moving.points[px].t);
      if (still.points[px].range == 0 || moving.points[px].range == 0) continue;
      const Vec3d a = moving.T_world_sensor[static_cast<size_t>(m)] *
                      Vec3d(moving.points[px].x, moving.points[px].y, moving.points[px].z);
      const Vec3d b = still.T_world_sensor[static_cast<size_t>(m)] *
                      Vec3d(still.points[px].x, still.points[px].y, still.points[px].z);
      const double dyaw = std::remainder(std::atan2(a.y(), a.x()) - std::atan2(b.y(), b.x()), 2 * kPi);
      max_error = std::max(max_error, std::abs(dyaw - shift));
      // the scan as the sensor reports it (no deskew) is rotated the other way
      const double dsensor = std::remainder(std::atan2(moving.points[px].y, moving.points[px].x) -
                                                std::atan2(still.points[px].y, still.points[px].x), 2 * kPi);
      EXPECT_NEAR(dsensor, 0.0, 1e-3);  // same sensor-frame ray: the world turned under it
    }
  }
  EXPECT_LT(max_error, 2e-4);
  // the last column is turned by almost omega / f
  EXPECT_NEAR(pose.omega * to_sec(column_time_ns(in, in.columns - 1)), 0.2 * 1023.0 / 1024.0, 1e-6);
}

// ---- noise and dropouts ----

TEST(LidarNoise, WallAtTenMetresHasModelSigma) {
  // a 10% wall 10 m ahead of the sensor's +x (OS0: u ~ 0.7, sigma well inside (sigma_min, sigma_max))
  const scenes::Scene scene =
      scene_of({scenes::make_quad(Vec3d(10, -20, -20), Vec3d(0, 0, 40), Vec3d(0, 40, 0))}, 10.0f);
  LidarConfig config = clean_config("os0-32", 2048, 10);
  config.noise = true;
  const SensorIntrinsics in = make_intrinsics(config);
  const RayCaster caster(scene);
  const LidarSimulator sim(caster, in, config, 11);
  double sum_z = 0, sum_zz = 0, sum_rr = 0;
  int count = 0, count_headon = 0;
  for (int index = 0; index < 4; ++index) {
    Scan scan;
    sim.simulate(index, 0, fixed_pose(Iso3d::Identity()), 2, scan);
    for (int i = 0; i < scan.rows; ++i)
      for (int m = 0; m < scan.columns; ++m) {
        const size_t px = static_cast<size_t>(i * scan.columns + m);
        const PointTruth& gt = scan.truth[px];
        if (scan.points[px].range == 0 || gt.object_id == 0) continue;
        const WorldRay ray = design_ray(in, Iso3d::Identity(), m, i);
        const double cos_incidence = std::abs(ray.direction.dot(gt.normal_world.cast<double>()));
        const double sigma = range_sigma(in, gt.range, 10.0, cos_incidence);
        const double residual = scan.points[px].range * 1e-3 - gt.range;
        sum_z += residual / sigma;
        sum_zz += (residual / sigma) * (residual / sigma);
        ++count;
        if (cos_incidence > 0.98) {
          sum_rr += residual * residual;
          ++count_headon;
        }
      }
  }
  ASSERT_GT(count, 20000);
  ASSERT_GT(count_headon, 1000);
  const double mean = sum_z / count;
  const double sd = std::sqrt(sum_zz / count - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.03);
  EXPECT_NEAR(sd, 1.0, 0.03);  // includes the 1 mm quantisation, negligible against ~3 cm
  const double sd_headon = std::sqrt(sum_rr / count_headon);
  EXPECT_NEAR(sd_headon, range_sigma(in, 10.0, 10.0, 1.0), 0.1 * range_sigma(in, 10.0, 10.0, 1.0));
  EXPECT_GT(sd_headon, in.sigma_min);
  EXPECT_LT(sd_headon, in.sigma_max);
}

TEST(LidarNoise, DropoutsIncreaseWithRange) {
  LidarConfig config = clean_config("os0-32", 1024, 10);
  config.dropouts = true;
  const SensorIntrinsics in = make_intrinsics(config);
  double previous = 1.0;
  for (double distance : {5.0, 10.0, 15.0, 20.0, 25.0}) {
    const scenes::Scene scene = scene_of(
        {scenes::make_quad(Vec3d(distance, -30, -30), Vec3d(0, 0, 60), Vec3d(0, 60, 0))}, 10.0f);
    const RayCaster caster(scene);
    const LidarSimulator sim(caster, in, config, 5);
    int hits = 0, detected = 0;
    double expected = 0;
    for_each_hit(sim, 6, [&](const Scan& scan, size_t px, int i, int m) {
      const PointTruth& gt = scan.truth[px];
      const WorldRay ray = design_ray(in, Iso3d::Identity(), m, i);
      const double c = std::abs(ray.direction.dot(gt.normal_world.cast<double>()));
      if (c < 0.95) return;  // near head-on only, so the range decides
      ++hits;
      detected += scan.points[px].range != 0;
      expected += detection_probability(in, gt.range, 10.0, c);
    });
    ASSERT_GT(hits, 1000);
    const double fraction = static_cast<double>(detected) / hits;
    EXPECT_NEAR(fraction, expected / hits, 0.03) << distance << " m";
    EXPECT_LT(fraction, previous + 0.01) << distance << " m";
    if (distance == 15.0) {
      EXPECT_NEAR(fraction, 0.88, 0.04);  // 0.9 head-on, a little less at cos a < 1
    }
    previous = fraction;
  }
  EXPECT_LT(previous, 0.3);
}

// ---- determinism ----

scenes::Scene cluttered_scene() {
  std::vector<TriangleMesh> meshes;
  meshes.push_back(scenes::make_quad(Vec3d(-60, -60, -1.5), Vec3d(120, 0, 0), Vec3d(0, 120, 0)));
  for (int k = 0; k < 40; ++k) {
    const double a = 0.7 * k, r = 3.0 + 0.9 * k;
    meshes.push_back(scenes::make_cylinder(Vec3d(r * std::cos(a), r * std::sin(a), -1.5), 0.2 + 0.01 * k, 8.0, 16));
    meshes.push_back(scenes::make_box(Vec3d(r * std::sin(a), -r * std::cos(a), -1.0), Vec3d(0.5, 0.3, 0.5), a));
  }
  return scene_of(meshes, 30.0f);
}

bool same(const LidarPoint& a, const LidarPoint& b) {
  return a.x == b.x && a.y == b.y && a.z == b.z && a.intensity == b.intensity && a.t == b.t &&
         a.reflectivity == b.reflectivity && a.ring == b.ring && a.ambient == b.ambient && a.range == b.range;
}
bool same(const PointTruth& a, const PointTruth& b) {
  return a.range == b.range && a.normal_world == b.normal_world && a.object_id == b.object_id &&
         a.primitive_id == b.primitive_id;
}

TEST(LidarDeterminism, ThreadCountDoesNotMatterSeedDoes) {
  const scenes::Scene scene = cluttered_scene();
  LidarConfig config;  // noise and dropouts on
  config.model = "os1-128";
  config.columns = 1024;
  config.rate_hz = 20;
  const SensorIntrinsics in = make_intrinsics(config);
  const RayCaster caster(scene);
  const Turning pose{0.8, Vec3d(3.0, 0.5, 0.0)};
  Scan reference;
  const LidarSimulator sim(caster, in, config, 42);
  sim.simulate(9, 123456789, pose, 1, reference);
  ASSERT_GT(reference.valid_count(), 10000u);
  for (int threads : {2, 3, 8}) {
    Scan scan;
    sim.simulate(9, 123456789, pose, threads, scan);
    size_t differing = 0;
    for (size_t px = 0; px < scan.points.size(); ++px)
      differing += !same(scan.points[px], reference.points[px]) || !same(scan.truth[px], reference.truth[px]);
    EXPECT_EQ(differing, 0u) << threads << " threads";
  }
  // another seed: same geometry, other noise
  Scan other;
  LidarSimulator(caster, in, config, 43).simulate(9, 123456789, pose, 2, other);
  size_t range_differs = 0, truth_differs = 0;
  for (size_t px = 0; px < other.points.size(); ++px) {
    range_differs += other.points[px].range != reference.points[px].range;
    truth_differs += !same(other.truth[px], reference.truth[px]);
  }
  EXPECT_EQ(truth_differs, 0u);
  EXPECT_GT(range_differs, reference.valid_count() / 2);
  // and another scan index draws other noise too
  Scan next;
  sim.simulate(10, 123456789, pose, 2, next);
  size_t next_differs = 0;
  for (size_t px = 0; px < next.points.size(); ++px) next_differs += next.points[px].range != reference.points[px].range;
  EXPECT_GT(next_differs, reference.valid_count() / 2);
}

// every field of every pixel, bit for bit (NaN == NaN, -0 != +0)
std::uint64_t scan_hash(const Scan& scan) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a over 32-bit words
  auto mix = [&h](std::uint32_t word) {
    for (int b = 0; b < 4; ++b) h = (h ^ ((word >> (8 * b)) & 0xffu)) * 1099511628211ull;
  };
  auto mixf = [&mix](float x) { mix(std::bit_cast<std::uint32_t>(x)); };
  for (size_t px = 0; px < scan.points.size(); ++px) {
    const LidarPoint& p = scan.points[px];
    const PointTruth& t = scan.truth[px];
    mixf(p.x), mixf(p.y), mixf(p.z), mixf(p.intensity), mix(p.t), mix(p.reflectivity), mix(p.ring), mix(p.ambient);
    mix(p.range);
    mixf(t.range), mixf(t.normal_world.x()), mixf(t.normal_world.y()), mixf(t.normal_world.z()), mix(t.object_id);
    mix(t.primitive_id);
  }
  return h;
}

// one noisy scan of the cluttered scene, on @p threads threads
Scan cluttered_scan(LidarSimulator::Kernel kernel, int threads, bool* wide = nullptr) {
  static const scenes::Scene scene = cluttered_scene();
  static const RayCaster caster(scene);
  LidarConfig config;  // noise and dropouts on
  config.model = "os1-128";
  config.columns = 1024;
  config.rate_hz = 20;
  const LidarSimulator sim(caster, make_intrinsics(config), config, 42, kernel);
  if (wide) *wide = sim.wide_kernel();
  Scan scan;
  sim.simulate(9, 123456789, Turning{0.8, Vec3d(3.0, 0.5, 0.0)}, threads, scan);
  return scan;
}

TEST(LidarDeterminism, WideAndBaselineKernelsWriteTheSameBits) {
  bool wide = false, baseline_wide = true;
  const Scan widest = cluttered_scan(LidarSimulator::Kernel::kWidest, 2, &wide);
  const Scan baseline = cluttered_scan(LidarSimulator::Kernel::kBaseline, 1, &baseline_wide);
  EXPECT_FALSE(baseline_wide);
  EXPECT_EQ(wide, __builtin_cpu_supports("avx2") != 0);  // else both ran the baseline kernel
  ASSERT_GT(widest.valid_count(), 10000u);
  EXPECT_EQ(scan_hash(widest), scan_hash(baseline));
  size_t differing = 0;
  for (size_t px = 0; px < widest.points.size(); ++px)
    differing += !same(widest.points[px], baseline.points[px]) || !same(widest.truth[px], baseline.truth[px]);
  EXPECT_EQ(differing, 0u);
}

// the scan's bits as the simulator wrote them before the lane kernels (main at 2cc9368, one 8-lane packet of
// Embree per beam, one pixel at a time in float): any change to the model's operations or their order shows here
TEST(LidarDeterminism, ScanBitsMatchTheRecordedReference) {
  // (recorded with Embree 3.13.5 pinned to avx2; Embree's sse4.2 kernels differ in the last float bits)
  if (RayCaster(scenes::Scene{}).device_config() != "isa=avx2") GTEST_SKIP() << "CPU without AVX2";
  for (auto kernel : {LidarSimulator::Kernel::kWidest, LidarSimulator::Kernel::kBaseline}) {
    const Scan scan = cluttered_scan(kernel, 2);
    EXPECT_EQ(scan_hash(scan), 0x4b297818e533f8a3ull) << std::hex << scan_hash(scan);
    EXPECT_EQ(scan.valid_count(), 69313u);
  }
}

TEST(LidarFields, ReflectivitySignalAmbient) {
  const scenes::Scene scene = scene_of({scenes::make_quad(Vec3d(-50, -50, -1.0), Vec3d(100, 0, 0), Vec3d(0, 100, 0))},
                                       35.0f);
  const Fixture f = simulate_clean(scene, "os1-128", 1024, 10, Iso3d::Identity());
  float previous_signal = 1e30f;
  // along one downward beam, farther columns hit at the same range; compare beams instead: steeper = closer
  for (int i = f.scan.rows - 1; i >= 0; --i) {
    const LidarPoint& p = f.scan.points[static_cast<size_t>(i * f.scan.columns + 100)];
    if (p.range == 0) continue;
    EXPECT_EQ(p.reflectivity, 35);
    EXPECT_GT(p.ambient, 0);
    EXPECT_LT(p.intensity, previous_signal);  // signal ~ rho cos a / R^2 falls as the floor gets farther
    previous_signal = p.intensity;
  }
  // misses above the horizon: no return, sky ambient only
  const LidarPoint& up = f.scan.points[0];
  EXPECT_EQ(up.range, 0u);
  EXPECT_EQ(up.x, 0.0f);
  EXPECT_GT(up.ambient, 0);
  EXPECT_EQ(f.scan.truth[0].object_id, 0u);
}

TEST(LidarCaster, EmptySceneAndNoErrors) {
  const scenes::Scene scene;
  const RayCaster caster(scene);
  EXPECT_EQ(caster.errors(), "");
  EXPECT_NE(caster.device_config().find("isa="), std::string::npos);
  EXPECT_THROW(RayCaster(scene, "neon"), std::invalid_argument);
  LidarConfig config = clean_config("os0-32", 512, 20);
  const LidarSimulator sim(caster, make_intrinsics(config), config, 1);
  Scan scan;
  sim.simulate(0, 0, fixed_pose(Iso3d::Identity()), 4, scan);
  EXPECT_EQ(scan.valid_count(), 0u);
  EXPECT_EQ(scan.points.size(), 32u * 512u);
}

// ---- glass panes (scenes::GlassMaterial) ----

/// Within @p z standard deviations (plus one count) of the binomial mean: @p k successes of @p n at probability @p p.
void expect_binomial(int k, int n, double p, const char* what, double z = 4.5) {
  const double mean = n * p, sd = std::sqrt(n * p * (1.0 - p));
  EXPECT_LE(std::abs(k - mean), z * sd + 1.0) << what << ": " << k << " of " << n << ", expected " << mean;
}

TEST(LidarGlass, ReturnsPassesAndLossesAtTheMaterialsRates) {
  // a glass pane 4 m ahead (x = 4) and a wall behind it (x = 8); within 10 degrees of normal incidence a return
  // from the pane with probability 0.6, else through it with 0.7, else lost; beyond 10 degrees through it with 0.7
  scenes::Scene scene = scene_of({scenes::make_quad(Vec3d(4, -30, -30), Vec3d(0, 60, 0), Vec3d(0, 0, 60)),
                                  scenes::make_quad(Vec3d(8, -60, -60), Vec3d(0, 120, 0), Vec3d(0, 0, 120))});
  scene.objects[0].glass = scenes::GlassMaterial{10.0, 0.6, 0.7};
  const LidarConfig config = clean_config("os1-128", 1024, 10);  // no dropouts: every outcome is the pane's
  const SensorIntrinsics in = make_intrinsics(config);
  const RayCaster caster(scene);
  EXPECT_EQ(caster.glass_count(), 1u);
  const LidarSimulator sim(caster, in, config, 5);
  // per cone (inside, outside): pixels, returns from the pane, passes to the wall, losses
  int n[2] = {0, 0}, returned[2] = {0, 0}, passed[2] = {0, 0}, lost[2] = {0, 0};
  for (int index = 0; index < 4; ++index) {
    Scan scan;
    sim.simulate(index, 0, fixed_pose(Iso3d::Identity()), 2, scan);
    for (int i = 0; i < scan.rows; ++i)
      for (int m = 0; m < scan.columns; ++m) {
        const WorldRay ray = design_ray(in, Iso3d::Identity(), m, i);
        if (ray.direction.x() <= 0.1) continue;  // not towards the pane
        const double t_pane = (4.0 - ray.origin.x()) / ray.direction.x(), t_wall = (8.0 - ray.origin.x()) / ray.direction.x();
        const Vec3d on_pane = ray.origin + t_pane * ray.direction, on_wall = ray.origin + t_wall * ray.direction;
        if (on_pane.tail<2>().cwiseAbs().maxCoeff() > 29.0 || on_wall.tail<2>().cwiseAbs().maxCoeff() > 59.0) continue;
        const double angle = std::acos(ray.direction.x() / ray.direction.norm()) * 180.0 / kPi;
        if (std::abs(angle - 10.0) < 0.05) continue;  // on the cone's edge round-off decides
        const int c = angle < 10.0 ? 0 : 1;
        const size_t px = static_cast<size_t>(i * scan.columns + m);
        const LidarPoint& p = scan.points[px];
        const PointTruth& t = scan.truth[px];
        ++n[c];
        if (p.range == 0) {
          // lost: the pane's hit stands in the truth, no return
          ++lost[c];
          EXPECT_EQ(t.object_id, 1u);
          EXPECT_NEAR(t.range, expected_mm(in, t_pane) / 1000.0, 1e-3);
        } else if (t.object_id == 1) {
          ++returned[c];
          EXPECT_NEAR(p.range, expected_mm(in, t_pane), 1.0);
        } else {
          ++passed[c];
          EXPECT_EQ(t.object_id, 2u);
          EXPECT_NEAR(p.range, expected_mm(in, t_wall), 1.0);
        }
      }
  }
  std::printf("glass: within the cone %d pixels (%d returned, %d passed, %d lost), beyond it %d (%d, %d, %d)\n", n[0],
              returned[0], passed[0], lost[0], n[1], returned[1], passed[1], lost[1]);
  ASSERT_GT(n[0], 5000);
  ASSERT_GT(n[1], 100000);
  expect_binomial(returned[0], n[0], 0.6, "returns within the cone");
  expect_binomial(passed[0], n[0], 0.4 * 0.7, "passes within the cone");
  expect_binomial(lost[0], n[0], 0.4 * 0.3, "losses within the cone");
  EXPECT_EQ(returned[1], 0);
  expect_binomial(passed[1], n[1], 0.7, "passes beyond the cone");
  expect_binomial(lost[1], n[1], 0.3, "losses beyond the cone");
}

/// A hallway with doors, pillars and openings, and glass panes in 60 % of its wall cells.
const scenes::Scene& glass_hallway() {
  static const scenes::Scene scene = [] {
    scenes::HallwayConfig c;
    c.feature_density = 0.1;
    c.glass = scenes::GlassConfig{};
    c.glass->fraction = 0.6;
    c.glass->specular_angle = 5.0;
    return scenes::make_hallway(c, 3);
  }();
  return scene;
}

/// One noisy scan (noise and dropouts on) from inside glass_hallway(), on @p threads threads.
Scan glass_hallway_scan(LidarSimulator::Kernel kernel, int threads) {
  static const RayCaster caster(glass_hallway());
  LidarConfig config;
  config.model = "os0-32";
  const LidarSimulator sim(caster, make_intrinsics(config), config, 11, kernel);
  Scan scan;
  sim.simulate(4, 0, fixed_pose(sensor_pose(Vec3d(20.0, 0.3, 1.0), 0.2)), threads, scan);
  return scan;
}

TEST(LidarGlass, OneAndTwoThreadsAndBothKernelsWriteTheSameBits) {
  const Scan one = glass_hallway_scan(LidarSimulator::Kernel::kWidest, 1);
  const Scan two = glass_hallway_scan(LidarSimulator::Kernel::kWidest, 2);
  const Scan baseline = glass_hallway_scan(LidarSimulator::Kernel::kBaseline, 2);
  ASSERT_GT(one.valid_count(), 5000u);
  size_t differing = 0;
  for (size_t px = 0; px < one.points.size(); ++px) {
    differing += !same(one.points[px], two.points[px]) || !same(one.truth[px], two.truth[px]);
    differing += !same(one.points[px], baseline.points[px]) || !same(one.truth[px], baseline.truth[px]);
  }
  EXPECT_EQ(differing, 0u);
  EXPECT_EQ(scan_hash(one), scan_hash(two));
  // the scan met the glass: beams kept by panes (returned or lost), and beams through them into the rooms behind
  const auto& objects = glass_hallway().objects;
  size_t on_panes = 0, in_rooms = 0;
  for (const PointTruth& t : one.truth) {
    if (t.object_id == 0) continue;
    const std::string& name = objects[t.object_id - 1].name;
    on_panes += objects[t.object_id - 1].glass.has_value();
    in_rooms += name.rfind("glass_room_", 0) == 0;
  }
  EXPECT_GT(on_panes, 100u);
  EXPECT_GT(in_rooms, 100u);
}

TEST(LidarGlass, TheFootprintWithGlassIsAnError) {
  scenes::Scene scene = scene_of({scenes::make_quad(Vec3d(4, -30, -30), Vec3d(0, 60, 0), Vec3d(0, 0, 60))});
  scene.objects[0].glass = scenes::GlassMaterial{};
  const RayCaster caster(scene);
  LidarConfig config = clean_config("os1-128", 1024, 10);
  config.footprint = FootprintConfig{};
  EXPECT_THROW(LidarSimulator(caster, make_intrinsics(config), config, 1), std::invalid_argument);
}

}  // namespace
}  // namespace kf::sim
