// The kfsim program end to end: datasets are complete, deterministic for any thread count, readable by PCL, and
// bad input gives a clear message, a non-zero exit and no dataset-looking output.
#include <gtest/gtest.h>

#include "../kfsim_runner.hpp"
#include "kf/core/scan_record.hpp"
#include "kf/reports/map_source.hpp"
#include <pcl/PCLPointCloud2.h>
#include <pcl/io/pcd_io.h>

#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;

namespace {

using kf::test::read_json;
using kf::test::read_text;
using Result = kf::test::KfsimResult;
using kf::test::kfsim;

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

/// A 3.5 s drive through @p scene (OS0-32 512 x 10) with two strategies: DLIO's rules and the paper's.
std::string two_strategies(const std::string& scene) {
  return "duration: 3.5\nscene: {type: " + scene + "}\nlidar: {model: os0-32, columns: 512, rate_hz: 10}\n"
         "strategies:\n"
         "  - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}\n"
         "  - {name: paper, odometry: {keyframe_policy: descriptor, submap_policy: submodular}}\n";
}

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

// several strategies run on the same scans, each in its folder, one comparison table
TEST_F(KfsimTest, RunComparesStrategiesOnTheSameScans) {
  write("cmp.yaml", two_strategies("campus"));
  const Result r = kfsim("run " + path("cmp.yaml") + " --out " + path("cmp"));
  ASSERT_EQ(r.code, 0) << r.output;
  const auto top = read_json(dir_ / "cmp/metrics.json");
  ASSERT_EQ(top["strategies"].size(), 2u);
  EXPECT_EQ(top["strategies"][1]["metrics"]["keyframes"]["policy"], "descriptor");
  EXPECT_EQ(top["strategies"][1]["metrics"]["submap"]["policy"], "submodular");
  EXPECT_TRUE(top["strategies"][1]["metrics"]["keyframes"]["policy_figures"].contains("optimum_upper_bound"));
  EXPECT_EQ(top["strategies"][0]["metrics"]["scans"], top["strategies"][1]["metrics"]["scans"]);
  const std::string table = read_text(dir_ / "cmp/comparison.md");
  EXPECT_NE(table.find("| dlio | dlio_adaptive | dlio |"), std::string::npos) << table;
  EXPECT_NE(table.find("| paper | descriptor | submodular |"), std::string::npos) << table;

  // bad strategies: an error naming the key, exit 2, nothing written
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"strategies: [{name: x, odometry: {keyframe_policy: every_scan}}]", "strategies[0].odometry.keyframe_policy"},
      {"strategies: [{name: x, odometry: {descriptor_keyframes: {alpha: 0}}}]",
       "strategies[0].odometry.descriptor_keyframes.alpha"},
      {"strategies: [{name: x, odometry: {submodular_submap: {max_keyframes: 0}}}]",
       "strategies[0].odometry.submodular_submap.max_keyframes"},
      {"strategies: [{name: x}, {name: x}]", "strategies[1].name"},
      {"strategies: [{name: a/b}]", "strategies[0].name"},
      {"strategies: [{name: x, odometry: {submap_policy: nearest}}]", "strategies[0].odometry.submap_policy"},
  };
  for (const auto& [yaml, key] : bad) {
    write("bad.yaml", yaml + "\n");
    const Result b = kfsim("run " + path("bad.yaml") + " --out " + path("bad"));
    EXPECT_EQ(b.code, 2) << yaml;
    EXPECT_NE(b.output.find(key), std::string::npos) << yaml << "\n" << b.output;
    EXPECT_FALSE(fs::exists(dir_ / "bad"));
  }
}

