// tests for core/src/keyframes.cpp: keyframe baselines, DLIO submap baseline, keyframe store bytes, submap builder
#include "kf/core/keyframes.hpp"

#include <gtest/gtest.h>
#include <nanoflann.hpp>

#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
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

std::vector<KeyframeInfo> infos_at(const std::vector<Vec3d>& positions) {
  std::vector<KeyframeInfo> infos;
  for (std::size_t i = 0; i < positions.size(); ++i)
    infos.push_back(KeyframeInfo{static_cast<int>(i), 0, make_pose(positions[i]), {}});
  return infos;
}

std::vector<int> iota_ids(int first, int last) {
  std::vector<int> ids(static_cast<std::size_t>(last - first + 1));
  std::iota(ids.begin(), ids.end(), first);
  return ids;
}

// ------------------------------------------------------------------------------------------------------------
// keyframe policies

TEST(FixedDistanceKeyframes, StraightLineEverySixMetres) {
  // 1 m steps: with D = 5 m a keyframe needs a distance > 5, i.e. 6 m past the previous one; rotation is ignored
  std::vector<Iso3d> poses;
  for (int i = 0; i <= 20; ++i) poses.push_back(make_pose(Vec3d(i, 0.0, 0.0), 30.0 * i));
  FixedDistanceKeyframePolicy policy;
  EXPECT_EQ(run_policy(policy, poses, 0.0), (std::vector<int>{0, 6, 12, 18}));
  EXPECT_STREQ(policy.name(), "fixed_distance");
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
  EXPECT_DOUBLE_EQ(policy.threshold_m(), 1.0);
  EXPECT_STREQ(policy.name(), "dlio");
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
    EXPECT_DOUBLE_EQ(policy.threshold_m(), expected);
  }
  // fixed mode ignores spaciousness
  DlioKeyframeConfig config;
  config.adaptive = false;
  config.distance_m = 2.5;
  DlioKeyframePolicy fixed(config);
  stats.spaciousness_m = 0.1;
  fixed.should_add(Iso3d::Identity(), stats, none);
  EXPECT_DOUBLE_EQ(fixed.threshold_m(), 2.5);
}

// ------------------------------------------------------------------------------------------------------------
// submap policy

TEST(DlioSubmap, FewerThanFourKeyframesGivesAllWithoutHulls) {
  DlioSubmapPolicy policy;
  EXPECT_TRUE(policy.select(Iso3d::Identity(), {}).empty());
  const auto infos = infos_at({{0, 0, 0}, {5, 0, 0}, {0, 7, 0}});
  EXPECT_EQ(policy.select(make_pose(Vec3d(1, 1, 0)), infos), (std::vector<int>{0, 1, 2}));
  EXPECT_TRUE(policy.last_hulls().convex.empty());
  EXPECT_TRUE(policy.last_hulls().concave.empty());
}

TEST(DlioSubmap, LineGivesNearestTenAndTheFarEnd) {
  std::vector<Vec3d> positions;
  for (int i = 0; i < 30; ++i) positions.emplace_back(i, 0.0, 0.0);
  DlioSubmapPolicy policy;
  testing::internal::CaptureStderr();
  const std::vector<int> ids = policy.select(make_pose(Vec3d(-0.5, 0.0, 0.0)), infos_at(positions));
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  std::vector<int> expected = iota_ids(0, 9);
  expected.push_back(29);
  EXPECT_EQ(ids, expected);
  EXPECT_EQ(policy.last_hulls().dimension, 1);
  EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 29}));
  EXPECT_TRUE(policy.last_hulls().concave.empty());
}

// 5 x 5 grid of 1 m spacing in the plane z = 0, id = 5 iy + ix
std::vector<Vec3d> grid5() {
  std::vector<Vec3d> positions;
  for (int iy = 0; iy < 5; ++iy)
    for (int ix = 0; ix < 5; ++ix) positions.emplace_back(ix, iy, 0.0);
  return positions;
}

