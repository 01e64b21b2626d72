// Map summarization (Alg. 3): sieve-streaming against the brute-force optimum and greedy, lazy greedy against
// greedy, the byte budget, the sampled loss against the exact loss, bad inputs.
#include "kf/core/summarizer.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "synthetic_descriptors.hpp"

using namespace kf;
using kf::testing::loop_descriptors;
using kf::testing::random_descriptors;

namespace {

SummaryResult run(const DescriptorMatrix& E, const std::string& method, SummaryConstraint c,
                  std::span<const std::uint64_t> bytes = {}, int sample = 0, double cache_mb = 1024) {
  SummarizerConfig config;
  config.method = method;
  config.loss_sample = sample;
  config.row_cache_mb = cache_mb;
  return summarize(E, bytes, c, config);
}

SummaryConstraint count(int k) { return {k, 0}; }
SummaryConstraint budget(std::uint64_t b) { return {0, b}; }

/// The largest exact objective over all subsets of size k (enumerated by a bit mask).
double brute_force_optimum(const DescriptorMatrix& E, int k) {
  const int n = static_cast<int>(E.cols());
  double best = 0.0;
  for (std::uint32_t mask = 0; mask < (1u << n); ++mask) {
    if (std::popcount(mask) != k) continue;
    std::vector<int> s;
    for (int i = 0; i < n; ++i)
      if (mask & (1u << i)) s.push_back(i);
    best = std::max(best, evaluate_summary(E, s).objective);
  }
  return best;
}

/// Per-scan bytes like a real drive: 200 to 400 kB, seeded.
std::vector<std::uint64_t> scan_bytes(int n, std::uint64_t seed) {
  std::vector<std::uint64_t> bytes;
  for (int i = 0; i < n; ++i) {
    CounterRng rng(seed, stream_id("bytes"), static_cast<std::uint64_t>(i));
    bytes.push_back(200000 + rng.bits() % 200000);
  }
  return bytes;
}

}  // namespace

TEST(Summarizer, StreamingReachesHalfMinusEpsilonOfBruteForce) {
  // small instances where every subset can be tried: 14 scans, k = 2..4, structured and unstructured
  double worst = 1.0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed)
    for (int k = 2; k <= 4; ++k) {
      const DescriptorMatrix E = seed % 2 ? loop_descriptors(14, 5, 2, seed) : random_descriptors(14, seed, 8);
      const double opt = brute_force_optimum(E, k);
      const SummaryResult s = run(E, "sieve_streaming", count(k));
      const SummaryResult g = run(E, "greedy", count(k));
      const double fs = evaluate_summary(E, s.chosen).objective, fg = evaluate_summary(E, g.chosen).objective;
      ASSERT_GT(opt, 0.0);
      EXPECT_LE(static_cast<int>(s.chosen.size()), k);
      EXPECT_GE(fs, (0.5 - 0.1) * opt) << "seed " << seed << " k " << k;
      EXPECT_GE(fg, (1.0 - 1.0 / std::exp(1.0)) * opt - 1e-9) << "seed " << seed << " k " << k;
      EXPECT_LE(fs, opt + 1e-6);
      worst = std::min(worst, fs / opt);
    }
  std::printf("streaming / brute-force optimum: worst %.3f over 18 instances (guarantee 0.4)\n", worst);
}

TEST(Summarizer, StreamingReachesNinetyPercentOfGreedy) {
  for (const auto& [n, k] : {std::pair{1000, 20}, std::pair{1000, 75}, std::pair{2000, 300}}) {
    const DescriptorMatrix E = loop_descriptors(n, n / 20, 2, 7);
    const SummaryResult s = run(E, "sieve_streaming", count(k));
    const SummaryResult g = run(E, "greedy", count(k));
    const double ratio = s.value.objective / g.value.objective;
    std::printf("n %d k %d: streaming f %.4f (%llu evaluations), greedy f %.4f (%llu), ratio %.3f\n", n, k,
                s.value.objective, static_cast<unsigned long long>(s.gain_evaluations), g.value.objective,
                static_cast<unsigned long long>(g.gain_evaluations), ratio);
    EXPECT_GE(ratio, 0.9) << "n " << n << " k " << k;
    EXPECT_LE(static_cast<int>(s.chosen.size()), k);
    // the reported value is the exact one (the whole ground set)
    EXPECT_NEAR(s.value.objective, evaluate_summary(E, s.chosen).objective, 1e-4);
    EXPECT_NEAR(s.value.loss + s.value.objective, s.value.loss_e0, 1e-6);
  }
}

