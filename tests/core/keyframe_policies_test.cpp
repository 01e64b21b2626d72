// tests for core/src/keyframe_policies.cpp: the keyframe baselines and Alg. 1
#include "kf/core/keyframe_policies.hpp"
#include "kf/core/descriptor.hpp"

#include <gtest/gtest.h>
#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <memory>
#include <numeric>
#include <random>
#include <span>
#include <stdexcept>
#include <string>

namespace kf {
namespace {

constexpr double kPi = 3.14159265358979323846;

Iso3d make_pose(const Vec3d& t, double yaw_deg = 0.0) {
  Iso3d T = Iso3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_deg * kPi / 180.0, Vec3d::UnitZ()).toRotationMatrix();
  T.translation() = t;
  return T;
}

// runs a policy over a pose sequence and returns the indices of the scans that became keyframes
std::vector<int> run_policy(KeyframePolicy& policy, const std::vector<Iso3d>& poses, double spaciousness_m) {
  std::vector<KeyframeInfo> keyframes;
  std::vector<int> added;
  ScanStats stats;
  stats.spaciousness_m = spaciousness_m;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (policy.should_add(poses[i], stats, keyframes)) {
      keyframes.push_back(KeyframeInfo{static_cast<int>(keyframes.size()), 0, poses[i], {}});
      added.push_back(static_cast<int>(i));
    }
  }
  return added;
}


// ------------------------------------------------------------------------------------------------------------
// keyframe policies

TEST(FixedDistanceKeyframes, StraightLineEverySixMetres) {
  // 1 m steps: with D = 5 m a keyframe needs a distance > 5, i.e. 6 m past the previous one; rotation is ignored
  std::vector<Iso3d> poses;
  for (int i = 0; i <= 20; ++i) poses.push_back(make_pose(Vec3d(i, 0.0, 0.0), 30.0 * i));
  FixedDistanceKeyframePolicy policy;
  EXPECT_EQ(run_policy(policy, poses, 0.0), (std::vector<int>{0, 6, 12, 18}));
  EXPECT_STREQ(policy.name(), "fixed");
}

TEST(FixedDistanceKeyframes, NearestKeyframeNotLast) {
  // drive out 8 m and back: coming back, the keyframes laid on the way out are near, so none is added
  std::vector<Iso3d> poses;
  for (int i = 0; i <= 8; ++i) poses.push_back(make_pose(Vec3d(i, 0.0, 0.0)));
  for (int i = 7; i >= 0; --i) poses.push_back(make_pose(Vec3d(i, 0.5, 0.0)));
  FixedDistanceKeyframePolicy policy(FixedDistanceKeyframeConfig{3.0});
  EXPECT_EQ(run_policy(policy, poses, 0.0), (std::vector<int>{0, 4, 8}));
}

// straight 1 m steps along x to x = 4, then turning in place at x = 4 in 20 deg steps to 180 deg
std::vector<Iso3d> straight_then_turn() {
  std::vector<Iso3d> poses;
  for (int i = 0; i <= 4; ++i) poses.push_back(make_pose(Vec3d(i, 0.0, 0.0)));  // scans 0..4
  for (int k = 1; k <= 9; ++k) poses.push_back(make_pose(Vec3d(4.0, 0.0, 0.0), 20.0 * k));  // scans 5..13
  return poses;
}

TEST(DlioKeyframes, AdaptiveDistanceAndRotationWithFewNearby) {
  // m = 1 m: D = 1; keyframes at x = 0, 2, 4 (d > 1); turning at x = 4 the rotation to the nearest keyframe
  // (the one at x = 4) passes 45 deg at 60 deg (scan 7), with only that keyframe within 1.5 m: a keyframe. From
  // then on two keyframes lie at distance 0 (the nearest is the lower id, yaw 0) so no more rotation keyframes.
  DlioKeyframePolicy policy;
  EXPECT_EQ(run_policy(policy, straight_then_turn(), 1.0), (std::vector<int>{0, 2, 4, 7}));
  EXPECT_DOUBLE_EQ(policy.distance_threshold_m(), 1.0);
  EXPECT_STREQ(policy.name(), "dlio_adaptive");
}