TEST(DlioSubmap, GridNearestPlusHullMembers) {
  // query left of the grid near (0, 2): 3 nearest {10, 15, 5}; convex hull = the corners, 2 nearest {20, 0};
  // concave hull (alpha 1 m: every grid triangle has circumradius 0.71 m) = the 16 border points, 4 nearest
  // {10, 15, 5, 20} although the interior point 11 is nearer than 20
  DlioSubmapConfig config;
  config.knn = 3;
  config.convex_knn = 2;
  config.concave_knn = 4;
  config.concave_alpha_m = 1.0;
  DlioSubmapPolicy policy(config);
  testing::internal::CaptureStderr();
  const std::vector<int> ids = policy.select(make_pose(Vec3d(-1.0, 2.1, 0.0)), infos_at(grid5()));
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(ids, (std::vector<int>{0, 5, 10, 15, 20}));
  EXPECT_EQ(policy.last_hulls().dimension, 2);
  EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 4, 20, 24}));
  EXPECT_EQ(policy.last_hulls().concave,
            (std::vector<int>{0, 1, 2, 3, 4, 5, 9, 10, 14, 15, 19, 20, 21, 22, 23, 24}));
}

TEST(DlioSubmap, GridTiesGoToLowerIdsUnlessIncluded) {
  // at grid point 12 the four neighbours 7, 11, 13, 17 are all 1 m away
  DlioSubmapConfig config;
  config.knn = 2;
  config.convex_knn = 0;
  config.concave_knn = 0;
  DlioSubmapPolicy exact(config);
  EXPECT_EQ(exact.select(make_pose(Vec3d(2, 2, 0)), infos_at(grid5())), (std::vector<int>{7, 12}));
  config.include_ties = true;
  DlioSubmapPolicy ties(config);
  EXPECT_EQ(ties.select(make_pose(Vec3d(2, 2, 0)), infos_at(grid5())), (std::vector<int>{7, 11, 12, 13, 17}));
}

TEST(DlioSubmap, TiltedGridIsStillPlanar) {
  // the grid rotated out of the horizontal and shifted far from the origin: same hulls
  const Iso3d T = Eigen::Translation3d(1000.0, -2000.0, 50.0) * Eigen::AngleAxisd(0.4, Vec3d(1, 1, 0).normalized());
  std::vector<Vec3d> positions;
  for (const Vec3d& p : grid5()) positions.push_back(T * p);
  DlioSubmapConfig config;
  const KeyframeHulls hulls = keyframe_hulls(positions, config);
  EXPECT_EQ(hulls.dimension, 2);
  EXPECT_EQ(hulls.convex, (std::vector<int>{0, 4, 20, 24}));
  EXPECT_EQ(hulls.concave.size(), 16u);
}

TEST(DlioSubmap, LShape) {
  // leg A: ids 0..19 at (i, 0); leg B: ids 20..39 at (19, j), j = 1..20. Convex hull: the three corners. With
  // alpha 1 m only the corner triangle (18,0)-(19,0)-(19,1) (circumradius 0.71 m) is in the alpha shape; every
  // other Delaunay triangle has circumradius >= 1.58 m
  std::vector<Vec3d> positions;
  for (int i = 0; i < 20; ++i) positions.emplace_back(i, 0.0, 0.0);
  for (int j = 1; j <= 20; ++j) positions.emplace_back(19.0, j, 0.0);
  DlioSubmapConfig config;
  config.knn = 3;
  config.convex_knn = 2;
  config.concave_knn = 2;
  DlioSubmapPolicy policy(config);
  testing::internal::CaptureStderr();
  const std::vector<int> ids = policy.select(make_pose(Vec3d(0, 0, 0)), infos_at(positions));
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 19, 39}));
  EXPECT_EQ(policy.last_hulls().concave, (std::vector<int>{18, 19, 20}));
  // 3 nearest {0, 1, 2}; convex 2 nearest {0, 19}; concave 2 nearest {18, 19}
  EXPECT_EQ(ids, (std::vector<int>{0, 1, 2, 18, 19}));
}

TEST(DlioSubmap, RingDefaultsGiveTheTenNearest) {
  // 20 keyframes on a circle of radius 10 m: all are convex-hull vertices; alpha 1 m keeps no triangle (all
  // circumradii are 10 m), alpha 20 m keeps all, so the boundary is the whole ring
  std::vector<Vec3d> positions;
  for (int i = 0; i < 20; ++i)
    positions.emplace_back(10.0 * std::cos(i * kPi / 10.0), 10.0 * std::sin(i * kPi / 10.0), 0.0);
  DlioSubmapPolicy policy;
  const std::vector<int> ids = policy.select(make_pose(Vec3d(10.5, 0.2, 0.0)), infos_at(positions));
  EXPECT_EQ(ids, (std::vector<int>{0, 1, 2, 3, 4, 5, 16, 17, 18, 19}));
  EXPECT_EQ(policy.last_hulls().convex, iota_ids(0, 19));
  EXPECT_TRUE(policy.last_hulls().concave.empty());
  DlioSubmapConfig wide;
  wide.concave_alpha_m = 20.0;
  EXPECT_EQ(keyframe_hulls(positions, wide).concave, iota_ids(0, 19));
  // DLIO couples alpha to the keyframe threshold
  policy.set_concave_alpha(20.0);
  policy.select(make_pose(Vec3d(10.5, 0.2, 0.0)), infos_at(positions));
  EXPECT_EQ(policy.last_hulls().concave, iota_ids(0, 19));
}

