// tests for core/src/point_cloud.cpp: filtering, voxel downsampling, kd-tree, covariances
#include "kf/core/point_cloud.hpp"

#include "synthetic_clouds.hpp"

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

namespace kf {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(VoxelDownsample, HandMadeVoxelsGiveExactCentroidsInKeyOrder) {
  // four voxels of edge 1 m, listed out of key order; dyadic coordinates so centroids are exact
  const std::vector<Vec3d> points = {
      {0.25, 0.25, 1.25}, {2.5, -2.5, 0.5},   {0.125, 0.25, 0.375}, {-0.5, 0.5, 0.5},
      {0.75, 0.75, 1.75}, {0.875, 0.75, 0.625}, {0.5, 0.5, 1.5},
  };
  const std::vector<Vec3d> out = voxel_downsample(points, 1.0);
  ASSERT_EQ(out.size(), 4u);
  // sorted by (ix, iy, iz): (-1,0,0), (0,0,0), (0,0,1), (2,-3,0)
  EXPECT_EQ(out[0], Vec3d(-0.5, 0.5, 0.5));
  EXPECT_EQ(out[1], Vec3d(0.5, 0.5, 0.5));
  EXPECT_EQ(out[2], Vec3d(0.5, 0.5, 1.5));
  EXPECT_EQ(out[3], Vec3d(2.5, -2.5, 0.5));
}

TEST(VoxelDownsample, RegularGridCountsAndOrderIndependence) {
  // a 6 x 4 x 2 lattice with 0.25 m spacing starting at 0.125: with 0.5 m voxels each voxel holds 2 x 2 x 2
  std::vector<Vec3d> grid;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 2; ++k) grid.emplace_back(0.125 + 0.25 * i, -1.0 + 0.125 + 0.25 * j, 0.125 + 0.25 * k);
  const std::vector<Vec3d> out = voxel_downsample(grid, 0.5);
  ASSERT_EQ(out.size(), 3u * 2u * 1u);
  for (std::size_t v = 0; v < out.size(); ++v) {
    const std::size_t ix = v / 2, iy = v % 2;
    EXPECT_EQ(out[v], Vec3d(0.25 + 0.5 * static_cast<double>(ix), -1.0 + 0.25 + 0.5 * static_cast<double>(iy), 0.25));
  }
  // reversed input order gives the same output (exact sums here)
  std::vector<Vec3d> reversed(grid.rbegin(), grid.rend());
  EXPECT_EQ(voxel_downsample(reversed, 0.5), out);
  // voxel size 0 is a no-op
  EXPECT_EQ(voxel_downsample(grid, 0.0).size(), grid.size());
}

// against a brute-force grid (std::map from voxel index to the points' sum in input order): same centroids, bit
// for bit, in key order, for a cloud with more voxels than the hash table starts with (it regrows)
TEST(VoxelDownsample, EqualsBruteForceGridBitForBit) {
  std::vector<Vec3d> points;
  std::uint64_t state = 12345;
  const auto uniform = [&state] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) * 0x1.0p-53;
  };
  for (int i = 0; i < 40000; ++i) points.emplace_back(40.0 * uniform() - 20.0, 30.0 * uniform() - 10.0, 4.0 * uniform() - 2.0);
  const double voxel = 0.4;
  std::map<std::array<std::int64_t, 3>, std::pair<Vec3d, int>> grid;
  for (const Vec3d& p : points) {
    auto& [sum, count] = grid[{static_cast<std::int64_t>(std::floor(p.x() / voxel)),
                               static_cast<std::int64_t>(std::floor(p.y() / voxel)),
                               static_cast<std::int64_t>(std::floor(p.z() / voxel))}];
    if (count == 0) sum = Vec3d::Zero();
    sum += p;
    ++count;
  }
  const std::vector<Vec3d> out = voxel_downsample(points, voxel);
  ASSERT_GT(grid.size(), 10000u);
  ASSERT_EQ(out.size(), grid.size());
  std::size_t i = 0, not_equal = 0;
  for (const auto& [key, sum_count] : grid) not_equal += out[i++] == sum_count.first / static_cast<double>(sum_count.second) ? 0 : 1;
  EXPECT_EQ(not_equal, 0u);
}

