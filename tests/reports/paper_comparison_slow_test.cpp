// The paper's two comparisons (Sec. V) end to end on simulated ground truth, on drives the algorithms were not
// tuned on (alpha from reports/tradeoffs, beta from reports/degeneracy; these use the shipped scenarios), every
// strategy on DLIO's front end:
//   1. keyframe selection: Alg. 1 (descriptor) against DLIO's adaptive rule, both with DLIO's submap;
//   2. submap generation with identical keyframes (every 5 m): Alg. 2 (submodular, and the steady variant beyond
//      the paper) against DLIO's submap.
// The directions the paper reports are asserted with margins; the measured table is printed.
#include "kf/reports/comparison.hpp"
#include "kf/reports/run.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "kf/sim/scenario.hpp"

using namespace kf;
namespace fs = std::filesystem;

namespace {

const char* kStrategies = R"(
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
  - {name: fixed5_steady, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular_steady}}
)";

// a shipped scenario with its duration and sensor replaced, and the four strategies
sim::Scenario scenario(const std::string& name, double duration_s, const std::string& lidar) {
  const std::string path = std::string(KF_SOURCE_DIR) + "/scenes/scenarios/" + name + ".yaml";
  sim::Scenario s = sim::load_scenario(path);
  const sim::Scenario strategies = sim::parse_scenario(std::string("lidar: ") + lidar + kStrategies, "strategies");
  s.duration = duration_s;
  s.lidar = strategies.lidar;
  s.strategies = strategies.strategies;
  return s;
}

const nlohmann::json& strategy(const nlohmann::json& m, const std::string& name) {
  for (const auto& s : m["strategies"])
    if (s["name"] == name) return s["metrics"];
  throw std::runtime_error("no strategy " + name);
}

double at(const nlohmann::json& m, const char* pointer) { return m[nlohmann::json::json_pointer(pointer)].get<double>(); }

void compare(const sim::Scenario& s) {
  const fs::path out = fs::temp_directory_path() / ("kf_paper_" + s.name + "_" + std::to_string(::getpid()));
  const io::RunMetrics run = reports::run_experiment(s, out, true, 2);
  const nlohmann::json m = io::to_json(run);  // the figures below by their metrics.json pointers
  std::printf("[ %s, %s %dx%d, %.0f s ]\n%s", s.name.c_str(), s.lidar.model.c_str(), s.lidar.columns,
              s.lidar.rate_hz, s.duration, reports::comparison_table(run.strategies).c_str());
  fs::remove_all(out);
  EXPECT_FALSE(m["vehicle"]["off_route"].get<bool>());
  for (const auto& st : m["strategies"]) EXPECT_EQ(st["metrics"]["scans_not_ok"], 0) << st["name"];

  // 1. Alg. 1 at the default alpha keeps DLIO's accuracy; it does so with more keyframes than DLIO's adaptive
  //    rule (reports/tradeoffs/README.md: the paper's saving is not reproduced at matched accuracy), so only the
  //    accuracy and a bound on the keyframes are asserted
  const auto& dlio = strategy(m, "dlio");
  const auto& alg1 = strategy(m, "alg1");
  EXPECT_LE(at(alg1, "/keyframes/count"), 3.0 * at(dlio, "/keyframes/count"));
  EXPECT_LT(at(alg1, "/ate/position_yaw_aligned/rmse_m"), 1.5 * at(dlio, "/ate/position_yaw_aligned/rmse_m") + 0.02);

  // 2. with the same keyframes, Alg. 2's submaps hold far fewer keyframes and constrain the weakest direction
  //    at least as well (lambda_min per correspondence, same definition for both)
  //    (the steady variant too, on its 300-point sample)
  const auto& fixed_dlio = strategy(m, "fixed5_dlio");
  for (const char* name : {"fixed5_alg2", "fixed5_steady"}) {
    const auto& alg2 = strategy(m, name);
    EXPECT_EQ(at(fixed_dlio, "/keyframes/count"), at(alg2, "/keyframes/count")) << name;
    EXPECT_LT(at(alg2, "/submap_keyframes/mean"), 0.8 * at(fixed_dlio, "/submap_keyframes/mean")) << name;
    EXPECT_GT(at(alg2, "/lambda_min_tt_per_correspondence/mean"),
              0.95 * at(fixed_dlio, "/lambda_min_tt_per_correspondence/mean")) << name;
  }
}

}  // namespace

// (short drives in the 512 x 10 modes keep the suite within CI's budget; README has the longer runs)
// campus over 60 s: on its first 30 s Alg. 1 kept 17 keyframes to DLIO's 15 (the start dominates a short drive)
TEST(PaperComparison, CampusOs0_32) { compare(scenario("campus", 60.0, "{model: os0-32, columns: 1024, rate_hz: 10}")); }

TEST(PaperComparison, ForestOs1_128) { compare(scenario("forest", 30.0, "{model: os1-128, columns: 512, rate_hz: 10}")); }

TEST(PaperComparison, HallwayWithSparseFeatures) {
  compare(scenario("hallway", 20.0, "{model: os1-128, columns: 512, rate_hz: 10}"));
}
