// Statistics of sweeps: the bootstrap interval and the Wilcoxon signed-rank test, against analytic answers, a
// brute-force enumeration of every sign assignment, and a textbook example.
#include "kf/reports/stats.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace kf::reports {
namespace {

TEST(StatsTest, MeanAndMedian) {
  EXPECT_DOUBLE_EQ(mean_of({1.0, 2.0, 6.0}), 3.0);
  EXPECT_DOUBLE_EQ(median_of({6.0, 1.0, 2.0}), 2.0);
  EXPECT_DOUBLE_EQ(median_of({4.0, 1.0, 2.0, 10.0}), 3.0);
  EXPECT_TRUE(std::isnan(mean_of({})));
  EXPECT_TRUE(std::isnan(median_of({})));
}

TEST(StatsTest, BootstrapIntervalIsDeterministicAndBracketsTheMean) {
  const std::vector<double> x = {0.12, 0.31, 0.08, 0.44, 0.27, 0.19, 0.35};
  const auto a = bootstrap_mean_ci(x), b = bootstrap_mean_ci(x);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->low, b->low);  // same seed, same draws: bit-identical
  EXPECT_EQ(a->high, b->high);
  const double m = mean_of(x);
  EXPECT_LT(a->low, m);
  EXPECT_GT(a->high, m);
  // a resample mean lies between the sample's extremes
  EXPECT_GE(a->low, *std::min_element(x.begin(), x.end()));
  EXPECT_LE(a->high, *std::max_element(x.begin(), x.end()));
  // another seed gives other draws (close, but not the same bits)
  BootstrapConfig other;
  other.seed = 2;
  const auto c = bootstrap_mean_ci(x, other);
  EXPECT_TRUE(c->low != a->low || c->high != a->high);
}

TEST(StatsTest, BootstrapIntervalMatchesTheNormalWidthForALargeSample) {
  // n = 400 values of a known spread: the percentile interval is about mean +- 1.96 sd / sqrt(n)
  std::vector<double> x;
  for (int i = 0; i < 400; ++i) x.push_back(std::fmod(i * 0.618033988749895, 1.0));  // ~uniform on [0, 1)
  const double m = mean_of(x);
  double var = 0.0;
  for (double v : x) var += (v - m) * (v - m);
  var /= static_cast<double>(x.size());
  const double half = 1.96 * std::sqrt(var / static_cast<double>(x.size()));
  const auto ci = bootstrap_mean_ci(x);
  ASSERT_TRUE(ci);
  EXPECT_NEAR(ci->high - ci->low, 2.0 * half, 0.1 * 2.0 * half);
  EXPECT_NEAR(0.5 * (ci->low + ci->high), m, 0.1 * half);
}

TEST(StatsTest, BootstrapOfOneOrNoValue) {
  EXPECT_FALSE(bootstrap_mean_ci({}).has_value());
  const auto one = bootstrap_mean_ci({2.5});
  ASSERT_TRUE(one);
  EXPECT_EQ(one->low, 2.5);
  EXPECT_EQ(one->high, 2.5);
  // a constant sample: a zero-width interval
  const auto same = bootstrap_mean_ci({1.5, 1.5, 1.5});
  EXPECT_EQ(same->low, 1.5);
  EXPECT_EQ(same->high, 1.5);
}

// p-value by enumerating all 2^n sign assignments of the mid-ranks (the definition of the exact test)
double brute_force_p(const std::vector<double>& d) {
  std::vector<double> nz;
  for (double v : d)
    if (v != 0.0) nz.push_back(v);
  const int n = static_cast<int>(nz.size());
  std::vector<double> rank(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    int less = 0, equal = 0;
    for (int j = 0; j < n; ++j) {
      less += std::fabs(nz[j]) < std::fabs(nz[i]);
      equal += std::fabs(nz[j]) == std::fabs(nz[i]);
    }
    rank[i] = less + (equal + 1) / 2.0;
  }
  double w = 0.0;
  for (int i = 0; i < n; ++i)
    if (nz[i] > 0) w += rank[i];
  long below = 0, above = 0;
  for (long mask = 0; mask < (1L << n); ++mask) {
    double s = 0.0;
    for (int i = 0; i < n; ++i)
      if (mask & (1L << i)) s += rank[i];
    below += s <= w + 1e-9;
    above += s >= w - 1e-9;
  }
  return std::min(1.0, 2.0 * std::min(below, above) / static_cast<double>(1L << n));
}

TEST(StatsTest, SignedRankExactMatchesBruteForceEnumeration) {
  // samples with and without ties and zeros, n up to 14
  const std::vector<std::vector<double>> samples = {
      {1.0},
      {-2.0, 3.0},
      {0.5, -1.5, 2.5, 3.5, -4.5},
      {1, 2, 3, 4, 5, 6, 7, 8},
      {1, -1, 2, 0},
      {2, 2, -2, 3, 3, -1, 4, 4, 4, -4},
      {0.3, -0.1, 0.7, 1.1, -0.4, 0.9, 0.2, -0.6, 1.3, 0.8, -0.05, 0.45, 0.0, 0.65},
      {-5, -4, -3, -3, -2, -1, 1, 2, 6, 7, 7, 8},
  };
  for (const auto& d : samples) {
    const SignedRankResult r = wilcoxon_signed_rank(d);
    EXPECT_TRUE(r.exact);
    EXPECT_NEAR(r.p_value, brute_force_p(d), 1e-12) << "sample of " << d.size();
  }
  // and a deterministic pseudo-random batch with heavy ties (values on a coarse grid)
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<double> d;
    const int n = 1 + trial % 13;
    for (int i = 0; i < n; ++i) d.push_back(static_cast<double>(((trial * 7 + i * 13) % 9) - 4));
    EXPECT_NEAR(wilcoxon_signed_rank(d).p_value, brute_force_p(d), 1e-12) << "trial " << trial;
  }
}