TEST(DlioKeyframes, LargerThresholdCountsNearbyWithinOneAndAHalf) {
  // m = 2 m: D = 2; keyframes at x = 0, 3; at x = 4 the nearest keyframe (x = 3, 1 m) is the only one within
  // 3 m, so turning past 45 deg (scan 7) adds one
  DlioKeyframePolicy policy;
  EXPECT_EQ(run_policy(policy, straight_then_turn(), 2.0), (std::vector<int>{0, 3, 7}));
  // with two keyframes within 1.5 D = 3 m no rotation keyframe: keyframes at x = 0 and 2.5 (scans 0, 5); at
  // x = 1 both are within 3 m (scan 6, turned 90 deg: none); at x = 4 only x = 2.5 is (scan 7: one)
  std::vector<Iso3d> poses;
  for (int i = 0; i <= 5; ++i) poses.push_back(make_pose(Vec3d(0.5 * i, 0.0, 0.0)));
  poses.push_back(make_pose(Vec3d(1.0, 0.0, 0.0), 90.0));
  poses.push_back(make_pose(Vec3d(4.0, 0.0, 0.0), 90.0));
  DlioKeyframePolicy second;
  EXPECT_EQ(run_policy(second, poses, 2.0), (std::vector<int>{0, 5, 7}));
}

TEST(DlioKeyframes, ThresholdIsClampedSpaciousness) {
  DlioKeyframePolicy policy;
  const std::vector<KeyframeInfo> none;
  ScanStats stats;
  for (const auto& [m, expected] : std::vector<std::pair<double, double>>{{0.1, 0.5}, {3.0, 3.0}, {20.0, 5.0}}) {
    stats.spaciousness_m = m;
    EXPECT_TRUE(policy.should_add(Iso3d::Identity(), stats, none));
    EXPECT_DOUBLE_EQ(policy.distance_threshold_m(), expected);
  }
  // fixed mode ignores spaciousness
  DlioKeyframeConfig config;
  config.adaptive = false;
  config.distance_m = 2.5;
  DlioKeyframePolicy fixed(config);
  stats.spaciousness_m = 0.1;
  fixed.should_add(Iso3d::Identity(), stats, none);
  EXPECT_DOUBLE_EQ(fixed.distance_threshold_m(), 2.5);
}

// ------------------------------------------------------------------------------------------------------------
// the paper's Alg. 1

// random unit descriptors (seeded)
std::vector<std::vector<float>> random_descriptors(int n, int dim, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  std::vector<std::vector<float>> out(static_cast<std::size_t>(n), std::vector<float>(static_cast<std::size_t>(dim)));
  for (auto& d : out) {
    double norm = 0.0;
    std::vector<double> v(static_cast<std::size_t>(dim));
    for (double& x : v) x = normal(rng), norm += x * x;
    for (std::size_t i = 0; i < v.size(); ++i) d[i] = static_cast<float>(v[i] / std::sqrt(norm));
  }
  return out;
}

// f(K) for a set given as indices, in increasing index order (the order keyframes are taken)
double objective_of(const std::vector<std::vector<float>>& desc, const std::vector<int>& set) {
  std::vector<std::span<const float>> spans;
  for (int i : set) spans.emplace_back(desc[static_cast<std::size_t>(i)]);
  return keyframe_objective(spans);
}

// f is monotone and submodular as a function of the SET (the paper's proof: the marginal value of K is its
// distance to the nearest keyframe of the set); checked on random nested sets A subset of B and an element K
// added last, which is how Alg. 1 adds keyframes (in scan order)
TEST(Alg1, ObjectiveIsMonotoneAndSubmodularOnNestedSets) {
  const auto desc = random_descriptors(40, 16, 3);
  std::mt19937 rng(9);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<int> b, a;
    for (int i = 0; i < 39; ++i)
      if (rng() % 2) b.push_back(i);
    for (int i : b)
      if (rng() % 2) a.push_back(i);
    const int k = 39;
    std::vector<int> ak = a, bk = b;
    ak.push_back(k), bk.push_back(k);
    const double gain_a = objective_of(desc, ak) - objective_of(desc, a);
    const double gain_b = objective_of(desc, bk) - objective_of(desc, b);
    if (!a.empty()) {
      EXPECT_GE(gain_a, 0.0);                      // monotone
      EXPECT_GE(gain_a + 1e-12, gain_b) << trial;  // diminishing returns
    }
    EXPECT_GE(objective_of(desc, b) + 1e-12, objective_of(desc, a));  // f(A) <= f(B)
  }
}

