// tests for core/src/keyframe_store.cpp: keyframe store bytes, the submap set tracker, the submap builder
#include "kf/core/keyframe_store.hpp"

#include <gtest/gtest.h>
#include <nanoflann.hpp>

#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <string>

namespace kf {
namespace {

Iso3d make_pose(const Vec3d& t, double yaw_deg = 0.0) {
  Iso3d T = Iso3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_deg * 3.14159265358979323846 / 180.0, Vec3d::UnitZ()).toRotationMatrix();
  T.translation() = t;
  return T;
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
