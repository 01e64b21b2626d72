// What kfsim render reads: a dataset's scans put at their ground-truth poses (NaN, zero and near returns
// dropped), a run's estimate aligned to ground truth as the 4-DoF ATE does, keyframes from scans.csv, a keyframe
// map from PCD viewpoints; and bad folders fail naming the file, leaving no image behind.
#include <gtest/gtest.h>

#include "../kfsim_runner.hpp"
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "kf/core/metrics.hpp"
#include "kf/reports/map_source.hpp"
#include "kf/reports/render.hpp"

namespace fs = std::filesystem;
using namespace kf;
using namespace kf::reports;

namespace {

using kf::test::read_json;
using kf::test::read_text;
using Result = kf::test::KfsimResult;
using kf::test::kfsim;

Iso3d pose(double x, double y, double z, double yaw_deg) {
  Iso3d T = Iso3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Vec3d::UnitZ()).toRotationMatrix();
  T.translation() = Vec3d(x, y, z);
  return T;
}

// an organised 3 x 2 scan: two returns, a zero (no return, staggered layout), a NaN, one too near, one more
void write_scan(const fs::path& file, const Iso3d* viewpoint = nullptr) {
  pcl::PointCloud<pcl::PointXYZ> c;
  c.width = 3;
  c.height = 2;
  c.is_dense = false;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  c.points = {{1, 0, 0}, {0, 0, 0}, {nan, nan, nan}, {0.1f, 0, 0}, {0, 2, 0}, {0, 0, 3}};
  if (viewpoint != nullptr) {
    c.sensor_origin_ = Eigen::Vector4f(0, 0, 0, 0);
    c.sensor_origin_.head<3>() = viewpoint->translation().cast<float>();
    c.sensor_orientation_ = Eigen::Quaternionf(viewpoint->linear().cast<float>());
  }
  ASSERT_EQ(pcl::io::savePCDFileBinary(file.string(), c), 0);
}

const std::vector<Vec3d> kScanReturns = {{1, 0, 0}, {0, 2, 0}, {0, 0, 3}};  // what survives min_range 0.3

class MapSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("map_source_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "ds/scans");
    for (int i = 0; i < 4; ++i) poses_.push_back({1000000000LL + i * 100000000LL, pose(i, 0, 1, 30.0 * i)});
    ASSERT_TRUE(write_tum_file((dir_ / "ds/poses_tum.txt").string(), poses_));
    for (int i = 0; i < 4; ++i) write_scan(dir_ / "ds/scans" / ("00000" + std::to_string(i) + ".pcd"));
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
  std::vector<StampedPose> poses_;
};

void expect_points(std::vector<Vec3d> got, std::vector<Vec3d> want) {
  auto less = [](const Vec3d& a, const Vec3d& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  };
  std::sort(got.begin(), got.end(), less);
  std::sort(want.begin(), want.end(), less);
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_LT((got[i] - want[i]).norm(), 1e-5) << i;
}

}  // namespace

TEST_F(MapSourceTest, DatasetPutsEveryKthScanAtItsPose) {
  MapSourceOptions o;
  o.max_keyframes = 2;  // 4 scans -> every 2nd: scans 0 and 2
  o.voxel_size_m = 0.0;
  const MapSource s = load_map_source(dir_ / "ds", o);
  EXPECT_EQ(s.kind, "dataset");
  EXPECT_EQ(s.scans_total, 4);
  EXPECT_EQ(s.scans_used, 2);
  std::vector<Vec3d> want;
  for (int i : {0, 2})
    for (const Vec3d& p : kScanReturns) want.push_back(poses_[static_cast<std::size_t>(i)].T * p);
  expect_points(s.input.points_world, want);
  ASSERT_EQ(s.input.keyframes_T_world_sensor.size(), 2u);
  EXPECT_TRUE(s.input.keyframes_T_world_sensor[1].isApprox(poses_[2].T, 1e-6));
  ASSERT_EQ(s.input.ground_truth.size(), 4u);
  EXPECT_TRUE(s.input.ground_truth[3].isApprox(Vec3d(3, 0, 1)));
  EXPECT_TRUE(s.input.estimate.empty());

  // every = 3: scans 0 and 3; a coarse voxel merges the points of each scan
  o.every = 3;
  EXPECT_EQ(load_map_source(dir_ / "ds", o).input.keyframes_T_world_sensor[1].translation(), Vec3d(3, 0, 1));
}