// "spaced": a degenerate scan is a keyframe only beyond DLIO's adaptive distance clamp(m, 0.5, 5) m from every
// keyframe; "paper": every degenerate scan is one
TEST(Alg1, SpacedDegeneracyRuleKeepsDliosAdaptiveDistance) {
  const std::vector<float> same(8, 0.5f);  // one descriptor for every scan: only the degeneracy rule can add
  for (const char* rule : {"spaced", "paper"}) {
    DescriptorKeyframeConfig config;
    config.degeneracy_rule = rule;
    DescriptorKeyframePolicy policy(config);
    std::vector<KeyframeInfo> keyframes;
    std::vector<double> added_at;
    for (int i = 0; i < 12; ++i) {
      const double x = 0.5 * i;  // scans every 0.5 m along x, all degenerate, spaciousness 1.6 m
      ScanStats stats;
      stats.descriptor = same;
      stats.spaciousness_m = 1.6;
      stats.degeneracy = config.beta;
      Iso3d T = Iso3d::Identity();
      T.translation() = Vec3d(x, 0.0, 0.0);
      if (!policy.decide(T, stats, keyframes).add) continue;
      keyframes.push_back(KeyframeInfo{static_cast<int>(keyframes.size()), 0, T, same});
      added_at.push_back(x);
    }
    if (std::string(rule) == "paper") {
      EXPECT_EQ(added_at.size(), 12u);
    } else {
      // first at 0, then the first scan farther than 1.6 m from the last keyframe: 2.0, 4.0
      EXPECT_EQ(added_at, (std::vector<double>{0.0, 2.0, 4.0}));
    }
  }
}

// max_gap (beyond the paper): with one descriptor for every scan (a saturated descriptor: nothing looks novel) the
// paper's rule adds only the first scan; max_gap 3 m adds the first scan farther than 3 m from every keyframe, at
// gamma = alpha - d_min = alpha, and an earlier keyframe nearby (a revisit) counts as near
TEST(Alg1, MaxGapAddsWhereEveryKeyframeIsFartherThanIt) {
  const std::vector<float> same(8, 0.5f);
  for (double max_gap : {0.0, 3.0}) {
    DescriptorKeyframeConfig config;
    config.max_gap_m = max_gap;
    config.local_radius_m = 0.0;  // the paper's rule, and max_gap alone
    DescriptorKeyframePolicy policy(config);
    std::vector<KeyframeInfo> keyframes;
    std::vector<double> added_at;
    std::vector<std::string> reasons;
    // out along x every 0.5 m to 10 m, then back: the way back is near the keyframes of the way out
    for (int i = 0; i <= 40; ++i) {
      const double x = 0.5 * (i <= 20 ? i : 40 - i);
      ScanStats stats;
      stats.descriptor = same;
      Iso3d T = Iso3d::Identity();
      T.translation() = Vec3d(x, 0.0, 0.0);
      const KeyframeDecision d = policy.decide(T, stats, keyframes);
      if (!d.add) continue;
      if (!keyframes.empty()) {
        EXPECT_DOUBLE_EQ(d.gamma, config.alpha);
      }
      keyframes.push_back(KeyframeInfo{static_cast<int>(keyframes.size()), 0, T, same});
      added_at.push_back(x);
      reasons.emplace_back(d.reason);
    }
    if (max_gap == 0.0) {
      EXPECT_EQ(added_at, (std::vector<double>{0.0}));
    } else {
      EXPECT_EQ(added_at, (std::vector<double>{0.0, 3.5, 7.0}));
      EXPECT_EQ(reasons, (std::vector<std::string>{"first", "gap", "gap"}));
      EXPECT_DOUBLE_EQ(policy.gamma_sum(), 2 * config.alpha);
    }
  }
}

