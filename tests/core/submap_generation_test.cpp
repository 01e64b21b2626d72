// tests for core/src/submap_generation.cpp (paper Alg. 2): pruned == unpruned, greedy against exhaustive search,
// a hallway whose x constraint lives in a few keyframes, the N-nearest baseline, stop reasons, bad configs
#include "kf/core/submap_generation.hpp"
#include "kf/core/submap_policies.hpp"

#include "synthetic_clouds.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

namespace kf {
namespace {

PreprocessConfig test_preprocess() {
  PreprocessConfig c;
  c.min_range_m = 0.0;
  c.voxel_size_m = 0.3;
  return c;
}

// world points within view_m of the sensor position, in the sensor frame of T_world_sensor
std::vector<Vec3d> view_of(const std::vector<Vec3d>& points_world, const Iso3d& T_world_sensor, double view_m) {
  const Iso3d T_sensor_world = T_world_sensor.inverse();
  std::vector<Vec3d> out;
  for (const Vec3d& p : points_world)
    if ((p - T_world_sensor.translation()).norm() <= view_m) out.push_back(T_sensor_world * p);
  return out;
}

int add_keyframe(KeyframeStore& store, const std::vector<Vec3d>& points_world, const Iso3d& T_world_kf,
                 double view_m) {
  return store.add(0, T_world_kf, preprocess(view_of(points_world, T_world_kf, view_m), test_preprocess()));
}

PointCloud scan_of(const std::vector<Vec3d>& points_world, const Iso3d& T_world_scan, double view_m) {
  return preprocess(view_of(points_world, T_world_scan, view_m), test_preprocess()).cloud;
}

SubmodularSubmapConfig config_with(int max_keyframes, const std::string& pruning) {
  SubmodularSubmapConfig c;
  c.max_keyframes = max_keyframes;
  c.pruning = pruning;
  return c;
}

// the baseline: the N keyframes nearest to the scan (DLIO's knn part alone), nearest first (ties: lower id)
std::vector<int> nearest_keyframes(const KeyframeStore& store, const Iso3d& T_world_scan, int n) {
  DlioSubmapConfig dc;
  dc.knn = n;
  dc.convex_knn = 0;
  dc.concave_knn = 0;
  DlioSubmapPolicy policy(dc);
  std::vector<int> ids = policy.select(T_world_scan, store.infos());
  auto dist = [&](int id) { return (store[id].T_world_sensor.translation() - T_world_scan.translation()).norm(); };
  std::stable_sort(ids.begin(), ids.end(), [&](int a, int b) { return dist(a) < dist(b); });
  return ids;
}

// a random layout in the box room: a scan and keyframes with random poses and view radii
struct Layout {
  KeyframeStore store;
  PointCloud scan;
  Iso3d T_world_scan = Iso3d::Identity();
};

Layout random_room_layout(std::uint64_t seed, int num_keyframes) {
  Layout l;
  CounterRng rng(seed, stream_id("test_layout"));
  auto pose = [&] {
    const Vec3d t(-7 + 14 * rng.uniform(), -4 + 8 * rng.uniform(), -0.5 + rng.uniform());
    return test::make_pose(0, 0, 360 * rng.uniform(), t);
  };
  const std::vector<Vec3d> scan_world = test::room_points(1000 + seed, 0.2);
  l.T_world_scan = pose();
  l.scan = scan_of(scan_world, l.T_world_scan, 6 + 6 * rng.uniform());
  const std::vector<Vec3d> kf_world = test::room_points(seed, 0.2);
  for (int k = 0; k < num_keyframes; ++k) {
    const Iso3d T = pose();
    add_keyframe(l.store, kf_world, T, 3 + 7 * rng.uniform());
  }
  return l;
}

// ------------------------------------------------------------------------------------------------------------
// configuration

TEST(SubmapGenerationConfig, BadValuesNameTheirKey) {
  auto expect_error = [](SubmodularSubmapConfig c, const std::string& key) {
    try {
      validate(c);
      ADD_FAILURE() << "no error for " << key;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("submap_generation." + key), std::string::npos) << e.what();
    }
  };
  SubmodularSubmapConfig c;
  EXPECT_NO_THROW(validate(c));
  c.max_keyframes = 0;
  expect_error(c, "max_keyframes");
  for (double f : {0.0, -0.1, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    c = {};
    c.sample_fraction = f;
    expect_error(c, "sample_fraction");
  }
  c = {};
  c.pruning = "lazy";
  expect_error(c, "pruning");
  c = {};
  c.min_relative_gain = -1.0;
  expect_error(c, "min_relative_gain");
  c = {};
  c.sensor_range_m = std::numeric_limits<double>::infinity();
  expect_error(c, "sensor_range");
  c = {};
  c.objective = "rotation";
  expect_error(c, "objective");
  c = {};
  c.rotation_length_m = 0.0;
  expect_error(c, "rotation_length");
  c = {};
  c.keep_distance_m = -1.0;
  expect_error(c, "keep_distance");
  c = {};
  c.keep_angle_deg = 200.0;
  expect_error(c, "keep_angle");
  c = {};
  c.sample_budget = -2;
  expect_error(c, "sample_budget");
  for (double r : {-0.1, -2.0, 1.0, std::numeric_limits<double>::quiet_NaN()}) {
    c = {};
    c.steady_ratio = r;
    expect_error(c, "steady_ratio");
  }
  // generate_submap checks too
  c = {};
  c.max_keyframes = 0;
  KeyframeStore store;
  EXPECT_THROW(generate_submap(PointCloud{}, Iso3d::Identity(), store, c, {}, 0), std::invalid_argument);
  // the name table round-trips
  for (std::size_t i = 0; i < kSubmapPruningNames.size(); ++i)
    EXPECT_EQ(parse_submap_pruning(kSubmapPruningNames[i]), static_cast<SubmapPruning>(i));
}

TEST(SubmapGenerationConfig, ScanWithoutCovariancesIsAnError) {
  PointCloud scan;
  scan.points.assign(10, Vec3d::Zero());
  KeyframeStore store;
  EXPECT_THROW(generate_submap(scan, Iso3d::Identity(), store, {}, {}, 0), std::invalid_argument);
}

// ------------------------------------------------------------------------------------------------------------
// definitions

TEST(SubmapGeneration, HessianOfOneKeyframeIsHessianTtOfTheScan) {
  // sample_fraction 1 and N = 1: H_tt_world is hessian_tt(scan, K) rotated into the world frame
  const Layout l = random_room_layout(3, 6);
  SubmodularSubmapConfig c = config_with(1, "none");
  c.sample_fraction = 1.0;
  GicpConfig gicp;
  const SubmapGeneration g = generate_submap(l.scan, l.T_world_scan, l.store, c, gicp, 0);
  ASSERT_EQ(g.ids.size(), 1u);
  EXPECT_EQ(g.sampled_points, l.scan.size());
  const Keyframe& kf = l.store[g.ids[0]];
  const Iso3d T_kf_scan = kf.T_world_sensor.inverse() * l.T_world_scan;
  const HessianTtResult h = hessian_tt(l.scan, kf.cloud.cloud, kf.cloud.tree, T_kf_scan, gicp);
  const Mat3d R = kf.T_world_sensor.linear();
  const Mat3d expected = R * h.H_tt * R.transpose();
  EXPECT_LT((g.H_tt_world - expected).norm(), 1e-9 * expected.norm());
  EXPECT_EQ(g.matched_points, h.num_correspondences);
  EXPECT_NEAR(g.lambda_min, min_eigen(expected).value, 1e-9 * expected.norm());
}

TEST(SubmapGeneration, ReportedHessianIsTheOrderedSubmapHessian) {
  const Layout l = random_room_layout(4, 8);
  const SubmodularSubmapConfig c = config_with(3, "directional");
  const SubmapGeneration g = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 7);
  ASSERT_GE(g.order.size(), 2u);
  const SubmapHessian h = submap_hessian(l.scan, l.T_world_scan, l.store, g.order, c, {}, 7);
  EXPECT_EQ(h.H_tt_world, g.H_tt_world);
  EXPECT_EQ(h.lambda_min, g.lambda_min);
  EXPECT_EQ(h.matched_points, g.matched_points);
  // gains add up to lambda_min (telescoping sum from lambda_min(0) = 0)
  EXPECT_NEAR(std::accumulate(g.gains.begin(), g.gains.end(), 0.0), g.lambda_min, 1e-9 * g.lambda_min);
  // ids are the order, sorted
  std::vector<int> sorted = g.order;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(g.ids, sorted);
}

TEST(SubmapGeneration, SampleIsSeededAndAboutTheConfiguredFraction) {
  const Layout l = random_room_layout(5, 4);
  SubmodularSubmapConfig c;
  const SubmapGeneration a = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 11);
  const SubmapGeneration b = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 11);
  EXPECT_EQ(a.sampled_points, b.sampled_points);
  EXPECT_EQ(a.H_tt_world, b.H_tt_world);
  // binomial(n, 0.25): within 5 sigma
  const double n = static_cast<double>(l.scan.size());
  EXPECT_NEAR(static_cast<double>(a.sampled_points), 0.25 * n, 5 * std::sqrt(n * 0.25 * 0.75));
  // another scan index or seed draws another sample
  const SubmapGeneration other = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 12);
  c.seed = 1;
  const SubmapGeneration reseeded = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 11);
  EXPECT_NE(other.H_tt_world, a.H_tt_world);
  EXPECT_NE(reseeded.H_tt_world, a.H_tt_world);
}

