// Google Benchmark: MuJoCo vehicle steps per second and simulated seconds per wall second, on a flat grid (the
// terrain becomes a plane) and on rough terrain (a height field), both driving a 20 m square loop, and on the
// default forest scene.

#include <benchmark/benchmark.h>

#include <cmath>

#include "kf/sim/vehicle.hpp"

namespace {

using namespace kf;

// 101 x 101 samples, 0.5 m apart; rough: forest-like hills (0.75 m, 25 m wavelength) plus 5 cm bumps every 2 m
scenes::Scene loop_scene(bool rough) {
  scenes::Scene s;
  const int n = 101;
  s.terrain.cell = 0.5;
  s.terrain.nx = s.terrain.ny = n;
  s.terrain.origin = Vec2d(-25, -25);
  s.terrain.z.assign(static_cast<size_t>(n * n), 0.0f);
  if (rough)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double x = -25 + 0.5 * i, y = -25 + 0.5 * j;
        s.terrain.z[static_cast<size_t>(j * n + i)] = static_cast<float>(
            0.75 * std::sin(2 * M_PI * x / 25) * std::cos(2 * M_PI * y / 25) +
            0.05 * std::sin(2 * M_PI * (x + 0.6 * y) / 2.1));
      }
  const Vec2d corners[5] = {{-10, -10}, {10, -10}, {10, 10}, {-10, 10}, {-10, -10}};
  for (int c = 0; c < 4; ++c)
    for (int k = 0; k < 20; ++k) s.route.waypoints.push_back(corners[c] + (corners[c + 1] - corners[c]) * (k / 20.0));
  s.route.mode = scenes::RouteMode::Loop;
  return s;
}

// one item = one physics step; counters: steps per second, simulated seconds per second of CPU time
// (realtime_x) and, given a goal, realtime_x / goal (goal_ratio: >= 1 meets it)
void run_steps(benchmark::State& state, const scenes::Scene& scene, double physics_dt = 0.0, double goal_x = 0.0) {
  sim::VehicleConfig cfg;  // physics_dt 0: the default step for the default 200 Hz IMU (2.5 ms)
  cfg.physics_dt = physics_dt;
  sim::ImuConfig imu;
  sim::Vehicle vehicle(scene, cfg, imu, 1);
  std::vector<StampedPose> poses;
  std::vector<sim::ImuSample> samples;
  const TimeNs dt = to_ns(cfg.time_step(imu.rate_hz));

  // warm up: start-up transient, first contacts
  vehicle.advance_to(to_ns(2.0), poses, samples);
  constexpr int kBatch = 500;
  for (auto _ : state) {
    state.PauseTiming();
    poses.clear();
    samples.clear();
    state.ResumeTiming();
    vehicle.advance_to(vehicle.time() + kBatch * dt, poses, samples);
    benchmark::DoNotOptimize(poses.data());
  }
  const double steps = static_cast<double>(state.iterations()) * kBatch;
  state.SetItemsProcessed(static_cast<std::int64_t>(steps));
  state.counters["steps/s"] = benchmark::Counter(steps, benchmark::Counter::kIsRate);
  state.counters["realtime_x"] = benchmark::Counter(steps * to_sec(dt), benchmark::Counter::kIsRate);
  if (goal_x > 0.0)
    state.counters["goal_ratio"] = benchmark::Counter(steps * to_sec(dt) / goal_x, benchmark::Counter::kIsRate);
  if (vehicle.status().off_route || vehicle.status().stuck) state.SkipWithError(vehicle.status().message.c_str());
}

void BM_VehicleStep(benchmark::State& state, bool rough) { run_steps(state, loop_scene(rough)); }

// the default forest scene: noise terrain, trees along the trail; issue 12's goal: 150x real time
void BM_VehicleForest(benchmark::State& state, double physics_dt) {
  run_steps(state, scenes::make_forest(scenes::ForestConfig{}, 1), physics_dt, 150.0);
}

}  // namespace

BENCHMARK_CAPTURE(BM_VehicleStep, flat, false)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_CAPTURE(BM_VehicleStep, rough, true)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_CAPTURE(BM_VehicleForest, dt_2ms, 0.002)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_CAPTURE(BM_VehicleForest, dt_default, 0.0)->Unit(benchmark::kMillisecond)->MinTime(2.0);

BENCHMARK_MAIN();
