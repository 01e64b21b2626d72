// tests for core/src/degeneracy.cpp: spaciousness, smoothing and the degeneracy formula
#include "kf/core/degeneracy.hpp"

#include "kf/core/gicp.hpp"
#include "synthetic_clouds.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace kf {
namespace {

TEST(Spaciousness, MedianHorizontalRange) {
  // horizontal ranges 1, 2, 3, 4, 5 (z ignored) in scrambled order, plus a NaN that is ignored
  const std::vector<Vec3d> odd = {{0, 3, 9}, {1, 0, -4}, {-5, 0, 0}, {0, -2, 1}, {2.4, 3.2, 0},
                                  {std::numeric_limits<double>::quiet_NaN(), 0, 0}};
  EXPECT_DOUBLE_EQ(spaciousness(odd), 3.0);
  // even count: mean of the two middle values
  const std::vector<Vec3d> even = {{1, 0, 0}, {2, 0, 0}, {3, 0, 0}, {10, 0, 0}};
  EXPECT_DOUBLE_EQ(spaciousness(even), 2.5);
  EXPECT_EQ(spaciousness({}), 0.0);
}

TEST(DegeneracyTracker, SmoothsAndComputesFormula) {
  DegeneracyTracker d;
  // first update takes the raw values
  d.update(10.0, 0.04);
  EXPECT_DOUBLE_EQ(d.spaciousness_m, 10.0);
  EXPECT_DOUBLE_EQ(d.density_m2, 0.04);
  // then m_k = 0.95 m_{k-1} + 0.05 M_k
  d.update(20.0, 0.08);
  EXPECT_DOUBLE_EQ(d.spaciousness_m, 0.95 * 10.0 + 0.05 * 20.0);
  EXPECT_DOUBLE_EQ(d.density_m2, 0.95 * 0.04 + 0.05 * 0.08);
  // invalid input is ignored
  d.update(std::numeric_limits<double>::quiet_NaN(), 1.0);
  d.update(5.0, -1.0);
  EXPECT_DOUBLE_EQ(d.spaciousness_m, 10.5);
  // d = sqrt(z) / lambda, lambda per correspondence
  const double lambda = 400.0;
  EXPECT_DOUBLE_EQ(d.degeneracy(lambda), std::sqrt(d.density_m2) / lambda);
  // the flag at the threshold
  d.config.flag_lambda = lambda;
  EXPECT_TRUE(d.is_degenerate(lambda * 0.99));
  EXPECT_FALSE(d.is_degenerate(lambda));
  // smaller lambda (less constrained) -> larger degeneracy; zero -> infinite
  EXPECT_GT(d.degeneracy(1.0), d.degeneracy(lambda));
  EXPECT_TRUE(std::isinf(d.degeneracy(0.0)));
  EXPECT_TRUE(std::isinf(DegeneracyTracker{}.degeneracy(10.0)));
}

TEST(DegeneracyTracker, OpenCorridorIsMoreDegenerateThanClosedOne) {
  // same scan statistics, H_tt from the open and the closed corridor: the open one must score higher
  PreprocessConfig pre;
  pre.min_range_m = 0.0;
  pre.voxel_size_m = 0.3;
  auto degeneracy_of = [&](bool end_wall) {
    const std::vector<Vec3d> raw_target = test::corridor_points(1, end_wall);
    const PreparedCloud target = preprocess(raw_target, pre);
    const PreparedCloud source = preprocess(test::corridor_points(2, end_wall), pre);
    const HessianTtResult h = hessian_tt(source.cloud, target.cloud, target.tree, Iso3d::Identity());
    DegeneracyTracker tracker;
    tracker.update(spaciousness(raw_target), source.stats.density_m2);
    return min_eigen(h.H_tt).value / static_cast<double>(h.num_correspondences);
  };
  const double open = degeneracy_of(false);  // lambda per correspondence
  const double closed = degeneracy_of(true);
  EXPECT_GT(open, 0.0);
  EXPECT_GT(closed, 10.0 * open);
  // d follows, and the open corridor is flagged (the closed one's end wall is a small share of its points, so
  // per correspondence it stays weak too: the flag is calibrated on whole simulated scans, degeneracy.hpp)
  DegeneracyTracker tracker;
  tracker.update(2.0, 0.09);
  EXPECT_GT(tracker.degeneracy(open), 10.0 * tracker.degeneracy(closed));
  EXPECT_TRUE(tracker.is_degenerate(open));
}

}  // namespace
}  // namespace kf