// the budget lowers the share to budget / points, and leaves a sample already within it alone (bit for bit)
TEST(SubmapGeneration, SampleBudgetCapsTheSampleAndOtherwiseChangesNothing) {
  const Layout l = random_room_layout(5, 4);
  const double n = static_cast<double>(l.scan.size());
  ASSERT_GT(n, 2000.0);
  SubmodularSubmapConfig c;
  const SubmapGeneration paper = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 11);
  c.sample_budget = static_cast<int>(n);  // above 0.25 n: the paper's sample
  const SubmapGeneration above = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 11);
  EXPECT_EQ(above.sampled_points, paper.sampled_points);
  EXPECT_EQ(above.H_tt_world, paper.H_tt_world);
  EXPECT_EQ(above.order, paper.order);
  for (int budget : {100, 300}) {
    c.sample_budget = budget;
    const SubmapGeneration capped = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 11);
    // binomial(n, budget / n): within 5 sigma of the budget
    const double p = budget / n;
    EXPECT_NEAR(static_cast<double>(capped.sampled_points), budget, 5 * std::sqrt(n * p * (1 - p))) << budget;
    EXPECT_LT(capped.queries, paper.queries);
  }
}

TEST(SubmapGeneration, ThreadCountNeverChangesTheAnswer) {
  const Layout l = random_room_layout(6, 10);
  const SubmodularSubmapConfig c = config_with(4, "directional");
  GicpConfig one, four;
  one.num_threads = 1;
  four.num_threads = 4;
  const SubmapGeneration a = generate_submap(l.scan, l.T_world_scan, l.store, c, one, 0);
  const SubmapGeneration b = generate_submap(l.scan, l.T_world_scan, l.store, c, four, 0);
  EXPECT_EQ(a.order, b.order);
  EXPECT_EQ(a.gains, b.gains);
  EXPECT_EQ(a.H_tt_world, b.H_tt_world);
  EXPECT_EQ(a.evaluations, b.evaluations);
}

