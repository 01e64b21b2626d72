// Merged submap vs per-keyframe kd-trees as the GICP target, per scan, on simulated forest scans.
//
// With Alg. 2's submaps of 2-3 keyframes the selection changes nearly every scan, so the merged path pays a
// merge + kd-tree build per scan; the per-keyframe path (align_gicp over KeyframeTargets) searches every
// keyframe's own tree instead, at the cost of one query per keyframe per source point and iteration.
//
// Data: bench/forest_drive.hpp (kKeyframeSeconds of keyframes, then queries). The submap of a query is its n
// nearest keyframes (true poses), n = 2, 3, 5, 10.
//
// Benchmarks (wall time per query scan, one thread; GICP starts 0.3 m and 1 deg off the truth):
//   BM_MergedRebuild/<n>/<dlio>   SubmapBuilder merge + kd-tree build + align_gicp (the submap changed)
//   BM_MergedCached/<n>/<dlio>    align_gicp on an already built merged submap (the submap did not change)
//   BM_PerKeyframe/<n>/<dlio>     align_gicp over the n keyframes' own clouds and trees
//   BM_MergeOnly/<n>              SubmapBuilder merge + kd-tree build alone
// <dlio> = 0: the scenario's GICP settings; 1: dlio_gicp_preset() (0.25 m correspondence distance).
// Before the run a table checks, per n, that both targets give the same correspondence counts and poses.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <vector>

#include "kf/core/gicp.hpp"
#include "kf/core/keyframe_store.hpp"
#include "kf/sim/simulation.hpp"
#include "forest_drive.hpp"