// a vehicle that cannot follow its route (an octagon of 0.6 m radius, smaller than the vehicle) circles without
// progress: kfsim run reports it as stuck and exits 3
TEST_F(KfsimTest, RunExitsThreeWhenTheVehicleIsStuck) {
  write("stuck.yaml", R"(duration: 14
scene: {type: hallway, route: [[5.6, 0.0], [5.424, 0.424], [5.0, 0.6], [4.576, 0.424], [4.4, 0.0], [4.576, -0.424],
                               [5.0, -0.6], [5.424, -0.424]]}
vehicle: {stuck_timeout: 3, route_mode: loop, max_cross_track: 50}
lidar: {model: os0-32, columns: 512, rate_hz: 10}
)");
  const Result r = kfsim("run " + path("stuck.yaml") + " --out " + path("stuck"));
  EXPECT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("vehicle STUCK"), std::string::npos) << r.output;
  const auto m = read_json(dir_ / "stuck/metrics.json");
  EXPECT_TRUE(m["vehicle"]["stuck"].get<bool>());
  EXPECT_FALSE(m["vehicle"]["finished"].get<bool>());
  ASSERT_FALSE(m["failures"].empty());
  EXPECT_NE(m["failures"][0].get<std::string>().find("vehicle stuck"), std::string::npos);
}

using kf::test::without_timing;

// the same scenario with 1 and 2 LiDAR threads, the strategies one after another or two at once: identical
// estimates and metrics apart from timing
TEST_F(KfsimTest, RunIsReproducibleAcrossThreadCounts) {
  write("rep.yaml", two_strategies("forest"));
  write("rep_parallel.yaml", two_strategies("forest") + "strategy_threads: 2\n");
  const Result one = kfsim("run " + path("rep.yaml") + " --out " + path("rep1") + " --threads 1");
  const Result two = kfsim("run " + path("rep_parallel.yaml") + " --out " + path("rep2") + " --threads 2");
  ASSERT_EQ(one.code, 0) << one.output;
  ASSERT_EQ(two.code, 0) << two.output;
  for (const char* f : {"dlio/estimate_tum.txt", "paper/estimate_tum.txt", "groundtruth_tum.txt", "paper/descriptors.bin"})
    EXPECT_EQ(read_text(dir_ / "rep1" / f), read_text(dir_ / "rep2" / f)) << f;
  nlohmann::json a = without_timing(read_json(dir_ / "rep1/metrics.json"));
  nlohmann::json b = without_timing(read_json(dir_ / "rep2/metrics.json"));
  for (const char* key : {"threads", "strategy_threads"}) a["scenario"].erase(key), b["scenario"].erase(key);
  EXPECT_EQ(a, b) << nlohmann::json::diff(a, b).dump(1);
}

// the keyframe-free map beside a keyframe strategy, both maps judged on the true scene (map_check): close to the
// true surfaces, covering part of what the sensor saw; the keyframe-free map keeps no keyframes but has bytes
TEST_F(KfsimTest, RunJudgesEachMapOnTheTrueSceneAndRunsTheKeyframeFreeMap) {
  write("map.yaml", "duration: 4.0\nscene: {type: forest}\nlidar: {model: os0-32, columns: 512, rate_hz: 10}\n"
                    "map_check: {enabled: true, voxel: 0.5, keep_clouds: true}\n"
                    "strategies:\n"
                    "  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive}}\n"
                    "  - {name: cube, odometry: {front_end: dlio, keyframe_policy: none, "
                    "submap_policy: moving_cube}}\n");
  const Result r = kfsim("run " + path("map.yaml") + " --out " + path("map"));
  ASSERT_EQ(r.code, 0) << r.output;
  const auto m = read_json(dir_ / "map/metrics.json");
  for (const auto& s : m["strategies"]) {
    SCOPED_TRACE(s["name"].get<std::string>());
    const auto& check = s["metrics"]["map_check"];
    ASSERT_TRUE(check.is_object()) << s["metrics"];
    EXPECT_GT(check["seen_voxels"].get<int>(), 1000);
    const auto& dense = check["dense"];
    EXPECT_GT(dense["points"].get<int>(), 1000);
    EXPECT_LT(dense["mean_m"].get<double>(), 0.05);  // a 4 s drive: millimetres of error, centimetres of blur
    EXPECT_LT(dense["p95_m"].get<double>(), 0.15);
    EXPECT_GT(dense["coverage"].get<double>(), 0.2);
    EXPECT_LE(dense["coverage"].get<double>(), 1.0);
    EXPECT_TRUE(check["summary_75"].is_null());  // a handful of keyframes
  }
  const auto& cube = m["strategies"][1]["metrics"];
  EXPECT_EQ(cube["keyframes"]["count"], 0);
  EXPECT_EQ(cube["map_check"]["dense"]["keyframes"], 0);
  EXPECT_GT(cube["odometry_map_bytes"].get<double>(), 1e6);
  EXPECT_TRUE(cube["submap_keyframes"]["mean"].is_null());
  EXPECT_NE(read_text(dir_ / "map/comparison.md").find("map MB"), std::string::npos);
  // the maps kept for snapshots: one PCD per keyframe, the keyframe-free map as one; the report draws them
  EXPECT_TRUE(fs::exists(dir_ / "map/dlio/keyframes/000000.pcd"));
  const auto clouds = std::distance(fs::directory_iterator(dir_ / "map/dlio/keyframes"), fs::directory_iterator());
  EXPECT_EQ(static_cast<int>(clouds), m["strategies"][0]["metrics"]["keyframes"]["count"].get<int>());
  EXPECT_TRUE(fs::exists(dir_ / "map/cube/keyframes/map.pcd"));
  EXPECT_NE(read_text(dir_ / "map/report.md").find("keyframe clouds"), std::string::npos);
}

