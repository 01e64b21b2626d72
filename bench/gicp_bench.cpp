// GICP benchmarks: our kf::align_gicp pipeline against pcl::GeneralizedIterativeClosestPoint on the same
// simulated scan pairs, one thread, identical voxelised input and identical correspondence settings.
//
// Scan pairs: OS1-128 1024x10 in the campus and forest scenes (make_scene defaults, seed kSeed), scans kScanK and
// kScanK + kScanGap of a drive that starts with the vehicle standing still (VehicleConfig::still_duration) and
// then ramps up to its speed, so the pair is taken once it drives; motion distortion off so
// SimulationStep::T_world_sensor is the exact truth of every point (noise and dropouts stay on). Source = the
// later scan, target = the earlier one, both filtered (min range 0.3 m) and voxelised with kf::voxel_downsample,
// then rounded to float so both libraries see bit-identical points. Initial guess: identity, or the truth
// perturbed by 0.3 m and 3 deg (four directions).
//
// What the comparison assumes is checked before any timing: the pair moves (at least kMinMotionM between the two
// scans, else identity would be the answer) and both scans see something (at least kMinPoints after voxelising).
// A pair that does not is skipped with an error (state.SkipWithError) and the program exits non-zero.
//
// Shared settings: max correspondence distance 1 m, k = 16 covariance neighbours (the point itself included),
// plane regularisation (eps, 1, 1) with eps = 1e-3, at most 30 outer iterations, convergence at 1e-4 m and
// 1e-4 rad per iteration (PCL: transformation and rotation epsilon; it compares matrix entries of consecutive
// iterates, we compare the norms of the step).
//
// Benchmarks (times are thread CPU time, counters are per alignment, in ms):
//   BM_Ours      kd-trees of both clouds, covariances of both clouds, align_gicp (split: kdtree_ms, cov_ms, opt_ms)
//   BM_Pcl       setInputSource + setInputTarget + align, as a user calls it (total only)
//   BM_PclSplit  the same work cut into PCL's own steps: search::KdTree builds, computeCovariances (reached
//                through a subclass), then align with the trees and covariances handed in (opt_ms)
// Counters err_t_mm / err_r_deg are the final error against ground truth; iterations are outer iterations; cost is
// our GICP objective re-evaluated at each library's final pose (same covariances and nearest-neighbour rule), so
// the two optimisers can be compared on one objective as well as against the truth.
// A table with the ratio ours / PCL is printed after the run.

#include <benchmark/benchmark.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/gicp.h>
#include <pcl/search/kdtree.h>

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "kf/core/gicp.hpp"
#include "kf/core/point_cloud.hpp"
#include "kf/sim/simulation.hpp"
#include "forest_drive.hpp"

