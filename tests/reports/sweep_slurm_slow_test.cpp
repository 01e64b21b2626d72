// kfsim sweep on a real Slurm cluster: a single-node cluster (munged, slurmctld, slurmd on localhost, configured in
// a temporary folder by tests/reports/slurm_cluster.sh) runs a 4-run sweep as one job array through sbatch; what
// `kfsim sweep collect` makes of it equals, bit for bit apart from timing fields, what the local executor gives.
// Needs root, slurm-wlm and munge; without them the test is skipped and says why (label slow: CI runs it apart).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "../kfsim_runner.hpp"

namespace fs = std::filesystem;
using kf::test::kfsim;
using kf::test::read_json;
using kf::test::read_text;

namespace {

// drops the fields that hold measured times (sweep.json's "timing_fields") and the sweep file's path
void strip_timing(nlohmann::json& j) {
  if (j.is_object()) {
    j.erase("wall_s");
    j.erase("time_per_scan_ms");
    for (auto& [key, value] : j.items()) strip_timing(value);
  } else if (j.is_array()) {
    for (auto& value : j) strip_timing(value);
  }
}

class SlurmCluster {
 public:
  explicit SlurmCluster(const fs::path& dir) : dir_(dir) {
    const std::string script = std::string(KF_SOURCE_DIR) + "/tests/reports/slurm_cluster.sh";
    const std::string cmd = script + " start '" + dir.string() + "' > '" + (dir / "start.log").string() + "' 2>&1";
    const int status = std::system(cmd.c_str());
    code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    output_ = read_text(dir / "start.log");
  }
  ~SlurmCluster() { stop(); }
  /// Stops the daemons by the pid files in the folder (call before the folder is removed).
  void stop() {
    const std::string cmd =
        std::string(KF_SOURCE_DIR) + "/tests/reports/slurm_cluster.sh stop '" + dir_.string() + "' > /dev/null 2>&1";
    (void)std::system(cmd.c_str());
  }
  int code() const { return code_; }
  const std::string& output() const { return output_; }

 private:
  fs::path dir_;
  int code_ = -1;
  std::string output_;
};

TEST(SweepSlurmSlowTest, JobArrayResultsEqualTheLocalExecutors) {
  const fs::path dir = fs::temp_directory_path() / ("kfsim_slurm_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "cluster");
  SlurmCluster cluster(dir / "cluster");
  if (cluster.code() == 77) GTEST_SKIP() << "no Slurm test cluster here: " << cluster.output();
  ASSERT_EQ(cluster.code(), 0) << cluster.output();
  ::setenv("SLURM_CONF", (dir / "cluster" / "slurm.conf").c_str(), 1);

  std::ofstream(dir / "tiny.yaml") << R"(name: tiny_slurm
base:
  duration: 2
  scene: {type: hallway, hallway: {length: 30, feature_density: 0.1}}
  vehicle: {speed: 2.0, route_mode: scene}
  lidar: {model: os0-32, columns: 512, rate_hz: 10}
  strategies:
    - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}
    - {name: alg1, odometry: {keyframe_policy: descriptor, submap_policy: dlio}}
seeds: [1, 2]
axes:
  scene.hallway.feature_density: [0.0, 0.2]
resources: {cpus: 1, mem_mb: 500, time_min: 5}
)";
  const std::string sweep = (dir / "tiny.yaml").string();
  const auto slurm = kfsim("sweep " + sweep + " --out " + (dir / "slurm").string() + " --slurm --wait");
  ASSERT_EQ(slurm.code, 0) << slurm.output << read_text(dir / "cluster" / "log" / "slurmctld.log");
  EXPECT_NE(slurm.output.find("ended (sbatch exit 0)"), std::string::npos) << slurm.output;
  const auto local = kfsim("sweep " + sweep + " --out " + (dir / "local").string() + " --local -j 2");
  ASSERT_EQ(local.code, 0) << local.output;

  // every array task left its own log, and ran its run once
  int task_logs = 0;
  for (const auto& e : fs::directory_iterator(dir / "slurm" / "slurm"))
    task_logs += e.path().filename().string().rfind("task-", 0) == 0;
  EXPECT_EQ(task_logs, 4);
  nlohmann::json a = read_json(dir / "slurm" / "sweep.json"), b = read_json(dir / "local" / "sweep.json");
  EXPECT_EQ(a["counts"]["ok"], 4);
  strip_timing(a);
  strip_timing(b);
  EXPECT_EQ(a.dump(2), b.dump(2));
  // and the runs' trajectories byte for byte
  for (const char* run : {"0000", "0001", "0002", "0003"})
    for (const char* strategy : {"dlio", "alg1"}) {
      const fs::path f = fs::path("runs") / run / "run" / strategy / "estimate_tum.txt";
      EXPECT_EQ(read_text(dir / "slurm" / f), read_text(dir / "local" / f)) << f;
      EXPECT_FALSE(read_text(dir / "slurm" / f).empty()) << f;
    }
  cluster.stop();
  if (!HasFailure()) fs::remove_all(dir);
}

}  // namespace