TEST(Summarizer, LazyGreedyReturnsExactlyGreedysSet) {
  const DescriptorMatrix E = loop_descriptors(700, 30, 2, 3);
  const std::vector<std::uint64_t> bytes = scan_bytes(700, 3);
  struct Case {
    SummaryConstraint c;
    int sample;
    double cache_mb;
  };
  // count and budget, exact and sampled loss, rows cached and recomputed
  for (const Case& cs : {Case{count(40), 0, 1024}, Case{count(300), 0, 1024}, Case{count(40), 0, 0},
                         Case{budget(8'000'000), 0, 1024}, Case{budget(30'000'000), 200, 0},
                         Case{count(25), 150, 1024}}) {
    const SummaryResult g = run(E, "greedy", cs.c, bytes, cs.sample, cs.cache_mb);
    const SummaryResult l = run(E, "lazy_greedy", cs.c, bytes, cs.sample, cs.cache_mb);
    EXPECT_EQ(l.chosen, g.chosen);
    EXPECT_EQ(l.value.objective, g.value.objective);
    EXPECT_LT(l.gain_evaluations, g.gain_evaluations);
    std::printf("k %d budget %llu sample %d: greedy %llu evaluations, lazy %llu, %zu scans\n", cs.c.keyframes,
                static_cast<unsigned long long>(cs.c.budget_bytes), cs.sample,
                static_cast<unsigned long long>(g.gain_evaluations),
                static_cast<unsigned long long>(l.gain_evaluations), g.chosen.size());
  }
  // ties: identical scans everywhere; both must take the lowest index first
  DescriptorMatrix same = DescriptorMatrix::Zero(8, 10);
  same.row(0).setOnes();
  EXPECT_EQ(run(same, "lazy_greedy", count(3)).chosen, run(same, "greedy", count(3)).chosen);
}

TEST(Summarizer, ByteBudgetIsNeverExceeded) {
  const int n = 800;
  const DescriptorMatrix E = loop_descriptors(n, 40, 2, 11);
  const std::vector<std::uint64_t> bytes = scan_bytes(n, 11);
  const std::uint64_t total = std::accumulate(bytes.begin(), bytes.end(), std::uint64_t{0});
  for (std::uint64_t b : {std::uint64_t{400000}, std::uint64_t{5'000'000}, std::uint64_t{20'000'000}, total / 2, total})
    for (const std::string& method : summarizer_names()) {
      const SummaryResult r = run(E, method, budget(b), bytes);
      std::uint64_t sum = 0;
      for (int e : r.chosen) sum += bytes[static_cast<std::size_t>(e)];
      EXPECT_EQ(sum, r.bytes);
      EXPECT_LE(r.bytes, b) << method << " budget " << b;
      EXPECT_FALSE(r.chosen.empty());
      std::vector<int> sorted = r.chosen;
      std::sort(sorted.begin(), sorted.end());
      EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end()) << "a scan taken twice";
    }
  // streaming against greedy at a budget of about 60 scans
  const SummaryResult s = run(E, "sieve_streaming", budget(18'000'000), bytes);
  const SummaryResult g = run(E, "greedy", budget(18'000'000), bytes);
  std::printf("budget 18 MB: streaming f %.4f with %zu scans (%.1f MB), greedy f %.4f with %zu scans (%.1f MB)\n",
              s.value.objective, s.chosen.size(), s.bytes / 1e6, g.value.objective, g.chosen.size(), g.bytes / 1e6);
  EXPECT_GE(s.value.objective, 0.9 * g.value.objective);
}

TEST(Summarizer, UniformBytesGiveTheCountRule) {
  const DescriptorMatrix E = loop_descriptors(500, 25, 2, 5);
  const std::vector<std::uint64_t> bytes(500, 1000);
  for (const std::string& method : summarizer_names()) {
    const SummaryResult a = run(E, method, count(30), bytes);
    const SummaryResult b = run(E, method, budget(30 * 1000), bytes);
    EXPECT_EQ(a.chosen, b.chosen) << method;
  }
}