// local_radius (beyond the paper): a drive along x every 0.5 m whose descriptor repeats every 6 m (a place that
// looks like one 6 m back: aliasing) and otherwise moves 0.1 per metre. The paper's rule takes the first scan
// and the next 0.1-per-metre novel ones up to 1.6 m, then nothing, because every later scan looks like a keyframe
// 6 m or 12 m back. With local_radius 4 m those keyframes are too far to count: a scan is added where no
// keyframe within 4 m is within alpha in descriptor space, at gamma = alpha - d_min (d_min over all keyframes)
TEST(Alg1, LocalRadiusIgnoresLookAlikeKeyframesFartherThanIt) {
  // descriptor of position x: e0 cos + e1 sin of an angle that advances 0.1 rad per metre and wraps every 6 m
  auto descriptor_at = [](double x) {
    const double a = 0.1 * std::fmod(x, 6.0);
    std::vector<float> v(8, 0.0f);
    v[0] = static_cast<float>(std::cos(a));
    v[1] = static_cast<float>(std::sin(a));
    return v;
  };
  for (double radius : {0.0, 4.0}) {
    DescriptorKeyframeConfig config;
    config.alpha = 0.16;
    config.local_radius_m = radius;
    DescriptorKeyframePolicy policy(config);
    std::vector<KeyframeInfo> keyframes;
    std::vector<double> added_at;
    std::vector<std::string> reasons;
    double gamma_sum = 0.0;
    std::deque<std::vector<float>> descriptors;  // KeyframeInfo and ScanStats hold spans: the vectors stay here
    for (int i = 0; i <= 48; ++i) {
      const double x = 0.5 * i;
      const std::vector<float>& desc = descriptors.emplace_back(descriptor_at(x));
      ScanStats stats;
      stats.descriptor = desc;
      Iso3d T = Iso3d::Identity();
      T.translation() = Vec3d(x, 0.0, 0.0);
      const KeyframeDecision d = policy.decide(T, stats, keyframes);
      // a transcription of the rule: d_min over all keyframes, d_local over those within the radius
      double d_all = std::numeric_limits<double>::infinity(), d_local = d_all;
      for (const KeyframeInfo& k : keyframes) {
        const double dk = descriptor_distance(stats.descriptor, k.descriptor);
        d_all = std::min(d_all, dk);
        if (std::abs(k.T_world_sensor.translation().x() - x) <= radius) d_local = std::min(d_local, dk);
      }
      const bool expect = keyframes.empty() || d_all > config.alpha || (radius > 0.0 && d_local > config.alpha);
      EXPECT_EQ(d.add, expect) << "x " << x;
      if (!d.add) continue;
      if (!keyframes.empty() && d_all <= config.alpha) {
        EXPECT_NEAR(d.gamma, config.alpha - d_all, 1e-12) << "x " << x;
      }
      gamma_sum += d.gamma;
      keyframes.push_back(KeyframeInfo{static_cast<int>(keyframes.size()), 0, T, desc});
      added_at.push_back(x);
      reasons.emplace_back(d.reason);
    }
    EXPECT_NEAR(policy.gamma_sum(), gamma_sum, 1e-12);
    if (radius == 0.0) {
      // alpha 0.16: the chord 2 sin(0.05 x) passes 0.16 after 1.6 m of angle; nothing after the first wrap
      EXPECT_EQ(added_at, (std::vector<double>{0.0, 2.0, 4.0}));
    } else {
      // the same keyframes in the first 6 m, then every scan where the keyframes within 4 m all look different
      EXPECT_GT(added_at.size(), 3u);
      EXPECT_EQ(std::count(reasons.begin(), reasons.end(), "aliased"), static_cast<long>(added_at.size()) - 3);
      for (std::size_t i = 1; i < added_at.size(); ++i) {
        EXPECT_LE(added_at[i] - added_at[i - 1], 4.5) << "a hole after x " << added_at[i - 1];
      }
    }
  }
}

