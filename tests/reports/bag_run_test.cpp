// kfsim and ROS 1 bags end to end: a simulated bag run through `kfsim run --bag` gives the in-memory run's
// trajectories and metrics bit for bit (timing apart); python3-rosbag reads the bag as the README describes it;
// bad input is a clear error naming the file and topic; a bag kfsim did not write is never replaced.
#include <gtest/gtest.h>

#include <sys/mount.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "bag_round_trip.hpp"
#include "kf/io/bag.hpp"

namespace fs = std::filesystem;

namespace {

using kf::test::kfsim;
using kf::test::read_json;
using kf::test::read_text;
using Result = kf::test::KfsimResult;

/// The names in @p dir.
std::vector<std::string> names_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  return names;
}

using kf::test::without_timing;
using kf::test::csv_without_timing;
using kf::test::kShortScenario;
using kf::test::SmallDisk;
constexpr const char* kScenario = kf::test::kRoundTripScenario;

/// A python3 that imports rosbag and numpy ("" if none).
std::string python_with_rosbag() {
  for (const char* python : {"/usr/bin/python3", "python3"})
    if (std::system((std::string(python) + " -c 'import rosbag, numpy' > /dev/null 2>&1").c_str()) == 0)
      return python;
  return "";
}

/// One simulated bag shared by the tests of this file (simulated once).
class BagRunTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!kf::io::bag_support()) return;
    dir_ = fs::temp_directory_path() / ("kfsim_bag_run_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "scenario.yaml") << kScenario;
    simulate_ = kfsim("simulate " + path("scenario.yaml") + " --bag " + path("sim.bag") + " --out " + path("ds"));
  }
  static void TearDownTestSuite() {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  void SetUp() override {
    if (!kf::io::bag_support()) GTEST_SKIP() << "built without ROS bag support (librosbag-dev not found)";
    ASSERT_EQ(simulate_.code, 0) << simulate_.output;
  }
  static std::string path(const std::string& name) { return (dir_ / name).string(); }

  static inline fs::path dir_;
  static inline Result simulate_;
};

}  // namespace

TEST_F(BagRunTest, RunOnTheSimulatedBagEqualsTheInMemoryRun) {
  EXPECT_NE(simulate_.output.find("bag " + path("sim.bag")), std::string::npos) << simulate_.output;
  EXPECT_TRUE(fs::exists(dir_ / "ds/manifest.json"));  // --bag beside --out: one simulation, both outputs
  const Result memory = kfsim("run " + path("scenario.yaml") + " --out " + path("memory"));
  const Result bag = kfsim("run " + path("scenario.yaml") + " --bag " + path("sim.bag") + " --out " + path("bag"));
  ASSERT_EQ(memory.code, 0) << memory.output;
  ASSERT_EQ(bag.code, 0) << bag.output;
  EXPECT_NE(bag.output.find("extrinsic from /tf_static os_imu <- os_sensor"), std::string::npos) << bag.output;

  kf::test::expect_bag_run_equals_memory_run(dir_ / "memory", dir_ / "bag");
  // the report says what was read, not a scenario's fields it does not have
  const std::string report = read_text(dir_ / "bag/report.md");
  EXPECT_NE(report.find("Input: bag **" + path("sim.bag") + "**: 35 scans on /ouster/points, 701 IMU samples on "
                        "/ouster/imu, 35 ground-truth poses on /ground_truth/sensor, extrinsic from /tf_static"),
            std::string::npos)
      << report;
  EXPECT_NE(report.find("| input | bag "), std::string::npos) << report;
  EXPECT_EQ(report.find("n/a scene"), std::string::npos) << report;

  // the extrinsic given on the command line instead of /tf_static: the same run
  const Result given = kfsim("run " + path("scenario.yaml") + " --bag " + path("sim.bag") + " --out " +
                             path("given") + " --extrinsic 0.3,0,0.6,0,0,0,1");
  ASSERT_EQ(given.code, 0) << given.output;
  EXPECT_EQ(read_text(dir_ / "memory/paper/estimate_tum.txt"), read_text(dir_ / "given/paper/estimate_tum.txt"));
}