namespace {

using namespace kf;

constexpr std::uint64_t kSeed = 7;
// the vehicle stands for its first 2 s (still_duration) and reaches its 2 m/s (speed) at 1 m/s^2 by 4 s: the pair
// is taken at full speed, 0.3 s (about 0.6 m) apart
constexpr int kScanK = 40;      // target scan index (10 Hz: t = 4.0 s)
constexpr int kScanGap = 3;     // source = scan kScanK + kScanGap
constexpr double kDuration = (kScanK + kScanGap + 1) / 10.0;  // [s]
constexpr double kMinMotionM = 0.3;     // a pair must move at least this much [m]
constexpr std::size_t kMinPoints = 2000;  // and each scan keep this many points after voxelising
const char* kSceneNames[] = {"campus", "forest"};

// ---- settings shared by both libraries ----

/// Preprocessing options of our pipeline (covariances only; filtering and voxelisation happen once, up front).
PreprocessConfig preprocess_config(double voxel_m) {
  PreprocessConfig c;
  c.min_range_m = 0.3;
  c.voxel_size_m = voxel_m;
  c.num_neighbors = 16;
  c.plane_epsilon = 1e-3;
  c.num_threads = 1;
  return c;
}

/// GICP options of our pipeline (Gauss-Newton, one thread).
GicpConfig gicp_config() {
  GicpConfig c;
  c.max_correspondence_distance_m = 1.0;
  c.max_iterations = 30;
  c.translation_tolerance_m = 1e-4;
  c.rotation_tolerance_rad = 1e-4;
  c.num_threads = 1;
  return c;
}

// ---- pcl access ----

using PclCloud = pcl::PointCloud<pcl::PointXYZ>;
using PclTree = pcl::search::KdTree<pcl::PointXYZ>;

/// PCL's GICP with its protected covariance step and iteration count made reachable (no behaviour change).
class PclGicp : public pcl::GeneralizedIterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> {
 public:
  /// Runs PCL's own computeCovariances over @p cloud with @p tree (built over it).
  void covariances(const PclCloud::ConstPtr& cloud, const PclTree::Ptr& tree, MatricesVector& out) {
    computeCovariances<pcl::PointXYZ>(cloud, tree, out);
  }
  /// Outer iterations of the last align call.
  int iterations() const { return nr_iterations_; }
};

/// Applies the shared settings to a PCL GICP object.
void configure(PclGicp& gicp) {
  const GicpConfig c = gicp_config();
  gicp.setMaxCorrespondenceDistance(c.max_correspondence_distance_m);
  gicp.setCorrespondenceRandomness(preprocess_config(0.0).num_neighbors);
  gicp.setMaximumIterations(c.max_iterations);
  gicp.setTransformationEpsilon(c.translation_tolerance_m);
  gicp.setRotationEpsilon(c.rotation_tolerance_rad);
}

// ---- timing ----

/// CPU time of the calling thread [s] (robust against load from other processes on a shared machine).
double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// ---- scan pairs, simulated once per process ----

/// Raw returns (sensor frame) of the two scans of a pair and the true relative pose.
struct RawPair {
  std::vector<Vec3d> source_sensor, target_sensor;
  Iso3d T_target_source = Iso3d::Identity();
};

/// One scan pair after filtering and voxelisation, in both libraries' formats.
struct ScanPair {
  std::string label;
  std::vector<Vec3d> source, target;  ///< voxelised, float-exact, sensor frames [m]
  PclCloud::Ptr pcl_source, pcl_target;
  Iso3d T_target_source = Iso3d::Identity();  ///< ground truth
  double motion_m = 0.0, motion_deg = 0.0;    ///< size of the true relative motion
};

using bench::returns_of;

const RawPair& raw_pair(int scene_index) {
  static std::map<int, std::unique_ptr<RawPair>> cache;
  auto& slot = cache[scene_index];
  if (slot) return *slot;
  // a short drive in the scene's default layout, OS1-128 1024x10, truth exact per scan
  sim::Scenario scenario;
  scenario.seed = kSeed;
  scenario.duration = kDuration;
  scenario.scene.type = kSceneNames[scene_index];
  scenario.vehicle.still_duration = 2.0;
  scenario.vehicle.speed = 2.0;
  scenario.lidar.model = "os1-128";
  scenario.lidar.columns = 1024;
  scenario.lidar.rate_hz = 10;
  scenario.lidar.motion_distortion = false;
  const scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
  // keep the two scans of the pair and their ground-truth poses
  auto pair = std::make_unique<RawPair>();
  Iso3d T_world_target = Iso3d::Identity(), T_world_source = Iso3d::Identity();
  int found = 0;
  sim::run_simulation(scenario, scene, 0, [&](const sim::SimulationStep& step) {
    if (step.scan.index == kScanK) {
      pair->target_sensor = returns_of(step.scan);
      T_world_target = step.T_world_sensor;
      ++found;
    } else if (step.scan.index == kScanK + kScanGap) {
      pair->source_sensor = returns_of(step.scan);
      T_world_source = step.T_world_sensor;
      ++found;
    }
  });
  if (found != 2) throw std::runtime_error("gicp_bench: the scenario is too short for the scan pair");
  pair->T_target_source = T_world_target.inverse() * T_world_source;
  slot = std::move(pair);
  return *slot;
}

PclCloud::Ptr to_pcl(const std::vector<Vec3d>& points) {
  auto cloud = pcl::make_shared<PclCloud>();
  cloud->reserve(points.size());
  for (const Vec3d& p : points)
    cloud->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())));
  cloud->width = static_cast<std::uint32_t>(points.size());
  cloud->height = 1;
  cloud->is_dense = true;
  return cloud;
}