// the rules, the gamma bookkeeping, and the proposition f(K) >= (alpha / 2) f(K*) - sum gamma against the
// brute-force optimum over every keyframe set of the same size drawn from the same scans
TEST(Alg1, RulesAndTheSuboptimalityBoundAgainstBruteForce) {
  for (std::uint32_t seed = 1; seed <= 20; ++seed) {
    const auto desc = random_descriptors(14, 8, seed);
    DescriptorKeyframeConfig config;
    config.alpha = 0.9;
    config.beta = 1.0;
    config.degeneracy_rule = "paper";  // every degenerate scan (all poses are the same here)
    DescriptorKeyframePolicy policy(config);
    std::mt19937 rng(seed);
    std::vector<KeyframeInfo> keyframes;
    std::vector<int> chosen;
    double gamma_sum = 0.0;
    for (int i = 0; i < 14; ++i) {
      ScanStats stats;
      stats.descriptor = desc[static_cast<std::size_t>(i)];
      stats.degeneracy = (rng() % 4 == 0) ? 2.0 : 0.1;  // every fourth scan or so is degenerate
      const KeyframeDecision d = policy.decide(Iso3d::Identity(), stats, keyframes);
      // the rules, transcribed
      if (keyframes.empty()) {
        EXPECT_TRUE(d.add);
        EXPECT_STREQ(d.reason, "first");
      } else if (d.descriptor_distance > config.alpha) {
        EXPECT_TRUE(d.add);
        EXPECT_EQ(d.gamma, 0.0);
      } else if (stats.degeneracy >= config.beta) {
        EXPECT_TRUE(d.add);
        EXPECT_STREQ(d.reason, "degeneracy");
        EXPECT_NEAR(d.gamma, config.alpha - d.descriptor_distance, 1e-12);
      } else {
        EXPECT_FALSE(d.add);
      }
      if (!d.add) continue;
      keyframes.push_back(KeyframeInfo{static_cast<int>(keyframes.size()), 0, Iso3d::Identity(),
                                       desc[static_cast<std::size_t>(i)]});
      chosen.push_back(i);
      gamma_sum += d.gamma;
    }
    const double f = objective_of(desc, chosen);
    EXPECT_NEAR(policy.objective(), f, 1e-9);
    EXPECT_NEAR(policy.gamma_sum(), gamma_sum, 1e-12);
    // brute force: the best set of the same size (in scan order)
    const int n = 14, k = static_cast<int>(chosen.size());
    double best = 0.0;
    for (unsigned mask = 0; mask < (1u << n); ++mask) {
      if (__builtin_popcount(mask) != k) continue;
      std::vector<int> set;
      for (int i = 0; i < n; ++i)
        if (mask & (1u << i)) set.push_back(i);
      best = std::max(best, objective_of(desc, set));
    }
    EXPECT_GE(f + 1e-12, config.alpha / 2.0 * best - gamma_sum) << seed;
    EXPECT_GE(policy.optimum_upper_bound() + 1e-12, best) << seed;
  }
}

TEST(Alg1Overlap, JaccardOfVoxelSetsIsExact) {
  // a row of n points one voxel apart; the same row shifted by k voxels shares n - k voxels of n + k
  constexpr int n = 20;
  std::vector<Vec3d> row;
  for (int i = 0; i < n; ++i) row.push_back(Vec3d(0.25 + 0.5 * i, 0.25, 0.25));
  const auto a = occupied_voxels(row, Iso3d::Identity(), 0.5);
  ASSERT_EQ(a.size(), static_cast<std::size_t>(n));
  EXPECT_DOUBLE_EQ(jaccard(a, a), 1.0);
  for (int k = 1; k <= 3; ++k) {
    const auto b = occupied_voxels(row, make_pose(Vec3d(0.5 * k, 0.0, 0.0)), 0.5);
    EXPECT_DOUBLE_EQ(jaccard(a, b), static_cast<double>(n - k) / (n + k)) << "shift " << k;
  }
  // a 90 deg yaw about the first point's voxel centre moves every voxel but that one: 1 of 2n - 1
  Iso3d T = make_pose(Vec3d::Zero(), 90.0);
  T.translation() = Vec3d(0.25, 0.25, 0.0) - T.linear() * Vec3d(0.25, 0.25, 0.0);
  EXPECT_DOUBLE_EQ(jaccard(a, occupied_voxels(row, T, 0.5)), 1.0 / (2 * n - 1));
  EXPECT_DOUBLE_EQ(jaccard({}, {}), 0.0);
  // duplicates and points in one voxel count once
  std::vector<Vec3d> twice = row;
  twice.insert(twice.end(), row.begin(), row.end());
  twice.push_back(Vec3d(0.3, 0.3, 0.3));
  EXPECT_EQ(occupied_voxels(twice, Iso3d::Identity(), 0.5), a);
}