namespace {

using namespace kf;

constexpr double kDuration = 21.0;         // simulated drive [s]
constexpr double kKeyframeSeconds = 18.0;  // keyframes come from this first part [s] (10 or more)
constexpr int kSizes[] = {2, 3, 5, 10};

using Drive = bench::ForestDrive;
const Drive& drive() { return bench::forest_drive(kDuration, kKeyframeSeconds); }

/// The n keyframes nearest to a pose, ascending ids.
std::vector<int> nearest_ids(const KeyframeStore& store, const Iso3d& T_world_scan, int n) {
  std::vector<int> ids(store.size());
  for (std::size_t k = 0; k < ids.size(); ++k) ids[k] = static_cast<int>(k);
  auto dist = [&](int id) { return (store[id].T_world_sensor.translation() - T_world_scan.translation()).norm(); };
  std::stable_sort(ids.begin(), ids.end(), [&](int a, int b) { return dist(a) < dist(b); });
  ids.resize(std::min<std::size_t>(ids.size(), static_cast<std::size_t>(n)));
  std::sort(ids.begin(), ids.end());
  return ids;
}

std::vector<KeyframeTarget> targets_of(const KeyframeStore& store, const std::vector<int>& ids) {
  std::vector<KeyframeTarget> t;
  for (int id : ids) t.push_back(KeyframeTarget{&store[id].cloud.cloud, &store[id].cloud.tree, store[id].T_world_sensor});
  return t;
}

Iso3d guess_for(const Iso3d& T_true) {
  Iso3d guess = T_true;
  guess.translation() += Vec3d(0.2, -0.2, 0.1);
  guess.linear() = Eigen::AngleAxisd(M_PI / 180.0, Vec3d::UnitZ()).toRotationMatrix() * guess.linear();
  return guess;
}

GicpConfig config_for(bool dlio) {
  if (!dlio) return drive().gicp;
  GicpConfig c = dlio_gicp_preset();
  c.num_threads = 1;
  return c;
}

void print_table() {
  const Drive& d = drive();
  std::size_t points = 0;
  for (const PointCloud& s : d.scans) points += s.size();
  std::size_t kf_points = 0;
  for (std::size_t k = 0; k < d.store.size(); ++k) kf_points += d.store[static_cast<int>(k)].cloud.cloud.size();
  std::printf("forest OS1-128 1024x10: %zu keyframes of %zu points, %zu query scans of %zu points on average\n",
              d.store.size(), kf_points / std::max<std::size_t>(d.store.size(), 1), d.scans.size(),
              points / std::max<std::size_t>(d.scans.size(), 1));
  std::printf("%4s %5s %14s %14s %16s %16s\n", "n", "dlio", "same_counts", "same_iters", "max|dT| merged", "max|dH|/|H|");
  for (int n : kSizes)
    for (bool dlio : {false, true}) {
      const GicpConfig c = config_for(dlio);
      std::size_t same_counts = 0, same_iters = 0;
      double max_dT = 0.0, max_dH = 0.0;
      for (std::size_t q = 0; q < d.scans.size(); ++q) {
        const std::vector<int> ids = nearest_ids(d.store, d.T_world_scan[q], n);
        SubmapBuilder builder;
        const PreparedCloud& m = builder.build(ids, d.store);
        const GicpResult a = align_gicp(d.scans[q], m.cloud, m.tree, guess_for(d.T_world_scan[q]), c);
        const GicpResult b = align_gicp(d.scans[q], targets_of(d.store, ids), guess_for(d.T_world_scan[q]), c);
        same_counts += a.num_correspondences == b.num_correspondences;
        same_iters += a.iterations == b.iterations;
        max_dT = std::max(max_dT, (a.T_target_source.matrix() - b.T_target_source.matrix()).cwiseAbs().maxCoeff());
        max_dH = std::max(max_dH, (a.H - b.H).cwiseAbs().maxCoeff() / a.H.cwiseAbs().maxCoeff());
      }
      std::printf("%4d %5d %10zu/%-3zu %10zu/%-3zu %16.3g %16.3g\n", n, dlio ? 1 : 0, same_counts, d.scans.size(),
                  same_iters, d.scans.size(), max_dT, max_dH);
    }
  std::fflush(stdout);
}

// per query: the n nearest keyframes, their targets and a prebuilt merged submap
struct Queries {
  std::vector<std::vector<int>> ids;
  std::vector<std::vector<KeyframeTarget>> targets;
  std::vector<std::unique_ptr<SubmapBuilder>> merged;
};
const Queries& queries(int n) {
  static std::unique_ptr<Queries> cache[11];
  auto& slot = cache[n];
  if (slot) return *slot;
  slot = std::make_unique<Queries>();
  const Drive& d = drive();
  for (std::size_t q = 0; q < d.scans.size(); ++q) {
    slot->ids.push_back(nearest_ids(d.store, d.T_world_scan[q], n));
    slot->targets.push_back(targets_of(d.store, slot->ids.back()));
    slot->merged.push_back(std::make_unique<SubmapBuilder>());
    slot->merged.back()->build(slot->ids.back(), d.store);
  }
  return *slot;
}

void counters(benchmark::State& state, std::size_t calls, std::size_t iterations) {
  state.SetItemsProcessed(static_cast<std::int64_t>(calls));
  state.counters["iterations"] = static_cast<double>(iterations) / static_cast<double>(std::max<std::size_t>(calls, 1));
}

void BM_MergedRebuild(benchmark::State& state) {
  const Drive& d = drive();
  const int n = static_cast<int>(state.range(0));
  const GicpConfig c = config_for(state.range(1) != 0);
  const Queries& qs = queries(n);
  SubmapBuilder builder;
  std::size_t q = 0, calls = 0, iterations = 0;
  for (auto _ : state) {
    builder.invalidate();  // a new selection every scan
    const PreparedCloud& m = builder.build(qs.ids[q], d.store);
    const GicpResult r = align_gicp(d.scans[q], m.cloud, m.tree, guess_for(d.T_world_scan[q]), c);
    benchmark::DoNotOptimize(r.T_target_source);
    iterations += static_cast<std::size_t>(r.iterations), ++calls;
    q = (q + 1) % d.scans.size();
  }
  counters(state, calls, iterations);
}

void BM_MergedCached(benchmark::State& state) {
  const Drive& d = drive();
  const GicpConfig c = config_for(state.range(1) != 0);
  const Queries& qs = queries(static_cast<int>(state.range(0)));
  std::size_t q = 0, calls = 0, iterations = 0;
  for (auto _ : state) {
    const PreparedCloud& m = qs.merged[q]->build(qs.ids[q], d.store);  // unchanged ids: no rebuild
    const GicpResult r = align_gicp(d.scans[q], m.cloud, m.tree, guess_for(d.T_world_scan[q]), c);
    benchmark::DoNotOptimize(r.T_target_source);
    iterations += static_cast<std::size_t>(r.iterations), ++calls;
    q = (q + 1) % d.scans.size();
  }
  counters(state, calls, iterations);
}

void BM_PerKeyframe(benchmark::State& state) {
  const Drive& d = drive();
  const GicpConfig c = config_for(state.range(1) != 0);
  const Queries& qs = queries(static_cast<int>(state.range(0)));
  std::size_t q = 0, calls = 0, iterations = 0;
  for (auto _ : state) {
    const GicpResult r = align_gicp(d.scans[q], qs.targets[q], guess_for(d.T_world_scan[q]), c);
    benchmark::DoNotOptimize(r.T_target_source);
    iterations += static_cast<std::size_t>(r.iterations), ++calls;
    q = (q + 1) % d.scans.size();
  }
  counters(state, calls, iterations);
}

void BM_MergeOnly(benchmark::State& state) {
  const Drive& d = drive();
  const Queries& qs = queries(static_cast<int>(state.range(0)));
  SubmapBuilder builder;
  std::size_t q = 0;
  for (auto _ : state) {
    builder.invalidate();
    benchmark::DoNotOptimize(builder.build(qs.ids[q], d.store).tree.size());
    q = (q + 1) % d.scans.size();
  }
  state.SetItemsProcessed(state.iterations());
}

void sizes(benchmark::internal::Benchmark* b) {
  for (int dlio : {0, 1})
    for (int n : kSizes) b->Args({n, dlio});
}

BENCHMARK(BM_MergedRebuild)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MergedCached)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_PerKeyframe)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MergeOnly)->Arg(2)->Arg(3)->Arg(5)->Arg(10)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  print_table();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