TEST(DlioSubmap, ThreeDimensionalRingWithCentre) {
  // 12 keyframes on a radius-5 ring alternating between z = 0 and z = 1, and one at the centre (id 12): the
  // 3-D convex hull has the ring as vertices, not the centre
  std::vector<Vec3d> positions;
  for (int i = 0; i < 12; ++i)
    positions.emplace_back(5.0 * std::cos(i * kPi / 6.0), 5.0 * std::sin(i * kPi / 6.0), i % 2);
  positions.emplace_back(0.0, 0.0, 0.5);
  DlioSubmapConfig config;
  config.knn = 1;
  config.convex_knn = 2;
  config.concave_knn = 0;
  DlioSubmapPolicy policy(config);
  testing::internal::CaptureStderr();
  // query near the centre: nearest is the centre; the 2 nearest hull vertices are 0 and 1 (just off +x)
  const std::vector<int> ids = policy.select(make_pose(Vec3d(0.5, 0.1, 0.5)), infos_at(positions));
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(policy.last_hulls().dimension, 3);
  EXPECT_EQ(policy.last_hulls().convex, iota_ids(0, 11));
  EXPECT_EQ(ids, (std::vector<int>{0, 1, 12}));
}

TEST(DlioSubmap, DegenerateLayoutsPrintNothing) {
  DlioSubmapPolicy policy;
  testing::internal::CaptureStderr();
  // coincident
  const auto same = infos_at(std::vector<Vec3d>(7, Vec3d(1, 2, 3)));
  EXPECT_EQ(policy.select(Iso3d::Identity(), same), iota_ids(0, 6));
  EXPECT_EQ(policy.last_hulls().dimension, 0);
  // a line with a tiny lateral wiggle, and a grid with tiny height noise (flat by the 1e-3 ratio)
  std::vector<Vec3d> line, flat;
  for (int i = 0; i < 15; ++i) line.emplace_back(i, 1e-4 * (i % 2), 0.0);
  for (const Vec3d& p : grid5()) flat.push_back(p + Vec3d(0, 0, 1e-4 * (static_cast<int>(p.x()) % 2)));
  policy.select(Iso3d::Identity(), infos_at(line));
  EXPECT_EQ(policy.last_hulls().dimension, 1);
  policy.select(Iso3d::Identity(), infos_at(flat));
  EXPECT_EQ(policy.last_hulls().dimension, 2);
  EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 4, 20, 24}));
  // duplicated positions in a plane
  std::vector<Vec3d> doubled = grid5();
  const std::vector<Vec3d> copy = doubled;
  doubled.insert(doubled.end(), copy.begin(), copy.end());
  policy.select(Iso3d::Identity(), infos_at(doubled));
  EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 4, 20, 24}));
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
}

TEST(DlioSubmap, DeterministicAcrossCalls) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-30.0, 30.0), h(-1.0, 1.0);
  std::vector<Vec3d> positions;
  for (int i = 0; i < 200; ++i) positions.emplace_back(u(rng), u(rng), h(rng));
  DlioSubmapConfig config;
  config.concave_alpha_m = 5.0;
  const KeyframeHulls a = keyframe_hulls(positions, config);
  const KeyframeHulls b = keyframe_hulls(positions, config);
  EXPECT_EQ(a.convex, b.convex);
  EXPECT_EQ(a.concave, b.concave);
  EXPECT_FALSE(a.convex.empty());
}

TEST(SubmapSetTracker, ReportsChanges) {
  SubmapSetTracker tracker;
  EXPECT_TRUE(tracker.update({}));  // first call
  EXPECT_FALSE(tracker.update({}));
  EXPECT_TRUE(tracker.update({1, 2, 3}));
  EXPECT_FALSE(tracker.update({1, 2, 3}));
  EXPECT_TRUE(tracker.update({1, 2, 4}));
  tracker.reset();
  EXPECT_TRUE(tracker.update({1, 2, 4}));
  EXPECT_EQ(tracker.ids(), (std::vector<int>{1, 2, 4}));
}