// a map with more keyframes than the smaller summary: the run writes the summary's keyframe ids beside the kept
// clouds, and the report draws it alone beside the dense map (top and perspective); a corrupted id list is
// named by kfsim report, which then leaves the folder as it was
TEST_F(KfsimTest, RunKeepsTheSummariesAndTheReportDrawsThem) {
  write("sum.yaml", "duration: 8.0\nscene: {type: forest}\nlidar: {model: os0-32, columns: 512, rate_hz: 20}\n"
                    "map_check: {enabled: true, voxel: 0.5, keep_clouds: true}\n"
                    "strategies:\n"
                    "  - {name: dense, odometry: {front_end: dlio, keyframe_policy: fixed, "
                    "fixed_keyframes: {distance: 0.02}}}\n");
  const Result r = kfsim("run " + path("sum.yaml") + " --out " + path("sum"));
  ASSERT_EQ(r.code, 0) << r.output;
  const auto m = read_json(dir_ / "sum/metrics.json")["strategies"][0]["metrics"];
  const int keyframes = m["keyframes"]["count"].get<int>();
  ASSERT_GT(keyframes, 75) << "the drive must give more keyframes than the summary keeps";
  ASSERT_LE(keyframes, 300);
  EXPECT_EQ(m["map_check"]["summary_75"]["keyframes"], 75);
  EXPECT_TRUE(m["map_check"]["summary_300"].is_null());
  // the ids: 75 distinct keyframes of the map, ascending, each with its PCD
  const fs::path kept = dir_ / "sum/dense/keyframes";
  std::istringstream ids(read_text(kept / "summary_75.txt"));
  std::vector<int> chosen;
  for (int id; ids >> id;) chosen.push_back(id);
  ASSERT_EQ(chosen.size(), 75u);
  EXPECT_TRUE(std::is_sorted(chosen.begin(), chosen.end()));
  EXPECT_EQ(std::adjacent_find(chosen.begin(), chosen.end()), chosen.end());
  char name[32];
  std::snprintf(name, sizeof name, "%06d.pcd", chosen.back());
  EXPECT_TRUE(fs::exists(kept / name));
  EXPECT_FALSE(fs::exists(kept / "summary_300.txt"));
  // the snapshots: the dense map in two views and the summary alone, each in report.md
  const std::string report = read_text(dir_ / "sum/report.md");
  for (const char* png : {"dense/snapshot.png", "dense/snapshot_oblique.png", "dense/snapshot_summary_75.png"}) {
    EXPECT_TRUE(fs::exists(dir_ / "sum" / png)) << png;
    EXPECT_NE(report.find(std::string("](") + png + ")"), std::string::npos) << png;
  }
  EXPECT_NE(read_text(dir_ / "sum/dense/snapshot.png"), read_text(dir_ / "sum/dense/snapshot_summary_75.png"));
  EXPECT_NE(report.find("Alg. 3 summary: 75 of the " + std::to_string(keyframes) + " keyframe clouds"),
            std::string::npos) << report;

  // a corrupted id list: named with its line, exit non-zero, the report as it was
  write("sum/dense/keyframes/summary_75.txt", "3\nx7\n");
  const Result bad = kfsim("report " + path("sum"));
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("summary_75.txt: line 2: 'x7' is not a keyframe id"), std::string::npos) << bad.output;
  EXPECT_EQ(read_text(dir_ / "sum/report.md"), report);
}