TEST(FilterPoints, DropsNaNRangeAndFootprint) {
  PreprocessConfig config;
  config.min_range_m = 0.5;
  config.max_range_m = 10.0;
  config.crop_footprint = true;
  config.footprint_min_m = Vec3d(-2.0, -1.0, -1.0);
  config.footprint_max_m = Vec3d(1.0, 1.0, 0.5);
  const std::vector<Vec3d> points = {
      {kNaN, 0, 0}, {0.1, 0.1, 0.0},  // NaN, too close
      {20, 0, 0},                     // too far
      {-1.5, 0.5, 0.0},               // inside the footprint
      {3, 0, 0},   {0, 2, 0},  {-1.5, 0.5, 0.6},  // kept
  };
  PreprocessStats stats;
  const std::vector<Vec3d> kept = filter_points(points, config, &stats);
  ASSERT_EQ(kept.size(), 3u);
  EXPECT_EQ(kept[0], Vec3d(3, 0, 0));
  EXPECT_EQ(stats.non_finite, 1u);
  EXPECT_EQ(stats.out_of_range, 2u);
  EXPECT_EQ(stats.in_footprint, 1u);
}

TEST(KdTree, MatchesBruteForce) {
  const std::vector<Vec3d> pts = test::room_points(3, 0.5);
  const KdTree tree(pts);
  ASSERT_EQ(tree.size(), pts.size());
  for (int q = 0; q < 50; ++q) {
    CounterRng rng(1, stream_id("kdtree_query"), static_cast<std::uint64_t>(q));
    const Vec3d query(16 * rng.uniform() - 8, 10 * rng.uniform() - 5, 3.5 * rng.uniform() - 1.5);
    // brute force 5 nearest
    std::vector<double> d2(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) d2[i] = (pts[i] - query).squaredNorm();
    std::vector<double> sorted = d2;
    std::sort(sorted.begin(), sorted.end());
    std::uint32_t idx[5];
    double dist[5];
    ASSERT_EQ(tree.knn(query, 5, idx, dist), 5u);
    for (int k = 0; k < 5; ++k) EXPECT_DOUBLE_EQ(dist[k], sorted[static_cast<std::size_t>(k)]);
    // nearest within a radius
    std::uint32_t j = 0;
    double dj = 0;
    EXPECT_TRUE(tree.nearest(query, sorted[0] + 1e-9, &j, &dj));
    EXPECT_DOUBLE_EQ(dj, sorted[0]);
    EXPECT_FALSE(tree.nearest(query, sorted[0] * 0.5, &j, &dj));
  }
  // an empty tree finds nothing
  const std::vector<Vec3d> none;
  const KdTree empty(none);
  std::uint32_t j = 0;
  double dj = 0;
  EXPECT_FALSE(empty.nearest(Vec3d::Zero(), 1.0, &j, &dj));
  EXPECT_EQ(empty.knn(Vec3d::Zero(), 3, &j, &dj), 0u);
}

TEST(NearestMemo, SameAnswerAsAFreshSearchAlongRandomWalks) {
  // queries that random-walk with shrinking steps (as GICP iterations converge) through a room
  const std::vector<Vec3d> pts = test::room_points(3, 0.5);
  const KdTree tree(pts);
  const double max_sq = 0.3 * 0.3;
  std::size_t searches = 0, steps = 0, matches = 0;
  for (int w = 0; w < 40; ++w) {
    CounterRng rng(1, stream_id("memo_walk"), static_cast<std::uint64_t>(w));
    Vec3d q(16 * rng.uniform() - 8, 10 * rng.uniform() - 5, 3.5 * rng.uniform() - 1.5);
    NearestMemo memo;
    double step = 0.2;
    for (int s = 0; s < 30; ++s, step *= 0.7) {
      q += step * Vec3d(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5);
      std::uint32_t j_fresh = 0, j_memo = 0;
      double d_fresh = 0.0, d_memo = 0.0;
      bool searched = false;
      const bool fresh = tree.nearest(q, max_sq, &j_fresh, &d_fresh);
      const bool memoed = nearest_memo(tree, pts, q, max_sq, 0.45, memo, &j_memo, &d_memo, &searched);
      ASSERT_EQ(fresh, memoed) << "walk " << w << " step " << s;
      if (fresh) {
        EXPECT_EQ(j_fresh, j_memo);
        EXPECT_EQ(d_fresh, d_memo);  // bitwise: the same summation as the tree
        ++matches;
      }
      searches += searched ? 1 : 0;
      ++steps;
    }
  }
  // the memo saves most searches once the steps are small, and some queries had a match
  EXPECT_LT(searches, steps / 2);
  EXPECT_GT(matches, steps / 10);
}