const ScanPair& scan_pair(int scene_index, int voxel_cm) {
  static std::map<std::pair<int, int>, std::unique_ptr<ScanPair>> cache;
  auto& slot = cache[{scene_index, voxel_cm}];
  if (slot) return *slot;
  const RawPair& raw = raw_pair(scene_index);
  const PreprocessConfig pre = preprocess_config(voxel_cm / 100.0);
  // filter and voxelise, then round to float so both libraries get the very same coordinates
  auto prepare = [&](const std::vector<Vec3d>& points) {
    std::vector<Vec3d> v = voxel_downsample(filter_points(points, pre), pre.voxel_size_m);
    for (Vec3d& p : v) p = p.cast<float>().cast<double>();
    return v;
  };
  auto pair = std::make_unique<ScanPair>();
  pair->source = prepare(raw.source_sensor);
  pair->target = prepare(raw.target_sensor);
  pair->pcl_source = to_pcl(pair->source);
  pair->pcl_target = to_pcl(pair->target);
  pair->T_target_source = raw.T_target_source;
  pair->motion_m = raw.T_target_source.translation().norm();
  pair->motion_deg = Eigen::AngleAxisd(raw.T_target_source.linear()).angle() * 180.0 / std::numbers::pi;
  char label[96];
  std::snprintf(label, sizeof label, "%s os1-128 %d->%d v%.2f", kSceneNames[scene_index], kScanK + kScanGap,
                kScanK, voxel_cm / 100.0);
  pair->label = label;
  slot = std::move(pair);
  return *slot;
}

/// The initial guess: identity (guess 0) or the truth perturbed by 0.3 m and 3 deg (guess 1-4: four fixed
/// translation directions and rotation axes, applied on the left, in the target frame).
Iso3d initial_guess(const ScanPair& pair, int guess) {
  if (guess <= 0) return Iso3d::Identity();
  static const Vec3d kDirections[4] = {{1.0, 1.0, 0.5}, {-1.0, 1.0, -0.5}, {-1.0, -1.0, 0.5}, {1.0, -1.0, -0.5}};
  static const Vec3d kAxes[4] = {{0.2, -0.3, 1.0}, {1.0, 0.2, 0.3}, {-0.3, 1.0, 0.2}, {0.3, 0.3, -1.0}};
  const int i = (guess - 1) % 4;
  Iso3d delta = Iso3d::Identity();
  delta.linear() = Eigen::AngleAxisd(3.0 * std::numbers::pi / 180.0, kAxes[i].normalized()).toRotationMatrix();
  delta.translation() = 0.3 * kDirections[i].normalized();
  return delta * pair.T_target_source;
}

/// Set when a pair fails what the comparison assumes; main then exits non-zero.
bool& bad_input() {
  static bool bad = false;
  return bad;
}

/// Whether @p pair is what the comparison assumes (it moves, both scans see something); otherwise the benchmark
/// is skipped with an error saying why.
bool check_pair(benchmark::State& state, const ScanPair& pair) {
  char why[256] = "";
  if (pair.motion_m < kMinMotionM)
    std::snprintf(why, sizeof why, "%s: the scans are %.3f m apart, less than %.2f m: the vehicle does not move",
                  pair.label.c_str(), pair.motion_m, kMinMotionM);
  else if (std::min(pair.source.size(), pair.target.size()) < kMinPoints)
    std::snprintf(why, sizeof why, "%s: %zu source / %zu target points after voxelising, fewer than %zu",
                  pair.label.c_str(), pair.source.size(), pair.target.size(), kMinPoints);
  if (why[0] == 0) return true;
  bad_input() = true;
  state.SkipWithError(why);
  return false;
}

// ---- errors and the summary table ----

struct PoseError {
  double t_mm = 0.0, r_deg = 0.0;
};

PoseError pose_error(const Iso3d& T_est, const Iso3d& T_true) {
  const Iso3d E = T_true.inverse() * T_est;
  return {E.translation().norm() * 1e3, Eigen::AngleAxisd(E.linear()).angle() * 180.0 / std::numbers::pi};
}

/// Our GICP cost sum e^T M e (fresh nearest-neighbour correspondences, our covariances) at a pose: a
/// library-independent score of where each optimiser stopped. Uses align_gicp with no iteration allowed.
double objective_at(const ScanPair& pair, int voxel_cm, const Iso3d& T_target_source, std::size_t* matches) {
  const PreprocessConfig pre = preprocess_config(voxel_cm / 100.0);
  PreparedCloud source = prepare_cloud(pair.source, pre);
  PreparedCloud target = prepare_cloud(pair.target, pre);
  GicpConfig config = gicp_config();
  config.max_iterations = 0;  // report at the given pose
  const GicpResult r = align_gicp(source.cloud, target.cloud, target.tree, T_target_source, config);
  *matches = r.num_correspondences;
  return r.cost;
}

