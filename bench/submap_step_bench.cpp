// The submap step of the odometry loop per scan, Alg. 2 against DLIO's submap rule, on recorded scans.
//
// Data: a simulated campus drive (make_scene defaults, seed 1), OS0-32 1024x10, 2 m/s, motion distortion off, every
// scan preprocessed with DLIO's front end (0.25 m voxels, no range limit, the 1 m crop cube) and recorded once with
// its true pose. The replay runs the drive in order as the loop does: each scan queries the policy with the
// keyframes stored so far (from its true pose, 5 cm and 0.3 deg off as a prediction), SubmapBuilder merges the
// answer (rebuilt only when the id set changed), and a scan 5 m past the last keyframe becomes a keyframe (adding
// it is not timed). GICP settings: dlio_gicp_preset(), one thread (Alg. 2 matches points with its distance).
//
// Benchmarks (one iteration = the whole replay; items = scans, so time per item is time per scan):
//   BM_SubmapStep/<policy>       policy select + SubmapBuilder::build: step 4 of the loop
//   BM_SubmapAndAlign/<policy>   the same + align_gicp against the merged submap: steps 4 and 5
// <policy>: dlio (DLIO's knn + hull rule); alg2 (the paper's Alg. 2, faithful, with the exact bounds test);
//   alg2_nobounds (the bounds test off: what the bounds test saves); alg2_keep1 (the keep rule at 1 m / 10 deg,
//   beyond the paper); alg2_pose (objective "pose", beyond the paper); alg2_pose_keep1 (both); alg2_steady (the
//   policy "submodular_steady": a 300-point sample and the steady rule, beyond the paper).
// Counters per scan: keyframes (per submap), rebuilt (share of scans whose merged submap was rebuilt), generated
// (share of scans that ran Alg. 2), queries (Alg. 2's kd-tree searches), evaluations (Alg. 2's gain evaluations).
// Counts do not depend on the machine; times do: run it on an idle machine.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "kf/core/gicp.hpp"
#include "kf/core/keyframe_store.hpp"
#include "kf/core/odometry.hpp"
#include "kf/core/submap_policies.hpp"
#include "kf/sim/simulation.hpp"
#include "forest_drive.hpp"

