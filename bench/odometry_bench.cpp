// Odometry time per scan on simulated sequences (issue 12): OS1-128 1024x20 in the forest and OS0-32 1024x10 on
// the campus, at the default odometry settings, one and two threads for preprocessing and GICP. Each iteration
// runs a fresh Odometry over the whole cached sequence, so keyframe and submap work is included.
//
// Only processed scans count: the first imu_calibration_s (1 s) of scans wait for the static IMU calibration and
// cost nothing, so they are excluded from every per-scan figure. Counters (per processed scan, from ScanRecord):
//   ms_per_scan       mean wall time of register_scan [ms]
//   cpu_ms_per_scan   process CPU time over the scans / processed scans [ms] (with one thread: the wall time on
//                     a quiet core, and robust when other jobs share the core)
//   goal_ratio        ms_per_scan / the goal (25 ms for OS1-128, 6 ms for OS0-32): <= 1 meets it
//   cpu_goal_ratio    cpu_ms_per_scan / the same goal
//   realtime_ratio    ms_per_scan / the scan period (50 ms at 20 Hz, 100 ms at 10 Hz)
//   deskew, preprocess, descriptor, submap, align, keyframe   stage means [ms]
//   ate_mm            ATE (SE(3)-aligned RMSE) against the simulator's ground truth [mm]
//   failed_scans      processed scans that were not ok

#include <benchmark/benchmark.h>

#include <ctime>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kf/core/degeneracy.hpp"
#include "kf/core/metrics.hpp"
#include "kf/core/odometry.hpp"
#include "kf/sim/simulation.hpp"

namespace {

using namespace kf;

/// A simulated sequence as the robot sees it: scans (returns with time offsets), IMU samples per scan, and the
/// ground-truth sensor pose at every stamp.
struct Sequence {
  sim::Scenario scenario;
  std::vector<OdometryScan> scans;
  std::vector<std::vector<ImuSample>> imu;
  std::vector<StampedPose> ground_truth;
};

const Sequence& sequence(const std::string& scene, const std::string& model, int rate_hz) {
  static std::map<std::string, std::unique_ptr<Sequence>> cache;
  auto& slot = cache[scene + model];
  if (slot) return *slot;
  slot = std::make_unique<Sequence>();
  Sequence& s = *slot;
  s.scenario.seed = 1;
  s.scenario.duration = 4.0;  // 1 s of static IMU calibration, then 3 s of driving
  s.scenario.scene.type = scene;
  s.scenario.lidar.model = model;
  s.scenario.lidar.rate_hz = rate_hz;
  const scenes::Scene world = scenes::make_scene(s.scenario.scene, s.scenario.seed);
  sim::run_simulation(s.scenario, world, 0, [&](const sim::SimulationStep& step) {
    s.scans.push_back(sim::to_odometry_scan(step.scan));
    s.imu.push_back(step.imu);
    s.ground_truth.push_back(StampedPose{step.scan.stamp, step.T_world_sensor});
  });
  return s;
}

/// CPU time of the process (all its threads) [s]: on a shared machine the time the odometry itself used.
double process_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

/// Per-scan means over the processed scans of one run.
struct RunTimes {
  std::size_t scans = 0, failed = 0;
  double points = 0.0, iterations = 0.0;
  ScanTimings sum;
  void add(const ScanRecord& r) {
    if (r.status == ScanStatus::kImuCalibrating) return;
    ++scans;
    failed += r.ok() ? 0 : 1;
    points += static_cast<double>(r.preprocessed_points);
    iterations += r.gicp_iterations;
    sum.deskew_ms += r.time.deskew_ms;
    sum.preprocess_ms += r.time.preprocess_ms;
    sum.descriptor_ms += r.time.descriptor_ms;
    sum.submap_ms += r.time.submap_ms;
    sum.alignment_ms += r.time.alignment_ms;
    sum.keyframe_ms += r.time.keyframe_ms;
    sum.total_ms += r.time.total_ms;
  }
};

void BM_Odometry(benchmark::State& state, const std::string& scene, const std::string& model, int rate_hz,
                 double goal_ms) {
  const Sequence& seq = sequence(scene, model, rate_hz);
  OdometryConfig config = sim::odometry_config(seq.scenario);
  config.preprocess.num_threads = static_cast<int>(state.range(0));
  config.gicp.num_threads = static_cast<int>(state.range(0));
  RunTimes times;
  double ate_m = 0.0, cpu_s = 0.0;
  for (auto _ : state) {
    const double cpu0 = process_cpu_s();
    Odometry odometry(config);
    for (std::size_t k = 0; k < seq.scans.size(); ++k) times.add(odometry.register_scan(seq.scans[k], seq.imu[k]));
    benchmark::DoNotOptimize(odometry.trajectory().back());
    cpu_s += process_cpu_s() - cpu0;
    state.PauseTiming();
    ate_m = absolute_trajectory_error(odometry.trajectory(), seq.ground_truth).rmse_m;
    state.ResumeTiming();
  }
  const double n = static_cast<double>(std::max<std::size_t>(times.scans, 1));
  const double ms = times.sum.total_ms / n, cpu_ms = 1e3 * cpu_s / n;
  state.counters["ms_per_scan"] = ms;
  state.counters["cpu_ms_per_scan"] = cpu_ms;
  state.counters["goal_ratio"] = ms / goal_ms;
  state.counters["cpu_goal_ratio"] = cpu_ms / goal_ms;
  state.counters["realtime_ratio"] = ms / (1000.0 / rate_hz);
  state.counters["deskew"] = times.sum.deskew_ms / n;
  state.counters["preprocess"] = times.sum.preprocess_ms / n;
  state.counters["descriptor"] = times.sum.descriptor_ms / n;
  state.counters["submap"] = times.sum.submap_ms / n;
  state.counters["align"] = times.sum.alignment_ms / n;
  state.counters["keyframe"] = times.sum.keyframe_ms / n;
  state.counters["points"] = times.points / n;
  state.counters["iterations"] = times.iterations / n;
  state.counters["ate_mm"] = 1e3 * ate_m;
  state.counters["failed_scans"] = static_cast<double>(times.failed) / static_cast<double>(state.iterations());
}

BENCHMARK_CAPTURE(BM_Odometry, forest_os1_128_1024x20, std::string("forest"), std::string("os1-128"), 20, 25.0)
    ->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK_CAPTURE(BM_Odometry, campus_os0_32_1024x10, std::string("campus"), std::string("os0-32"), 10, 6.0)
    ->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);