// ------------------------------------------------------------------------------------------------------------
// keyframe store and bytes

// a cloud with exact capacities: n points on a line, diagonal covariances, its tree
PreparedCloud exact_cloud(std::size_t n, const Vec3d& offset = Vec3d::Zero()) {
  PreparedCloud cloud;
  std::vector<Vec3d> points;
  points.reserve(n);
  for (std::size_t i = 0; i < n; ++i) points.push_back(offset + Vec3d(0.5 * static_cast<double>(i), 1.0, 0.0));
  std::vector<Mat3d> covs;
  covs.reserve(n);
  for (std::size_t i = 0; i < n; ++i) covs.push_back(Vec3d(1.0, 2.0, 3.0).asDiagonal());
  cloud.cloud.points = std::move(points);
  cloud.cloud.covariances = std::move(covs);
  cloud.tree = KdTree(cloud.cloud.points);
  return cloud;
}

TEST(KeyframeBytes, KdTreeEstimateHandValues) {
  EXPECT_EQ(kdtree_bytes_estimate(0), 0u);
  EXPECT_EQ(kdtree_bytes_estimate(1), 4u + 8192u);      // one leaf node, one pool block
  EXPECT_EQ(kdtree_bytes_estimate(10), 40u + 8192u);
  EXPECT_EQ(kdtree_bytes_estimate(11), 44u + 8192u);    // 3 nodes
  // 20000 points: 2 * 2858 - 1 = 5715 nodes, 170 per block -> 34 blocks
  EXPECT_EQ(kdtree_bytes_estimate(20000), 80000u + 34u * 8192u);
}

// nanoflann tree as KdTree builds it, to check the estimate against the allocator's own count
struct Buffer {
  const std::vector<Vec3d>* points;
  std::size_t kdtree_get_point_count() const { return points->size(); }
  double kdtree_get_pt(std::size_t i, std::size_t d) const { return (*points)[i][static_cast<Eigen::Index>(d)]; }
  template <class B> bool kdtree_get_bbox(B&) const { return false; }
};
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Buffer>, Buffer, 3,
                                                 std::uint32_t>;

TEST(KeyframeBytes, KdTreeEstimateTracksNanoflann) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 40.0);
  for (std::size_t n : {500u, 3000u, 15000u}) {
    // a voxel-downsampled-like layout: points on a ground plane and a wall, 0.25 m lattice
    std::vector<Vec3d> points;
    for (std::size_t i = 0; i < n; ++i) {
      const double a = std::floor(u(rng) / 0.25) * 0.25, b = std::floor(u(rng) / 0.25) * 0.25;
      points.push_back(i % 3 == 0 ? Vec3d(a, 0.0, b / 8.0) : Vec3d(a, b, 0.0));
    }
    Buffer buffer{&points};
    Tree tree(3, buffer, nanoflann::KDTreeSingleIndexAdaptorParams(10));
    const double pool = tree.pool.usedMemory + tree.pool.wastedMemory;
    const double actual = static_cast<double>(n) * 4.0 + std::ceil(pool / 8184.0) * 8192.0;
    EXPECT_NEAR(static_cast<double>(kdtree_bytes_estimate(n)), actual, 0.05 * actual) << n;
  }
}

