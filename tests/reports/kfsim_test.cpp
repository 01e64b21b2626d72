// The kfsim program end to end: datasets are complete, deterministic for any thread count, readable by PCL, and
// bad input gives a clear message, a non-zero exit and no dataset-looking output.
#include <gtest/gtest.h>
#include <pcl/PCLPointCloud2.h>
#include <pcl/io/pcd_io.h>

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace fs = std::filesystem;

namespace {

struct Result {
  int code = 0;
  std::string output;  // stdout and stderr together
};

/// Runs kfsim with @p args, capturing its output.
Result kfsim(const std::string& args) {
  const fs::path log = fs::temp_directory_path() / ("kfsim_test_" + std::to_string(::getpid()) + ".log");
  const std::string cmd = std::string(KF_KFSIM) + " " + args + " > " + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  fs::remove(log);
  return {WEXITSTATUS(status), text.str()};
}

nlohmann::json read_json(const fs::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

/// A per-test scratch folder holding a small, fast scenario.
class KfsimTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("kfsim_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    write("small.yaml", kSmall);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  /// Everything in the scratch folder whose name says it is unfinished.
  int partial_count() const {
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir_))
      if (e.path().filename().string().find(".partial-") != std::string::npos) ++n;
    return n;
  }

  static constexpr const char* kSmall = R"(name: small
seed: 5
duration: 0.3
scene: {type: hallway, hallway: {length: 20, feature_density: 0.2}}
vehicle: {speed: 1.0}
lidar: {model: os0-32, columns: 512, rate_hz: 10}
)";
  fs::path dir_;
};

}  // namespace

TEST_F(KfsimTest, SimulateWritesACompleteDataset) {
  const Result r = kfsim("simulate " + path("small.yaml") + " --out " + path("ds"));
  ASSERT_EQ(r.code, 0) << r.output;
  const fs::path ds = dir_ / "ds";
  for (const char* f : {"manifest.json", "metadata.json", "scene.json", "poses_tum.txt", "poses_kitti.txt",
                        "times.txt", "imu.csv", "base_poses_tum.txt", "scans/000000.pcd", "scans/000002.pcd",
                        "truth/000000.pcd", "truth/000000_columns.tum"})
    EXPECT_TRUE(fs::exists(ds / f)) << f;
  EXPECT_FALSE(fs::exists(ds / "scans/000003.pcd"));
  EXPECT_EQ(partial_count(), 0);

  // the manifest records the scenario, the counts and a content hash
  const auto m = read_json(ds / "manifest.json");
  EXPECT_EQ(m["counts"]["scans"], 3);
  EXPECT_EQ(m["scenario"]["seed"], 5);
  EXPECT_EQ(m["content_hash"]["value"].get<std::string>().size(), 32u);

  // PCL reads the scan with Ouster's field names, organised 32 x 512
  pcl::PCLPointCloud2 cloud;
  ASSERT_EQ(pcl::io::loadPCDFile((ds / "scans/000001.pcd").string(), cloud), 0);
  EXPECT_EQ(cloud.width, 512u);
  EXPECT_EQ(cloud.height, 32u);
  std::string names;
  for (const auto& f : cloud.fields) names += f.name + " ";
  EXPECT_EQ(names, "x y z intensity t reflectivity ring ambient range ");
  EXPECT_FALSE(cloud.is_dense);
  pcl::PCLPointCloud2 truth;
  ASSERT_EQ(pcl::io::loadPCDFile((ds / "truth/000001.pcd").string(), truth), 0);
  names.clear();
  for (const auto& f : truth.fields) names += f.name + " ";
  EXPECT_EQ(names, "x y z range_true normal_x normal_y normal_z object_id primitive_id ");

  // destaggered by default: no return is NaN x and range 0, a return has a finite x
  std::size_t nan_x = 0, no_return = 0;
  for (std::size_t k = 0; k < std::size_t{cloud.width} * cloud.height; ++k) {
    float x;
    std::uint32_t range;
    std::memcpy(&x, cloud.data.data() + k * cloud.point_step, 4);
    std::memcpy(&range, cloud.data.data() + k * cloud.point_step + cloud.fields[8].offset, 4);
    nan_x += std::isnan(x) ? 1 : 0;
    no_return += range == 0 ? 1 : 0;
    ASSERT_EQ(std::isnan(x), range == 0) << k;
  }
  EXPECT_GT(no_return, 0u);
  EXPECT_EQ(nan_x, no_return);

  // one TUM line per scan, one IMU line per sample at 200 Hz (0.3 s -> about 60)
  std::ifstream tum(ds / "poses_tum.txt");
  int lines = 0;
  for (std::string l; std::getline(tum, l);) lines += l.empty() || l[0] == '#' ? 0 : 1;
  EXPECT_EQ(lines, 3);
  std::ifstream imu(ds / "imu.csv");
  int samples = -1;  // header
  for (std::string l; std::getline(imu, l);) ++samples;
  EXPECT_NEAR(samples, 60, 2);

  // Ouster-style metadata
  const auto meta = read_json(ds / "metadata.json");
  EXPECT_EQ(meta["beam_intrinsics"]["beam_altitude_angles"].size(), 32u);
  EXPECT_EQ(meta["config_params"]["lidar_mode"], "512x10");
}

