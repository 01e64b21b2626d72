#include "kf/reports/stats.hpp"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "kf/core/random.hpp"

namespace kf::reports {

double mean_of(const std::vector<double>& x) {
  if (x.empty()) return std::numeric_limits<double>::quiet_NaN();
  return std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(x.size());
}

double median_of(const std::vector<double>& x) {
  if (x.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::vector<double> s = x;
  std::sort(s.begin(), s.end());
  const std::size_t n = s.size();
  return n % 2 == 1 ? s[n / 2] : 0.5 * (s[n / 2 - 1] + s[n / 2]);
}

namespace {

// quantile of sorted values, type 7 (linear between order statistics, R's and NumPy's default)
double quantile_sorted(const std::vector<double>& s, double q) {
  const double h = q * static_cast<double>(s.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, s.size() - 1);
  return s[lo] + (h - static_cast<double>(lo)) * (s[hi] - s[lo]);
}

}  // namespace

std::optional<ConfidenceInterval> bootstrap_mean_ci(const std::vector<double>& x, const BootstrapConfig& config) {
  if (x.empty()) return std::nullopt;
  if (x.size() == 1) return ConfidenceInterval{x[0], x[0]};
  if (config.resamples < 1 || !(config.level > 0.0 && config.level < 1.0))
    throw std::invalid_argument("bootstrap: need resamples >= 1 and 0 < level < 1");
  // the means of B resamples with replacement; draw i of resample b is keyed by (seed, b, i)
  const std::uint64_t n = x.size();
  std::vector<double> means(static_cast<std::size_t>(config.resamples));
  for (int b = 0; b < config.resamples; ++b) {
    CounterRng rng(config.seed, stream_id("bootstrap"), static_cast<std::uint64_t>(b), 0, 0);
    double sum = 0.0;
    for (std::uint64_t i = 0; i < n; ++i) {
      // an index in [0, n) (the modulo's bias is below n / 2^64)
      sum += x[rng.bits() % n];
    }
    means[static_cast<std::size_t>(b)] = sum / static_cast<double>(n);
  }
  std::sort(means.begin(), means.end());
  const double alpha = 1.0 - config.level;
  return ConfidenceInterval{quantile_sorted(means, alpha / 2.0), quantile_sorted(means, 1.0 - alpha / 2.0)};
}

double spearman(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) throw std::invalid_argument("spearman: the samples differ in length");
  auto ranks = [](const std::vector<double>& v) {
    std::vector<std::size_t> order(v.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return v[x] < v[y]; });
    std::vector<double> r(v.size());
    for (std::size_t i = 0; i < order.size();) {
      std::size_t j = i;
      while (j + 1 < order.size() && v[order[j + 1]] == v[order[i]]) ++j;
      for (std::size_t k = i; k <= j; ++k) r[order[k]] = 0.5 * static_cast<double>(i + j) + 1.0;
      i = j + 1;
    }
    return r;
  };
  const std::vector<double> ra = ranks(a), rb = ranks(b);
  const double n = static_cast<double>(a.size());
  const double ma = std::accumulate(ra.begin(), ra.end(), 0.0) / n;
  const double mb = std::accumulate(rb.begin(), rb.end(), 0.0) / n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < ra.size(); ++i) {
    sab += (ra[i] - ma) * (rb[i] - mb);
    saa += (ra[i] - ma) * (ra[i] - ma);
    sbb += (rb[i] - mb) * (rb[i] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0.0;
}

SignedRankResult wilcoxon_signed_rank(const std::vector<double>& differences) {
  SignedRankResult r;
  // drop zeros, rank the absolute values with mid-ranks for ties
  std::vector<double> d;
  for (double v : differences) {
    if (std::isnan(v)) throw std::invalid_argument("wilcoxon_signed_rank: a difference is NaN");
    if (v == 0.0)
      ++r.zeros;
    else
      d.push_back(v);
  }
  const int n = static_cast<int>(d.size());
  r.n = n;
  if (n == 0) return r;
  std::vector<int> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return std::fabs(d[a]) < std::fabs(d[b]); });
  // doubled ranks are integers also with ties: a tie group over positions i..j-1 (1-based i+1..j) gets i + j + 1
  std::vector<int> rank2(static_cast<std::size_t>(n));
  double tie_term = 0.0;  // sum of t^3 - t over tie groups
  for (int i = 0; i < n;) {
    int j = i + 1;
    while (j < n && std::fabs(d[order[j]]) == std::fabs(d[order[i]])) ++j;
    for (int k = i; k < j; ++k) rank2[order[k]] = i + j + 1;
    const double t = j - i;
    tie_term += t * t * t - t;
    i = j;
  }
  int w2_plus = 0, total2 = 0;
  for (int i = 0; i < n; ++i) {
    total2 += rank2[i];
    if (d[i] > 0.0) w2_plus += rank2[i];
  }
  r.w_plus = w2_plus / 2.0;
  r.w_minus = (total2 - w2_plus) / 2.0;

  if (n <= kExactMaxN) {
    // counts[s]: sign assignments whose positive doubled ranks sum to s (long double: exact up to 2^64)
    std::vector<long double> counts(static_cast<std::size_t>(total2) + 1, 0.0L);
    counts[0] = 1.0L;
    int reach = 0;
    for (int i = 0; i < n; ++i) {
      for (int s = reach; s >= 0; --s)
        if (counts[s] != 0.0L) counts[s + rank2[i]] += counts[s];
      reach += rank2[i];
    }
    long double below = 0.0L, above = 0.0L;
    for (int s = 0; s <= total2; ++s) {
      if (s <= w2_plus) below += counts[s];
      if (s >= w2_plus) above += counts[s];
    }
    const long double all = std::ldexp(1.0L, n);
    r.p_value = static_cast<double>(std::min(1.0L, 2.0L * std::min(below, above) / all));
    r.exact = true;
    return r;
  }
  // normal approximation: mean n(n+1)/4, variance n(n+1)(2n+1)/24 less the tie term / 48
  const double nn = n;
  const double mu = nn * (nn + 1.0) / 4.0;
  const double var = nn * (nn + 1.0) * (2.0 * nn + 1.0) / 24.0 - tie_term / 48.0;
  const double z = (std::fabs(r.w_plus - mu) - 0.5) / std::sqrt(var);
  const boost::math::normal_distribution<double> normal;
  r.p_value = std::min(1.0, 2.0 * boost::math::cdf(boost::math::complement(normal, std::max(z, 0.0))));
  r.exact = false;
  return r;
}

}  // namespace kf::reports
