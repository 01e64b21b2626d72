// kfsim sweep end to end with the local executor: bad input fails before any run with a clear message; a sweep's
// collected statistics equal what its runs' metrics.json files say; a sweep stopped by SIGTERM and started again
// executes every run exactly once.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "../kfsim_runner.hpp"
#include "kf/reports/sweep.hpp"
#include "kf/sim/scenario.hpp"

namespace fs = std::filesystem;
using kf::test::kfsim;
using kf::test::read_json;
using kf::test::read_text;

namespace {

// runs of a few seconds: a 2 s drive (1 s of it IMU calibration) in a short hallway, OS0-32 at 512 columns
constexpr const char* kTinyBase = R"(base:
  name: tiny
  duration: 2
  scene: {type: hallway, hallway: {length: 30, feature_density: 0.1}}
  vehicle: {speed: 2.0, route_mode: scene}
  lidar: {model: os0-32, columns: 512, rate_hz: 10}
  strategies:
    - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}
    - {name: alg1, odometry: {keyframe_policy: descriptor, submap_policy: dlio}}
)";

class SweepTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("kfsim_sweep_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  fs::path write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  // the 4-run sweep: two feature densities x two seeds
  fs::path tiny_sweep() {
    return write("tiny.yaml", std::string("name: tiny\n") + kTinyBase +
                                  "seeds: [1, 2]\naxes:\n  scene.hallway.feature_density: [0.0, 0.2]\n");
  }
  fs::path dir_;
};