TEST_F(KfsimTest, SameSeedSameHashForAnyThreadCountOtherSeedDiffers) {
  ASSERT_EQ(kfsim("simulate " + path("small.yaml") + " --out " + path("a") + " --threads 1").code, 0);
  ASSERT_EQ(kfsim("simulate " + path("small.yaml") + " --out " + path("b") + " --threads 2").code, 0);
  std::string other = kSmall;
  other.replace(other.find("seed: 5"), 7, "seed: 6");
  write("other.yaml", other);
  ASSERT_EQ(kfsim("simulate " + path("other.yaml") + " --out " + path("c") + " --threads 2").code, 0);
  const auto ha = read_json(dir_ / "a/manifest.json")["content_hash"]["value"];
  const auto hb = read_json(dir_ / "b/manifest.json")["content_hash"]["value"];
  const auto hc = read_json(dir_ / "c/manifest.json")["content_hash"]["value"];
  EXPECT_EQ(ha, hb);
  EXPECT_NE(ha, hc);
}

TEST_F(KfsimTest, ExistingOutputIsKeptUnlessForced) {
  ASSERT_EQ(kfsim("simulate " + path("small.yaml") + " --out " + path("ds")).code, 0);
  const auto before = fs::last_write_time(dir_ / "ds/manifest.json");
  const Result again = kfsim("simulate " + path("small.yaml") + " --out " + path("ds"));
  EXPECT_NE(again.code, 0);
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
  EXPECT_EQ(fs::last_write_time(dir_ / "ds/manifest.json"), before);
  EXPECT_EQ(kfsim("simulate " + path("small.yaml") + " --out " + path("ds") + " --force").code, 0);

  // a folder that is not a dataset is never replaced, even with --force
  fs::create_directories(dir_ / "mine");
  write("mine/notes.txt", "precious");
  const Result refused = kfsim("simulate " + path("small.yaml") + " --out " + path("mine") + " --force");
  EXPECT_NE(refused.code, 0);
  EXPECT_NE(refused.output.find("not a kfsim output"), std::string::npos) << refused.output;
  EXPECT_TRUE(fs::exists(dir_ / "mine/notes.txt"));
}

TEST_F(KfsimTest, BadScenarioFilesFailWithTheKeyAndLeaveNothing) {
  struct Case {
    const char* yaml;
    const char* expect;
  };
  const Case cases[] = {
      {"scene: {type: hallway\n", "malformed YAML"},
      {"scene: {hallway: {lenght: 3}}\n", "unknown key 'scene.hallway.lenght'"},
      {"lidar: {model: os2-64}\n", "lidar.model: got 'os2-64'"},
      {"lidar: {model: os1-128, columns: 2048, rate_hz: 20}\n", "2048x20"},
      {"duration: -1\n", "duration"},
      {"scene: {route: [[0, 0], [1]]}\n", "scene.route[1]"},
      // a route through the sculpture's pedestal at the campus centre
      {"scene: {type: campus, route: [[-10, 0], [10, 0]]}\n", "is inside obstacle"},
      {"scene: {type: campus, route: [[900, 900], [901, 900]]}\n", "outside the terrain grid"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.yaml);
    write("bad.yaml", c.yaml);
    const Result r = kfsim("simulate " + path("bad.yaml") + " --out " + path("bad_out"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find(c.expect), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "bad_out"));
    EXPECT_EQ(partial_count(), 0);
  }
}

