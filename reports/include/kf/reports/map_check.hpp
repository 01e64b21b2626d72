#pragma once
/// @file map_check.hpp
/// A strategy's map judged on the true scene (scenario map_check; metrics map_check): the dense map (every
/// keyframe's cloud at its estimated pose, or a keyframe-free map's points) and Alg. 3 summaries of 75 and 300
/// keyframes (the paper's sizes; only where there are more keyframes), each by the distance of its points to the
/// true surfaces and its coverage of the voxels the sensor saw (sim/surface_distance.hpp).

#include "kf/core/odometry.hpp"
#include "kf/core/summarizer.hpp"
#include "kf/io/run_metrics.hpp"
#include "kf/sim/surface_distance.hpp"

#include <vector>

namespace kf::reports {

/// The summary sizes judged beside the dense map.
inline constexpr int kMapCheckSummaries[] = {75, 300};

/// The points of keyframes @p ids of @p store at their estimated poses, mapped by @p T_b_world (the true frame's
/// from the estimate's) [m].
std::vector<Vec3d> keyframe_map_points(const KeyframeStore& store, const std::vector<int>& ids,
                                       const Iso3d& T_b_world = Iso3d::Identity());

/// @p odometry's dense map and summaries against @p surfaces and @p seen (its voxel edge is the coverage's),
/// distances capped at @p max_m, the estimate's world frame placed in the true one by @p T_truth_estimate;
/// summaries by @p summarizer over the keyframes' descriptors (count constraint).
io::MapCheckMetrics check_map(const Odometry& odometry, const Iso3d& T_truth_estimate,
                              const sim::SurfaceDistance& surfaces, const sim::VoxelSet& seen, double max_m,
                              const SummarizerConfig& summarizer = {}, int num_threads = 1);

}  // namespace kf::reports
