// kf_io's run metrics: metrics.json read and written through the blocks' fields() (JsonWriter, JsonReader); a
// file read and written again is the same bytes, a figure without data is null both ways, and a file that is
// not a run's metrics is an error naming the file and the field.
#include "kf/io/run_metrics.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using namespace kf::io;

namespace {

std::string read(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// the error a read of @p text (as FILE) gives, "" for none
std::string run_error_of(const nlohmann::json& j) {
  try {
    run_metrics_from_json(j, "run/metrics.json");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

// a strategy's metrics without ground truth: no ATE, no RPE, no path length
StrategyMetrics without_truth() {
  StrategyMetrics m;
  m.scans = 12;
  m.status_counts = {{"ok", 11}, {"imu_calibrating", 1}};
  m.keyframes.policy = "dlio_adaptive";
  m.keyframes.reasons = {{"first", 1}};
  m.submap.policy = "dlio";
  m.time_ms["total"] = TimeSummary{11, 2.5, 2.0, 4.0, 5.0};
  m.degenerate.flag_threshold = 7.0;
  return m;
}

class RunMetricsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("run_metrics_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(RunMetricsTest, AKfsimRunsMetricsReadAndWrittenAgainAreTheSameBytes) {
  // committed runs (kfsim run's output; kfsim-run-4 or -5 and, the last, kfsim-run-3), top level and one
  // strategy's file
  for (const char* run : {"reports/paper_campus", "reports/paper_forest", "reports/tradeoffs/runs/campus_long_s11"}) {
    const fs::path file = fs::path(KF_SOURCE_DIR) / run / "metrics.json";
    const RunMetrics m = read_run_metrics(file);
    ASSERT_FALSE(m.strategies.empty()) << file;
    write_metrics(dir_ / "metrics.json", m);
    // written again it is the same bytes (an older file: those of its kfsim-run-6 form)
    EXPECT_EQ(read(dir_ / "metrics.json"), metrics_text(upgraded_run_metrics(nlohmann::json::parse(read(file)))))
        << file;
    write_metrics(dir_ / "strategy.json", m.strategies.front().metrics);
    EXPECT_EQ(read_strategy_metrics(dir_ / "strategy.json").scans, m.strategies.front().metrics.scans);
    EXPECT_EQ(metrics_text(upgraded_run_metrics(nlohmann::json::parse(read(file)))["strategies"][0]["metrics"]),
              read(dir_ / "strategy.json"));
  }
}

TEST_F(RunMetricsTest, AnOlderFileReadsWithTheLaterBlocksNullAndARun5FileMustHaveThem) {
  // a committed kfsim-run-3 file (the trade-off study's runs were made before kfsim-run-4)
  const fs::path file = fs::path(KF_SOURCE_DIR) / "reports/tradeoffs/runs/campus_long_s11/metrics.json";
  nlohmann::json j = nlohmann::json::parse(read(file));
  ASSERT_EQ(j["format"], "kfsim-run-3");
  const RunMetrics m = run_metrics_from_json(j, "old");
  EXPECT_EQ(m.format, kRunMetricsFormat);
  EXPECT_FALSE(m.strategies.front().metrics.degenerate_stretches.has_value());
  EXPECT_FALSE(m.strategies.front().metrics.corridor.has_value());
  EXPECT_FALSE(m.strategies.front().metrics.descriptor_overlap.has_value());
  EXPECT_FALSE(m.strategies.front().metrics.map_check.has_value());
  // the same content labelled kfsim-run-6 lacks the new keys: an error naming the key
  j["format"] = kRunMetricsFormat;
  try {
    (void)run_metrics_from_json(j, "new");
    FAIL() << "a kfsim-run-6 file without degenerate_stretches was read";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("degenerate_stretches: missing"), std::string::npos) << e.what();
  }
}

TEST_F(RunMetricsTest, AFigureWithoutDataIsNullAndReadsBackAsAbsent) {
  StrategyMetrics m = without_truth();
  RpeMetrics rpe;
  rpe.per_length.push_back({100.0, 0, std::nullopt, std::nullopt});
  m.rpe = RpeBlock{rpe, rpe};
  const nlohmann::json j = to_json(m);
  EXPECT_TRUE(j["ate"].is_null());
  EXPECT_TRUE(j["path_length_m"].is_null());
  EXPECT_TRUE(j["submap_keyframes"]["mean"].is_null());
  EXPECT_TRUE(j["rpe"]["kitti"]["per_length"][0]["translation_percent"].is_null());
  EXPECT_EQ(j["keyframes"]["policy_figures"], nlohmann::json::object());  // an empty map is {}

  const StrategyMetrics back = strategy_metrics_from_json(j, "m.json");
  EXPECT_FALSE(back.ate);
  EXPECT_FALSE(back.path_length_m);
  EXPECT_FALSE(back.submap_keyframes.mean);
  ASSERT_TRUE(back.rpe);
  ASSERT_EQ(back.rpe->kitti.per_length.size(), 1u);
  EXPECT_FALSE(back.rpe->kitti.per_length[0].translation_percent);
  EXPECT_DOUBLE_EQ(back.rpe->kitti.per_length[0].length_m, 100.0);
  EXPECT_EQ(back.status_counts.at("imu_calibrating"), 1);
  EXPECT_DOUBLE_EQ(back.time_ms.at("total").p95, 4.0);
  EXPECT_EQ(to_json(back).dump(), j.dump());
}

TEST_F(RunMetricsTest, TheInputBlockIsWrittenOnlyWhenThereIsOne) {
  RunMetrics run;
  run.strategies.push_back({"dlio", without_truth()});
  EXPECT_FALSE(to_json(run).contains("input"));
  EXPECT_TRUE(to_json(run)["vehicle"].is_null());
  run.input = nlohmann::json{{"kind", "bag"}};
  const RunMetrics back = run_metrics_from_json(to_json(run), "m.json");
  ASSERT_TRUE(back.input);
  EXPECT_EQ((*back.input)["kind"], "bag");
  EXPECT_EQ(back.strategies.at(0).name, "dlio");
  EXPECT_FALSE(run_metrics_from_json(to_json(RunMetrics{}), "m.json").input);
}

TEST_F(RunMetricsTest, AMissingOrWrongFieldIsAnErrorNamingTheFileAndTheField) {
  RunMetrics run;
  run.strategies.push_back({"dlio", without_truth()});
  nlohmann::json j = to_json(run);
  j["strategies"][0]["metrics"]["keyframes"].erase("count");
  EXPECT_EQ(run_error_of(j), "run/metrics.json: strategies[0].metrics.keyframes.count: missing");

  j = to_json(run);
  j["strategies"][0]["metrics"]["scans"] = -3;
  EXPECT_EQ(run_error_of(j), "run/metrics.json: strategies[0].metrics.scans: got '-3', expected an integer >= 0");
  j = to_json(run);
  j["strategies"][0]["metrics"]["time_ms"]["total"]["mean"] = "fast";
  EXPECT_EQ(run_error_of(j),
            "run/metrics.json: strategies[0].metrics.time_ms.total.mean: got '\"fast\"', expected a number");
  j = to_json(run);
  j["strategies"][0]["metrics"]["status_counts"]["ok"] = 1.5;
  EXPECT_EQ(run_error_of(j), "run/metrics.json: strategies[0].metrics.status_counts.ok: got '1.5', expected an integer");
  j = to_json(run);
  j["vehicle"] = 1;
  EXPECT_EQ(run_error_of(j), "run/metrics.json: vehicle: got '1', expected an object");
  j = to_json(run);
  j["colour"] = "red";
  EXPECT_EQ(run_error_of(j), "run/metrics.json: colour: unknown key");
}

TEST_F(RunMetricsTest, AFileThatIsNotJsonOrMissingIsNamed) {
  const fs::path file = dir_ / "metrics.json";
  try {
    read_run_metrics(file);
    FAIL() << "read a missing file";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).find(file.string() + ": missing"), 0u) << e.what();
  }
  std::ofstream(file) << "{ not json";
  try {
    read_run_metrics(file);
    FAIL() << "read a broken file";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).find(file.string() + ": not valid JSON"), 0u) << e.what();
  }
  std::ofstream(file) << "[1, 2]";
  EXPECT_THROW(read_metrics_document(file), ConfigError);
}

}  // namespace