TEST_F(KfsimTest, UnwritableOutputIsAClearError) {
  write("plain_file", "x");
  const Result under_file = kfsim("simulate " + path("small.yaml") + " --out " + path("plain_file") + "/ds");
  EXPECT_EQ(under_file.code, 2) << under_file.output;
  EXPECT_NE(under_file.output.find("is not a folder"), std::string::npos) << under_file.output;

  // an unwritable parent stays an error, also when folders below it are missing
  fs::create_directories(dir_ / "locked");
  fs::permissions(dir_ / "locked", fs::perms::owner_read | fs::perms::owner_exec);
  const Result locked = kfsim("simulate " + path("small.yaml") + " --out " + path("locked") + "/a/b");
  fs::permissions(dir_ / "locked", fs::perms::owner_all);
  if (::geteuid() != 0) {  // root may write anywhere
    EXPECT_EQ(locked.code, 2) << locked.output;
    EXPECT_NE(locked.output.find("not writable"), std::string::npos) << locked.output;
  }

  const Result proc = kfsim("simulate " + path("small.yaml") + " --out /proc/kfsim_cannot_write_here");
  EXPECT_EQ(proc.code, 2) << proc.output;
  EXPECT_NE(proc.output.find("/proc/kfsim_cannot_write_here"), std::string::npos) << proc.output;
}

TEST_F(KfsimTest, MissingParentFoldersAreCreated) {
  // `--out out/default` on a fresh clone: the parents are made like mkdir -p
  const Result r = kfsim("simulate " + path("small.yaml") + " --out " + path("out/nested/default") + " --force");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir_ / "out/nested/default/manifest.json"));
  EXPECT_EQ(partial_count(), 0);
}

TEST_F(KfsimTest, SceneExportWritesAPly) {
  const Result r = kfsim("scene " + path("small.yaml") + " --out " + path("scene.ply"));
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream in(dir_ / "scene.ply", std::ios::binary);
  std::string magic;
  std::getline(in, magic);
  EXPECT_EQ(magic, "ply");
  EXPECT_EQ(partial_count(), 0);
  EXPECT_NE(kfsim("scene " + path("small.yaml") + " --out " + path("scene.ply")).code, 0);  // no overwrite
}

TEST_F(KfsimTest, MissingScenarioFileAndMissingOutAreUsageErrors) {
  EXPECT_NE(kfsim("simulate " + path("nope.yaml") + " --out " + path("x")).code, 0);
  EXPECT_NE(kfsim("simulate " + path("small.yaml")).code, 0);
  EXPECT_FALSE(fs::exists(dir_ / "x"));
}

TEST_F(KfsimTest, RunScoresTheOdometryAgainstGroundTruth) {
  write("run.yaml", R"(seed: 2
duration: 2.0
scene: {type: campus}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
odometry: {keyframe_policy: fixed, preprocess: {voxel_size: 0.4}}
)");
  const Result r = kfsim("run " + path("run.yaml") + " --out " + path("run"));
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"metrics.json", "scans.csv", "estimate_tum.txt", "estimate_kitti.txt", "groundtruth_tum.txt",
                        "groundtruth_kitti.txt"})
    EXPECT_TRUE(fs::exists(dir_ / "run" / f)) << f;
  const auto m = read_json(dir_ / "run/metrics.json");
  EXPECT_EQ(m["scans"], 20);
  EXPECT_EQ(m["status_counts"]["ok"], 20);
  EXPECT_LT(m["ate"]["aligned"]["rmse_m"].get<double>(), 0.05);
  EXPECT_GE(m["keyframes"]["count"].get<int>(), 1);
  EXPECT_GT(m["keyframes"]["bytes"].get<double>(), 0.0);
  EXPECT_GT(m["peak_rss_bytes"].get<double>(), 0.0);
  EXPECT_GT(m["lambda_min_tt_mean"].get<double>(), 0.0);
  EXPECT_EQ(partial_count(), 0);

  // an unknown odometry key is an error naming it
  write("bad_run.yaml", "odometry: {gicp: {max_iteration: 3}}\n");
  const Result bad = kfsim("run " + path("bad_run.yaml") + " --out " + path("bad_run"));
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("odometry.gicp.max_iteration"), std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(dir_ / "bad_run"));
}