/// Per-alignment means of one benchmark's final run.
struct Row {
  bool valid = false;
  double kdtree_ms = 0.0, cov_ms = 0.0, opt_ms = 0.0, total_ms = 0.0;
  PoseError err;
  int iterations = 0;
  double cost = 0.0;        ///< objective_at the final pose
  std::size_t matches = 0;  ///< its correspondences
};

/// Results by pair label + guess, per library ("ours", "pcl", "pcl_split"); the last run of each wins.
std::map<std::string, std::map<std::string, Row>>& table() {
  static std::map<std::string, std::map<std::string, Row>> rows;
  return rows;
}

std::string row_key(const ScanPair& pair, int guess) {
  return pair.label + (guess == 0 ? " identity" : " perturbed " + std::to_string(guess));
}

void set_counters(benchmark::State& state, const ScanPair& pair, const Row& row) {
  state.counters["kdtree_ms"] = row.kdtree_ms;
  state.counters["cov_ms"] = row.cov_ms;
  state.counters["opt_ms"] = row.opt_ms;
  state.counters["total_ms"] = row.total_ms;
  state.counters["err_t_mm"] = row.err.t_mm;
  state.counters["err_r_deg"] = row.err.r_deg;
  state.counters["iterations"] = row.iterations;
  state.counters["src_pts"] = static_cast<double>(pair.source.size());
  state.counters["tgt_pts"] = static_cast<double>(pair.target.size());
  state.counters["cost"] = row.cost;
  state.counters["matches"] = static_cast<double>(row.matches);
  state.SetItemsProcessed(state.iterations());  // one item = one alignment with its preprocessing
}

// ---- benchmarks ----

