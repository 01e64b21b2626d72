#pragma once
/// @file stats.hpp
/// Statistics over the seeds of a sweep: mean, median, a percentile bootstrap confidence interval of the mean
/// (deterministic: its resamples are drawn from the project's counter-based generator, keyed by a seed), and the
/// Wilcoxon signed-rank test for paired differences (exact distribution for small samples, ties and zeros
/// handled as below).

#include <cstdint>
#include <optional>
#include <vector>

namespace kf::reports {

/// Arithmetic mean; NaN for an empty sample.
double mean_of(const std::vector<double>& x);
/// Median (mean of the two middle values for an even count); NaN for an empty sample.
double median_of(const std::vector<double>& x);

/// A two-sided confidence interval.
struct ConfidenceInterval {
  double low = 0.0;
  double high = 0.0;
};

/// How the bootstrap resamples.
struct BootstrapConfig {
  int resamples = 4000;     ///< number of resamples B
  double level = 0.95;      ///< coverage of the interval
  std::uint64_t seed = 1;   ///< keys the resample draws (same seed and sample: same interval)
};

/// Percentile bootstrap interval of the mean of @p x: the (1-level)/2 and (1+level)/2 quantiles (type 7, linear
/// between order statistics) of the means of B resamples drawn with replacement. Resample b, draw i is
/// CounterRng(seed, "bootstrap", b, i). std::nullopt for an empty sample; [x, x] for one value.
std::optional<ConfidenceInterval> bootstrap_mean_ci(const std::vector<double>& x, const BootstrapConfig& config = {});

/// Spearman's rank correlation of @p a and @p b (Pearson correlation of their ranks; ties get their mean rank);
/// 0 when either is constant. Throws std::invalid_argument when the lengths differ.
double spearman(const std::vector<double>& a, const std::vector<double>& b);

/// The Wilcoxon signed-rank test of paired differences d_i = a_i - b_i against a median of zero.
struct SignedRankResult {
  int n = 0;               ///< differences that are not zero (zeros are dropped, Wilcoxon's rule)
  int zeros = 0;           ///< differences that were exactly zero
  double w_plus = 0.0;     ///< sum of the ranks of the positive differences (ties get mid-ranks)
  double w_minus = 0.0;    ///< sum of the ranks of the negative differences
  double p_value = 1.0;    ///< two-sided: 2 min(P(W+ <= w), P(W+ >= w)), at most 1
  bool exact = true;       ///< exact permutation distribution (n <= kExactMaxN), else the normal approximation
};

/// Up to this many non-zero differences the p-value is exact: the distribution of W+ over all 2^n sign
/// assignments of the (mid-)ranks, counted by dynamic programming over doubled ranks (so it stays exact with
/// ties). Above it: the normal approximation with the tie correction of the variance and a continuity
/// correction of 1/2 (Boost.Math's normal distribution).
inline constexpr int kExactMaxN = 60;

/// Wilcoxon signed-rank test of @p differences (NaN entries are not allowed). n = 0 gives p = 1.
SignedRankResult wilcoxon_signed_rank(const std::vector<double>& differences);

}  // namespace kf::reports