// ------------------------------------------------------------------------------------------------------------
// pruning

TEST(SubmapGenerationPruning, PrunedEqualsUnprunedOnRandomLayouts) {
  constexpr int kLayouts = 30;
  constexpr std::size_t kModes = kSubmapPruningNames.size();
  std::size_t total[kModes] = {}, pruned[kModes] = {};
  int layouts_pruned[kModes] = {};
  for (int s = 0; s < kLayouts; ++s) {
    const Layout l = random_room_layout(100 + static_cast<std::uint64_t>(s), 12);
    const int n = 1 + s % 4;
    SubmapGeneration g[kModes];
    for (std::size_t m = 0; m < kModes; ++m) {
      g[m] = generate_submap(l.scan, l.T_world_scan, l.store, config_with(n, kSubmapPruningNames[m]), {}, 0);
      total[m] += g[m].evaluations + g[m].evaluations_pruned;
      pruned[m] += g[m].evaluations_pruned;
      layouts_pruned[m] += g[m].evaluations_pruned > 0 ? 1 : 0;
    }
    EXPECT_EQ(g[0].evaluations_pruned, 0u);
    for (std::size_t m = 1; m < kModes; ++m) {
      SCOPED_TRACE("layout " + std::to_string(s) + ", pruning " + kSubmapPruningNames[m]);
      EXPECT_EQ(g[m].order, g[0].order);
      EXPECT_EQ(g[m].ids, g[0].ids);
      EXPECT_EQ(g[m].gains, g[0].gains);
      EXPECT_EQ(g[m].lambda_min, g[0].lambda_min);
      EXPECT_EQ(g[m].H_tt_world, g[0].H_tt_world);
      EXPECT_EQ(g[m].stop_reason, g[0].stop_reason);
      // every candidate of every round is either evaluated or pruned
      EXPECT_EQ(g[m].evaluations + g[m].evaluations_pruned, g[0].evaluations);
    }
  }
  for (std::size_t m = 1; m < kModes; ++m)
    std::printf("[ info ] %s pruning: %zu of %zu evaluations pruned (%.1f%%), on %d of %d layouts\n",
                kSubmapPruningNames[m], pruned[m], total[m],
                100.0 * static_cast<double>(pruned[m]) / static_cast<double>(total[m]), layouts_pruned[m], kLayouts);
  // Weyl's bound (lambda_max of H_K) is loose; the directional and Loewner bounds prune on most layouts
  const auto weyl = static_cast<std::size_t>(SubmapPruning::kWeyl);
  const auto directional = static_cast<std::size_t>(SubmapPruning::kDirectional);
  const auto loewner = static_cast<std::size_t>(SubmapPruning::kLoewner);
  EXPECT_GT(pruned[weyl], 0u);
  EXPECT_GT(pruned[directional], pruned[weyl]);
  EXPECT_GE(pruned[loewner], pruned[directional]);
  EXPECT_GE(layouts_pruned[directional], kLayouts * 8 / 10);
  EXPECT_GE(layouts_pruned[loewner], kLayouts * 8 / 10);
}

// ------------------------------------------------------------------------------------------------------------
// bounds test (amortisation, exact)

