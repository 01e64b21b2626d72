// LiDAR simulator benchmarks:
//  (1) rays per second of the full sensor path (per-column poses, ray generation, tracing, noise, point output)
//      against raw Embree packet tracing of the very same rays in the same scene, one thread;
//  (2) simulated seconds per wall second (counter "x_realtime") for OS1-128 1024x20 and OS0-32 1024x10 in the
//      forest, hallway and campus scenes (make_scene defaults), on one and two threads.
// ISA variants (sse4.2 / avx2 / avx512) of (1) show what pinning the Embree ISA costs.

#include <benchmark/benchmark.h>

#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kf/sim/lidar.hpp"

namespace {

using namespace kf;
using namespace kf::sim;

const char* kSceneNames[] = {"forest", "hallway", "campus"};

// scenes are generated once per process
const scenes::Scene& scene(int which) {
  static std::map<int, std::unique_ptr<scenes::Scene>> cache;
  auto& slot = cache[which];
  if (!slot) {
    scenes::SceneConfig config;
    config.type = kSceneNames[which];
    slot = std::make_unique<scenes::Scene>(scenes::make_scene(config, 1));
  }
  return *slot;
}

// a sensor driving along the scene's first route leg at 2 m/s, 0.8 m above the terrain, turning at 0.3 rad/s
PoseAt route_pose(const scenes::Scene& s) {
  Vec2d start = Vec2d::Zero(), heading = Vec2d::UnitX();
  if (s.route.waypoints.size() >= 2) {
    start = s.route.waypoints[0];
    heading = (s.route.waypoints[1] - s.route.waypoints[0]).normalized();
  }
  const double z = s.terrain.nx > 0 ? s.terrain.height(start.x(), start.y()) + 0.8 : 0.8;
  const double yaw0 = std::atan2(heading.y(), heading.x());
  return [=](TimeNs t) {
    const double sec = to_sec(t);
    Iso3d T = Iso3d::Identity();
    T.linear() = Eigen::AngleAxisd(yaw0 + 0.3 * sec, Vec3d::UnitZ()).toRotationMatrix();
    T.translation() = Vec3d(start.x() + 2.0 * sec * heading.x(), start.y() + 2.0 * sec * heading.y(), z);
    return T;
  };
}

LidarConfig config_of(const char* model, int columns, int rate_hz) {
  LidarConfig config;  // noise and dropouts on, motion distortion on
  config.model = model;
  config.columns = columns;
  config.rate_hz = rate_hz;
  return config;
}

std::string isa_name(int isa) { return isa == 0 ? "sse4.2" : isa == 1 ? "avx2" : "avx512"; }

// ---- (1) full path vs raw packet tracing, OS1-128 1024x20, one thread ----

void BM_FullPath(benchmark::State& state) {
  const scenes::Scene& s = scene(static_cast<int>(state.range(0)));
  const RayCaster caster(s, isa_name(static_cast<int>(state.range(1))));
  LidarConfig config = config_of("os1-128", 1024, 20);
  config.noise = config.dropouts = state.range(2) == 0;
  const SensorIntrinsics in = make_intrinsics(config);
  const LidarSimulator sim(caster, in, config, 1);
  const PoseAt pose = route_pose(s);
  Scan scan;
  int index = 0;
  for (auto _ : state) {
    sim.simulate(index, 0, pose, 1, scan);  // same rays as BM_RawTrace every time
    benchmark::DoNotOptimize(scan.points.data());
    ++index;
  }
  state.SetItemsProcessed(state.iterations() * in.rows() * in.columns);
  state.SetLabel(std::string(kSceneNames[state.range(0)]) + " " + caster.device_config() +
                 (config.noise ? "" : " noise/dropouts off"));
}

void BM_RawTrace(benchmark::State& state) {
  const scenes::Scene& s = scene(static_cast<int>(state.range(0)));
  const RayCaster caster(s, isa_name(static_cast<int>(state.range(1))));
  const LidarConfig config = config_of("os1-128", 1024, 20);
  const SensorIntrinsics in = make_intrinsics(config);
  const PoseAt pose = route_pose(s);
  // the same rays in the same packet order as LidarSimulator: 8 columns of one beam, beams outside
  const int W = in.columns, rows = in.rows();
  std::vector<RTCRayHit8> packets;
  for (int i = 0; i < rows; ++i)
    for (int m0 = 0; m0 < W; m0 += 8) {
      RTCRayHit8 p{};
      for (int k = 0; k < 8; ++k) {
        const int m = m0 + k;
        const Iso3d T_world_lidar = pose(column_time_ns(in, m)) * in.T_sensor_lidar;
        const BeamRay ray = beam_ray(in, m, i);
        const Vec3d o = T_world_lidar * ray.origin, d = T_world_lidar.linear() * ray.direction;
        p.ray.org_x[k] = static_cast<float>(o.x());
        p.ray.org_y[k] = static_cast<float>(o.y());
        p.ray.org_z[k] = static_cast<float>(o.z());
        p.ray.dir_x[k] = static_cast<float>(d.x());
        p.ray.dir_y[k] = static_cast<float>(d.y());
        p.ray.dir_z[k] = static_cast<float>(d.z());
        p.ray.tnear[k] = 0.0f;
        p.ray.tfar[k] = static_cast<float>(in.max_range - in.beam_origin_offset);
        p.ray.mask[k] = 0xffffffffu;
        p.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      }
      packets.push_back(p);
    }
  alignas(32) const int valid[8] = {-1, -1, -1, -1, -1, -1, -1, -1};
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  RTCRayHit8 work;
  unsigned sink = 0;
  for (auto _ : state) {
    for (const RTCRayHit8& p : packets) {
      work = p;
      rtcIntersect8(valid, caster.scene(), &context, &work);
      sink += work.hit.geomID[0];
    }
    benchmark::DoNotOptimize(sink);
  }
  state.SetItemsProcessed(state.iterations() * rows * W);
  state.SetLabel(std::string(kSceneNames[state.range(0)]) + " " + caster.device_config());
}

// ---- (2) simulated seconds per wall second ----

void BM_RealTime(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const bool os1 = state.range(1) == 1;
  const int threads = static_cast<int>(state.range(2));
  const scenes::Scene& s = scene(which);
  const RayCaster caster(s);
  const LidarConfig config = os1 ? config_of("os1-128", 1024, 20) : config_of("os0-32", 1024, 10);
  const SensorIntrinsics in = make_intrinsics(config);
  const LidarSimulator sim(caster, in, config, 1);
  const PoseAt pose = route_pose(s);
  Scan scan;
  int index = 0;
  std::size_t valid = 0;
  for (auto _ : state) {
    sim.simulate(index, index * in.scan_period_ns(), pose, threads, scan);
    valid += scan.valid_count();
    ++index;
  }
  state.SetItemsProcessed(state.iterations() * in.rows() * in.columns);
  state.counters["x_realtime"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * to_sec(in.scan_period_ns()),
                         benchmark::Counter::kIsRate);
  state.counters["returns"] = static_cast<double>(valid) / static_cast<double>(state.iterations());
  state.SetLabel(std::string(kSceneNames[which]) + (os1 ? " os1-128 1024x20" : " os0-32 1024x10") + " " +
                 std::to_string(threads) + "T, " + std::to_string(s.triangle_count()) + " tris");
}

}  // namespace

BENCHMARK(BM_FullPath)
    ->ArgsProduct({{0, 1, 2}, {1}, {0}})
    ->Args({0, 1, 1})
    ->Args({0, 0, 0})
    ->Args({0, 2, 0})
    ->ArgNames({"scene", "isa", "noiseless"})
    ->MinWarmUpTime(0.2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RawTrace)
    ->ArgsProduct({{0, 1, 2}, {1}})
    ->Args({0, 0})
    ->Args({0, 2})
    ->ArgNames({"scene", "isa"})
    ->MinWarmUpTime(0.2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RealTime)
    ->ArgsProduct({{0, 1, 2}, {1, 0}, {1, 2}})
    ->ArgNames({"scene", "os1", "threads"})
    ->MinWarmUpTime(0.2)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
