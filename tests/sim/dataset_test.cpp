// The dataset writer: scans and truth in both cloud layouts (Ouster's destaggered NaN and staggered zero), the
// noiseless hit points in truth/, Ouster-style metadata with every section Ouster's SDK requires, and scene.json's
// degenerate axis.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>

#include "kf/io/scan_folder.hpp"
#include "kf/sim/dataset.hpp"

namespace fs = std::filesystem;
using namespace kf;
using namespace kf::sim;

namespace {

/// A binary PCD read back by a second, independent parser: field name -> values as double, per point.
struct Pcd {
  int width = 0, height = 0;
  std::map<std::string, std::vector<double>> fields;
};

Pcd read_pcd(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  Pcd pcd;
  std::vector<std::string> names, types;
  std::vector<int> sizes;
  for (std::string line; std::getline(in, line);) {
    std::istringstream s(line);
    std::string key;
    s >> key;
    if (key == "FIELDS") for (std::string v; s >> v;) names.push_back(v);
    if (key == "SIZE") for (int v; s >> v;) sizes.push_back(v);
    if (key == "TYPE") for (std::string v; s >> v;) types.push_back(v);
    if (key == "WIDTH") s >> pcd.width;
    if (key == "HEIGHT") s >> pcd.height;
    if (key == "DATA") {
      std::string kind;
      s >> kind;
      EXPECT_EQ(kind, "binary");
      break;
    }
  }
  const std::size_t n = static_cast<std::size_t>(pcd.width) * static_cast<std::size_t>(pcd.height);
  int step = 0;
  for (int sz : sizes) step += sz;
  std::vector<char> data(n * static_cast<std::size_t>(step));
  in.read(data.data(), static_cast<std::streamsize>(data.size()));
  EXPECT_EQ(static_cast<std::size_t>(in.gcount()), data.size()) << file;
  for (std::size_t f = 0, offset = 0; f < names.size(); offset += static_cast<std::size_t>(sizes[f]), ++f) {
    std::vector<double>& out = pcd.fields[names[f]];
    for (std::size_t k = 0; k < n; ++k) {
      const char* p = data.data() + k * static_cast<std::size_t>(step) + offset;
      if (types[f] == "F") {
        float v;
        std::memcpy(&v, p, 4);
        out.push_back(v);
      } else if (sizes[f] == 2) {
        std::uint16_t v;
        std::memcpy(&v, p, 2);
        out.push_back(v);
      } else {
        std::uint32_t v;
        std::memcpy(&v, p, 4);
        out.push_back(v);
      }
    }
  }
  return pcd;
}

nlohmann::json read_json(const fs::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

/// A synthetic OS0-32 512x10 scan with known values: every 7th pixel without return, every 11th a miss.
struct Fixture {
  Scenario scenario;
  SensorIntrinsics in;
  Scan scan;
  std::vector<ImuSample> imu;
  std::vector<StampedPose> base;
  VehicleStatus status;
  Iso3d T = Iso3d::Identity();
  scenes::Scene scene;  // empty unless a test sets it

  explicit Fixture(const std::string& layout) {
    scenario.lidar.model = "os0-32";
    scenario.lidar.columns = 512;
    scenario.lidar.rate_hz = 10;
    scenario.lidar.cloud_layout = layout;
    in = make_intrinsics(scenario.lidar);
    scan.rows = in.rows();
    scan.columns = in.columns;
    const int n = scan.rows * scan.columns;
    for (int k = 0; k < n; ++k) {
      const int i = k / scan.columns, m = k % scan.columns;
      LidarPoint p;
      p.range = k % 7 == 0 ? 0u : static_cast<std::uint32_t>(k + 1);
      if (p.range) p.x = static_cast<float>(k), p.y = -static_cast<float>(k), p.z = 0.5f;
      p.t = static_cast<std::uint32_t>(column_time_ns(in, m));
      p.ring = static_cast<std::uint16_t>(i);
      scan.points.push_back(p);
      PointTruth g;
      if (k % 11 != 0) g.range = 2.0f + 0.001f * static_cast<float>(m), g.object_id = 1;
      g.primitive_id = static_cast<std::uint32_t>(k);
      scan.truth.push_back(g);
    }
    scan.T_world_sensor.assign(static_cast<std::size_t>(scan.columns), Iso3d::Identity());
  }

  fs::path write(const fs::path& dir) {
    DatasetWriter writer(dir, false, scenario, in, scene);
    writer.write(SimulationStep{scan, T, imu, base, status, 1});
    SimulationSummary summary;
    summary.scans = 1;
    writer.commit(summary);
    return dir;
  }
};

class DatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("dataset_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

/// Spread of the azimuths of one output column's truth points across rows [rad], worst over all columns.
double worst_column_azimuth_spread(const Pcd& truth) {
  double worst = 0.0;
  for (int c = 0; c < truth.width; ++c) {
    double lo = 1e9, hi = -1e9;
    for (int i = 0; i < truth.height; ++i) {
      const std::size_t k = static_cast<std::size_t>(i * truth.width + c);
      const double x = truth.fields.at("x")[k], y = truth.fields.at("y")[k];
      if (std::isnan(x) || (x == 0 && y == 0)) continue;
      // azimuth relative to the column's first valid point, unwrapped
      double a = std::atan2(y, x);
      if (lo < 1e8) a = lo + std::remainder(a - lo, 2 * std::numbers::pi);
      lo = std::min(lo, a), hi = std::max(hi, a);
    }
    worst = std::max(worst, hi - lo);
  }
  return worst;
}

}  // namespace

TEST(PixelShift, IsOustersRoundedAzimuthInColumns) {
  LidarConfig c;
  c.model = "os1-128";
  c.columns = 1024;
  c.rate_hz = 10;
  const std::vector<int> shift = pixel_shift_by_row(make_intrinsics(c));
  ASSERT_EQ(shift.size(), 128u);
  // azimuth offsets +4.2, +1.4, -1.4, -4.2 deg at 1024 columns: round(az * 1024 / 360)
  EXPECT_EQ(shift[0], 12);
  EXPECT_EQ(shift[1], 4);
  EXPECT_EQ(shift[2], -4);
  EXPECT_EQ(shift[3], -12);
  EXPECT_EQ(shift[127], -12);
}

TEST_F(DatasetTest, DestaggeredNanLayoutAlignsColumnsAndMarksNoReturnWithNan) {
  Fixture f("destaggered_nan");
  const fs::path ds = f.write(dir_ / "ds");
  const Pcd scan = read_pcd(ds / "scans/000000.pcd");
  const Pcd truth = read_pcd(ds / "truth/000000.pcd");
  ASSERT_EQ(scan.width, 512);
  ASSERT_EQ(scan.height, 32);
  const std::vector<int> shift = pixel_shift_by_row(f.in);
  const int W = scan.width;
  for (int i = 0; i < scan.height; ++i)
    for (int c = 0; c < W; ++c) {
      const std::size_t k = static_cast<std::size_t>(i * W + c);
      const int m = ((c - shift[static_cast<size_t>(i)]) % W + W) % W;
      const LidarPoint& q = f.scan.points[static_cast<std::size_t>(i * W + m)];
      ASSERT_EQ(scan.fields.at("range")[k], q.range) << i << " " << c;
      ASSERT_EQ(scan.fields.at("t")[k], q.t);
      ASSERT_EQ(scan.fields.at("ring")[k], i);
      if (q.range == 0) {
        ASSERT_TRUE(std::isnan(scan.fields.at("x")[k]) && std::isnan(scan.fields.at("z")[k]));
      } else {
        ASSERT_EQ(scan.fields.at("x")[k], q.x);
      }
      ASSERT_EQ(truth.fields.at("primitive_id")[k], i * W + m);
    }
  // OS0-32 beams look 2.6 to 4.5 deg to the side (3.8 columns at 512): destaggered, each column looks along one
  // azimuth to within a column (0.7 deg)
  EXPECT_LT(worst_column_azimuth_spread(truth), 2 * std::numbers::pi / W);

  const auto meta = read_json(ds / "metadata.json");
  EXPECT_EQ(meta["kfsim"]["cloud_layout"], "destaggered_nan");
  EXPECT_EQ(meta["lidar_data_format"]["pixel_shift_by_row"].get<std::vector<int>>(), shift);
}

TEST_F(DatasetTest, StaggeredZeroLayoutIsMeasurementOrderWithZeros) {
  Fixture f("staggered_zero");
  const fs::path ds = f.write(dir_ / "ds");
  const Pcd scan = read_pcd(ds / "scans/000000.pcd");
  const Pcd truth = read_pcd(ds / "truth/000000.pcd");
  for (std::size_t k = 0; k < f.scan.points.size(); ++k) {
    const LidarPoint& q = f.scan.points[k];
    ASSERT_EQ(scan.fields.at("range")[k], q.range);
    ASSERT_EQ(scan.fields.at("x")[k], q.x);  // zero for no return
    ASSERT_EQ(scan.fields.at("y")[k], q.y);
    ASSERT_EQ(truth.fields.at("primitive_id")[k], k);
  }
  // staggered, one column spans the beams' azimuth offsets (about 1.9 deg for OS0-32)
  EXPECT_GT(worst_column_azimuth_spread(truth), 1.5 * std::numbers::pi / 180.0);
  EXPECT_EQ(read_json(ds / "metadata.json")["kfsim"]["cloud_layout"], "staggered_zero");
}

TEST_F(DatasetTest, TruthHoldsTheNoiselessHitPointInTheSensorFrame) {
  Fixture f("staggered_zero");
  const fs::path ds = f.write(dir_ / "ds");
  const Pcd truth = read_pcd(ds / "truth/000000.pcd");
  ASSERT_EQ(truth.fields.count("x") + truth.fields.count("y") + truth.fields.count("z"), 3u);
  const int W = truth.width;
  for (std::size_t k = 0; k < f.scan.truth.size(); ++k) {
    const PointTruth& g = f.scan.truth[k];
    const Vec3d p(truth.fields.at("x")[k], truth.fields.at("y")[k], truth.fields.at("z")[k]);
    if (g.range == 0) {
      ASSERT_EQ(p.norm(), 0.0);
      continue;
    }
    // o + (range - n) d in the lidar frame, moved into the sensor frame
    const BeamRay ray = beam_ray(f.in, static_cast<int>(k) % W, static_cast<int>(k) / W);
    const Vec3d expected =
        f.in.T_sensor_lidar * (ray.origin + (g.range - f.in.beam_origin_offset) * ray.direction);
    ASSERT_LT((p - expected).norm(), 1e-5) << k;
  }
}

TEST_F(DatasetTest, SceneJsonHasTheDegenerateAxisAndABendsCircle) {
  // none, straight (the axis alone, as before bends), bent (the axis where the bend starts, radius and centre),
  // cornered (the axis where the first leg starts, the centre line and the turns' radius)
  Fixture f("destaggered_nan");
  EXPECT_FALSE(read_json(f.write(dir_ / "none") / "scene.json").contains("degenerate_axis"));
  f.scene.degenerate_axis = scenes::DegenerateAxis{};
  const auto straight = read_json(f.write(dir_ / "straight") / "scene.json");
  EXPECT_EQ(straight["degenerate_axis"], nlohmann::json::parse("[1.0, 0.0, 0.0]"));
  EXPECT_FALSE(straight.contains("degenerate_bend"));
  f.scene.degenerate_axis = scenes::DegenerateAxis{Vec3d::UnitX(), 40.0, Vec2d(0.0, 40.0)};
  const auto bent = read_json(f.write(dir_ / "bent") / "scene.json");
  EXPECT_EQ(bent["degenerate_axis"], nlohmann::json::parse("[1.0, 0.0, 0.0]"));
  EXPECT_EQ(bent["degenerate_bend"], nlohmann::json::parse(R"({"radius_m": 40.0, "centre": [0.0, 40.0]})"));
  EXPECT_FALSE(bent.contains("degenerate_corners"));
  scenes::DegenerateAxis corners;
  corners.centre_line = {Vec2d(0.0, 0.0), Vec2d(20.0, 0.0), Vec2d(20.0, 20.0)};
  corners.turn_radius = 1.5;
  f.scene.degenerate_axis = corners;
  const nlohmann::json cornered = read_json(f.write(dir_ / "corners") / "scene.json");
  EXPECT_EQ(cornered["degenerate_axis"], nlohmann::json::parse("[1.0, 0.0, 0.0]"));
  EXPECT_FALSE(cornered.contains("degenerate_bend"));
  EXPECT_EQ(cornered["degenerate_corners"],
            nlohmann::json::parse(R"({"centre_line": [[0.0, 0.0], [20.0, 0.0], [20.0, 20.0]], "turn_radius_m": 1.5})"));
}

TEST_F(DatasetTest, SceneJsonHasEachGlassPanesMaterial) {
  // a glass pane's object carries its material; any other object has no "glass" key, as before glass
  Fixture f("destaggered_nan");
  f.scene.objects.resize(2);
  f.scene.objects[0].name = "wall";
  f.scene.objects[1].name = "glass_0";
  f.scene.objects[1].glass = scenes::GlassMaterial{3.0, 0.9, 0.75};
  const nlohmann::json scene = read_json(f.write(dir_ / "glass") / "scene.json");
  EXPECT_FALSE(scene["objects"][0].contains("glass"));
  EXPECT_EQ(scene["objects"][1]["glass"],
            nlohmann::json::parse(R"({"specular_angle_deg": 3.0, "specular_return": 0.9, "transmission": 0.75})"));
}

TEST_F(DatasetTest, MetadataHasEverySectionOustersSdkRequires) {
  Fixture f("destaggered_nan");
  const fs::path ds = f.write(dir_ / "ds");
  const auto meta = read_json(ds / "metadata.json");
  for (const char* section : {"sensor_info", "beam_intrinsics", "lidar_intrinsics", "lidar_data_format",
                              "config_params", "imu_intrinsics", "calibration_status"})
    EXPECT_TRUE(meta.contains(section)) << section;
  // as a sensor writes them: the serial number a string (Ouster's SDK logs a number), the initialization id a number
  EXPECT_TRUE(meta["sensor_info"]["prod_sn"].is_string()) << meta["sensor_info"]["prod_sn"];
  EXPECT_TRUE(meta["sensor_info"]["initialization_id"].is_number());
  // imu.csv is in the base frame: imu_to_sensor_transform = T_sensor_base, row-major, translation in mm
  const Iso3d T_sensor_base = f.scenario.vehicle.T_base_sensor().inverse();
  const auto m = meta["imu_intrinsics"]["imu_to_sensor_transform"].get<std::vector<double>>();
  ASSERT_EQ(m.size(), 16u);
  for (int r = 0; r < 3; ++r) {
    EXPECT_NEAR(m[static_cast<size_t>(4 * r + 3)], 1000.0 * T_sensor_base.translation()[r], 1e-9);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(m[static_cast<size_t>(4 * r + c)], T_sensor_base.linear()(r, c), 1e-12);
  }
  EXPECT_EQ(m[15], 1.0);
  EXPECT_EQ(meta["lidar_data_format"]["columns_per_frame"], 512);
  EXPECT_EQ(meta["lidar_data_format"]["pixels_per_column"], 32);
}

TEST(OusterMetadata, RecordsTheRangeModelOnlyWhereGiven) {
  // no lidar.range_model: neither key (metadata.json as before the option)
  LidarConfig c;
  const nlohmann::json plain = ouster_metadata(make_intrinsics(c), Iso3d::Identity(), c.cloud_layout);
  EXPECT_FALSE(plain["config_params"].contains("min_range_threshold_cm"));
  EXPECT_FALSE(plain["kfsim"].contains("range_model"));
  // the datasheet model: Ouster's key (what ouster-sdk reads as $.config_params.min_range_threshold_cm) and ours
  c.range_model = RangeModelConfig{.model = "datasheet", .min_range_threshold_cm = 30, .ambient_klx = 20.0};
  const nlohmann::json j = ouster_metadata(make_intrinsics(c), Iso3d::Identity(), c.cloud_layout);
  EXPECT_EQ(j["config_params"]["min_range_threshold_cm"], 30);
  EXPECT_EQ(j["kfsim"]["range_model"], "datasheet");
  EXPECT_EQ(j["kfsim"]["ambient_klx"], 20.0);
  EXPECT_EQ(j["kfsim"]["min_range_m"], 0.3);
}

TEST_F(DatasetTest, DualReturnsAddTheSecondReturnsFieldsTheProfileAndFormatTwo) {
  // lidar.footprint with dual returns: the second return's fields after the first's, ouster-sdk's dual profile
  Fixture f("destaggered_nan");
  f.scenario.lidar.footprint = FootprintConfig{};
  f.in = make_intrinsics(f.scenario.lidar);
  f.scan.points2 = f.scan.points;
  f.scan.truth2 = f.scan.truth;
  for (std::size_t k = 0; k < f.scan.points2.size(); ++k) {
    LidarPoint& q = f.scan.points2[k];
    q.range = k % 3 == 0 ? static_cast<std::uint32_t>(k + 20000) : 0u;
    q.x = q.range ? 2.0f * static_cast<float>(k) : 0.0f;
    q.intensity = 3.0f, q.reflectivity = 7;
    f.scan.truth2[k].range = q.range ? 20.0f : 0.0f;
    f.scan.truth2[k].object_id = q.range ? 2u : 0u;
  }
  const fs::path ds = f.write(dir_ / "ds");
  const Pcd scan = read_pcd(ds / "scans/000000.pcd");
  const Pcd truth = read_pcd(ds / "truth/000000.pcd");
  const std::vector<int> shift = pixel_shift_by_row(f.in);
  const int W = scan.width;
  for (int i = 0; i < scan.height; ++i)
    for (int c = 0; c < W; ++c) {
      const std::size_t k = static_cast<std::size_t>(i * W + c);
      const auto m = static_cast<std::size_t>(i * W + ((c - shift[static_cast<size_t>(i)]) % W + W) % W);
      ASSERT_EQ(scan.fields.at("range")[k], f.scan.points[m].range);
      ASSERT_EQ(scan.fields.at("range2")[k], f.scan.points2[m].range);
      ASSERT_EQ(scan.fields.at("reflectivity2")[k], f.scan.points2[m].reflectivity);
      ASSERT_EQ(scan.fields.at("intensity2")[k], 3.0);
      if (f.scan.points2[m].range == 0) {
        ASSERT_TRUE(std::isnan(scan.fields.at("x2")[k]));
      } else {
        ASSERT_EQ(scan.fields.at("x2")[k], f.scan.points2[m].x);
      }
      ASSERT_EQ(truth.fields.at("range_true2")[k], f.scan.truth2[m].range);
      ASSERT_EQ(truth.fields.at("object_id2")[k], f.scan.truth2[m].object_id);
    }
  // the first return's x y z are what a reader of x y z sees (kfsim's own reader, through PCL)
  std::size_t first = 0;
  for (const LidarPoint& q : f.scan.points) first += q.range != 0;
  EXPECT_EQ(io::read_pcd_points(ds / "scans/000000.pcd").size(), first);
  const auto meta = read_json(ds / "metadata.json");
  EXPECT_EQ(meta["config_params"]["udp_profile_lidar"], "RNG19_RFL8_SIG16_NIR16_DUAL");
  EXPECT_EQ(meta["lidar_data_format"]["udp_profile_lidar"], "RNG19_RFL8_SIG16_NIR16_DUAL");
  EXPECT_EQ(meta["config_params"]["return_order"], "STRONGEST_TO_WEAKEST");
  EXPECT_EQ(meta["kfsim"]["footprint"]["sub_rays"], 7);
  EXPECT_NEAR(meta["kfsim"]["footprint"]["beam_divergence_fwhm_deg"].get<double>(), 0.35, 1e-12);  // the OS0's
  EXPECT_EQ(read_json(ds / "manifest.json")["format"], "kfsim-dataset-2");
}

TEST(OusterMetadata, RecordsTheFootprintAndTheDualProfileOnlyWhereGiven) {
  // no lidar.footprint: the LEGACY profile and no footprint key, as before the option
  LidarConfig c;
  const nlohmann::json plain = ouster_metadata(make_intrinsics(c), Iso3d::Identity(), c.cloud_layout);
  EXPECT_EQ(plain["config_params"]["udp_profile_lidar"], "LEGACY");
  EXPECT_FALSE(plain["config_params"].contains("return_order"));
  EXPECT_FALSE(plain["kfsim"].contains("footprint"));
  // a footprint with one return: the profile stays LEGACY (one return per pixel)
  c.footprint = FootprintConfig{.dual_returns = false};
  const nlohmann::json single = ouster_metadata(make_intrinsics(c), Iso3d::Identity(), c.cloud_layout);
  EXPECT_EQ(single["lidar_data_format"]["udp_profile_lidar"], "LEGACY");
  EXPECT_EQ(single["kfsim"]["footprint"]["dual_returns"], false);
  EXPECT_NEAR(single["kfsim"]["footprint"]["beam_divergence_fwhm_deg"].get<double>(), 0.18, 1e-12);  // the OS1's
}