TEST_F(BagRunTest, WithoutGroundTruthTheRunReportsWhatItCan) {
  const Result r = kfsim("run " + path("scenario.yaml") + " --bag " + path("sim.bag") + " --out " + path("blind") +
                         " --topics truth=");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("no ground truth"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ATE n/a 4-DoF"), std::string::npos) << r.output;
  const nlohmann::json m = read_json(dir_ / "blind/paper/metrics.json");
  EXPECT_TRUE(m["ate"].is_null());
  EXPECT_TRUE(m["rpe"].is_null());
  EXPECT_TRUE(m["path_length_m"].is_null());
  EXPECT_EQ(m["scans"], 35);
  EXPECT_GE(m["keyframes"]["count"].get<int>(), 1);
  EXPECT_GT(m["keyframes"]["bytes"].get<double>(), 0.0);
  EXPECT_GT(m["lambda_min_tt_per_correspondence"]["mean"].get<double>(), 0.0);
  EXPECT_TRUE(m["degenerate"]["scans"].is_number());
  EXPECT_GT(m["time_ms"]["total"]["count"].get<int>(), 0);
  EXPECT_FALSE(fs::exists(dir_ / "blind/groundtruth_tum.txt"));
  EXPECT_TRUE(read_json(dir_ / "blind/metrics.json")["path_length_m"].is_null());
}

TEST_F(BagRunTest, Python3RosbagReadsWhatTheReadmeSays) {
  const std::string python = python_with_rosbag();
  if (python.empty()) GTEST_SKIP() << "python3 with rosbag and numpy not found (Debian: python3-rosbag)";
  // topics, types and counts; a cloud's fields, layout and no-return pixels; the IMU rate and frame; the
  // static transforms; ground truth frames (README "ROS bags")
  const std::string script = R"PY(
import json, sys, rosbag, numpy as np
b = rosbag.Bag(sys.argv[1])
topics = {t: (v.msg_type, v.message_count) for t, v in b.get_type_and_topic_info().topics.items()}
assert topics['/ouster/points'] == ('sensor_msgs/PointCloud2', 35), topics
assert topics['/ouster/imu'] == ('sensor_msgs/Imu', 701), topics
assert topics['/ouster/metadata'] == ('std_msgs/String', 1), topics
assert topics['/tf_static'] == ('tf2_msgs/TFMessage', 1), topics
assert topics['/ground_truth/sensor'] == ('nav_msgs/Odometry', 35), topics
assert topics['/ground_truth/base'][0] == 'nav_msgs/Odometry', topics
assert len(topics) == 6, topics
latched = {c.topic for c in b._connections.values() if c.header.get('latching') == b'1'}
assert latched == {'/ouster/metadata', '/tf_static'}, latched
stamps = [m.header.stamp.to_nsec() for _, m, _ in b.read_messages('/ouster/imu')]
rate = 1e9 / np.mean(np.diff(stamps))
assert abs(rate - 200.0) < 1e-6, rate
_, imu, _ = next(b.read_messages('/ouster/imu'))
assert imu.header.frame_id == 'os_imu' and imu.orientation_covariance[0] == -1.0
assert abs(imu.linear_acceleration_covariance[0] - 2e-3 ** 2 * 200) < 1e-15
_, m, t = next(b.read_messages('/ouster/points'))
assert m.header.frame_id == 'os_sensor' and m.header.stamp.to_nsec() == 1700000000 * 10**9, m.header
assert t.to_nsec() == m.header.stamp.to_nsec() + 100000000  # recorded when the sweep ends
fields = [(f.name, f.offset, f.datatype) for f in m.fields]
assert fields == [('x', 0, 7), ('y', 4, 7), ('z', 8, 7), ('intensity', 16, 7), ('t', 20, 6),
                  ('reflectivity', 24, 4), ('ring', 26, 4), ('ambient', 28, 4), ('range', 32, 6)], fields
assert (m.height, m.width, m.point_step, m.row_step, m.is_dense) == (32, 512, 48, 48 * 512, False)
dt = np.dtype({'names': ['x', 'y', 'z', 't', 'ring', 'range'],
               'formats': ['<f4', '<f4', '<f4', '<u4', '<u2', '<u4'],
               'offsets': [0, 4, 8, 20, 26, 32], 'itemsize': 48})
a = np.frombuffer(m.data, dtype=dt).reshape(m.height, m.width)
hit = a['range'] > 0
assert 0 < hit.sum() < hit.size
assert np.isnan(a['x'][~hit]).all() and np.isfinite(a['x'][hit]).all()
assert (a['ring'] == np.arange(32)[:, None]).all()
assert a['t'].min() == 0 and a['t'].max() < 100000000
meta = json.loads(next(b.read_messages('/ouster/metadata'))[1].data)
for section in ['sensor_info', 'config_params', 'beam_intrinsics', 'lidar_intrinsics', 'imu_intrinsics',
                'lidar_data_format', 'calibration_status']:
    assert section in meta, section
assert meta['kfsim']['bag_time_offset_ns'] == 1700000000 * 10**9
tf = {(x.header.frame_id, x.child_frame_id) for x in next(b.read_messages('/tf_static'))[1].transforms}
assert tf == {('os_sensor', 'os_lidar'), ('os_sensor', 'os_imu')}, tf
_, gt, _ = next(b.read_messages('/ground_truth/sensor'))
assert (gt.header.frame_id, gt.child_frame_id) == ('world', 'os_sensor')
_, gt, _ = next(b.read_messages('/ground_truth/base'))
assert (gt.header.frame_id, gt.child_frame_id) == ('world', 'base_link')
print('bag ok')
)PY";
  std::ofstream(dir_ / "check_bag.py") << script;
  const std::string log = path("check_bag.log");
  const int rc = std::system((python + " " + path("check_bag.py") + " " + path("sim.bag") + " > " + log + " 2>&1").c_str());
  EXPECT_EQ(rc, 0) << read_text(log);
  EXPECT_NE(read_text(log).find("bag ok"), std::string::npos) << read_text(log);
}

