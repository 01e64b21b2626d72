// Submap generation (paper Alg. 2, kf::generate_submap) on simulated forest scans, per pruning mode, next to the
// GICP alignment it serves.
//
// Data: bench/forest_drive.hpp (keyframes from the first kKeyframeSeconds, then query scans).
//
// Benchmarks (times are wall time per query scan, one thread unless the argument says otherwise):
//   BM_Generate/<mode>/<threads>/<sample %>  generate_submap at the true pose, N = 3 (counters per call:
//                                 evaluations, pruned, pruned share, candidates, chosen keyframes, sampled points)
//   BM_CandidateSearch            submap_hessian over all candidates: the correspondence search every mode pays
//   BM_Gicp/<submap>              align_gicp of the query scan against the merged submap (generated, the 3
//                                 nearest keyframes, DLIO's knn+hull submap), started 0.3 m and 1 deg off
// A table of lambda_min per query (generated vs 3 nearest, same definition; and hessian_tt of the whole scan
// against each merged submap) is printed before the run.

#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kf/core/gicp.hpp"
#include "kf/core/keyframe_policies.hpp"
#include "kf/core/submap_policies.hpp"
#include "kf/core/submap_generation.hpp"
#include "kf/sim/simulation.hpp"
#include "forest_drive.hpp"

