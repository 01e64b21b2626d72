// Odometry time per scan on simulated sequences: OS1-128 1024x20 in the forest and OS0-32 1024x10 on the campus,
// with one and two threads for preprocessing and GICP. Each iteration runs a fresh Odometry over the whole
// cached sequence (2 s), so keyframe and submap work is included; items are scans.

#include <benchmark/benchmark.h>

#include <map>
#include <memory>

#include "kf/core/odometry.hpp"
#include "kf/sim/simulation.hpp"

namespace {

using namespace kf;

/// A simulated sequence as the robot sees it: scans (returns with time offsets) and IMU samples per scan.
struct Sequence {
  sim::Scenario scenario;
  std::vector<OdometryScan> scans;
  std::vector<std::vector<ImuSample>> imu;
};

const Sequence& sequence(const std::string& scene, const std::string& model, int rate_hz) {
  static std::map<std::string, std::unique_ptr<Sequence>> cache;
  auto& slot = cache[scene + model];
  if (slot) return *slot;
  slot = std::make_unique<Sequence>();
  Sequence& s = *slot;
  s.scenario.seed = 1;
  s.scenario.duration = 2.0;
  s.scenario.scene.type = scene;
  s.scenario.lidar.model = model;
  s.scenario.lidar.rate_hz = rate_hz;
  const scenes::Scene world = scenes::make_scene(s.scenario.scene, s.scenario.seed);
  sim::run_simulation(s.scenario, world, 0, [&](const sim::SimulationStep& step) {
    s.scans.push_back(sim::to_odometry_scan(step.scan));
    s.imu.push_back(step.imu);
  });
  return s;
}

void BM_Odometry(benchmark::State& state, const std::string& scene, const std::string& model, int rate_hz) {
  const Sequence& seq = sequence(scene, model, rate_hz);
  OdometryConfig config = sim::odometry_config(seq.scenario);
  config.preprocess.num_threads = static_cast<int>(state.range(0));
  config.gicp.num_threads = static_cast<int>(state.range(0));
  std::size_t failed = 0;
  for (auto _ : state) {
    Odometry odometry(config);
    for (std::size_t k = 0; k < seq.scans.size(); ++k) failed += odometry.register_scan(seq.scans[k], seq.imu[k]).ok() ? 0 : 1;
    benchmark::DoNotOptimize(odometry.trajectory().back());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * seq.scans.size()));
  // wall time per scan: an inverted rate over (scans / 1000) reads in milliseconds
  state.counters["ms_per_scan"] = benchmark::Counter(1e-3 * static_cast<double>(state.iterations() * seq.scans.size()),
                                                     benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["failed_scans"] = static_cast<double>(failed);
}

BENCHMARK_CAPTURE(BM_Odometry, forest_os1_128_1024x20, std::string("forest"), std::string("os1-128"), 20)
    ->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK_CAPTURE(BM_Odometry, campus_os0_32_1024x10, std::string("campus"), std::string("os0-32"), 10)
    ->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