TEST(KeyframeStore, BytesAreHandComputed) {
  KeyframeStore store;
  EXPECT_EQ(store.total_bytes(), 0u);
  const int a = store.add(100, make_pose(Vec3d(1, 2, 3), 30.0), exact_cloud(100), std::vector<float>(256, 0.0f));
  const int b = store.add(200, make_pose(Vec3d(4, 5, 6)), exact_cloud(11));
  EXPECT_EQ(a, 0);
  EXPECT_EQ(b, 1);
  // 100 points: 29 nodes -> 1 block; 11 points: 3 nodes -> 1 block
  const std::size_t bytes_a = sizeof(Keyframe) + 100 * sizeof(Vec3d) + 100 * sizeof(Mat3d) + 256 * sizeof(float) +
                              (100 * 4 + 8192);
  const std::size_t bytes_b = sizeof(Keyframe) + 11 * sizeof(Vec3d) + 11 * sizeof(Mat3d) + (11 * 4 + 8192);
  EXPECT_EQ(sizeof(Vec3d), 24u);
  EXPECT_EQ(sizeof(Mat3d), 72u);
  EXPECT_EQ(store[a].bytes(), bytes_a);
  EXPECT_EQ(store[b].bytes(), bytes_b);
  EXPECT_EQ(store.total_bytes(), bytes_a + bytes_b);

  // infos mirror the keyframes; descriptors are views into the store
  ASSERT_EQ(store.infos().size(), 2u);
  EXPECT_EQ(store.infos()[1].id, 1);
  EXPECT_EQ(store.infos()[1].t, 200);
  EXPECT_TRUE(store.infos()[0].T_world_sensor.isApprox(make_pose(Vec3d(1, 2, 3), 30.0)));
  EXPECT_EQ(store.infos()[0].descriptor.size(), 256u);
  EXPECT_TRUE(store.infos()[1].descriptor.empty());
  store.set_descriptor(b, std::vector<float>(8, 0.5f));
  EXPECT_EQ(store.infos()[1].descriptor.size(), 8u);
  EXPECT_EQ(store.infos()[1].descriptor[3], 0.5f);
  EXPECT_EQ(store[b].bytes(), bytes_b + 8 * sizeof(float));

  // adding many keyframes moves the vector; trees and descriptor views survive
  for (int i = 0; i < 40; ++i) store.add(300 + i, Iso3d::Identity(), exact_cloud(5), std::vector<float>(4, 1.0f));
  EXPECT_EQ(store.infos()[0].descriptor.data(), store[0].descriptor.data());
  std::uint32_t index = 0;
  double sq = 0.0;
  ASSERT_TRUE(store[a].cloud.tree.nearest(Vec3d(10.1, 1.0, 0.0), 1.0, &index, &sq));
  EXPECT_EQ(index, 20u);
}

// ------------------------------------------------------------------------------------------------------------
// submap builder

TEST(SubmapBuilder, MergesInWorldFrameAndCachesById) {
  KeyframeStore store;
  const Iso3d T0 = make_pose(Vec3d(10, 0, 0), 90.0);
  const Iso3d T1 = make_pose(Vec3d(0, -5, 1));
  store.add(0, T0, exact_cloud(3));
  store.add(1, T1, exact_cloud(4));
  store.add(2, Iso3d::Identity(), exact_cloud(2));

  SubmapBuilder builder;
  const PreparedCloud& submap = builder.build({0, 1}, store);
  EXPECT_TRUE(builder.rebuilt());
  ASSERT_EQ(submap.cloud.size(), 7u);
  ASSERT_TRUE(submap.cloud.has_covariances());
  // keyframe 0 first: (0.5 i, 1, 0) rotated by 90 deg about z and shifted by (10, 0, 0) = (9, 0.5 i, 0)
  EXPECT_TRUE(submap.cloud.points[2].isApprox(Vec3d(9.0, 1.0, 0.0)));
  EXPECT_TRUE(submap.cloud.covariances[0].isApprox(Mat3d(Vec3d(2.0, 1.0, 3.0).asDiagonal())));
  EXPECT_TRUE(submap.cloud.points[3].isApprox(Vec3d(0.0, -4.0, 1.0)));
  EXPECT_TRUE(submap.cloud.covariances[3].isApprox(Mat3d(Vec3d(1.0, 2.0, 3.0).asDiagonal())));
  // one kd-tree over the merged points
  std::uint32_t index = 0;
  double sq = 0.0;
  ASSERT_TRUE(submap.tree.nearest(Vec3d(0.55, -4.0, 1.0), 0.1, &index, &sq));
  EXPECT_EQ(index, 4u);
  EXPECT_EQ(submap.tree.size(), 7u);
  EXPECT_EQ(builder.bytes(), 7 * sizeof(Vec3d) + 7 * sizeof(Mat3d) + kdtree_bytes_estimate(7));

  // same ids: cached; other ids: rebuilt; invalidate: rebuilt
  const PreparedCloud& again = builder.build({0, 1}, store);
  EXPECT_FALSE(builder.rebuilt());
  EXPECT_EQ(&again, &submap);
  builder.build({2}, store);
  EXPECT_TRUE(builder.rebuilt());
  EXPECT_EQ(builder.build({2}, store).cloud.size(), 2u);
  EXPECT_FALSE(builder.rebuilt());
  builder.invalidate();
  builder.build({2}, store);
  EXPECT_TRUE(builder.rebuilt());
  EXPECT_EQ(builder.ids(), (std::vector<int>{2}));
  EXPECT_TRUE(builder.build({}, store).cloud.empty());
}

}  // namespace
}  // namespace kf