// the same answer with and without the bounds test, with and without a cache kept across calls; the test skips
// searches, and every sampled point of every usable candidate is either searched or skipped
TEST(SubmapGenerationBounds, SameSubmapWithAndWithoutTheBoundsTest) {
  constexpr int kLayouts = 20;
  std::size_t queries_all = 0, queries_bounded = 0, skipped = 0;
  SubmapGenerationCache cache;
  for (int s = 0; s < kLayouts; ++s) {
    SCOPED_TRACE("layout " + std::to_string(s));
    const Layout l = random_room_layout(300 + static_cast<std::uint64_t>(s), 12);
    SubmodularSubmapConfig off = config_with(1 + s % 4, "loewner");
    off.skip_outside_bounds = false;
    SubmodularSubmapConfig on = off;
    on.skip_outside_bounds = true;
    GicpConfig gicp;
    gicp.max_correspondence_distance_m = 0.25 + 0.25 * (s % 4);
    const SubmapGeneration a = generate_submap(l.scan, l.T_world_scan, l.store, off, gicp, 0);
    const SubmapGeneration b = generate_submap(l.scan, l.T_world_scan, l.store, on, gicp, 0);
    // a new store each layout: the cache starts afresh when the store is not the one it saw (fewer keyframes)
    SubmapGenerationCache fresh;
    const SubmapGeneration c = generate_submap(l.scan, l.T_world_scan, l.store, on, gicp, 0, &fresh);
    for (const SubmapGeneration* g : {&b, &c}) {
      EXPECT_EQ(g->order, a.order);
      EXPECT_EQ(g->gains, a.gains);
      EXPECT_EQ(g->H_tt_world, a.H_tt_world);
      EXPECT_EQ(g->matched_points, a.matched_points);
      EXPECT_EQ(g->stop_reason, a.stop_reason);
      EXPECT_EQ(g->evaluations, a.evaluations);
      EXPECT_EQ(g->queries + g->queries_skipped, a.queries);
    }
    EXPECT_EQ(a.queries_skipped, 0u);
    EXPECT_EQ(a.queries, a.sampled_points * a.candidates);
    EXPECT_EQ(fresh.size(), l.store.size());
    queries_all += a.queries, queries_bounded += b.queries, skipped += b.queries_skipped;
  }
  std::printf("[ info ] bounds test: %zu of %zu kd-tree searches made (%zu skipped)\n", queries_bounded,
              queries_all, skipped);
  EXPECT_GT(skipped, 0u);
}

// the cache computes each keyframe's bounds once, as the store grows, and they are the cloud's bounds
TEST(SubmapGenerationBounds, CacheComputesEachKeyframeOnce) {
  const Layout l = random_room_layout(7, 6);
  SubmapGenerationCache cache;
  EXPECT_EQ(cache.update(l.store), 6u);
  EXPECT_EQ(cache.update(l.store), 0u);
  for (int id = 0; id < 6; ++id) {
    const KeyframeBounds b = bounds_of(l.store[id].cloud.cloud);
    EXPECT_EQ(cache.bounds(id).lo, b.lo);
    EXPECT_EQ(cache.bounds(id).hi, b.hi);
    for (const Vec3d& p : l.store[id].cloud.cloud.points) {
      EXPECT_TRUE((p.array() >= b.lo.array()).all() && (p.array() <= b.hi.array()).all());
    }
  }
  // an empty cloud: lo > hi
  const KeyframeBounds none = bounds_of(PointCloud{});
  EXPECT_GT(none.lo.x(), none.hi.x());
}

// ------------------------------------------------------------------------------------------------------------
// the steady rule (beyond the paper)

// a second scan over the same store keeps the first scan's submap exactly when every keyframe of it is a candidate,
// it is another set and its H_tt on the second scan's sample (submap_hessian, in its order) is at least
// (1 - steady_ratio) times the greedy's; then the answer is that submap with that Hessian
TEST(SubmapGenerationSteady, KeepsThePreviousSubmapExactlyWhenItIsNearlyAsGood) {
  int kept = 0, replaced = 0;
  for (int s = 0; s < 24; ++s) {
    SCOPED_TRACE("layout " + std::to_string(s));
    const Layout l = random_room_layout(500 + static_cast<std::uint64_t>(s), 10);
    // the second scan: the first one's room seen from 1-5 m away, turned by up to 90 deg
    CounterRng rng(static_cast<std::uint64_t>(s), stream_id("test_steady"));
    const Iso3d T_second = l.T_world_scan * test::make_pose(0, 0, 90 * rng.uniform(),
                                                            Vec3d(1.0 + 4.0 * rng.uniform(), 0.5, 0.0));
    const PointCloud second = scan_of(test::room_points(1000 + 500 + static_cast<std::uint64_t>(s), 0.2), T_second, 8);
    SubmodularSubmapConfig c = config_with(1 + s % 3, "loewner");
    c.steady_ratio = (s % 4 == 0) ? 0.02 : (s % 4 == 1) ? 0.1 : (s % 4 == 2) ? 0.3 : 0.9;
    SubmapGenerationCache cache;
    const SubmapGeneration first = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 0, &cache);
    EXPECT_EQ(cache.last_order, first.order);
    const SubmapGeneration steady = generate_submap(second, T_second, l.store, c, {}, 1, &cache);
    const SubmapGeneration greedy = generate_submap(second, T_second, l.store, config_with(1 + s % 3, "loewner"), {}, 1);
    const SubmapHessian prev = submap_hessian(second, T_second, l.store, first.order, c, {}, 1);
    std::vector<int> first_ids = first.ids;
    const bool keep = !first.order.empty() && !greedy.order.empty() && first_ids != greedy.ids &&
                      prev.lambda_min >= (1.0 - c.steady_ratio) * greedy.lambda_min;
    if (keep) {
      ++kept;
      EXPECT_EQ(steady.stop_reason, SubmapStopReason::kSteady);
      EXPECT_EQ(steady.order, first.order);
      EXPECT_EQ(steady.ids, first.ids);
      EXPECT_LT((steady.H_tt_world - prev.H_tt_world).norm(), 1e-12 * (1.0 + prev.H_tt_world.norm()));
      EXPECT_NEAR(steady.lambda_min, prev.lambda_min, 1e-9 * (1.0 + prev.lambda_min));
      EXPECT_EQ(steady.matched_points, prev.matched_points);
      EXPECT_NEAR(std::accumulate(steady.gains.begin(), steady.gains.end(), 0.0), steady.lambda_min,
                  1e-9 * (1.0 + steady.lambda_min));
    } else {
      if (first_ids != greedy.ids) ++replaced;
      EXPECT_EQ(steady.order, greedy.order);
      EXPECT_EQ(steady.H_tt_world, greedy.H_tt_world);
      EXPECT_EQ(steady.stop_reason, greedy.stop_reason);
    }
    EXPECT_EQ(cache.last_order, steady.order);
  }
  std::printf("[ info ] steady rule: %d kept, %d replaced of 24\n", kept, replaced);
  EXPECT_GT(kept, 0);
  EXPECT_GT(replaced, 0);
}