TEST_F(MapSourceTest, TumStampsAreExactAndBadLinesAreNamed) {
  const std::vector<StampedPose> back = read_tum(dir_ / "ds/poses_tum.txt");
  ASSERT_EQ(back.size(), 4u);
  EXPECT_EQ(back[3].t, 1300000000LL);
  EXPECT_TRUE(back[2].T.isApprox(poses_[2].T, 1e-9));
  std::ofstream(dir_ / "bad.txt") << "# comment\n1.5 0 0 0 0 0 0 1\n2.0 0 0 zero 0 0 0 1\n";
  try {
    read_tum(dir_ / "bad.txt");
    FAIL();
  } catch (const MapSourceError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.txt: line 3"), std::string::npos) << e.what();
  }
  std::ofstream(dir_ / "back.txt") << "2.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n";
  EXPECT_THROW(read_tum(dir_ / "back.txt"), MapSourceError);
}

TEST_F(MapSourceTest, RunEstimateIsAlignedAndItsKeyframesAndMapFollow) {
  // the estimate lives in a frame turned by 40 deg and shifted; ground truth curves so yaw is observable
  fs::create_directories(dir_ / "run/keyframes");
  const Iso3d T_gt_est = pose(5, -3, 0, 40);
  std::vector<StampedPose> gt, est;
  for (int i = 0; i < 20; ++i) {
    const double a = 0.1 * i;
    gt.push_back({i * 100000000LL, pose(10 * std::sin(a), 10 * (1 - std::cos(a)), 0.5, a * 180 / M_PI)});
    est.push_back({gt.back().t, T_gt_est.inverse() * gt.back().T});
  }
  ASSERT_TRUE(write_tum_file((dir_ / "run/groundtruth_tum.txt").string(), gt));
  ASSERT_TRUE(write_tum_file((dir_ / "run/estimate_tum.txt").string(), est));
  std::ofstream(dir_ / "run/scans.csv") << "index,stamp_ns,keyframe_added,message\n0,0,1,\n1,100000000,0,\n"
                                        << "2,200000000,1,x;y\n";
  write_scan(dir_ / "run/keyframes/000002.pcd", &est[2].T);  // sensor-frame cloud, estimated pose as viewpoint

  MapSourceOptions o;
  o.voxel_size_m = 0.0;
  const MapSource s = load_map_source(dir_ / "run", o);
  EXPECT_EQ(s.kind, "run");
  ASSERT_EQ(s.input.estimate.size(), 20u);
  for (std::size_t i = 0; i < 20; ++i) EXPECT_LT((s.input.estimate[i] - gt[i].T.translation()).norm(), 1e-6) << i;
  ASSERT_EQ(s.input.keyframes_T_world_sensor.size(), 2u);
  EXPECT_TRUE(s.input.keyframes_T_world_sensor[1].isApprox(gt[2].T, 1e-6));
  // keyframe clouds are drawn as they are (no range filter: they may be in the world frame)
  std::vector<Vec3d> want = {gt[2].T * Vec3d(0.1, 0, 0)};
  for (const Vec3d& p : kScanReturns) want.push_back(gt[2].T * p);
  expect_points(s.input.points_world, want);

  // without alignment the estimate stays in its own frame
  o.align = "none";
  EXPECT_GT((load_map_source(dir_ / "run", o).input.estimate[5] - gt[5].T.translation()).norm(), 1.0);

  // a run without scans.csv or keyframes/ still renders its trajectories
  fs::remove(dir_ / "run/scans.csv");
  fs::remove_all(dir_ / "run/keyframes");
  const MapSource bare = load_map_source(dir_ / "run");
  EXPECT_TRUE(bare.input.points_world.empty());
  EXPECT_TRUE(bare.input.keyframes_T_world_sensor.empty());
  EXPECT_EQ(bare.input.ground_truth.size(), 20u);
}

