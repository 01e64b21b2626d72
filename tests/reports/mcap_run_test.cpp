// kfsim and ROS 2 bags (FILE.mcap) end to end, as bag_run_test does for ROS 1: a simulated MCAP bag run through
// `kfsim run --bag` gives the in-memory run's trajectories and metrics bit for bit (timing apart); the independent
// reader (tests/io/mcap_read.mjs) finds the topics, counts and stamps the simulation wrote; an unknown extension
// and a full disk are errors naming the file.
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

namespace fs = std::filesystem;

namespace {

using kf::test::kfsim;
using kf::test::read_json;
using kf::test::read_text;
using kf::test::without_timing;
using Result = kf::test::KfsimResult;
using kf::test::kShortScenario;
using kf::test::SmallDisk;
constexpr const char* kScenario = kf::test::kRoundTripScenario;

/// One simulated MCAP bag shared by the tests of this file (simulated once).
class McapRunTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("kfsim_mcap_run_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "scenario.yaml") << kScenario;
    simulate_ = kfsim("simulate " + path("scenario.yaml") + " --bag " + path("sim.mcap") + " --out " + path("ds"));
  }
  static void TearDownTestSuite() {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  void SetUp() override { ASSERT_EQ(simulate_.code, 0) << simulate_.output; }
  static std::string path(const std::string& name) { return (dir_ / name).string(); }

  static inline fs::path dir_;
  static inline Result simulate_;
};

}  // namespace

TEST_F(McapRunTest, RunOnTheSimulatedBagEqualsTheInMemoryRun) {
  EXPECT_NE(simulate_.output.find("bag " + path("sim.mcap")), std::string::npos) << simulate_.output;
  const Result memory = kfsim("run " + path("scenario.yaml") + " --out " + path("memory"));
  const Result bag = kfsim("run " + path("scenario.yaml") + " --bag " + path("sim.mcap") + " --out " + path("bag"));
  ASSERT_EQ(memory.code, 0) << memory.output;
  ASSERT_EQ(bag.code, 0) << bag.output;
  EXPECT_NE(bag.output.find("extrinsic from /tf_static os_imu <- os_sensor"), std::string::npos) << bag.output;

  kf::test::expect_bag_run_equals_memory_run(dir_ / "memory", dir_ / "bag");
}

TEST_F(McapRunTest, TheIndependentReaderFindsWhatTheSimulationWrote) {
  const char* prefix_env = std::getenv("KF_MCAP_NPM_PREFIX");
  const fs::path prefix = prefix_env != nullptr ? fs::path(prefix_env) : fs::path(KF_MCAP_NPM_PREFIX);
  if (std::system("node --version > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "node not found: install Debian's nodejs to run the independent MCAP reader";
  if (!fs::exists(prefix / "node_modules/@mcap/core") ||
      !fs::exists(prefix / "node_modules/@foxglove/rosmsg2-serialization"))
    GTEST_SKIP() << "npm packages missing in " << prefix.string()
                 << "/node_modules: run .ci/run's npm install step or set KF_MCAP_NPM_PREFIX";
  const std::string out = path("node.json"), err = path("node.err");
  const int rc = std::system(("node '" KF_SOURCE_DIR "/tests/io/mcap_read.mjs' '" + prefix.string() + "' '" +
                              path("sim.mcap") + "' > '" + out + "' 2> '" + err + "'").c_str());
  ASSERT_EQ(rc, 0) << read_text(err);
  const nlohmann::json j = nlohmann::json::parse(read_text(out));
  // the topics of the ROS 1 bag, with their counts: 35 scans at 10 Hz, the IMU at 200 Hz, the base at 100 Hz
  const auto& t = j["topics"];
  EXPECT_EQ(t["/ouster/points"]["count"], 35);
  EXPECT_EQ(t["/ouster/imu"]["count"], 701);
  EXPECT_EQ(t["/ground_truth/sensor"]["count"], 35);
  EXPECT_EQ(t["/ouster/metadata"]["count"], 1);
  EXPECT_EQ(t["/tf_static"]["count"], 1);
  EXPECT_TRUE(t.contains("/ground_truth/base"));
  constexpr long long kOffset = 1'700'000'000LL * 1'000'000'000LL;
  EXPECT_EQ(t["/ouster/imu"]["firstStamp"], std::to_string(kOffset));
  EXPECT_EQ(t["/ouster/imu"]["lastStamp"], std::to_string(kOffset + 3'500'000'000LL));
  EXPECT_EQ(t["/ouster/points"]["firstStamp"], std::to_string(kOffset));
  EXPECT_EQ(t["/ground_truth/sensor"]["firstStamp"], t["/ouster/points"]["firstStamp"]);
  EXPECT_EQ(t["/ground_truth/sensor"]["lastStamp"], t["/ouster/points"]["lastStamp"]);
  EXPECT_EQ(j["channels"]["/ouster/points"]["schema"], "sensor_msgs/msg/PointCloud2");
  EXPECT_EQ(j["header"]["profile"], "ros2");
  EXPECT_GT(j["statistics"]["chunkCount"].get<int>(), 1);
}

TEST_F(McapRunTest, AnUnknownExtensionAndAFullDiskAreErrorsNamingTheFile) {
  std::ofstream(dir_ / "short.yaml") << kShortScenario;
  Result r = kfsim("simulate " + path("short.yaml") + " --bag " + path("x.db3"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find(path("x.db3") + ": unknown bag format '.db3'"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "x.db3"));
  r = kfsim("run --bag " + path("x.db3") + " --out " + path("x_run"));
  EXPECT_EQ(r.code, 2) << r.output;

  // 256 kB: less than the compressed clouds
  const SmallDisk disk(dir_ / "small", "256k");
  if (!disk.mounted()) GTEST_SKIP() << "cannot mount a 256 kB tmpfs here (" << disk.why() << "; needs root)";
  const std::string bag = path("small/x.mcap");
  r = kfsim("simulate " + path("short.yaml") + " --bag " + bag);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("kfsim: error: " + bag + ": the bag could not be written"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("No space left on device"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("terminate"), std::string::npos) << r.output;
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(dir_ / "small")) left.push_back(e.path().filename().string());
  EXPECT_TRUE(left.empty()) << r.output;
}

TEST_F(McapRunTest, ScoreReadsTheBagsTruthAndAnEstimateTopic) {
  // kfsim score on a ROS 2 bag: its own truth as the estimate scores zero; the format is found by the magic
  const Result r = kfsim("score " + path("sim.mcap") + " --estimate " + path("sim.mcap") +
                         " --topic /ground_truth/sensor --no-snapshots --out " + path("score"));
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json j = read_json(dir_ / "score/metrics.json");
  EXPECT_EQ(j["input"]["format"], "bag");
  EXPECT_NEAR(j["strategies"][0]["metrics"]["ate"]["position_yaw_aligned"]["rmse_m"].get<double>(), 0.0, 1e-12);
}