TEST(NearestMemo, TwoEquidistantPointsAlwaysSearch) {
  // a tie cannot be certified: every call searches and returns what nearest() returns
  const std::vector<Vec3d> pts{Vec3d(-1.0, 0.0, 0.0), Vec3d(1.0, 0.0, 0.0)};
  const KdTree tree(pts);
  NearestMemo memo;
  for (int s = 0; s < 3; ++s) {
    std::uint32_t j_fresh = 9, j_memo = 7;
    double d_fresh = 0.0, d_memo = 0.0;
    bool searched = false;
    ASSERT_TRUE(tree.nearest(Vec3d::Zero(), 4.0, &j_fresh, &d_fresh));
    ASSERT_TRUE(nearest_memo(tree, pts, Vec3d::Zero(), 4.0, 3.0, memo, &j_memo, &d_memo, &searched));
    EXPECT_TRUE(searched);
    EXPECT_EQ(j_fresh, j_memo);
  }
}

TEST(Covariances, PlaneNormalIsSmallestEigenvector) {
  // a 2 m x 2 m tilted plane through (1, 2, 3) with normal n, sampled on a jittered grid
  const Vec3d n = Vec3d(1, 2, 3).normalized();
  const Vec3d u = n.unitOrthogonal();
  const Vec3d v = n.cross(u);
  std::vector<Vec3d> pts;
  test::sample_rect(pts, Vec3d(1, 2, 3), 2 * u, 2 * v, 0.1, 7, 0);
  PreprocessConfig config;
  config.plane_epsilon = 1e-3;
  PreparedCloud pc = prepare_cloud(pts, config);
  ASSERT_TRUE(pc.cloud.has_covariances());
  for (std::size_t i = 0; i < pc.cloud.size(); ++i) {
    const Eigen::SelfAdjointEigenSolver<Mat3d> eig(pc.cloud.covariances[i]);
    EXPECT_NEAR(eig.eigenvalues()(0), 1e-3, 1e-9);
    EXPECT_NEAR(eig.eigenvalues()(1), 1.0, 1e-9);
    EXPECT_NEAR(eig.eigenvalues()(2), 1.0, 1e-9);
    EXPECT_GT(std::abs(eig.eigenvectors().col(0).dot(n)), 1.0 - 1e-9) << "point " << i;
  }
  EXPECT_EQ(pc.stats.degenerate_covariances, 0u);
}

// Two planes meeting at a right-angle edge (the floor z = 0 and the wall x = 0, 0.1 m lattices): away from the
// edge a neighbourhood is one plane, with its exact normal; at the edge it holds both, and its smallest
// eigenvalue is then 1/4 of the middle one or more. max_plane_ratio 0.1 keeps the identity there; 0 (DLIO)
// makes it a plane whose normal leans between the two.
TEST(Covariances, NonPlanarNeighbourhoodKeepsTheIdentity) {
  std::vector<Vec3d> pts;
  for (int i = 0; i <= 20; ++i)
    for (int j = 0; j <= 20; ++j) {
      pts.emplace_back(0.1 * i, 0.1 * j, 0.0);             // floor
      if (i > 0) pts.emplace_back(0.0, 0.1 * j, 0.1 * i);  // wall, the edge once
    }
  PreprocessConfig config;
  config.voxel_size_m = 0.0;
  config.max_plane_ratio = 0.1;
  const PreparedCloud on = prepare_cloud(pts, config);
  config.max_plane_ratio = 0.0;
  const PreparedCloud off = prepare_cloud(pts, config);
  std::size_t edge = 0;
  for (std::size_t i = 0; i < on.cloud.size(); ++i) {
    const Vec3d& p = on.cloud.points[i];
    const Eigen::SelfAdjointEigenSolver<Mat3d> eig(off.cloud.covariances[i]);
    const Vec3d n = eig.eigenvectors().col(0);
    if (p.x() > 0.35 || p.z() > 0.35) {  // 16 neighbours within 0.25 m: one plane
      const Vec3d normal = p.z() == 0.0 ? Vec3d::UnitZ() : Vec3d::UnitX();
      EXPECT_GT(std::abs(n.dot(normal)), 1.0 - 1e-9) << p.transpose();
      EXPECT_EQ(on.cloud.covariances[i], off.cloud.covariances[i]) << p.transpose();
    } else if (p.x() == 0.0 && p.z() == 0.0 && p.y() > 0.35 && p.y() < 1.65) {  // on the edge, inside
      ++edge;
      EXPECT_EQ(on.cloud.covariances[i], Mat3d::Identity()) << p.transpose();
      EXPECT_GT(std::min(std::abs(n.x()), std::abs(n.z())), 0.5) << "DLIO's leaning normal " << n.transpose();
    }
  }
  EXPECT_EQ(edge, 13u);
  EXPECT_GE(on.stats.nonplanar_covariances, edge);
  EXPECT_EQ(off.stats.nonplanar_covariances, 0u);
}