// ------------------------------------------------------------------------------------------------------------
// the pose objective (beyond the paper)

// pruned == unpruned with 6x6 matrices too; the reported H_tt is the translational block, so it is the ordered
// submap's H_tt of the same keyframes; its lambda_min is at most that of H_tt (a principal submatrix's)
TEST(SubmapGenerationPose, PrunedEqualsUnprunedAndTheTranslationalBlockIsHtt) {
  std::size_t pruned = 0, total = 0;
  for (int s = 0; s < 12; ++s) {
    SCOPED_TRACE("layout " + std::to_string(s));
    const Layout l = random_room_layout(500 + static_cast<std::uint64_t>(s), 10);
    SubmapGeneration g[kSubmapPruningNames.size()];
    for (std::size_t m = 0; m < kSubmapPruningNames.size(); ++m) {
      SubmodularSubmapConfig c = config_with(1 + s % 3, kSubmapPruningNames[m]);
      c.objective = "pose";
      c.rotation_length_m = 2.0 + s;
      g[m] = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 0);
      EXPECT_EQ(g[m].order, g[0].order) << kSubmapPruningNames[m];
      EXPECT_EQ(g[m].gains, g[0].gains) << kSubmapPruningNames[m];
      EXPECT_EQ(g[m].evaluations + g[m].evaluations_pruned, g[0].evaluations) << kSubmapPruningNames[m];
      pruned += g[m].evaluations_pruned, total += g[m].evaluations + g[m].evaluations_pruned;
    }
    ASSERT_FALSE(g[0].order.empty());
    const SubmapHessian h = submap_hessian(l.scan, l.T_world_scan, l.store, g[0].order, config_with(1, "none"), {}, 0);
    EXPECT_LT((g[0].H_tt_world - h.H_tt_world).norm(), 1e-9 * h.H_tt_world.norm());
    EXPECT_LE(g[0].lambda_min, h.lambda_min * (1.0 + 1e-9));
    EXPECT_GT(g[0].lambda_min, 0.0);
  }
  std::printf("[ info ] pose objective: %zu of %zu evaluations pruned over all modes\n", pruned, total);
  EXPECT_GT(pruned, 0u);
}

// ------------------------------------------------------------------------------------------------------------
// greedy against exhaustive search

// best value of the ordered-submap objective over all sequences of at most n distinct ids
double exhaustive_best(const Layout& l, const std::vector<int>& ids, int n, const SubmodularSubmapConfig& c) {
  double best = 0.0;
  std::vector<int> seq;
  std::vector<bool> used(ids.size(), false);
  std::function<void()> recurse = [&] {
    if (!seq.empty())
      best = std::max(best, submap_hessian(l.scan, l.T_world_scan, l.store, seq, c, {}, 0).lambda_min);
    if (static_cast<int>(seq.size()) == n) return;
    for (std::size_t k = 0; k < ids.size(); ++k) {
      if (used[k]) continue;
      used[k] = true;
      seq.push_back(ids[k]);
      recurse();
      seq.pop_back();
      used[k] = false;
    }
  };
  recurse();
  return best;
}

TEST(SubmapGenerationGreedy, AgainstExhaustiveSearchOnSmallInstances) {
  double worst_ratio = 1.0, sum_ratio = 0.0;
  int count = 0;
  for (int s = 0; s < 6; ++s) {
    const Layout l = random_room_layout(200 + static_cast<std::uint64_t>(s), 6);
    std::vector<int> all(l.store.size());
    std::iota(all.begin(), all.end(), 0);
    // N = 1: greedy is the best single keyframe (ties: lower id)
    SubmodularSubmapConfig c = config_with(1, "directional");
    c.min_relative_gain = 0.0;
    const SubmapGeneration g1 = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 0);
    double best_single = -1.0;
    int best_id = -1;
    for (int id : all) {
      const std::vector<int> one{id};
      const double v = submap_hessian(l.scan, l.T_world_scan, l.store, one, c, {}, 0).lambda_min;
      if (v > best_single) best_single = v, best_id = id;
    }
    ASSERT_EQ(g1.order.size(), 1u);
    EXPECT_EQ(g1.order[0], best_id);
    EXPECT_EQ(g1.lambda_min, best_single);
    // N = 2, 3: best single <= greedy <= exhaustive optimum
    for (int n = 2; n <= 3; ++n) {
      c.max_keyframes = n;
      const SubmapGeneration g = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 0);
      const double opt = exhaustive_best(l, all, n, c);
      EXPECT_GE(g.lambda_min, best_single * (1 - 1e-12));
      EXPECT_LE(g.lambda_min, opt * (1 + 1e-12));
      const double ratio = g.lambda_min / opt;
      worst_ratio = std::min(worst_ratio, ratio);
      sum_ratio += ratio;
      ++count;
    }
  }
  std::printf("[ info ] greedy / exhaustive optimum (N = 2, 3, 6 layouts of 6 keyframes): mean %.4f, worst %.4f\n",
              sum_ratio / count, worst_ratio);
}