// --only runs a subset of the strategies on the same scans: the same estimate as in the full run; a name that is
// not a strategy is exit 2 naming it and the strategies there are, with nothing written
TEST_F(KfsimTest, RunOnlyKeepsTheNamedStrategiesWithTheSameEstimates) {
  write("only.yaml", two_strategies("forest"));
  const Result all = kfsim("run " + path("only.yaml") + " --out " + path("all"));
  const Result only = kfsim("run " + path("only.yaml") + " --out " + path("only") + " --only paper");
  ASSERT_EQ(all.code, 0) << all.output;
  ASSERT_EQ(only.code, 0) << only.output;
  const auto m = read_json(dir_ / "only/metrics.json");
  ASSERT_EQ(m["strategies"].size(), 1u);
  EXPECT_EQ(m["strategies"][0]["name"], "paper");
  EXPECT_FALSE(fs::exists(dir_ / "only/dlio"));
  EXPECT_EQ(read_text(dir_ / "only/paper/estimate_tum.txt"), read_text(dir_ / "all/paper/estimate_tum.txt"));

  const Result bad = kfsim("run " + path("only.yaml") + " --out " + path("bad") + " --only dlio,nope");
  EXPECT_EQ(bad.code, 2) << bad.output;
  EXPECT_NE(bad.output.find("--only: no strategy 'nope' in " + path("only.yaml") + " (its strategies: dlio, paper)"),
            std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(dir_ / "bad"));
}