void BM_Ours(benchmark::State& state) {
  const int guess = static_cast<int>(state.range(2));
  const ScanPair& pair = scan_pair(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  if (!check_pair(state, pair)) return;
  const PreprocessConfig pre = preprocess_config(state.range(1) / 100.0);
  const GicpConfig config = gicp_config();
  const Iso3d T_guess = initial_guess(pair, guess);
  // the clouds own their points; trees and covariances are rebuilt every iteration
  PointCloud source, target;
  source.points = pair.source;
  target.points = pair.target;
  double kdtree_s = 0.0, cov_s = 0.0, opt_s = 0.0;
  GicpResult result;
  for (auto _ : state) {
    // kd-trees of both clouds
    const double t0 = thread_cpu_s();
    const KdTree target_tree(target.points);
    const KdTree source_tree(source.points);
    // covariances of both clouds
    const double t1 = thread_cpu_s();
    estimate_covariances(source, source_tree, pre);
    estimate_covariances(target, target_tree, pre);
    // optimisation
    const double t2 = thread_cpu_s();
    result = align_gicp(source, target, target_tree, T_guess, config);
    const double t3 = thread_cpu_s();
    benchmark::DoNotOptimize(result.T_target_source.matrix().data());
    kdtree_s += t1 - t0;
    cov_s += t2 - t1;
    opt_s += t3 - t2;
  }
  if (!result.ok()) {
    state.SkipWithError(("align_gicp failed: " + result.message).c_str());
    return;
  }
  // per-alignment means of this run
  const double n = static_cast<double>(state.iterations());
  Row row;
  row.valid = true;
  row.kdtree_ms = 1e3 * kdtree_s / n;
  row.cov_ms = 1e3 * cov_s / n;
  row.opt_ms = 1e3 * opt_s / n;
  row.total_ms = row.kdtree_ms + row.cov_ms + row.opt_ms;
  row.err = pose_error(result.T_target_source, pair.T_target_source);
  row.iterations = result.iterations;
  row.cost = objective_at(pair, static_cast<int>(state.range(1)), result.T_target_source, &row.matches);
  set_counters(state, pair, row);
  state.counters["converged"] = result.converged ? 1.0 : 0.0;
  table()[row_key(pair, guess)]["ours"] = row;
  char label[160];
  std::snprintf(label, sizeof label, "%s truth %.2f m %.1f deg", row_key(pair, guess).c_str(), pair.motion_m,
                pair.motion_deg);
  state.SetLabel(label);
}

void BM_Pcl(benchmark::State& state) {
  const int guess = static_cast<int>(state.range(2));
  const ScanPair& pair = scan_pair(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  if (!check_pair(state, pair)) return;
  const Eigen::Matrix4f guess_f = initial_guess(pair, guess).matrix().cast<float>();
  PclCloud aligned;
  Eigen::Matrix4f T_f = Eigen::Matrix4f::Identity();
  int iterations = 0;
  double total_s = 0.0;
  for (auto _ : state) {
    // a fresh registration object, inputs, align (trees and covariances are built inside align)
    const double t0 = thread_cpu_s();
    PclGicp gicp;
    configure(gicp);
    gicp.setInputSource(pair.pcl_source);
    gicp.setInputTarget(pair.pcl_target);
    gicp.align(aligned, guess_f);
    T_f = gicp.getFinalTransformation();
    iterations = gicp.iterations();
    total_s += thread_cpu_s() - t0;
    benchmark::DoNotOptimize(T_f.data());
  }
  const double n = static_cast<double>(state.iterations());
  Row row;
  row.valid = true;
  row.total_ms = 1e3 * total_s / n;
  row.err = pose_error(Iso3d(T_f.cast<double>()), pair.T_target_source);
  row.iterations = iterations;
  row.cost = objective_at(pair, static_cast<int>(state.range(1)), Iso3d(T_f.cast<double>()), &row.matches);
  set_counters(state, pair, row);
  table()[row_key(pair, guess)]["pcl"] = row;
  state.SetLabel(row_key(pair, guess));
}

void BM_PclSplit(benchmark::State& state) {
  const int guess = static_cast<int>(state.range(2));
  const ScanPair& pair = scan_pair(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  if (!check_pair(state, pair)) return;
  const Eigen::Matrix4f guess_f = initial_guess(pair, guess).matrix().cast<float>();
  PclCloud aligned;
  Eigen::Matrix4f T_f = Eigen::Matrix4f::Identity();
  int iterations = 0;
  double kdtree_s = 0.0, cov_s = 0.0, opt_s = 0.0;
  for (auto _ : state) {
    PclGicp gicp;
    configure(gicp);
    // kd-trees of both clouds (the same search::KdTree type align builds internally)
    const double t0 = thread_cpu_s();
    auto target_tree = pcl::make_shared<PclTree>();
    auto source_tree = pcl::make_shared<PclTree>();
    target_tree->setInputCloud(pair.pcl_target);
    source_tree->setInputCloud(pair.pcl_source);
    // covariances of both clouds with PCL's own routine
    const double t1 = thread_cpu_s();
    auto source_cov = pcl::make_shared<PclGicp::MatricesVector>();
    auto target_cov = pcl::make_shared<PclGicp::MatricesVector>();
    gicp.covariances(pair.pcl_source, source_tree, *source_cov);
    gicp.covariances(pair.pcl_target, target_tree, *target_cov);
    // optimisation: align with trees and covariances handed in, so it rebuilds neither
    const double t2 = thread_cpu_s();
    gicp.setInputSource(pair.pcl_source);
    gicp.setInputTarget(pair.pcl_target);
    gicp.setSearchMethodSource(source_tree, true);
    gicp.setSearchMethodTarget(target_tree, true);
    gicp.setSourceCovariances(source_cov);
    gicp.setTargetCovariances(target_cov);
    gicp.align(aligned, guess_f);
    const double t3 = thread_cpu_s();
    T_f = gicp.getFinalTransformation();
    iterations = gicp.iterations();
    benchmark::DoNotOptimize(T_f.data());
    kdtree_s += t1 - t0;
    cov_s += t2 - t1;
    opt_s += t3 - t2;
  }
  const double n = static_cast<double>(state.iterations());
  Row row;
  row.valid = true;
  row.kdtree_ms = 1e3 * kdtree_s / n;
  row.cov_ms = 1e3 * cov_s / n;
  row.opt_ms = 1e3 * opt_s / n;
  row.total_ms = row.kdtree_ms + row.cov_ms + row.opt_ms;
  row.err = pose_error(Iso3d(T_f.cast<double>()), pair.T_target_source);
  row.iterations = iterations;
  row.cost = objective_at(pair, static_cast<int>(state.range(1)), Iso3d(T_f.cast<double>()), &row.matches);
  set_counters(state, pair, row);
  table()[row_key(pair, guess)]["pcl_split"] = row;
  state.SetLabel(row_key(pair, guess));
}

/// Prints ours against PCL for every pair that both ran.
void print_table() {
  std::printf("\nGICP, one thread, thread CPU ms per alignment "
              "(kd-trees + covariances of both clouds + optimisation)\n");
  std::printf("%-42s | %27s | %27s | %7s %7s | %17s | %17s | %8s | %9s\n", "pair, guess", "ours kd/cov/opt = total",
              "PCL kd/cov/opt (split)", "PCL", "ours/", "ours err mm/deg", "PCL err mm/deg", "iters", "cost");
  std::printf("%-42s | %27s | %27s | %7s %7s | %17s | %17s | %8s | %9s\n", "", "", "", "total", "PCL", "", "",
              "ours/PCL", "ours/PCL");
  int rows = 0, ours_wins = 0, lower_cost = 0;
  double worst_ratio = 0.0, ratio_sum = 0.0, ours_t = 0.0, ours_r = 0.0, pcl_t = 0.0, pcl_r = 0.0;
  for (const auto& [key, libs] : table()) {
    const auto ours = libs.find("ours"), pcl_total = libs.find("pcl"), split = libs.find("pcl_split");
    if (ours == libs.end() || pcl_total == libs.end()) continue;
    const Row& o = ours->second;
    const Row& p = pcl_total->second;
    char split_text[64] = "-";
    if (split != libs.end())
      std::snprintf(split_text, sizeof split_text, "%.1f/%.1f/%.1f", split->second.kdtree_ms, split->second.cov_ms,
                    split->second.opt_ms);
    std::printf("%-42s | %6.1f/%5.1f/%6.1f = %6.1f | %27s | %7.1f %7.3f | %8.2f/%8.4f | %8.2f/%8.4f | %3d/%3d "
                " | %9.5f\n",
                key.c_str(), o.kdtree_ms, o.cov_ms, o.opt_ms, o.total_ms, split_text, p.total_ms,
                o.total_ms / p.total_ms, o.err.t_mm, o.err.r_deg, p.err.t_mm, p.err.r_deg, o.iterations,
                p.iterations, o.cost / p.cost);
    // running means over the rows
    ++rows;
    ratio_sum += o.total_ms / p.total_ms;
    worst_ratio = std::max(worst_ratio, o.total_ms / p.total_ms);
    lower_cost += o.cost <= p.cost ? 1 : 0;
    ours_t += o.err.t_mm;
    ours_r += o.err.r_deg;
    pcl_t += p.err.t_mm;
    pcl_r += p.err.r_deg;
    ours_wins += (o.err.t_mm <= p.err.t_mm ? 1 : 0) + (o.err.r_deg <= p.err.r_deg ? 1 : 0);
  }
  if (rows == 0) return;
  const double n = rows;
  std::printf("mean over %d rows: ours/PCL time %.3f (speed-up %.2fx, worst row %.2fx); error ours %.2f mm / %.4f "
              "deg, PCL %.2f mm / %.4f deg; ours equal or better in %d of %d error figures; ours at equal or lower "
              "cost in %d of %d rows\n",
              rows, ratio_sum / n, n / ratio_sum, 1.0 / worst_ratio, ours_t / n, ours_r / n, pcl_t / n, pcl_r / n,
              ours_wins, 2 * rows, lower_cost, rows);
}

}  // namespace

// args: scene (0 campus, 1 forest), voxel size [cm], guess (0 identity, 1-4 truth perturbed by 0.3 m / 3 deg);
// the same cases for every contender
void cases(benchmark::internal::Benchmark* b) {
  b->ArgsProduct({{0, 1}, {50}, {0, 1, 2, 3, 4}})
      ->ArgsProduct({{0}, {25}, {1, 2, 3, 4}})
      ->ArgNames({"scene", "voxel_cm", "guess"})
      ->MinWarmUpTime(0.2)
      ->Unit(benchmark::kMillisecond);
}
BENCHMARK(BM_Ours)->Apply(cases);
BENCHMARK(BM_Pcl)->Apply(cases);
BENCHMARK(BM_PclSplit)->Apply(cases);

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  print_table();
  benchmark::Shutdown();
  if (bad_input()) {
    std::fprintf(stderr, "gicp_bench: a scan pair is not what the comparison assumes (see the errors above)\n");
    return 1;
  }
  return 0;
}