namespace {

using namespace kf;

constexpr double kDuration = 40.0;          // simulated drive [s]
constexpr double kKeyframeSpacing = 5.0;    // fixed keyframe distance [m]

/// The recorded drive: every scan preprocessed, its true pose, whether it becomes a keyframe.
struct Recording {
  std::vector<PointCloud> scans;            // returns after the crop and voxel grid, with covariances; sensor frame
  std::vector<Iso3d> T_world_scan;          // true poses
  std::vector<char> keyframe;               // 1: the scan becomes a keyframe after its query
  PreprocessConfig preprocess;
  GicpConfig gicp;
};

const Recording& recording() {
  static const Recording r = [] {
    Recording out;
    OdometryConfig dlio;  // DLIO's front end (odometry.front_end dlio)
    front_ends().at("dlio").make(dlio);
    out.preprocess = dlio.preprocess;
    out.gicp = dlio.gicp;
    out.gicp.num_threads = 1;
    sim::Scenario scenario;
    scenario.seed = 1;
    scenario.duration = kDuration;
    scenario.scene.type = "campus";
    scenario.vehicle.speed = 2.0;
    scenario.lidar.model = "os0-32";
    scenario.lidar.columns = 1024;
    scenario.lidar.rate_hz = 10;
    scenario.lidar.motion_distortion = false;
    const scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
    Vec3d last_keyframe(1e9, 1e9, 1e9);
    sim::run_simulation(scenario, scene, 0, [&](const sim::SimulationStep& step) {
      PreparedCloud c = preprocess(bench::returns_of(step.scan), out.preprocess);
      if (c.cloud.size() < bench::kMinPoints) return;
      const Vec3d p = step.T_world_sensor.translation();
      const bool key = (p - last_keyframe).norm() > kKeyframeSpacing;
      if (key) last_keyframe = p;
      out.scans.push_back(std::move(c.cloud));
      out.T_world_scan.push_back(step.T_world_sensor);
      out.keyframe.push_back(key ? 1 : 0);
    });
    bench::require(out.scans.size() > 100, "recorded scans", out.scans.size(), 100);
    return out;
  }();
  return r;
}

/// The policy named in the benchmark's argument.
std::unique_ptr<SubmapPolicy> make_policy(const std::string& name, const GicpConfig& gicp) {
  SubmapPolicyConfigs c;
  c.gicp = gicp;
  if (name == "dlio") return make_submap_policy("dlio", c);
  if (name == "alg2_nobounds") c.submodular.skip_outside_bounds = false;
  if (name == "alg2_keep1" || name == "alg2_pose_keep1") c.submodular.keep_distance_m = 1.0;
  if (name == "alg2_pose" || name == "alg2_pose_keep1") c.submodular.objective = "pose";
  if (name == "alg2_steady") return make_submap_policy("submodular_steady", c);
  return make_submap_policy("submodular", c);
}

/// The prediction: the true pose 5 cm and 0.3 deg off.
Iso3d predicted(const Iso3d& T_true) {
  Iso3d T = T_true;
  T.translation() += Vec3d(0.03, -0.03, 0.02);
  T.linear() = Eigen::AngleAxisd(0.3 * M_PI / 180.0, Vec3d::UnitZ()).toRotationMatrix() * T.linear();
  return T;
}

/// Sums of the per-scan counters over a replay.
struct Counts {
  std::size_t scans = 0, keyframes = 0, rebuilt = 0, generated = 0, queries = 0, evaluations = 0;
};

/// One replay of the recording through @p name's policy; with @p align also GICP against each submap.
void replay(const std::string& name, bool align, benchmark::State& state, Counts* counts) {
  const Recording& r = recording();
  std::unique_ptr<SubmapPolicy> policy = make_policy(name, r.gicp);
  KeyframeStore store;
  SubmapBuilder builder;
  for (std::size_t q = 0; q < r.scans.size(); ++q) {
    // the submap step (and the alignment) of this scan
    if (!store.empty()) {
      const Iso3d T = predicted(r.T_world_scan[q]);
      const SubmapQuery query{r.scans[q], T, T, static_cast<std::uint64_t>(q), kKeyframeSpacing};
      const SubmapSelection s = policy->select(query, store);
      const PreparedCloud& submap = builder.build(s.ids, store);
      if (align) benchmark::DoNotOptimize(align_gicp(r.scans[q], submap.cloud, submap.tree, T, r.gicp).T_target_source);
      ++counts->scans;
      counts->keyframes += s.ids.size();
      counts->rebuilt += builder.rebuilt() ? 1 : 0;
      counts->generated += (name != "dlio" && std::string(s.stop_reason) != "kept") ? 1 : 0;
      counts->queries += s.queries;
      counts->evaluations += s.evaluations;
    }
    // a keyframe scan joins the store (not timed)
    if (r.keyframe[q] != 0) {
      state.PauseTiming();
      PreparedCloud c;
      c.cloud = r.scans[q];
      c.tree = KdTree(c.cloud.points);
      store.add(0, r.T_world_scan[q], std::move(c));
      state.ResumeTiming();
    }
  }
}

void run(benchmark::State& state, const std::string& name, bool align) {
  Counts counts;
  for (auto _ : state) replay(name, align, state, &counts);
  const double n = static_cast<double>(std::max<std::size_t>(counts.scans, 1));
  state.SetItemsProcessed(static_cast<std::int64_t>(counts.scans));
  state.counters["keyframes"] = static_cast<double>(counts.keyframes) / n;
  state.counters["rebuilt"] = static_cast<double>(counts.rebuilt) / n;
  state.counters["generated"] = static_cast<double>(counts.generated) / n;
  state.counters["queries"] = static_cast<double>(counts.queries) / n;
  state.counters["evaluations"] = static_cast<double>(counts.evaluations) / n;
}

void BM_SubmapStep(benchmark::State& state, const std::string& name) { run(state, name, false); }
void BM_SubmapAndAlign(benchmark::State& state, const std::string& name) { run(state, name, true); }

#define KF_SUBMAP_BENCH(fn)                                                                                    \
  BENCHMARK_CAPTURE(fn, dlio, std::string("dlio"))->Unit(benchmark::kMillisecond)->UseRealTime();              \
  BENCHMARK_CAPTURE(fn, alg2, std::string("alg2"))->Unit(benchmark::kMillisecond)->UseRealTime();              \
  BENCHMARK_CAPTURE(fn, alg2_nobounds, std::string("alg2_nobounds"))->Unit(benchmark::kMillisecond)->UseRealTime(); \
  BENCHMARK_CAPTURE(fn, alg2_keep1, std::string("alg2_keep1"))->Unit(benchmark::kMillisecond)->UseRealTime();   \
  BENCHMARK_CAPTURE(fn, alg2_pose, std::string("alg2_pose"))->Unit(benchmark::kMillisecond)->UseRealTime();     \
  BENCHMARK_CAPTURE(fn, alg2_pose_keep1, std::string("alg2_pose_keep1"))->Unit(benchmark::kMillisecond)->UseRealTime(); \
  BENCHMARK_CAPTURE(fn, alg2_steady, std::string("alg2_steady"))->Unit(benchmark::kMillisecond)->UseRealTime();
KF_SUBMAP_BENCH(BM_SubmapStep)
KF_SUBMAP_BENCH(BM_SubmapAndAlign)

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  const Recording& r = recording();
  std::size_t points = 0, keyframes = 0;
  for (const PointCloud& s : r.scans) points += s.size();
  for (char k : r.keyframe) keyframes += k != 0 ? 1 : 0;
  std::printf("campus OS0-32 1024x10, DLIO front end: %zu scans of %zu points on average, %zu keyframes (5 m)\n",
              r.scans.size(), points / r.scans.size(), keyframes);
  std::fflush(stdout);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
