// tests for core/src/submap_policies.cpp: the DLIO submap baseline and the Alg. 2 policy
#include "kf/core/submap_policies.hpp"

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


}  // namespace
}  // namespace kf
