// Alg. 1's defaults (descriptor weight, alpha, max_gap, local_radius) are the ones the rule of
// reports/tradeoffs/unit_weight/README.md picks from the committed calibration runs (seeds 1-3 of the forest and
// campus loops, OS0-32): reports/tradeoffs/unit_weight/runs_os0.csv and reports/tradeoffs/local_radius/runs_os0.csv.
// Of the candidates whose geometric-mean 4-DoF ATE ratio to dlio over the calibration seeds is at most 1.1 in every
// scene, the one with the smallest geometric-mean keyframe ratio over all calibration drives. (One drive's ratio
// spreads 0.3-2.5x between seeds, reports/tradeoffs/overlap: hence means over seeds.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "kf/core/descriptor.hpp"
#include "kf/core/keyframe_policies.hpp"

namespace fs = std::filesystem;

namespace {

/// A candidate's settings, from its strategy name: "alg1" (range weights, alpha 0.14, no gap), "uA" (unit
/// weights, alpha A), "uAgG" (unit weights, alpha A, max_gap G m), "uArR" (unit weights, alpha A, local_radius R m).
struct Candidate {
  std::string weight;
  double alpha = 0.0, max_gap_m = 0.0, local_radius_m = 0.0;
};
bool parse(const std::string& name, Candidate& c) {
  if (name == "alg1") {
    c = {"range", 0.14, 0.0, 0.0};
    return true;
  }
  if (name.size() < 2 || name[0] != 'u') return false;
  const std::size_t g = name.find('g'), r = name.find('r');
  const std::size_t end = std::min(g, r);
  c.weight = "unit";
  c.alpha = std::stod(name.substr(1, end == std::string::npos ? std::string::npos : end - 1));
  c.max_gap_m = g == std::string::npos ? 0.0 : std::stod(name.substr(g + 1));
  c.local_radius_m = r == std::string::npos ? 0.0 : std::stod(name.substr(r + 1));
  return true;
}

/// One row of runs_os0.csv: scenario, seed, strategy, keyframes, keyframe_mb, ate_4dof_m, ate_se3_m.
struct Row {
  std::string scenario, strategy;
  int seed = 0;
  double keyframes = 0.0, ate = 0.0;
};
std::vector<Row> read_runs(const fs::path& file) {
  std::ifstream in(file);
  EXPECT_TRUE(in) << file;
  std::vector<Row> rows;
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "scenario,seed,strategy,keyframes,keyframe_mb,ate_4dof_m,ate_se3_m") << file;
  while (std::getline(in, line)) {
    std::stringstream s(line);
    std::vector<std::string> f;
    for (std::string cell; std::getline(s, cell, ',');) f.push_back(cell);
    EXPECT_EQ(f.size(), 7u) << file << ": " << line;
    if (f.size() != 7) continue;
    rows.push_back({f[0], f[2], std::stoi(f[1]), std::stod(f[3]), std::stod(f[5])});
  }
  return rows;
}

}  // namespace

TEST(TradeoffRule, DefaultsAreTheRulesChoiceOnTheCalibrationRuns) {
  const fs::path tradeoffs = fs::path(KF_SOURCE_DIR) / "reports" / "tradeoffs";
  std::vector<Row> rows;
  for (const char* folder : {"unit_weight", "local_radius"})
    for (const Row& r : read_runs(tradeoffs / folder / "runs_os0.csv")) rows.push_back(r);
  // dlio's figures per calibration drive (scenario, seed); every file's dlio rows are the same runs, bit for bit
  std::map<std::pair<std::string, int>, Row> dlio;
  for (const Row& r : rows)
    if (r.strategy == "dlio" && r.seed <= 3) {
      const auto [it, added] = dlio.emplace(std::make_pair(r.scenario, r.seed), r);
      if (!added) {
        EXPECT_EQ(it->second.keyframes, r.keyframes) << r.scenario << " seed " << r.seed;
        EXPECT_EQ(it->second.ate, r.ate) << r.scenario << " seed " << r.seed;
      }
    }
  ASSERT_EQ(dlio.size(), 6u) << "two scenes x seeds 1-3";
  // per candidate: the sums of log ratios over the calibration drives, per scene for the ATE
  struct Sums {
    double log_kf = 0.0;
    std::map<std::string, std::pair<double, int>> log_ate;  // scene -> (sum, drives)
    int n = 0;
  };
  std::map<std::string, Sums> sums;
  for (const Row& r : rows) {
    Candidate c;
    if (r.seed > 3 || !parse(r.strategy, c)) continue;
    const Row& d = dlio.at({r.scenario, r.seed});
    Sums& s = sums[r.strategy];
    s.log_kf += std::log(r.keyframes / d.keyframes);
    s.log_ate[r.scenario].first += std::log(r.ate / d.ate);
    ++s.log_ate[r.scenario].second;
    ++s.n;
  }
  ASSERT_GE(sums.size(), 5u);
  std::string best;
  double best_kf = 1e9;
  for (const auto& [name, s] : sums) {
    ASSERT_EQ(s.n, 6) << name << " lacks a calibration drive";
    const double kf = std::exp(s.log_kf / s.n);
    bool accurate = true;
    std::string ates;
    for (const auto& [scene, sum] : s.log_ate) {
      const double ate = std::exp(sum.first / sum.second);
      accurate = accurate && ate <= 1.1;
      ates += " " + scene + " x" + std::to_string(ate).substr(0, 4);
    }
    std::printf("rule %-10s keyframes x%.2f  ATE%s%s\n", name.c_str(), kf, ates.c_str(), accurate ? "" : "  (> 1.1)");
    if (accurate && kf < best_kf) best = name, best_kf = kf;
  }
  ASSERT_FALSE(best.empty()) << "no candidate within 1.1x of dlio's ATE";
  Candidate choice;
  ASSERT_TRUE(parse(best, choice));
  std::printf("rule picks %s\n", best.c_str());
  EXPECT_EQ(kf::DescriptorConfig{}.weight, choice.weight);
  EXPECT_DOUBLE_EQ(kf::DescriptorKeyframeConfig{}.alpha, choice.alpha);
  EXPECT_DOUBLE_EQ(kf::DescriptorKeyframeConfig{}.max_gap_m, choice.max_gap_m);
  EXPECT_DOUBLE_EQ(kf::DescriptorKeyframeConfig{}.local_radius_m, choice.local_radius_m);
}