TEST(Covariances, DensityOfRegularGrid) {
  // unit-free check: a square lattice of spacing s has nearest-neighbour squared distance s^2 everywhere
  std::vector<Vec3d> pts;
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j) pts.emplace_back(0.5 * i, 0.5 * j, 0.0);
  PreparedCloud pc = prepare_cloud(pts, PreprocessConfig{});
  EXPECT_NEAR(pc.stats.mean_nn_sq_dist_m2, 0.25, 1e-12);
}

// DLIO's density (nano_gicp.cc, calculate_covariances) transcribed on a line of points spacing h with k = 3:
// an inner point's 2 other neighbours are at h and h -> 2 h^2 / ((k - 1)(k + 2) / 2 = 5); an end point's at h and
// 2 h -> 5 h^2 / 5. Mean over n points: ((n - 2) 0.4 + 2) h^2 / n.
TEST(Covariances, DlioDensityOfALine) {
  const double h = 0.3;
  const int n = 25;
  std::vector<Vec3d> pts;
  for (int i = 0; i < n; ++i) pts.emplace_back(h * i, 0.0, 0.0);
  PreprocessConfig config;
  config.num_neighbors = 3;
  PreparedCloud pc = prepare_cloud(pts, config);
  EXPECT_NEAR(pc.stats.density_m2, ((n - 2) * 0.4 + 2.0) * h * h / n, 1e-12);
  EXPECT_NEAR(pc.stats.mean_nn_sq_dist_m2, h * h, 1e-12);
}

TEST(Covariances, ThreadCountDoesNotChangeBits) {
  const std::vector<Vec3d> pts = test::room_points(5, 0.2);
  PreprocessConfig one;
  one.voxel_size_m = 0.3;
  PreprocessConfig two = one;
  two.num_threads = 2;
  const PreparedCloud a = preprocess(pts, one);
  const PreparedCloud b = preprocess(pts, two);
  ASSERT_EQ(a.cloud.size(), b.cloud.size());
  ASSERT_GT(a.cloud.size(), 1000u);
  EXPECT_EQ(0, std::memcmp(a.cloud.covariances.data(), b.cloud.covariances.data(),
                           a.cloud.size() * sizeof(Mat3d)));
  EXPECT_EQ(a.stats.mean_nn_sq_dist_m2, b.stats.mean_nn_sq_dist_m2);
}

TEST(Preprocess, BadInputGivesEmptyCloudWithoutCrashing) {
  PreprocessConfig config;
  // empty
  const PreparedCloud empty = preprocess({}, config);
  EXPECT_TRUE(empty.cloud.empty());
  EXPECT_EQ(empty.tree.size(), 0u);
  // all NaN
  const PreparedCloud nan = preprocess({Vec3d(kNaN, 0, 0), Vec3d(0, kNaN, 1)}, config);
  EXPECT_TRUE(nan.cloud.empty());
  EXPECT_EQ(nan.stats.non_finite, 2u);
  // two points: too few for a plane, identity covariances, counted
  const PreparedCloud two = preprocess({Vec3d(1, 0, 0), Vec3d(0, 1, 0)}, config);
  ASSERT_EQ(two.cloud.size(), 2u);
  EXPECT_EQ(two.stats.degenerate_covariances, 2u);
  EXPECT_EQ(two.cloud.covariances[0], Mat3d::Identity());
}

TEST(PointCloud, TransformRotatesCovariances) {
  PointCloud c;
  c.points = {Vec3d(1, 0, 0)};
  c.covariances = {Vec3d(1e-3, 1, 1).asDiagonal()};
  const Iso3d T = test::make_pose(0, 0, 90, Vec3d(0, 0, 1));
  const PointCloud d = transform_cloud(c, T);
  EXPECT_TRUE(d.points[0].isApprox(Vec3d(0, 1, 1), 1e-12));
  // the small-variance axis moves from x to y
  EXPECT_NEAR(d.covariances[0](1, 1), 1e-3, 1e-12);
  EXPECT_NEAR(d.covariances[0](0, 0), 1.0, 1e-12);
}

}  // namespace
}  // namespace kf