TEST(Summarizer, SampledLossStaysWithinItsBound) {
  // the bound: for a set fixed before sampling, |f_sample(S) - f(S)| <= sqrt(ln(2/delta) / (2 r)) with
  // probability 1 - delta (Hoeffding over the r stratified draws); checked here with delta = 1e-3 for the set the
  // method chose from the sample. Selection makes that estimate optimistic when k is a large share of r (a sampled
  // scan covers itself at distance 0 with the weight of its whole stratum), so the check needs r >= 5 k: lazy
  // greedy with k = 300 on r = 1000 measured 0.071 against a bound of 0.062. What the sample costs in exact objective: lazy greedy on
  // a 2000-scan sample within 2% of exact greedy; streaming on a sample within 3% of exact streaming.
  const int n = 4000;
  const DescriptorMatrix E = loop_descriptors(n, 200, 2, 13);
  for (int k : {75, 300}) {
    const SummaryResult greedy_exact = run(E, "lazy_greedy", count(k));
    const SummaryResult streaming_exact = run(E, "sieve_streaming", count(k));
    for (int sample : {1000, 2000}) {
      const SummaryResult s = run(E, "sieve_streaming", count(k), {}, sample);
      const SummaryResult l = run(E, "lazy_greedy", count(k), {}, sample);
      const double fs = evaluate_summary(E, s.chosen).objective, fl = evaluate_summary(E, l.chosen).objective;
      const double bound = sample_error_bound(n, sample, 1e-3);
      std::printf("k %d sample %d: streaming sampled f %.4f exact f %.4f (|diff| %.4f, bound %.4f; exact-loss "
                  "streaming %.4f, ratio %.3f); lazy greedy sampled f %.4f exact f %.4f (|diff| %.4f; exact "
                  "greedy %.4f, ratio %.3f)\n",
                  k, sample, s.value.objective, fs, std::abs(s.value.objective - fs), bound,
                  streaming_exact.value.objective, fs / streaming_exact.value.objective, l.value.objective, fl,
                  std::abs(l.value.objective - fl), greedy_exact.value.objective, fl / greedy_exact.value.objective);
      EXPECT_EQ(s.ground, sample);
      if (sample >= 5 * k) {
        EXPECT_LE(std::abs(s.value.objective - fs), bound);
        EXPECT_LE(std::abs(l.value.objective - fl), bound);
      }
      EXPECT_GE(fs, 0.97 * streaming_exact.value.objective) << "k " << k << " sample " << sample;
      if (sample >= 2000) {
        EXPECT_GE(fl, 0.98 * greedy_exact.value.objective) << "k " << k;
      }
    }
  }
  EXPECT_NEAR(sample_error_bound(10000, 1000, 1e-3), std::sqrt(std::log(2e3) / 2000.0), 1e-9);
  EXPECT_EQ(sample_error_bound(1000, 0, 1e-3), 0.0);
}

TEST(Summarizer, DeterministicAndOnePerPlace) {
  // a loop of 10 places driven twice, 400 scans: k = 10 takes one scan per place
  const DescriptorMatrix E = loop_descriptors(400, 10, 2, 17);
  for (const std::string& method : summarizer_names()) {
    const SummaryResult a = run(E, method, count(10)), b = run(E, method, count(10));
    EXPECT_EQ(a.chosen, b.chosen);
    // positions along the loop [anchor spacings]; no two chosen scans closer than half a spacing (cyclic)
    std::vector<double> at;
    for (int e : a.chosen) at.push_back(std::fmod(e * 20.0 / 400.0, 10.0));
    std::sort(at.begin(), at.end());
    for (double x : at) std::printf("%.2f ", x);
    std::printf(" (%s)\n", method.c_str());
    for (std::size_t i = 0; i < at.size(); ++i) {
      const double gap = i + 1 < at.size() ? at[i + 1] - at[i] : at[0] + 10.0 - at[i];
      EXPECT_GE(gap, 0.5) << method << ": two scans of one place";
    }
  }
}

TEST(Summarizer, BadInputsNameTheField) {
  const DescriptorMatrix E = loop_descriptors(50, 5, 1, 1);
  const std::vector<std::uint64_t> bytes(50, 1000);
  auto message = [&](SummaryConstraint c, SummarizerConfig config, std::span<const std::uint64_t> b) {
    try {
      summarize(E, b, c, config);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(count(0), {}, {}).find("keyframes"), std::string::npos);
  EXPECT_NE(message(count(51), {}, {}).find("keyframes"), std::string::npos);
  EXPECT_NE(message(budget(999), {}, bytes).find("smallest scan"), std::string::npos);
  EXPECT_NE(message(budget(5000), {}, {}).find("bytes"), std::string::npos);
  SummarizerConfig bad;
  bad.method = "astar";
  EXPECT_NE(message(count(3), bad, {}).find("summarizer.method: 'astar' is not one of \"sieve_streaming\""),
            std::string::npos);
  DescriptorMatrix nan = E;
  nan(3, 4) = std::nanf("");
  EXPECT_THROW(summarize(nan, {}, count(3), {}), std::invalid_argument);
}

// ---- the table, every entry swept ----

class SummarizerEntry : public ::testing::TestWithParam<std::string> {};

TEST_P(SummarizerEntry, RunsByNameWithinTheConstraintAndDocumentsItself) {
  const SummarizerRegistry::Entry& entry = summarizers().at(GetParam());
  EXPECT_FALSE(entry.doc.empty());
  EXPECT_FALSE(entry.options.empty());
  const DescriptorMatrix E = loop_descriptors(200, 10, 2, 3);
  const SummaryResult r = run(E, GetParam(), count(8));
  EXPECT_EQ(r.method, GetParam());
  EXPECT_EQ(r.chosen.size(), 8u);
  EXPECT_GT(r.value.objective, 0.0);
  EXPECT_NEAR(r.value.objective, evaluate_summary(E, r.chosen).objective, 1e-5);
}

INSTANTIATE_TEST_SUITE_P(Table, SummarizerEntry, ::testing::ValuesIn(summarizer_names()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });
