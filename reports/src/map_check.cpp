#include "kf/reports/map_check.hpp"

#include <algorithm>
#include <numeric>
#include <string>

namespace kf::reports {

std::vector<Vec3d> keyframe_map_points(const KeyframeStore& store, const std::vector<int>& ids,
                                       const Iso3d& T_b_world) {
  std::vector<Vec3d> out;
  for (int id : ids) {
    const Keyframe& k = store[id];
    const Iso3d T = T_b_world * k.T_world_sensor;
    for (const Vec3d& p : k.cloud.cloud.points) out.push_back(T * p);
  }
  return out;
}

namespace {

io::MapAccuracyEntry entry_of(const sim::MapAccuracy& a, int keyframes, std::size_t bytes, double seconds) {
  return {keyframes, a.points, bytes, a.mean_m, a.p95_m, a.far_points, a.covered_voxels, a.coverage, seconds};
}

}  // namespace

io::MapCheckMetrics check_map(const Odometry& odometry, const Iso3d& T_truth_estimate,
                              const sim::SurfaceDistance& surfaces, const sim::VoxelSet& seen, double max_m,
                              const SummarizerConfig& summarizer, int num_threads) {
  io::MapCheckMetrics out;
  out.voxel_m = seen.voxel_m();
  out.max_m = max_m;
  out.seen_voxels = seen.size();
  out.summarizer = summarizer.method;
  const KeyframeStore& store = odometry.keyframes();

  // the dense map: a keyframe-free map's points, or every keyframe
  if (const MovingCubeMap* map = odometry.submap_policy().local_map()) {
    std::vector<Vec3d> points = map->points();
    for (Vec3d& p : points) p = T_truth_estimate * p;
    out.dense = entry_of(sim::map_accuracy(surfaces, points, seen, max_m, num_threads), 0, map->bytes(), 0.0);
    return out;
  }
  std::vector<int> all(store.size());
  std::iota(all.begin(), all.end(), 0);
  out.dense =
      entry_of(sim::map_accuracy(surfaces, keyframe_map_points(store, all, T_truth_estimate), seen, max_m, num_threads),
               static_cast<int>(store.size()), store.total_bytes(), 0.0);

  // Alg. 3 summaries of the keyframes, by their descriptors
  const int n = static_cast<int>(store.size());
  if (n == 0 || store[0].descriptor.empty()) return out;
  DescriptorMatrix E(static_cast<Eigen::Index>(store[0].descriptor.size()), n);
  for (int i = 0; i < n; ++i) E.col(i) = Eigen::Map<const Eigen::VectorXf>(store[i].descriptor.data(), E.rows());
  for (const int k : kMapCheckSummaries) {
    if (n <= k) continue;
    SummaryConstraint constraint;
    constraint.keyframes = k;
    const SummaryResult r = summarize(E, {}, constraint, summarizer);
    std::size_t bytes = 0;
    for (int id : r.chosen) bytes += store[id].bytes();
    std::vector<int> ids = r.chosen;
    std::sort(ids.begin(), ids.end());
    io::MapAccuracyEntry e = entry_of(
        sim::map_accuracy(surfaces, keyframe_map_points(store, ids, T_truth_estimate), seen, max_m, num_threads),
        static_cast<int>(ids.size()), bytes, r.seconds);
    e.ids = std::move(ids);
    (k == 75 ? out.summary_75 : out.summary_300) = std::move(e);
  }
  return out;
}

}  // namespace kf::reports
