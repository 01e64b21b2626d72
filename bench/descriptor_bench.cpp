// Descriptor benchmarks: time per scan of the default descriptor (polar_histogram) and of the learned one (the
// shipped weights, libtorch on one thread; learned=1) on simulated scans of the forest, hallway and campus scenes
// (make_scene defaults), OS0-32 1024x10 (32k pixels) and OS1-128 1024x20 (131k pixels), one thread. Items are
// points (valid returns) per second. BM_LearnedTrainStep: one optimiser step of the learned descriptor's training
// on a batch of 16 range images (the shipped config); an epoch of kfsim train-descriptor is steps_per_epoch such
// steps (train.json says how many).

#include <benchmark/benchmark.h>

#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kf/core/descriptor.hpp"
#include "kf/core/learned_descriptor.hpp"
#include "kf/sim/lidar.hpp"

namespace {

using namespace kf;
using namespace kf::sim;

const char* kSceneNames[] = {"forest", "hallway", "campus"};

// the returns (sensor frame) of one scan from the first route waypoint, 0.8 m above the terrain, facing along
// the route; generated once per (scene, sensor) and process
const std::vector<Vec3d>& scan_points(int which, bool os1) {
  static std::map<int, std::vector<Vec3d>> cache;
  auto [it, fresh] = cache.try_emplace(which * 2 + (os1 ? 1 : 0));
  if (!fresh) return it->second;
  scenes::SceneConfig scene_config;
  scene_config.type = kSceneNames[which];
  const scenes::Scene scene = scenes::make_scene(scene_config, 1);
  const RayCaster caster(scene);
  LidarConfig config;
  config.model = os1 ? "os1-128" : "os0-32";
  config.columns = 1024;
  config.rate_hz = os1 ? 20 : 10;
  const SensorIntrinsics in = make_intrinsics(config);
  const LidarSimulator lidar(caster, in, config, 1);
  const Vec2d a = scene.route.waypoints[0], b = scene.route.waypoints[1];
  Iso3d T = Iso3d::Identity();
  T.linear() = Eigen::AngleAxisd(std::atan2((b - a).y(), (b - a).x()), Vec3d::UnitZ()).toRotationMatrix();
  T.translation() = Vec3d(a.x(), a.y(), scene.terrain.height(a.x(), a.y()) + 0.8);
  Scan scan;
  lidar.simulate(0, 0, [&](TimeNs) { return T; }, 1, scan);
  for (const LidarPoint& p : scan.points)
    if (p.range != 0) it->second.emplace_back(p.x, p.y, p.z);
  return it->second;
}

void BM_Descriptor(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const bool os1 = state.range(1) == 1;
  const std::vector<Vec3d>& points = scan_points(which, os1);
  DescriptorConfig config;
  if (state.range(2) == 1) {
    if (!learned_descriptor_available()) {
      state.SkipWithError("built without libtorch");
      return;
    }
    config.type = "learned";
  }
  const auto descriptor = make_descriptor(config);
  for (auto _ : state) {
    std::vector<float> d = descriptor->compute(points);
    benchmark::DoNotOptimize(d.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(points.size()));
  state.SetLabel(std::string(kSceneNames[which]) + (os1 ? " os1-128 1024x20 " : " os0-32 1024x10 ") +
                 std::to_string(points.size()) + " points, " + descriptor->name() +
                 (state.range(2) == 1 ? ", " + learned_blas_info() : std::string()));
}

void BM_LearnedTrainStep(benchmark::State& state) {
  if (!learned_descriptor_available()) {
    state.SkipWithError("built without libtorch");
    return;
  }
  // 16 range images: the six bench scans, each at a few yaws; overlap 1 within a scan, 0.2 within a scene
  const RangeImageGeometry g;
  std::vector<std::vector<float>> images;
  std::vector<int> scene_of, scan_of;
  for (int k = 0; images.size() < 16; ++k) {
    const int which = k % 3, os1 = (k / 3) % 2;
    std::vector<Vec3d> p = scan_points(which, os1 == 1);
    const Eigen::AngleAxisd R(0.37 * k, Vec3d::UnitZ());
    for (Vec3d& x : p) x = R * x;
    images.push_back(range_image(p, g));
    scene_of.push_back(which);
    scan_of.push_back(which * 2 + os1);
  }
  std::vector<float> overlap(16 * 16);
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j)
      overlap[i * 16 + j] = scan_of[i] == scan_of[j] ? 1.0f : scene_of[i] == scene_of[j] ? 0.2f : 0.0f;
  LearnedTrainer trainer(LearnedNetConfig{}, g, LearnedTrainerOptions{});
  for (auto _ : state) benchmark::DoNotOptimize(trainer.step(images, overlap).total);
  state.SetItemsProcessed(state.iterations() * 16);
  state.SetLabel("batch 16, 32x256 range images, " + std::to_string(trainer.parameter_count()) + " parameters, " +
                 learned_blas_info());
}

}  // namespace

BENCHMARK(BM_Descriptor)
    ->ArgsProduct({{0, 1, 2}, {0, 1}, {0, 1}})
    ->ArgNames({"scene", "os1", "learned"})
    ->MinWarmUpTime(0.1)
    ->Unit(benchmark::kMicrosecond);

BENCHMARK(BM_LearnedTrainStep)->MinWarmUpTime(0.5)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