namespace {

using namespace kf;

constexpr double kDuration = 16.0;         // simulated drive [s]
constexpr double kKeyframeSeconds = 13.0;  // keyframes come from this first part [s]
constexpr int kMaxKeyframes = 3;           // N

using Drive = bench::ForestDrive;
const Drive& drive() { return bench::forest_drive(kDuration, kKeyframeSeconds); }

SubmodularSubmapConfig submap_config(const std::string& pruning) {
  SubmodularSubmapConfig c;
  c.max_keyframes = kMaxKeyframes;
  c.pruning = pruning;
  return c;
}

/// The 3 keyframes nearest to a pose (DLIO's knn part alone), nearest first.
std::vector<int> nearest_ids(const KeyframeStore& store, const Iso3d& T_world_scan, int n) {
  DlioSubmapConfig dc;
  dc.knn = n;
  dc.convex_knn = 0;
  dc.concave_knn = 0;
  std::vector<int> ids = DlioSubmapPolicy(dc).select(T_world_scan, store.infos());
  auto dist = [&](int id) { return (store[id].T_world_sensor.translation() - T_world_scan.translation()).norm(); };
  std::stable_sort(ids.begin(), ids.end(), [&](int a, int b) { return dist(a) < dist(b); });
  return ids;
}

/// Merged submaps (world frame) of every query, for one submap rule.
struct Submaps {
  std::vector<std::unique_ptr<SubmapBuilder>> builders;
  std::vector<const PreparedCloud*> clouds;
  std::vector<std::size_t> sizes;  // keyframes per submap
};

const Submaps& submaps(const std::string& rule) {
  static std::map<std::string, std::unique_ptr<Submaps>> cache;
  auto& slot = cache[rule];
  if (slot) return *slot;
  slot = std::make_unique<Submaps>();
  const Drive& d = drive();
  for (std::size_t q = 0; q < d.scans.size(); ++q) {
    std::vector<int> ids;
    if (rule == "generated") {
      ids = generate_submap(d.scans[q], d.T_world_scan[q], d.store, submap_config("loewner"), d.gicp, q).ids;
    } else if (rule == "nearest3") {
      ids = nearest_ids(d.store, d.T_world_scan[q], kMaxKeyframes);
      std::sort(ids.begin(), ids.end());
    } else {
      ids = DlioSubmapPolicy().select(d.T_world_scan[q], d.store.infos());
    }
    slot->builders.push_back(std::make_unique<SubmapBuilder>());
    slot->clouds.push_back(&slot->builders.back()->build(ids, d.store));
    slot->sizes.push_back(ids.size());
  }
  return *slot;
}

void print_table() {
  const Drive& d = drive();
  std::printf("forest OS1-128 1024x10: %zu keyframes, %zu query scans of %zu points on average, N = %d\n",
              d.store.size(), d.scans.size(),
              [&] {
                std::size_t n = 0;
                for (const PointCloud& s : d.scans) n += s.size();
                return n / std::max<std::size_t>(d.scans.size(), 1);
              }(),
              kMaxKeyframes);
  std::printf("%5s %-12s %-18s %10s %10s %6s | %11s %11s %11s %6s\n", "query", "generated", "stop", "lambda_gen",
              "lambda_nn3", "ratio", "full_gen", "full_nn3", "full_dlio", "ratio");
  double sum_ratio = 0.0, sum_full = 0.0;
  for (std::size_t q = 0; q < d.scans.size(); ++q) {
    const SubmodularSubmapConfig c = submap_config("loewner");
    const SubmapGeneration g = generate_submap(d.scans[q], d.T_world_scan[q], d.store, c, d.gicp, q);
    const std::vector<int> nn = nearest_ids(d.store, d.T_world_scan[q], kMaxKeyframes);
    const SubmapHessian base = submap_hessian(d.scans[q], d.T_world_scan[q], d.store, nn, c, d.gicp, q);
    // hessian_tt of the whole scan against each merged submap: what GICP sees at the true pose
    auto full = [&](const std::string& rule) {
      const PreparedCloud& m = *submaps(rule).clouds[q];
      return min_eigen(hessian_tt(d.scans[q], m.cloud, m.tree, d.T_world_scan[q], d.gicp).H_tt).value;
    };
    const double fg = full("generated"), fn = full("nearest3"), fd = full("dlio");
    std::string ids;
    for (int id : g.order) ids += std::to_string(id) + " ";
    std::printf("%5zu %-12s %-18s %10.1f %10.1f %6.2f | %11.1f %11.1f %11.1f %6.2f\n", q, ids.c_str(),
                to_string(g.stop_reason), g.lambda_min, base.lambda_min, g.lambda_min / base.lambda_min, fg, fn, fd,
                fg / fn);
    sum_ratio += g.lambda_min / base.lambda_min;
    sum_full += fg / fn;
  }
  const double n = static_cast<double>(d.scans.size());
  std::printf("mean ratio generated / 3 nearest: %.3f (sample, same definition), %.3f (whole scan vs merged)\n",
              sum_ratio / n, sum_full / n);
  std::fflush(stdout);
}

void BM_Generate(benchmark::State& state, const std::string& pruning) {
  const Drive& d = drive();
  GicpConfig gicp = d.gicp;
  gicp.num_threads = static_cast<int>(state.range(0));
  SubmodularSubmapConfig c = submap_config(pruning);
  c.sample_fraction = 0.01 * static_cast<double>(state.range(1));
  std::size_t q = 0, calls = 0, evaluations = 0, pruned = 0, candidates = 0, chosen = 0, sampled = 0;
  for (auto _ : state) {
    const SubmapGeneration g = generate_submap(d.scans[q], d.T_world_scan[q], d.store, c, gicp, q);
    benchmark::DoNotOptimize(g.lambda_min);
    evaluations += g.evaluations, pruned += g.evaluations_pruned, candidates += g.candidates;
    chosen += g.ids.size(), sampled += g.sampled_points, ++calls;
    q = (q + 1) % d.scans.size();
  }
  const double n = static_cast<double>(calls);
  state.SetItemsProcessed(static_cast<std::int64_t>(calls));
  state.counters["evaluations"] = static_cast<double>(evaluations) / n;
  state.counters["pruned"] = static_cast<double>(pruned) / n;
  state.counters["pruned_share"] = static_cast<double>(pruned) / static_cast<double>(std::max<std::size_t>(
                                                                      evaluations + pruned, 1));
  state.counters["candidates"] = static_cast<double>(candidates) / n;
  state.counters["keyframes"] = static_cast<double>(chosen) / n;
  state.counters["sampled"] = static_cast<double>(sampled) / n;
}

void BM_CandidateSearch(benchmark::State& state) {
  const Drive& d = drive();
  const SubmodularSubmapConfig c = submap_config("none");
  std::vector<int> all(d.store.size());
  for (std::size_t k = 0; k < all.size(); ++k) all[k] = static_cast<int>(k);
  std::size_t q = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(submap_hessian(d.scans[q], d.T_world_scan[q], d.store, all, c, d.gicp, q).lambda_min);
    q = (q + 1) % d.scans.size();
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_Gicp(benchmark::State& state, const std::string& rule) {
  const Drive& d = drive();
  const Submaps& s = submaps(rule);
  std::size_t q = 0, keyframes = 0, iterations = 0, calls = 0;
  for (auto _ : state) {
    // start 0.3 m and 1 deg off the truth
    Iso3d guess = d.T_world_scan[q];
    guess.translation() += Vec3d(0.2, -0.2, 0.1);
    guess.linear() = Eigen::AngleAxisd(M_PI / 180.0, Vec3d::UnitZ()).toRotationMatrix() * guess.linear();
    const GicpResult r = align_gicp(d.scans[q], s.clouds[q]->cloud, s.clouds[q]->tree, guess, d.gicp);
    benchmark::DoNotOptimize(r.T_target_source);
    keyframes += s.sizes[q], iterations += static_cast<std::size_t>(r.iterations), ++calls;
    q = (q + 1) % d.scans.size();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(calls));
  state.counters["keyframes"] = static_cast<double>(keyframes) / static_cast<double>(calls);
  state.counters["iterations"] = static_cast<double>(iterations) / static_cast<double>(calls);
}

// arguments: threads, sample percent
BENCHMARK_CAPTURE(BM_Generate, none, std::string("none"))->Args({1, 25})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Generate, weyl, std::string("weyl"))->Args({1, 25})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Generate, directional, std::string("directional"))
    ->Args({1, 25})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Generate, loewner, std::string("loewner"))
    ->Args({1, 25})->Args({2, 25})->Args({1, 10})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CandidateSearch)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Gicp, generated, std::string("generated"))->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Gicp, nearest3, std::string("nearest3"))->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Gicp, dlio, std::string("dlio"))->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  print_table();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