TEST_F(MapSourceTest, BadFoldersAreNamed) {
  EXPECT_THROW(load_map_source(dir_ / "missing"), MapSourceError);
  fs::create_directories(dir_ / "neither");
  EXPECT_THROW(load_map_source(dir_ / "neither"), MapSourceError);
  fs::remove(dir_ / "ds/scans/000003.pcd");
  try {
    load_map_source(dir_ / "ds");
    FAIL();
  } catch (const MapSourceError& e) {
    EXPECT_NE(std::string(e.what()).find("poses_tum.txt has 4 poses but scans/ holds 3"), std::string::npos)
        << e.what();
  }
}

TEST_F(MapSourceTest, KfsimRenderWritesAPngOrFailsWithExitTwoAndNoFile) {
  Result r = kfsim("render " + path("ds") + " --out " + path("map.png") + " --size 320x240 --voxel 0");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("map of 4 of 4 scans"), std::string::npos) << r.output;
  const Image img = read_png(dir_ / "map.png");
  EXPECT_EQ(img.width, 320);
  EXPECT_EQ(img.height, 240);
  // the same input gives the same bytes, replaced only with --force
  r = kfsim("render " + path("ds") + " --out " + path("map.png") + " --size 320x240 --voxel 0");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--force"), std::string::npos) << r.output;
  std::ifstream a(dir_ / "map.png", std::ios::binary);
  const std::string first((std::istreambuf_iterator<char>(a)), {});
  r = kfsim("render " + path("ds") + " --out " + path("map.png") + " --size 320x240 --voxel 0 --force");
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream b(dir_ / "map.png", std::ios::binary);
  EXPECT_EQ(first, std::string((std::istreambuf_iterator<char>(b)), {}));

  // bad input: exit 2, the path named, no image and no staging left
  const std::pair<std::string, std::string> bad[] = {
      {"render " + path("nowhere") + " --out " + path("x.png"), "nowhere: not a folder"},
      {"render " + path("ds") + " --out " + path("x.png") + " --size 10x10", "--size '10x10'"},
      {"render " + path("ds") + " --out " + path("x.png") + " --view side", "--view"},
  };
  for (const auto& [args, message] : bad) {
    r = kfsim(args);
    EXPECT_EQ(r.code, 2) << args;
    EXPECT_NE(r.output.find(message), std::string::npos) << r.output;
  }
  // not PCD, and PCD cut short (PCL's reader would crash on the first)
  std::ofstream(dir_ / "ds/scans/000002.pcd") << "not a pcd";
  r = kfsim("render " + path("ds") + " --out " + path("x.png") + " --every 1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("000002.pcd: not a readable PCD"), std::string::npos) << r.output;
  const fs::path cut = dir_ / "ds/scans/000001.pcd";
  fs::resize_file(cut, fs::file_size(cut) - 10);
  fs::copy_file(dir_ / "ds/scans/000000.pcd", dir_ / "ds/scans/000002.pcd", fs::copy_options::overwrite_existing);
  r = kfsim("render " + path("ds") + " --out " + path("x.png") + " --every 1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("000001.pcd: not a readable PCD file (truncated"), std::string::npos) << r.output;
  // a file kfsim did not write is never replaced
  std::ofstream(dir_ / "mine.png") << "precious";
  r = kfsim("render " + path("ds") + " --out " + path("mine.png") + " --force --every 3");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("mine.png"), std::string::npos) << r.output;
  for (const auto& e : fs::directory_iterator(dir_)) {
    EXPECT_NE(e.path().filename(), "x.png");
    EXPECT_EQ(e.path().filename().string().find(".partial-"), std::string::npos) << e.path();
  }
}