TEST_F(SweepTest, UnknownAxisFieldIsAnErrorNamingIt) {
  const fs::path f = write("bad.yaml", std::string(kTinyBase) + "axes:\n  scene.hallway.feture_density: [0.1]\n");
  const auto r = kfsim("sweep " + f.string() + " --out " + (dir_ / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown key 'scene.hallway.feture_density'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("bad.yaml"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "out"));  // nothing started
}

TEST_F(SweepTest, EmptyAxisAndUnknownKeysAreErrors) {
  const fs::path empty = write("empty.yaml", std::string(kTinyBase) + "axes:\n  scene.hallway.feature_density: []\n");
  auto r = kfsim("sweep " + empty.string() + " --out " + (dir_ / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("axes.scene.hallway.feature_density: empty axis"), std::string::npos) << r.output;

  const fs::path key = write("key.yaml", std::string(kTinyBase) + "seedz: [1, 2]\n");
  r = kfsim("sweep " + key.string() + " --out " + (dir_ / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("seedz: unknown key"), std::string::npos) << r.output;

  // a value of the wrong type reaches the scenario parser, which names the field and the value
  const fs::path type = write("type.yaml", std::string(kTinyBase) + "axes:\n  scene.hallway.feature_density: [lots]\n");
  r = kfsim("sweep " + type.string() + " --out " + (dir_ / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("scene.hallway.feature_density: got 'lots'"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "out"));
}

// the top-level keys are read over fields() (io's YamlReader): a key given twice, or a value of the wrong type,
// is an error naming the file, line and key instead of being taken silently
TEST_F(SweepTest, TopLevelKeyTwiceOrOfTheWrongTypeIsAnErrorNamingTheLine) {
  const fs::path twice = write("twice.yaml", std::string(kTinyBase) + "seeds: [1]\nseeds: [2]\n");
  auto r = kfsim("sweep " + twice.string() + " --out " + (dir_ / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("twice.yaml:11:1: duplicate key 'seeds' (lines 10 and 11)"), std::string::npos)
      << r.output;

  const fs::path name = write("name.yaml", "name: {a: 1}\n" + std::string(kTinyBase));
  r = kfsim("sweep " + name.string() + " --out " + (dir_ / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("name.yaml:1:7: name: got '{a: 1}', expected a string"), std::string::npos) << r.output;

  const fs::path range = write("range.yaml", std::string(kTinyBase) + "seeds: {from: 1, to: 3, step: 1}\n");
  r = kfsim("sweep " + range.string() + " --out " + (dir_ / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown key 'seeds.step' (known keys here: from, to)"), std::string::npos) << r.output;

  // an empty reference names no strategy (left out, it is the first)
  const fs::path empty = write("empty.yaml", std::string(kTinyBase) + "reference: ''\n");
  r = kfsim("sweep " + empty.string() + " --out " + (dir_ / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("reference: got '', expected one of the strategies' names"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "out"));
}

TEST_F(SweepTest, MoreRunsThanTheLimitNeedYes) {
  const auto r = kfsim("sweep " + tiny_sweep().string() + " --out " + (dir_ / "out").string() + " --max-runs 3");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("4 runs, more than --max-runs 3; pass --yes"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "out"));
}

TEST_F(SweepTest, SbatchMissingOrFailingIsAnError) {
  auto r = kfsim("sweep " + tiny_sweep().string() + " --out " + (dir_ / "a").string() +
                 " --slurm --sbatch /nonexistent/sbatch");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("cannot run '/nonexistent/sbatch'"), std::string::npos) << r.output;
  // an sbatch that refuses the job: its own words are shown
  const fs::path fake = write("sbatch", "#!/bin/sh\necho 'sbatch: error: Batch job submission failed: Invalid "
                                        "partition name specified' >&2\nexit 1\n");
  fs::permissions(fake, fs::perms::owner_all);
  r = kfsim("sweep " + tiny_sweep().string() + " --out " + (dir_ / "b").string() + " --slurm --sbatch " +
            fake.string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("failed (exit 1)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("Invalid partition name specified"), std::string::npos) << r.output;
  // the job array script was written, one task per run
  const std::string script = read_text(dir_ / "b" / "slurm" / "sweep-1.sbatch");
  EXPECT_NE(script.find("#SBATCH --array=0-3\n"), std::string::npos) << script;
  EXPECT_NE(script.find("#SBATCH --cpus-per-task=1\n"), std::string::npos) << script;
}

TEST_F(SweepTest, CollectedStatisticsAreThoseOfTheRuns) {
  const fs::path out = dir_ / "out";
  const auto r = kfsim("sweep " + tiny_sweep().string() + " --out " + out.string() + " --local -j 2");
  ASSERT_EQ(r.code, 0) << r.output;
  const auto s = read_json(out / "sweep.json");
  EXPECT_EQ(s["counts"]["runs"], 4);
  EXPECT_EQ(s["counts"]["ok"], 4);
  ASSERT_EQ(s["cells"].size(), 2u);
  // runs in grid order: density outer, seed inner; each run's resolved scenario holds its values
  for (int i = 0; i < 4; ++i) {
    const std::string yaml = read_text(out / "runs" / ("000" + std::to_string(i)) / "scenario.yaml");
    EXPECT_NE(yaml.find(i < 2 ? "feature_density: 0.0" : "feature_density: 0.2"), std::string::npos) << yaml;
    EXPECT_NE(yaml.find("seed: " + std::to_string(1 + i % 2)), std::string::npos) << yaml;
  }
  // cell 1 (density 0.2), strategy alg1: mean and median of runs 2 and 3's ATE; paired difference alg1 - dlio
  auto ate = [&](int run, int strategy) {
    return read_json(out / "runs" / ("000" + std::to_string(run)) / "run" / "metrics.json")["strategies"][strategy]
        ["metrics"]["ate"]["position_yaw_aligned"]["rmse_m"].get<double>();
  };
  const auto& cell = s["cells"][1];
  EXPECT_EQ(cell["values"]["scene.hallway.feature_density"], "0.2");
  const auto& a = cell["strategies"][1]["metrics"]["ate_4dof_m"];
  EXPECT_EQ(a["n"], 2);
  EXPECT_DOUBLE_EQ(a["mean"].get<double>(), 0.5 * (ate(2, 1) + ate(3, 1)));
  EXPECT_DOUBLE_EQ(a["median"].get<double>(), 0.5 * (ate(2, 1) + ate(3, 1)));
  EXPECT_LE(a["ci95"][0].get<double>(), a["mean"].get<double>());
  EXPECT_GE(a["ci95"][1].get<double>(), a["mean"].get<double>());
  const auto& p = cell["paired"][0];
  EXPECT_EQ(p["difference"], "alg1 - dlio");
  EXPECT_DOUBLE_EQ(p["metrics"]["ate_4dof_m"]["mean"].get<double>(),
                   0.5 * ((ate(2, 1) - ate(2, 0)) + (ate(3, 1) - ate(3, 0))));
  // the report and a figure per metric group along the axis
  const std::string md = read_text(out / "report.md");
  EXPECT_NE(md.find("4 runs ok, 0 failed, 0 not done"), std::string::npos);
  EXPECT_TRUE(fs::exists(out / "plot_scene_hallway_feature_density_accuracy.png"));
  EXPECT_TRUE(fs::exists(out / "plot_scene_hallway_feature_density_map.png"));
  // collect again: the same bytes (no time stamps, seeded bootstrap)
  const std::string before = read_text(out / "sweep.json");
  ASSERT_EQ(kfsim("sweep collect " + out.string()).code, 0);
  EXPECT_EQ(read_text(out / "sweep.json"), before);
  // a finished sweep run again executes nothing
  const auto again = kfsim("sweep " + tiny_sweep().string() + " --out " + out.string());
  EXPECT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("4 done, 0 to run"), std::string::npos) << again.output;
  // another sweep into the same folder is refused
  const fs::path other = write("other.yaml", std::string(kTinyBase) + "seeds: [7, 8]\naxes:\n"
                                                                      "  scene.hallway.feature_density: [0.0, 0.2]\n");
  const auto refused = kfsim("sweep " + other.string() + " --out " + out.string());
  EXPECT_EQ(refused.code, 2) << refused.output;
  EXPECT_NE(refused.output.find("holds a different sweep"), std::string::npos) << refused.output;
}

// An axis of one value only sets a field: no figure along it; with no other axis, the seeds are on x
// mapping values are labelled short (figure tics and tables) by their values; flow YAML where the short labels
// would not tell them apart
TEST_F(SweepTest, MappingValuesGetShortLabels) {
  const auto labels = [&](const std::string& axis) {
    return kf::reports::load_sweep(write("m.yaml", std::string("name: m\n") + kTinyBase + "axes:\n" + axis)).axes[0].labels;
  };
  EXPECT_EQ(labels("  lidar: [{model: os0-32, columns: 512, rate_hz: 10}, {model: os1-128, columns: 512, rate_hz: 20}]\n"),
            (std::vector<std::string>{"os0-32 512 10", "os1-128 512 20"}));
  EXPECT_EQ(labels("  scene.hallway.glass: [{fraction: 0.2}, {transmission: 0.2}]\n"),
            (std::vector<std::string>{"{fraction: 0.2}", "{transmission: 0.2}"}));
}

TEST_F(SweepTest, ASetAxisValueSetsSeveralFieldsTogetherUnderItsLabel) {
  const kf::reports::Sweep sweep = kf::reports::load_sweep(write(
      "s.yaml", std::string("name: s\n") + kTinyBase +
                    "axes:\n  set:\n    - {label: off}\n"
                    "    - {label: both, scene.hallway.feature_density: 0.3, lidar.footprint: {sub_rays: 7}}\n"));
  ASSERT_EQ(sweep.axes.size(), 1u);
  EXPECT_EQ(sweep.axes[0].labels, (std::vector<std::string>{"off", "both"}));
  ASSERT_EQ(sweep.runs.size(), 2u);
  const kf::sim::Scenario off = kf::sim::parse_scenario(sweep.runs[0].scenario_yaml);
  const kf::sim::Scenario both = kf::sim::parse_scenario(sweep.runs[1].scenario_yaml);
  EXPECT_DOUBLE_EQ(off.scene.hallway.feature_density, 0.1);  // the base's
  EXPECT_FALSE(off.lidar.footprint.has_value());
  EXPECT_DOUBLE_EQ(both.scene.hallway.feature_density, 0.3);
  ASSERT_TRUE(both.lidar.footprint.has_value());
  EXPECT_EQ(both.lidar.footprint->sub_rays, 7);
  EXPECT_EQ(both.lidar.columns, 512);  // the rest of the base's block kept
  // a value without a label, or with a key that is not a dotted field, is an error naming it
  for (const std::string bad : {"    - {lidar.columns: 1024}\n", "    - {label: x, lidar..columns: 1024}\n"}) {
    try {
      (void)kf::reports::load_sweep(write("bad.yaml", std::string("name: bad\n") + kTinyBase + "axes:\n  set:\n" + bad));
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find("axes.set[0]"), std::string::npos) << e.what();
    }
  }
}

TEST_F(SweepTest, AxesOfOneValueGetNoFigure) {
  const std::string one_value = "  scene.hallway.wall_reflectivity: [60]\n";
  const fs::path two = write("two.yaml", std::string("name: two\n") + kTinyBase + "seeds: [1]\naxes:\n" +
                                             "  scene.hallway.feature_density: [0.0, 0.2]\n" + one_value);
  auto r = kfsim("sweep " + two.string() + " --out " + (dir_ / "two").string() + " --local -j 2");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir_ / "two" / "plot_scene_hallway_feature_density_0_accuracy.png"));
  EXPECT_FALSE(fs::exists(dir_ / "two" / "plot_scene_hallway_wall_reflectivity_0_accuracy.png"));
  const fs::path one = write("one.yaml", std::string("name: one\n") + kTinyBase + "seeds: [1, 2]\naxes:\n" + one_value);
  r = kfsim("sweep " + one.string() + " --out " + (dir_ / "one").string() + " --local -j 2");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir_ / "one" / "plot_seed_accuracy.png"));
  EXPECT_FALSE(fs::exists(dir_ / "one" / "plot_scene_hallway_wall_reflectivity_accuracy.png"));
}

// lines of @p file that start with @p prefix
int count_lines(const fs::path& file, const std::string& prefix) {
  std::ifstream in(file);
  int n = 0;
  for (std::string line; std::getline(in, line);) n += line.rfind(prefix, 0) == 0;
  return n;
}

TEST_F(SweepTest, StoppedSweepResumesAndRunsEachRunOnce) {
  const fs::path out = dir_ / "out", log = dir_ / "first.log";
  // start the sweep (one run at a time) and stop it with SIGTERM once the first run is done
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    const std::string sweep = tiny_sweep().string(), o = out.string();
    ::execl(KF_KFSIM, KF_KFSIM, "sweep", sweep.c_str(), "--out", o.c_str(), "--local", "-j", "1",
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  while (!fs::exists(out / "runs" / "0000" / "run" / "metrics.json") && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(fs::exists(out / "runs" / "0000" / "run" / "metrics.json")) << read_text(log);
  ::kill(pid, SIGTERM);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status)) << read_text(log);
  EXPECT_EQ(WEXITSTATUS(status), 143) << read_text(log);
  EXPECT_NE(read_text(log).find("run the same command again"), std::string::npos) << read_text(log);
  EXPECT_FALSE(fs::exists(out / "runs" / "0003" / "run" / "metrics.json"));  // it did stop

  // again: the rest runs, the finished ones are skipped
  const auto r = kfsim("sweep " + tiny_sweep().string() + " --out " + out.string() + " --local -j 2");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(read_json(out / "sweep.json")["counts"]["ok"], 4);
  for (int i = 0; i < 4; ++i) {
    const fs::path attempts = out / "runs" / ("000" + std::to_string(i)) / "attempts.log";
    // each run completed exactly once; a run cut short by the signal ended with exit 143 and was run again
    int completed = 0;
    std::ifstream in(attempts);
    for (std::string line; std::getline(in, line);) completed += line.find(" exit 0") != std::string::npos;
    EXPECT_EQ(completed, 1) << "run " << i << ":\n" << read_text(attempts);
    EXPECT_EQ(count_lines(attempts, "start "), count_lines(attempts, "end ")) << read_text(attempts);
  }
  EXPECT_EQ(count_lines(out / "runs" / "0000" / "attempts.log", "start "), 1);  // skipped the second time
}

}  // namespace