TEST(StatsTest, SignedRankTextbookExample) {
  // Darwin's paired Zea mays heights (cross- minus self-fertilised, eighths of an inch), as analysed by Fisher and
  // by Wilcoxon (1945); SciPy's documentation of scipy.stats.wilcoxon gives W = min(W+, W-) = 24 and the exact
  // two-sided p = 0.041259765625 (= 1352 / 2^15)
  const std::vector<double> d = {6, 8, 14, 16, 23, 24, 28, 29, 41, -48, 49, 56, 60, -67, 75};
  const SignedRankResult r = wilcoxon_signed_rank(d);
  EXPECT_EQ(r.n, 15);
  EXPECT_EQ(r.w_plus, 96.0);
  EXPECT_EQ(r.w_minus, 24.0);
  EXPECT_TRUE(r.exact);
  EXPECT_DOUBLE_EQ(r.p_value, 0.041259765625);
  // eight positive differences: only the all-positive and all-negative assignments are as extreme, p = 2 / 2^8
  EXPECT_DOUBLE_EQ(wilcoxon_signed_rank({1, 2, 3, 4, 5, 6, 7, 8}).p_value, 0.0078125);
}

TEST(StatsTest, SignedRankZerosSymmetryAndLargeSamples) {
  // all zeros: nothing to test
  const SignedRankResult z = wilcoxon_signed_rank({0.0, 0.0});
  EXPECT_EQ(z.n, 0);
  EXPECT_EQ(z.zeros, 2);
  EXPECT_EQ(z.p_value, 1.0);
  // flipping every sign leaves the two-sided p unchanged and swaps W+ and W-
  const std::vector<double> d = {0.4, -1.2, 2.2, 0.9, 1.7, -0.3, 2.9};
  std::vector<double> flipped;
  for (double v : d) flipped.push_back(-v);
  const SignedRankResult a = wilcoxon_signed_rank(d), b = wilcoxon_signed_rank(flipped);
  EXPECT_DOUBLE_EQ(a.p_value, b.p_value);
  EXPECT_EQ(a.w_plus, b.w_minus);
  // n = 80 > kExactMaxN: the normal approximation, which for a symmetric sample is near 1 and for an all-positive
  // one is tiny
  std::vector<double> sym, pos;
  for (int i = 1; i <= 40; ++i) {
    sym.push_back(i);
    sym.push_back(-i - 0.5);
  }
  for (int i = 1; i <= 80; ++i) pos.push_back(i);
  const SignedRankResult s = wilcoxon_signed_rank(sym), p = wilcoxon_signed_rank(pos);
  EXPECT_FALSE(s.exact);
  EXPECT_GT(s.p_value, 0.5);
  EXPECT_LT(p.p_value, 1e-10);
  // at n = kExactMaxN, exact and approximate p agree to about 1e-3 for a moderate effect
  std::vector<double> mid;
  for (int i = 1; i <= kExactMaxN; ++i) mid.push_back(i % 3 == 0 ? -i : i);
  const SignedRankResult e = wilcoxon_signed_rank(mid);
  EXPECT_TRUE(e.exact);
  mid.push_back(kExactMaxN + 1);
  mid.push_back(-(kExactMaxN + 2));
  const SignedRankResult approx = wilcoxon_signed_rank(mid);
  EXPECT_FALSE(approx.exact);
  EXPECT_NEAR(e.p_value, approx.p_value, 0.05);
}

}  // namespace
}  // namespace kf::reports

// Spearman's rho against hand-computed values: without ties 1 - 6 sum d^2 / (n (n^2 - 1)); with ties the Pearson
// correlation of the mid-ranks
TEST(StatsTest, SpearmanMatchesHandComputedValues) {
  EXPECT_DOUBLE_EQ(kf::reports::spearman({1, 2, 3, 4, 5}, {10, 20, 30, 40, 50}), 1.0);
  EXPECT_DOUBLE_EQ(kf::reports::spearman({1, 2, 3, 4, 5}, {9, 7, 5, 3, 1}), -1.0);
  EXPECT_NEAR(kf::reports::spearman({1, 2, 3, 4, 5}, {2, 1, 4, 3, 5}), 0.8, 1e-12);  // sum d^2 = 4
  // ranks (1, 2.5, 2.5, 4) and (1, 2, 3, 4): 4.5 / sqrt(4.5 * 5)
  EXPECT_NEAR(kf::reports::spearman({1, 2, 2, 3}, {1, 2, 3, 4}), 4.5 / std::sqrt(22.5), 1e-12);
  EXPECT_EQ(kf::reports::spearman({1, 1, 1}, {1, 2, 3}), 0.0);  // a constant sample
  EXPECT_THROW(kf::reports::spearman({1, 2}, {1, 2, 3}), std::invalid_argument);
}