TEST_F(KfsimTest, RunScoresTheOdometryAgainstGroundTruth) {
  write("run.yaml", R"(seed: 2
duration: 4.0
scene: {type: campus}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
odometry: {keyframe_policy: fixed, preprocess: {voxel_size: 0.4}}
)");
  const Result r = kfsim("run " + path("run.yaml") + " --out " + path("run"));
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"metrics.json", "comparison.md", "groundtruth_tum.txt", "default/groundtruth_kitti.txt",
                        "default/metrics.json", "default/scans.csv", "default/estimate_tum.txt",
                        "default/estimate_kitti.txt"})
    EXPECT_TRUE(fs::exists(dir_ / "run" / f)) << f;
  // KITTI files carry no times: the ground truth beside the estimate has one line per estimated pose (the
  // calibration scans have none), each the ground truth at that pose's stamp; one file for all would not pair
  EXPECT_FALSE(fs::exists(dir_ / "run/groundtruth_kitti.txt"));
  {
    const std::vector<kf::StampedPose> truth = kf::reports::read_tum(dir_ / "run/groundtruth_tum.txt");
    const std::vector<kf::StampedPose> estimate = kf::reports::read_tum(dir_ / "run/default/estimate_tum.txt");
    std::istringstream kitti(read_text(dir_ / "run/default/groundtruth_kitti.txt"));
    std::vector<std::string> lines;
    for (std::string l; std::getline(kitti, l);) lines.push_back(l);
    EXPECT_EQ(truth.size(), 40u);
    ASSERT_EQ(estimate.size(), 31u);
    ASSERT_EQ(lines.size(), estimate.size());
    const std::string estimate_kitti = read_text(dir_ / "run/default/estimate_kitti.txt");
    EXPECT_EQ(static_cast<std::size_t>(std::count(estimate_kitti.begin(), estimate_kitti.end(), '\n')),
              lines.size());
    for (std::size_t i = 0; i < lines.size(); ++i) {
      const auto at = std::find_if(truth.begin(), truth.end(),
                                   [&](const kf::StampedPose& p) { return p.t == estimate[i].t; });
      ASSERT_NE(at, truth.end()) << i;
      std::istringstream cells(lines[i]);
      double v[12];
      for (double& x : v) cells >> x;
      ASSERT_TRUE(cells) << lines[i];
      const kf::Vec3d t(v[3], v[7], v[11]);
      EXPECT_LT((t - at->T.translation()).norm(), 1e-6) << "line " << i + 1 << ": " << lines[i];
    }
  }
  const auto top = read_json(dir_ / "run/metrics.json");
  EXPECT_TRUE(top["failures"].empty()) << top["failures"];
  EXPECT_GT(top["peak_rss_bytes"].get<double>(), 0.0);
  ASSERT_EQ(top["strategies"].size(), 1u);
  const auto& m = top["strategies"][0]["metrics"];
  EXPECT_EQ(m, read_json(dir_ / "run/default/metrics.json"));
  EXPECT_EQ(m["scans"], 40);
  // the first second is the static imu calibration; every scan after it is aligned
  EXPECT_EQ(m["scans_imu_calibrating"], 9);
  EXPECT_EQ(m["status_counts"]["ok"], 31);
  EXPECT_EQ(m["scans_not_ok"], 0);
  EXPECT_LT(m["ate"]["se3_aligned"]["rmse_m"].get<double>(), 0.05);
  EXPECT_GT(m["ate"]["position_yaw_aligned"]["matched"].get<int>(), 0);
  EXPECT_GE(m["keyframes"]["count"].get<int>(), 1);
  EXPECT_GT(m["keyframes"]["bytes"].get<double>(), 0.0);
  EXPECT_GT(m["lambda_min_tt_per_correspondence"]["mean"].get<double>(), 0.0);
  EXPECT_EQ(m["lambda_min_tt_per_correspondence"]["scans_not_ok"], 0);
  // the descriptor against the true overlap: every 5th of the 40 scans, those with a pose (not calibrating)
  const auto& overlap = m["descriptor_overlap"];
  EXPECT_EQ(overlap["every"], 5);
  EXPECT_EQ(overlap["scans"], 6);  // scans 10, 15, ..., 35
  EXPECT_EQ(overlap["pairs"], 15);
  EXPECT_LT(overlap["spearman"].get<double>(), 0.0) << overlap;  // more overlap, closer descriptors
  // a 4 s drive (2 s of it standing still) has no 10 m segment: no drift figure, and the summary says so
  EXPECT_TRUE(m["rpe"]["short"]["translation_percent"].is_null());
  EXPECT_NE(r.output.find("drift n/a (short segments)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("0 not ok"), std::string::npos) << r.output;
  EXPECT_EQ(partial_count(), 0);

  // scans.csv: one column per entry of the record's table, then the errors against ground truth; rows complete
  std::string header;
  for (const kf::ScanColumn& c : kf::scan_record_columns()) header += std::string(c.name) + ",";
  header += "position_error_m,tilt_error_deg";
  std::istringstream csv(read_text(dir_ / "run/default/scans.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, header);
  const auto cells = [](const std::string& l) { return std::count(l.begin(), l.end(), ',') + 1; };
  int rows = 0;
  for (; std::getline(csv, line); ++rows) EXPECT_EQ(cells(line), cells(header)) << line;
  EXPECT_EQ(rows, 40);
  // per scan whether it became a keyframe, and why (the README's claim): a reason exactly where one was added
  {
    const auto split = [](const std::string& l) {
      std::vector<std::string> out;
      std::string cell;
      for (std::istringstream in(l); std::getline(in, cell, ',');) out.push_back(cell);
      if (!l.empty() && l.back() == ',') out.push_back("");
      return out;
    };
    const std::vector<std::string> names = split(header);
    const auto column = [&](const char* name) {
      return static_cast<std::size_t>(std::find(names.begin(), names.end(), name) - names.begin());
    };
    const std::size_t added = column("keyframe_added"), reason = column("keyframe_reason");
    ASSERT_LT(added, names.size());
    ASSERT_LT(reason, names.size());
    std::istringstream again(read_text(dir_ / "run/default/scans.csv"));
    std::getline(again, line);
    int keyframes = 0;
    while (std::getline(again, line)) {
      const std::vector<std::string> row = split(line);
      ASSERT_EQ(row.size(), names.size()) << line;
      keyframes += row[added] == "1";
      EXPECT_EQ(row[added] == "1", !row[reason].empty()) << line;
    }
    EXPECT_EQ(keyframes, m["keyframes"]["count"].get<int>());
  }
  // metrics.json's time split: one entry per timing column, named without "_ms"
  for (const kf::ScanColumn& c : kf::scan_record_columns()) {
    const std::string name = c.name;
    if (std::string(c.unit) == "ms") {
      EXPECT_TRUE(m["time_ms"].contains(name.substr(0, name.size() - 3))) << name;
    }
  }

  // the extrinsic is the vehicle's: an odometry key for it cannot take effect and is an error
  write("extrinsic.yaml", "odometry: {imu_sensor_xyz: [0, 0, 1]}\n");
  const Result extrinsic = kfsim("run " + path("extrinsic.yaml") + " --out " + path("extrinsic"));
  EXPECT_EQ(extrinsic.code, 2);
  EXPECT_NE(extrinsic.output.find("odometry.imu_sensor_xyz"), std::string::npos) << extrinsic.output;

  // an unknown odometry key is an error naming it
  write("bad_run.yaml", "odometry: {gicp: {max_iteration: 3}}\n");
  const Result bad = kfsim("run " + path("bad_run.yaml") + " --out " + path("bad_run"));
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("odometry.gicp.max_iteration"), std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(dir_ / "bad_run"));
}

TEST_F(KfsimTest, ADriveInsideTheImuCalibrationIsRefusedNotAGnuplotError) {
  // no scan after the 1 s calibration: refused before any work with the key to change, not left to fail in a figure
  write("short.yaml", "name: short\nduration: 0.8\nscene: {type: campus}\nlidar: {model: os0-32, columns: 512}\n");
  const Result r = kfsim("run " + path("short.yaml") + " --out " + path("short"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("duration 0.8 s leaves strategy"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("odometry.imu_calibration"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("gnuplot"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "short"));
  EXPECT_EQ(partial_count(), 0);
  // the same scenario simulates: a dataset needs no calibration
  EXPECT_EQ(kfsim("simulate " + path("short.yaml") + " --out " + path("short_ds")).code, 0);
}

TEST_F(KfsimTest, TrailingSlashAndDotOutputsNeverLoseADataset) {
  ASSERT_EQ(kfsim("simulate " + path("small.yaml") + " --out " + path("ds")).code, 0);
  // "ds/" is the folder ds: staged beside it, never inside the old dataset
  const Result slash = kfsim("simulate " + path("small.yaml") + " --out " + path("ds") + "/ --force");
  ASSERT_EQ(slash.code, 0) << slash.output;
  EXPECT_TRUE(fs::exists(dir_ / "ds/manifest.json"));
  EXPECT_EQ(partial_count(), 0);
  // "." and ".." are refused, and the dataset stays
  for (const char* out : {".", "..", "./"}) {
    const Result dot = kfsim("simulate " + path("small.yaml") + " --out " + out + " --force", dir_ / "ds");
    EXPECT_EQ(dot.code, 2) << out << dot.output;
    EXPECT_NE(dot.output.find("'.' and '..' are not accepted"), std::string::npos) << dot.output;
    EXPECT_TRUE(fs::exists(dir_ / "ds/manifest.json"));
  }
  EXPECT_EQ(partial_count(), 0);
}

TEST_F(KfsimTest, AFullDiskIsExitTwoNamingTheFileAndLeavesNothing) {
  // 1 MiB of tmpfs holds less than one scan with its truth (0.49 + 0.59 MB): the first truth PCD fills it
  const fs::path mnt = dir_ / "small_disk";
  fs::create_directories(mnt);
  if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=1m") != 0) GTEST_SKIP() << "cannot mount a tmpfs here";
  const Result r = kfsim("simulate " + path("small.yaml") + " --out " + (mnt / "ds").string());
  const bool empty = fs::is_empty(mnt);
  ::umount(mnt.c_str());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("No space left on device"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find((mnt / "ds.partial-").string()), std::string::npos) << r.output;  // names the file
  EXPECT_TRUE(empty);
}

TEST_F(KfsimTest, SigintAndSigtermRemoveTheUnfinishedDataset) {
  write("long.yaml", std::string(kSmall).replace(std::string(kSmall).find("duration: 0.3"), 13, "duration: 30"));
  for (const int sig : {SIGTERM, SIGINT}) {
    SCOPED_TRACE(sig);
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      const std::string log = path("signal.log");
      std::freopen(log.c_str(), "w", stdout);
      std::freopen(log.c_str(), "a", stderr);
      ::execl(KF_KFSIM, KF_KFSIM, "simulate", path("long.yaml").c_str(), "--out", path("ds").c_str(), nullptr);
      ::_exit(127);
    }
    // wait until the first scan is staged, then interrupt
    const fs::path first = dir_ / ("ds.partial-" + std::to_string(child)) / "scans/000000.pcd";
    for (int i = 0; i < 6000 && !fs::exists(first); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    ASSERT_TRUE(fs::exists(first));
    ::kill(child, sig);
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 128 + sig);
    EXPECT_FALSE(fs::exists(dir_ / "ds"));
    EXPECT_EQ(partial_count(), 0);
  }
}

TEST_F(KfsimTest, StaleStagingOfAGoneProcessIsRemovedAndSaid) {
  // kfsim's staging (its marker names this host) of a process id above any Linux pid_max (2^22): never runs
  fs::create_directories(dir_ / "ds.partial-999999999/scans");
  char host[256] = {};
  ::gethostname(host, sizeof(host) - 1);
  std::ifstream boot_file("/proc/sys/kernel/random/boot_id");
  std::string boot;
  std::getline(boot_file, boot);
  write("ds.partial-999999999/.kfsim-output", "kfsim-output 1\nkind dataset\nhost " + std::string(host) + "\nboot " +
                                                  boot + "\npid 999999999\nstart 0\n");
  // a user's folder with a staging-like name is not kfsim's to remove, with or without --force
  fs::create_directories(dir_ / "ds.partial-2023");
  write("ds.partial-2023/results.csv", "precious");
  const Result r = kfsim("simulate " + path("small.yaml") + " --out " + path("ds"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("removed " + path("ds.partial-999999999")), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "ds.partial-999999999"));
  EXPECT_EQ(kfsim("simulate " + path("small.yaml") + " --out " + path("ds") + " --force").code, 0);
  EXPECT_TRUE(fs::exists(dir_ / "ds.partial-2023/results.csv"));
  EXPECT_EQ(partial_count(), 1);
}

TEST_F(KfsimTest, SceneExportFollowsTheDatasetRules) {
  // a folder is never replaced by a file, and nothing is left beside it
  fs::create_directories(dir_ / "folder");
  const Result folder = kfsim("scene " + path("small.yaml") + " --out " + path("folder") + " --force");
  EXPECT_EQ(folder.code, 2) << folder.output;
  EXPECT_NE(folder.output.find("is a folder"), std::string::npos) << folder.output;
  // a file kfsim did not write is kept, even with --force
  write("mine.ply", "ply\nformat ascii 1.0\ncomment by hand\nend_header\n");
  const Result foreign = kfsim("scene " + path("small.yaml") + " --out " + path("mine.ply") + " --force");
  EXPECT_EQ(foreign.code, 2) << foreign.output;
  EXPECT_NE(foreign.output.find("not written by kfsim"), std::string::npos) << foreign.output;
  std::ifstream mine(dir_ / "mine.ply");
  std::string all((std::istreambuf_iterator<char>(mine)), std::istreambuf_iterator<char>());
  EXPECT_NE(all.find("by hand"), std::string::npos);
  // our own export is replaced with --force, through a staged file
  ASSERT_EQ(kfsim("scene " + path("small.yaml") + " --out " + path("scene.ply")).code, 0);
  EXPECT_EQ(kfsim("scene " + path("small.yaml") + " --out " + path("scene.ply") + " --force").code, 0);
  EXPECT_EQ(partial_count(), 0);
}

TEST_F(KfsimTest, UsageErrorsExitTwo) {
  for (const char* args : {"simulate --bogus --out x", "simulate", "simulate --out x --threads 4294967297",
                           "simulat --help", "bogus", ""}) {
    const Result r = kfsim(args);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.output;
  }
  EXPECT_NE(kfsim("simulat --help").output.find("unknown subcommand 'simulat'"), std::string::npos);
  EXPECT_EQ(kfsim("--help").code, 0);
  EXPECT_EQ(kfsim("simulate --help").code, 0);
  EXPECT_FALSE(fs::exists(dir_ / "x"));
}

TEST_F(KfsimTest, ConfigRunsTheSimulateChecksAndRefusesAFifo) {
  write("off.yaml", "scene: {type: campus, route: [[0, 5], [900, 900], [901, 900]]}\n");
  const Result off = kfsim("config " + path("off.yaml"));
  EXPECT_EQ(off.code, 2) << off.output;
  EXPECT_NE(off.output.find("scene.route[1] = (900, 900) is outside the terrain grid"), std::string::npos)
      << off.output;
  write("obstacle.yaml", "scene: {type: campus, route: [[-10, 0], [10, 0]]}\n");
  EXPECT_NE(kfsim("config " + path("obstacle.yaml")).output.find("is inside obstacle"), std::string::npos);
  ASSERT_EQ(::mkfifo(path("fifo.yaml").c_str(), 0600), 0);
  const Result fifo = kfsim("config " + path("fifo.yaml"));  // must not hang
  EXPECT_EQ(fifo.code, 2) << fifo.output;
  EXPECT_NE(fifo.output.find("not a regular file"), std::string::npos) << fifo.output;
}

// Open3D (python3-open3d), as a user opens a dataset: a dual-return scan's PCD with every field, the second return
// where its range is set
TEST_F(KfsimTest, Open3DReadsTheDualReturnPcds) {
  if (std::system("/usr/bin/python3 -c 'import open3d' > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "python3 with open3d not found (Debian: python3-open3d)";
  write("dual.yaml", R"(duration: 0.2
scene: {type: hallway, hallway: {length: 30}}
lidar: {model: os1-128, columns: 512, rate_hz: 10, footprint: {sub_rays: 7, dual_returns: true}}
)");
  const Result r = kfsim("simulate " + path("dual.yaml") + " --out " + path("dual"));
  ASSERT_EQ(r.code, 0) << r.output;
  write("read.py", R"PY(
import sys, numpy as np, open3d as o3d
c = o3d.t.io.read_point_cloud(sys.argv[1])
names = {'positions', 'intensity', 't', 'reflectivity', 'ring', 'ambient', 'range',
         'x2', 'y2', 'z2', 'intensity2', 'reflectivity2', 'range2'}
for n in names:
    assert n in c.point, n
p = c.point.positions.numpy()
assert p.shape == (512 * 128, 3), p.shape
r1, r2 = c.point.range.numpy().ravel(), c.point.range2.numpy().ravel()
x2 = np.hstack([c.point.x2.numpy(), c.point.y2.numpy(), c.point.z2.numpy()])
assert (r1 > 0).sum() > 0 and (r2 > 0).sum() > 0, ((r1 > 0).sum(), (r2 > 0).sum())
assert np.isfinite(p[r1 > 0]).all() and np.isnan(p[r1 == 0]).all()
assert np.isfinite(x2[r2 > 0]).all() and np.isnan(x2[r2 == 0]).all()
print('ok', (r1 > 0).sum(), (r2 > 0).sum())
)PY");
  const std::string cmd = "/usr/bin/python3 " + path("read.py") + " " + path("dual/scans/000000.pcd") + " 2>&1";
  std::string out;
  FILE* pipe = ::popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  char buf[512];
  while (std::fgets(buf, sizeof(buf), pipe)) out += buf;
  EXPECT_EQ(::pclose(pipe), 0) << out;
  EXPECT_EQ(out.rfind("ok ", 0), 0u) << out;
}