// three 4 x 4 m patches of the planes x = 0, y = 0, z = 0 (axis), 1.5 m from each other's planes, so no point
// of one is within the 1 m correspondence distance of another (the objective then does not depend on order)
std::vector<Vec3d> corner_plane(int axis, std::uint64_t seed) {
  std::vector<Vec3d> p;
  const Vec3d o(1.5, 1.5, 1.5);
  const Vec3d a = axis == 0 ? Vec3d(0, 4, 0) : Vec3d(4, 0, 0);
  const Vec3d b = axis == 2 ? Vec3d(0, 4, 0) : Vec3d(0, 0, 4);
  Vec3d origin = o;
  origin[axis] = 0.0;
  test::sample_rect(p, origin, a, b, 0.1, seed, static_cast<std::uint64_t>(axis));
  return p;
}

TEST(SubmapGenerationGreedy, FindsTheOptimumWhenEachKeyframeConstrainsOneAxis) {
  // keyframes: floor only, wall x only, wall y only, a second view of the same floor points, and one that sees
  // nothing.
  // With plane covariances (eps, 1, 1) a plane's M is about diag(1/(2 eps), 1/2, 1/2) in its own axes, so one
  // plane leaves two axes at n/2, two planes one axis, and the three planes together constrain every axis:
  // {floor, wall x, wall y} is the optimum for N = 3, and the duplicate floor view adds nothing after a floor.
  Layout l;
  std::vector<Vec3d> scan_world;
  for (int axis = 0; axis < 3; ++axis)
    for (const Vec3d& p : corner_plane(axis, 1)) scan_world.push_back(p);
  l.T_world_scan = test::make_pose(0, 0, 30, Vec3d(2, 2, 2));
  l.scan = scan_of(scan_world, l.T_world_scan, 100.0);
  const int floor = add_keyframe(l.store, corner_plane(2, 2), test::make_pose(0, 0, 10, Vec3d(2, 2, 1)), 100.0);
  const int wall_x = add_keyframe(l.store, corner_plane(0, 3), test::make_pose(0, 0, -20, Vec3d(1, 2, 2)), 100.0);
  const int wall_y = add_keyframe(l.store, corner_plane(1, 4), test::make_pose(0, 0, 50, Vec3d(2, 1, 2)), 100.0);
  const int floor2 = add_keyframe(l.store, corner_plane(2, 2), test::make_pose(0, 0, 90, Vec3d(2.5, 2, 1)), 100.0);
  std::vector<Vec3d> far_wall;
  test::sample_rect(far_wall, Vec3d(20, 0, 0), Vec3d(0, 4, 0), Vec3d(0, 0, 4), 0.1, 6, 0);
  const int nothing = add_keyframe(l.store, far_wall, test::make_pose(0, 0, 0, Vec3d(19, 2, 2)), 100.0);
  (void)nothing;
  SubmodularSubmapConfig c = config_with(3, "directional");
  c.min_relative_gain = 0.0;
  const SubmapGeneration g = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 0);
  std::vector<int> all(l.store.size());
  std::iota(all.begin(), all.end(), 0);
  const double opt = exhaustive_best(l, all, 3, c);
  EXPECT_NEAR(g.lambda_min, opt, 1e-9 * opt);  // the two floor views differ only by rounding
  ASSERT_EQ(g.ids.size(), 3u);
  EXPECT_TRUE(std::count(g.ids.begin(), g.ids.end(), floor) + std::count(g.ids.begin(), g.ids.end(), floor2) == 1);
  EXPECT_TRUE(std::count(g.ids.begin(), g.ids.end(), wall_x) == 1);
  EXPECT_TRUE(std::count(g.ids.begin(), g.ids.end(), wall_y) == 1);
  // the three planes constrain every axis: lambda_min is of the order of the normal stiffness, not n/2
  EXPECT_GT(g.lambda_min, 50.0 * g.gains[0]);
  // a fourth slot finds nothing: the three planes matched every sampled point
  c.max_keyframes = 4;
  const SubmapGeneration g4 = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 0);
  EXPECT_EQ(g4.order, g.order);
  EXPECT_EQ(g4.stop_reason, SubmapStopReason::kAllPointsMatched);
}

// ------------------------------------------------------------------------------------------------------------
// hallway: the x constraint lives in the keyframes that see a pillar or a box