// One scan's preprocessing split into its steps (a processed scan three quarters into the sequence; one thread;
// both sequences):
// 0 filter_points, 1 spaciousness, 2 voxel_downsample, 3 kd-tree, 4 estimate_covariances, 5 deskew_points (its
// own column times, constant velocity), 6 descriptor. Counter "points": points after the step.
enum Stage { kFilter, kSpaciousness, kVoxel, kTree, kCovariances, kDeskew, kDescriptor };

void BM_Stage(benchmark::State& state, const std::string& scene, const std::string& model, int rate_hz) {
  const Sequence& seq = sequence(scene, model, rate_hz);
  const OdometryConfig config = sim::odometry_config(seq.scenario);
  const OdometryScan& scan = seq.scans[seq.scans.size() * 3 / 4];
  std::vector<Vec3d> input;
  for (const Vec3d& p : scan.points_sensor)
    if (p.allFinite() && p.squaredNorm() > 0.0) input.push_back(p);
  const std::vector<Vec3d> kept = filter_points(input, config.preprocess);
  const std::vector<Vec3d> voxels = voxel_downsample(kept, config.preprocess.voxel_size_m);
  const auto descriptor = make_descriptor(config.descriptor);
  std::size_t out = 0;
  for (auto _ : state) {
    switch (static_cast<Stage>(state.range(0))) {
      case kFilter: out = filter_points(input, config.preprocess).size(); break;
      case kSpaciousness: benchmark::DoNotOptimize(spaciousness(kept)); out = kept.size(); break;
      case kVoxel: out = voxel_downsample(kept, config.preprocess.voxel_size_m).size(); break;
      case kTree: {
        const KdTree tree(voxels);
        out = tree.size();
        break;
      }
      case kCovariances: {
        state.PauseTiming();
        PointCloud cloud;
        cloud.points = voxels;
        const KdTree tree(cloud.points);
        state.ResumeTiming();
        estimate_covariances(cloud, tree, config.preprocess);
        out = cloud.size();
        break;
      }
      case kDeskew:
        // the scan's own column times, a constant-velocity pose per offset
        out = deskew_points(scan.points_sensor, scan.t_offset_ns, [](TimeNs dt) {
                return ConstantVelocity{Vec3d(2.0, 0.0, 0.0), Vec3d(0.0, 0.0, 0.5)}.extrapolate(Iso3d::Identity(),
                                                                                                to_sec(dt));
              }).size();
        break;
      case kDescriptor: out = descriptor->compute(input).size(); break;
    }
  }
  state.counters["points"] = static_cast<double>(out);
}

BENCHMARK_CAPTURE(BM_Stage, forest_os1_128_1024x20, std::string("forest"), std::string("os1-128"), 20)
    ->DenseRange(0, 6)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Stage, campus_os0_32_1024x10, std::string("campus"), std::string("os0-32"), 10)
    ->DenseRange(0, 6)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
