// Map summarization (paper Alg. 3, kf::summarize): sieve-streaming, lazy greedy and greedy side by side at the
// paper's scale (500 scans) and at a whole run's (5,000 and 35,000 scans: 30 minutes at 20 Hz), to 75 and 300.
//
// Data: tests/core/synthetic_descriptors.hpp loop_descriptors(n, 300 places, 2 laps, seed 1): the same world
// (a loop of 300 places driven twice) sampled as n scans, so a larger n means more redundant scans, as a 20 Hz
// run has. Unit 256-d descriptors, seeded.
//
// Benchmarks: BM_Summarize/<n>/<k>/<method> with method 0 sieve_streaming, 1 lazy_greedy, 2 greedy; one thread.
// Loss: exact up to 5,000 scans; at 35,000 the stratified sampled loss of kfsim's auto rule (max(2000, 10 k)
// scans). Counters: evaluations (gain evaluations), keyframes, f (objective on the loss ground), f_exact (exact
// objective of the chosen set, computed outside the timing), ratio (f_exact / exact lazy greedy's f_exact, where
// that reference is affordable: n <= 5000, or with KF_BENCH_EXACT=1 at 35,000, about 1 minute per k).
// Skipped with a message: plain greedy at 35,000 (its exact loss needs the 35,000^2 distance matrix, over a minute
// here; on the sampled loss it returns lazy greedy's set at ~10x the evaluations).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <map>

#include "../tests/core/synthetic_descriptors.hpp"
#include "kf/core/summarizer.hpp"

namespace {

using namespace kf;

const char* kMethods[] = {"sieve_streaming", "lazy_greedy", "greedy"};

const DescriptorMatrix& data(int n) {
  static std::map<int, DescriptorMatrix> cache;
  auto it = cache.find(n);
  if (it == cache.end()) it = cache.emplace(n, testing::loop_descriptors(n, 300, 2, 1)).first;
  return it->second;
}

int sample_for(int n, int k) { return n <= 5000 ? 0 : std::max(2000, 10 * k); }

/// Exact objective of exact lazy greedy (the reference), or 0 when not affordable.
double reference(int n, int k) {
  static std::map<std::pair<int, int>, double> cache;
  if (n > 5000 && !std::getenv("KF_BENCH_EXACT")) return 0.0;
  auto it = cache.find({n, k});
  if (it != cache.end()) return it->second;
  SummarizerConfig c;
  c.method = "lazy_greedy";
  const double f = summarize(data(n), {}, {k, 0}, c).value.objective;
  cache[{n, k}] = f;
  return f;
}

void BM_Summarize(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), k = static_cast<int>(state.range(1));
  const char* method = kMethods[state.range(2)];
  if (n > 5000 && state.range(2) == 2) {
    state.SkipWithError("skipped: plain greedy at 35,000 scans takes over a minute (exact loss); lazy greedy "
                        "returns the same set");
    for (auto _ : state) {
    }
    return;
  }
  const DescriptorMatrix& E = data(n);
  SummarizerConfig config;
  config.method = method;
  config.loss_sample = sample_for(n, k);
  SummaryResult r;
  for (auto _ : state) {
    r = summarize(E, {}, {k, 0}, config);
    benchmark::DoNotOptimize(r.chosen.data());
  }
  const double exact = config.loss_sample > 0 ? evaluate_summary(E, r.chosen).objective : r.value.objective;
  state.counters["evaluations"] = static_cast<double>(r.gain_evaluations);
  state.counters["keyframes"] = static_cast<double>(r.chosen.size());
  state.counters["f"] = r.value.objective;
  state.counters["f_exact"] = exact;
  state.counters["ground"] = r.ground;
  if (const double ref = reference(n, k); ref > 0) state.counters["ratio"] = exact / ref;
  state.SetLabel(std::string(method) + (config.loss_sample > 0 ? " sampled loss " + std::to_string(config.loss_sample)
                                                                : " exact loss"));
}

void Args(benchmark::internal::Benchmark* b) {
  for (int n : {500, 5000, 35000})
    for (int k : {75, 300})
      for (int m : {0, 1, 2}) b->Args({n, k, m});
}

}  // namespace

BENCHMARK(BM_Summarize)->Apply(Args)->Unit(benchmark::kMillisecond)->MinTime(0.5);

BENCHMARK_MAIN();