// corridor along x (walls y = +-1.5, floor z = -1.5, x in [-40, 40]) with a pillar at x = 18 and a box at x = -18
std::vector<Vec3d> hallway_points(std::uint64_t seed) {
  std::vector<Vec3d> p = test::corridor_points(seed, false, 40.0, 0.2);
  // drop the ceiling (z = 1.5): two walls and a floor
  p.erase(std::remove_if(p.begin(), p.end(), [](const Vec3d& q) { return q.z() > 1.49; }), p.end());
  test::sample_pillar(p, 18.0, 0.8, 0.25, -1.5, 1.4, 0.1, seed, 50);
  test::sample_box(p, Vec3d(-18.3, -1.5, -1.5), Vec3d(-17.7, -0.9, -0.5), 0.1, seed, 60);
  return p;
}

TEST(SubmapGenerationHallway, PicksTheKeyframesThatSeeFeaturesAndBeatsTheNearest) {
  Layout l;
  l.T_world_scan = test::make_pose(0, 0, 3, Vec3d(0.3, 0.1, 0.0));
  l.scan = scan_of(hallway_points(1), l.T_world_scan, 25.0);
  // keyframes every 5 m from x = -30 to 30 that see 8 m around them
  for (int k = 0; k <= 12; ++k)
    add_keyframe(l.store, hallway_points(10 + static_cast<std::uint64_t>(k)),
                 test::make_pose(0, 0, 0, Vec3d(-30 + 5 * k, 0, 0)), 8.0);
  SubmodularSubmapConfig c = config_with(3, "directional");
  c.sensor_range_m = 25.0;
  const SubmapGeneration g = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 0);
  auto x_of = [&](int id) { return l.store[id].T_world_sensor.translation().x(); };
  // it sees both features: a keyframe within 8 m of the pillar (x = 18) and one within 8 m of the box (x = -18)
  auto sees = [&](double x) {
    return std::any_of(g.ids.begin(), g.ids.end(), [&](int id) { return std::abs(x_of(id) - x) < 8.0 - 1.0; });
  };
  EXPECT_TRUE(sees(18.0));
  EXPECT_TRUE(sees(-18.0));
  // the N nearest keyframes (x = 0, -5, 5) see only walls and floor: x is their weak direction
  const std::vector<int> nearest = nearest_keyframes(l.store, l.T_world_scan, 3);
  const SubmapHessian base = submap_hessian(l.scan, l.T_world_scan, l.store, nearest, c, {}, 0);
  EXPECT_GT(std::abs(base.lambda_min_vector.x()), 0.95);
  EXPECT_GT(g.lambda_min, 2.0 * base.lambda_min);
  std::printf("[ info ] hallway: chosen x =");
  for (int id : g.order) std::printf(" %.0f", x_of(id));
  std::printf(" (stop: %s), lambda_min %.1f vs %.1f for the 3 nearest (ratio %.2f)\n", to_string(g.stop_reason),
              g.lambda_min, base.lambda_min, g.lambda_min / base.lambda_min);
}

TEST(SubmapGenerationBaseline, AtLeastTheNearestKeyframesOnRandomLayouts) {
  double worst = std::numeric_limits<double>::infinity(), sum = 0.0;
  int count = 0, below = 0;
  for (int s = 0; s < 20; ++s) {
    const Layout l = random_room_layout(300 + static_cast<std::uint64_t>(s), 10);
    const int n = 2 + s % 3;
    const SubmodularSubmapConfig c = config_with(n, "directional");
    const SubmapGeneration g = generate_submap(l.scan, l.T_world_scan, l.store, c, {}, 0);
    const std::vector<int> nearest = nearest_keyframes(l.store, l.T_world_scan, n);
    const SubmapHessian base = submap_hessian(l.scan, l.T_world_scan, l.store, nearest, c, {}, 0);
    SCOPED_TRACE("layout " + std::to_string(s));
    // not a theorem: a point counts with the covariance of the first keyframe that matches it, so another
    // owner can give a slightly larger sum, and gains below min_relative_gain are left out
    EXPECT_GE(g.lambda_min, 0.97 * base.lambda_min);
    below += g.lambda_min < base.lambda_min ? 1 : 0;
    const double ratio = g.lambda_min / base.lambda_min;
    worst = std::min(worst, ratio);
    sum += ratio;
    ++count;
  }
  std::printf("[ info ] lambda_min greedy / N nearest: mean %.3f, worst %.3f, below 1 on %d of %d room layouts\n",
              sum / count, worst, below, count);
  EXPECT_GT(sum / count, 1.5);
  EXPECT_LE(below, count / 5);
}

// ------------------------------------------------------------------------------------------------------------
// stop reasons

TEST(SubmapGenerationStop, NoCandidatesBeyondTwiceTheSensorRange) {
  const std::vector<Vec3d> world = test::room_points(1, 0.3);
  PointCloud scan = scan_of(world, Iso3d::Identity(), 20.0);
  KeyframeStore store;
  EXPECT_EQ(generate_submap(scan, Iso3d::Identity(), store, {}, {}, 0).stop_reason,
            SubmapStopReason::kNoCandidates);
  // keyframes at 2 range + 0.5 m and 2 range - 0.5 m: only the second is a candidate
  SubmodularSubmapConfig c;
  c.sensor_range_m = 10.0;
  add_keyframe(store, world, test::make_pose(0, 0, 0, Vec3d(20.5, 0, 0)), 30.0);
  SubmapGeneration g = generate_submap(scan, Iso3d::Identity(), store, c, {}, 0);
  EXPECT_EQ(g.stop_reason, SubmapStopReason::kNoCandidates);
  EXPECT_EQ(g.candidates, 0u);
  EXPECT_TRUE(g.ids.empty());
  EXPECT_EQ(g.lambda_min, 0.0);
  add_keyframe(store, world, test::make_pose(0, 0, 0, Vec3d(0, 19.5, 0)), 30.0);
  g = generate_submap(scan, Iso3d::Identity(), store, c, {}, 0);
  EXPECT_EQ(g.candidates, 1u);
  EXPECT_EQ(g.ids, (std::vector<int>{1}));
}

TEST(SubmapGenerationStop, CardinalityZeroGainAllMatchedExhaustedEmpty) {
  const std::vector<Vec3d> world = test::room_points(1, 0.3);
  const PointCloud scan = scan_of(world, Iso3d::Identity(), 30.0);  // the whole room
  SubmodularSubmapConfig c;
  c.min_relative_gain = 0.0;
  // cardinality: four views of different corners, N = 2
  {
    KeyframeStore store;
    for (const Vec3d& t : {Vec3d(-6, -3, 0), Vec3d(6, -3, 0), Vec3d(-6, 3, 0), Vec3d(6, 3, 0)})
      add_keyframe(store, world, test::make_pose(0, 0, 0, t), 4.0);
    c.max_keyframes = 2;
    const SubmapGeneration g = generate_submap(scan, Iso3d::Identity(), store, c, {}, 0);
    EXPECT_EQ(g.stop_reason, SubmapStopReason::kCardinality);
    EXPECT_EQ(g.ids.size(), 2u);
    // N = 4 with the same four: every candidate is taken
    c.max_keyframes = 5;
    const SubmapGeneration all = generate_submap(scan, Iso3d::Identity(), store, c, {}, 0);
    EXPECT_EQ(all.stop_reason, SubmapStopReason::kCandidatesExhausted);
    EXPECT_EQ(all.ids, (std::vector<int>{0, 1, 2, 3}));
  }
  // zero gain: two identical views of one corner; after the first the second matches nothing new
  {
    KeyframeStore store;
    add_keyframe(store, world, test::make_pose(0, 0, 0, Vec3d(-6, -3, 0)), 4.0);
    add_keyframe(store, world, test::make_pose(0, 0, 0, Vec3d(-6, -3, 0)), 4.0);
    c.max_keyframes = 3;
    const SubmapGeneration g = generate_submap(scan, Iso3d::Identity(), store, c, {}, 0);
    EXPECT_EQ(g.stop_reason, SubmapStopReason::kZeroGain);
    EXPECT_EQ(g.order, (std::vector<int>{0}));  // tie: the lower id
  }
  // all points matched: a keyframe that sees every sampled point, then nothing is left to match
  {
    KeyframeStore store;
    add_keyframe(store, world, Iso3d::Identity(), 30.0);
    add_keyframe(store, world, test::make_pose(0, 0, 0, Vec3d(6, 3, 0)), 4.0);
    c.max_keyframes = 3;
    const SubmapGeneration g = generate_submap(scan, Iso3d::Identity(), store, c, {}, 0);
    EXPECT_EQ(g.stop_reason, SubmapStopReason::kAllPointsMatched);
    EXPECT_EQ(g.order, (std::vector<int>{0}));
    EXPECT_EQ(g.matched_points, g.sampled_points);
    // an empty scan: nothing to sample
    const SubmapGeneration e = generate_submap(PointCloud{}, Iso3d::Identity(), store, c, {}, 0);
    EXPECT_EQ(e.stop_reason, SubmapStopReason::kEmptySample);
    EXPECT_EQ(e.candidates, 2u);
    EXPECT_TRUE(e.ids.empty());
  }
  // relative threshold: a keyframe whose gain is below min_relative_gain * lambda_min is not taken
  {
    KeyframeStore store;
    add_keyframe(store, world, Iso3d::Identity(), 6.0);                              // most of the room
    add_keyframe(store, world, test::make_pose(0, 0, 0, Vec3d(7.5, 4.5, 1.5)), 1.5);  // a sliver of a corner
    c.max_keyframes = 2;
    c.min_relative_gain = 0.0;
    const SubmapGeneration both = generate_submap(scan, Iso3d::Identity(), store, c, {}, 0);
    ASSERT_EQ(both.order.size(), 2u);
    const double relative = both.gains[1] / both.gains[0];
    c.min_relative_gain = 2.0 * relative;
    const SubmapGeneration one = generate_submap(scan, Iso3d::Identity(), store, c, {}, 0);
    EXPECT_EQ(one.stop_reason, SubmapStopReason::kZeroGain);
    EXPECT_EQ(one.order, (std::vector<int>{0}));
  }
}

}  // namespace
}  // namespace kf