TEST(Alg1Overlap, KeyframeWhereTheOverlapFallsBelowOneMinusAlpha) {
  // a wall of points along x seen from a sensor that moves along it in 0.5 m steps; the scan sees x in [-10, 10]
  // around itself, so after s metres the overlap with a keyframe is (40 - 2 s) / (40 + 2 s) voxels of 0.5 m
  DescriptorKeyframeConfig config;
  config.novelty = "overlap";
  config.alpha = 1.0 - 0.6;  // a keyframe once the overlap is below 0.6: (40 - 2 s) / (40 + 2 s) < 0.6, s > 5
  DescriptorKeyframePolicy policy(config);
  std::vector<KeyframeInfo> keyframes;
  std::vector<int> added;
  std::vector<Vec3d> scan;
  for (int i = 0; i < 40; ++i) scan.push_back(Vec3d(-10.0 + 0.25 + 0.5 * i, 3.25, 0.25));
  for (int step = 0; step <= 40; ++step) {
    const Iso3d T = make_pose(Vec3d(0.5 * step, 0.0, 0.0));
    ScanStats stats;
    stats.points_sensor = scan;
    const KeyframeDecision d = policy.decide(T, stats, keyframes);
    if (step > 0) {
      const double s = 0.5 * (step - added.back());
      EXPECT_NEAR(d.descriptor_distance, 1.0 - (40 - 2 * s) / (40 + 2 * s), 1e-12) << "step " << step;
    }
    if (d.add) {
      keyframes.push_back(KeyframeInfo{static_cast<int>(keyframes.size()), 0, T, {}});
      added.push_back(step);
    }
  }
  // s = 5.5 m (11 steps) is the first spacing with overlap below 0.6 (s = 5: exactly 0.6, not below)
  EXPECT_EQ(added, (std::vector<int>{0, 11, 22, 33}));
  // a keyframe the policy did not choose is an error, not a silent mismatch
  keyframes.push_back(KeyframeInfo{99, 0, Iso3d::Identity(), {}});
  EXPECT_THROW(policy.decide(Iso3d::Identity(), ScanStats{}, keyframes), std::logic_error);
}

// ---------------------------------------------------------------------------------------------------------------
// the table, every entry swept

// the option blocks KeyframePolicyConfigs::fields lists (OdometryConfig lists them through it)
struct BlockLister {
  std::vector<std::string> blocks;
  template <class S> void sub(const char* key, S&) { blocks.emplace_back(key); }
};

class KeyframePolicyEntry : public ::testing::TestWithParam<std::string> {};

TEST_P(KeyframePolicyEntry, BuildsItsNameDocumentsItsOptionsAndAddsTheFirstScan) {
  const KeyframePolicyRegistry::Entry& entry = keyframe_policies().at(GetParam());
  EXPECT_FALSE(entry.doc.empty());
  // its options name a block of KeyframePolicyConfigs
  if (!entry.options.empty()) {
    BlockLister lister;
    KeyframePolicyConfigs configs;
    configs.fields(lister);
    const std::string block = entry.options.substr(0, entry.options.find(':'));
    EXPECT_NE(std::find(lister.blocks.begin(), lister.blocks.end(), block), lister.blocks.end()) << entry.options;
  }
  // built by name (also through make_keyframe_policy); the first scan is always a keyframe, except for "none"
  // (a keyframe-free map), which never adds one
  const std::unique_ptr<KeyframePolicy> policy = make_keyframe_policy(GetParam(), KeyframePolicyConfigs{});
  EXPECT_EQ(policy->name(), GetParam());
  const KeyframeDecision first = policy->decide(Iso3d::Identity(), ScanStats{}, {});
  if (GetParam() == NoKeyframePolicy::kName) {
    EXPECT_FALSE(first.add);
    return;
  }
  EXPECT_TRUE(first.add);
  EXPECT_STREQ(first.reason, "first");
}

INSTANTIATE_TEST_SUITE_P(Table, KeyframePolicyEntry, ::testing::ValuesIn(keyframe_policy_names()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

TEST(KeyframePolicyTable, UnknownNamesAreErrorsNamingTheKeyAndTheNames) {
  try {
    make_keyframe_policy("every_scan", KeyframePolicyConfigs{}, "odometry.keyframe_policy");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("odometry.keyframe_policy: 'every_scan' is not one of"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("\"descriptor\""), std::string::npos);
  }
}

}  // namespace
}  // namespace kf