TEST_F(BagRunTest, StaggeredLayoutRoundTripsToo) {
  // lidar.cloud_layout staggered_zero: zeros for no return, measurement order; the same odometry as in memory
  std::string yaml = kScenario;
  yaml.replace(yaml.find("rate_hz: 10}"), 12, "rate_hz: 10, cloud_layout: staggered_zero}");
  yaml.replace(yaml.find("duration: 3.5"), 13, "duration: 1.5");
  std::ofstream(dir_ / "staggered.yaml") << yaml;
  ASSERT_EQ(kfsim("simulate " + path("staggered.yaml") + " --bag " + path("staggered.bag")).code, 0);
  const Result memory = kfsim("run " + path("staggered.yaml") + " --out " + path("st_memory"));
  const Result bag = kfsim("run " + path("staggered.yaml") + " --bag " + path("staggered.bag") + " --out " +
                           path("st_bag"));
  ASSERT_EQ(memory.code, 0) << memory.output;
  ASSERT_EQ(bag.code, 0) << bag.output;
  EXPECT_EQ(read_text(dir_ / "st_memory/paper/estimate_tum.txt"), read_text(dir_ / "st_bag/paper/estimate_tum.txt"));
}

TEST_F(BagRunTest, BadInputIsAClearErrorAndNothingIsReplaced) {
  // not a bag
  std::ofstream(dir_ / "notes.bag") << "plain text\n";
  Result r = kfsim("run --bag " + path("notes.bag") + " --out " + path("bad1"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find(path("notes.bag") + ": is not a ROS bag"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "bad1"));

  // a missing topic names the file, the topic and what the bag has
  r = kfsim("run " + path("scenario.yaml") + " --bag " + path("sim.bag") + " --out " + path("bad2") +
            " --topics points=/os_cloud_node/points");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find(path("sim.bag") + ": topic /os_cloud_node/points (points"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("/ouster/points (sensor_msgs/PointCloud2, 35)"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "bad2"));

  // bad option values
  r = kfsim("run --bag " + path("sim.bag") + " --out " + path("bad3") + " --topics lidar=/x");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown role 'lidar'"), std::string::npos) << r.output;
  r = kfsim("run --bag " + path("sim.bag") + " --out " + path("bad3") + " --extrinsic 1,2,3");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--extrinsic '1,2,3'"), std::string::npos) << r.output;
  r = kfsim("simulate " + path("scenario.yaml"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--out DIR, --bag FILE.bag or both"), std::string::npos) << r.output;

  // an existing bag is replaced only with --force, and only if kfsim wrote it
  std::ofstream(dir_ / "short.yaml") << kShortScenario;
  r = kfsim("simulate " + path("short.yaml") + " --bag " + path("sim.bag"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--force"), std::string::npos) << r.output;
  r = kfsim("simulate " + path("short.yaml") + " --bag " + path("notes.bag") + " --force");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("not written by kfsim"), std::string::npos) << r.output;
  EXPECT_EQ(read_text(dir_ / "notes.bag"), "plain text\n");
  ASSERT_EQ(kfsim("simulate " + path("short.yaml") + " --bag " + path("short.bag")).code, 0);
  r = kfsim("simulate " + path("short.yaml") + " --bag " + path("short.bag") + " --force");
  EXPECT_EQ(r.code, 0) << r.output;
  for (const auto& e : fs::directory_iterator(dir_))
    EXPECT_EQ(e.path().filename().string().find(".partial-"), std::string::npos) << e.path();
}

TEST_F(BagRunTest, AFullDiskIsAnErrorThatLeavesNothing) {
  // a 1 MiB disk holds the bag's first cloud at most: kfsim says which file it could not write, exits 2 like every
  // other writer (no abort) and leaves no staging behind, with and without a dataset beside the bag
  std::ofstream(dir_ / "short.yaml") << kShortScenario;
  const SmallDisk disk(dir_ / "small", "1m");
  if (!disk.mounted()) GTEST_SKIP() << "cannot mount a 1 MiB tmpfs here (" << disk.why() << "; needs root)";
  const std::string bag = path("small/x.bag");
  Result r = kfsim("simulate " + path("short.yaml") + " --bag " + bag);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("kfsim: error: " + bag + ": the bag could not be written"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("No space left on device"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("terminate"), std::string::npos) << r.output;
  EXPECT_TRUE(names_in(dir_ / "small").empty()) << r.output;

  r = kfsim("simulate " + path("short.yaml") + " --bag " + bag + " --out " + path("small/ds"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("kfsim: error: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("No space left on device"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("terminate"), std::string::npos) << r.output;
  EXPECT_TRUE(names_in(dir_ / "small").empty()) << r.output;
}

TEST_F(BagRunTest, TheBagAndTheOutputFolderMustNotCollide) {
  // simulate: one path for both, written differently (the cases are io::check_bag_and_folder_apart's, bag_test)
  std::ofstream(dir_ / "short.yaml") << kShortScenario;
  Result r = kfsim("simulate short.yaml --out same/ --bag ./same", dir_);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--bag ./same and --out same/ are one path (" + path("same") + ")"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "same"));

  // run: the bag as its own run folder, or inside the run folder (which --force would replace, bag and all)
  const auto bag_size = fs::file_size(dir_ / "sim.bag");
  r = kfsim("run --bag " + path("sim.bag") + " --out " + path("sim.bag") + " --force");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("are one path"), std::string::npos) << r.output;
  fs::create_directories(dir_ / "old_run");
  fs::create_hard_link(dir_ / "sim.bag", dir_ / "old_run/input.bag");
  r = kfsim("run --bag " + path("old_run/input.bag") + " --out " + path("old_run") + " --force");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("the bag lies inside the run folder"), std::string::npos) << r.output;
  EXPECT_EQ(fs::file_size(dir_ / "old_run/input.bag"), bag_size);
  EXPECT_EQ(fs::file_size(dir_ / "sim.bag"), bag_size);

  // a folder given as the bag is said to be one (the other cases: bag_test)
  r = kfsim("run --bag " + path("old_run") + " --out " + path("run_of_a_folder"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find(path("old_run") + ": is a folder, not a bag file"), std::string::npos) << r.output;
  for (const std::string& name : names_in(dir_)) EXPECT_EQ(name.find(".partial-"), std::string::npos) << name;
}
