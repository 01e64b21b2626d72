#include "kf/core/keyframe_store.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace kf {

bool SubmapSetTracker::update(const std::vector<int>& ids) {
  const bool changed = !valid_ || ids != ids_;
  if (changed) ids_ = ids;
  valid_ = true;
  return changed;
}


// ---------------------------------------------------------------------------------------------------------------
// keyframe store

std::size_t kdtree_bytes_estimate(std::size_t num_points) {
  if (num_points == 0) return 0;
  // nanoflann 1.4.2: nodes of 40 B rounded to its 16 B word, from 8192 B pool blocks with an 8 B header
  constexpr std::size_t kNodeBytes = 48, kBlockBytes = 8192, kBlockHeader = 8, kPointsPerLeaf = 7;
  constexpr std::size_t kNodesPerBlock = (kBlockBytes - kBlockHeader) / kNodeBytes;
  const std::size_t nodes = num_points <= 10 ? 1 : 2 * ((num_points + kPointsPerLeaf - 1) / kPointsPerLeaf) - 1;
  const std::size_t blocks = (nodes + kNodesPerBlock - 1) / kNodesPerBlock;
  return num_points * sizeof(std::uint32_t) + blocks * kBlockBytes;
}

std::size_t prepared_cloud_bytes(const PreparedCloud& cloud) {
  return cloud.cloud.points.capacity() * sizeof(Vec3d) + cloud.cloud.covariances.capacity() * sizeof(Mat3d) +
         kdtree_bytes_estimate(cloud.tree.size());
}

std::size_t Keyframe::bytes() const {
  return sizeof(Keyframe) + prepared_cloud_bytes(cloud) + descriptor.capacity() * sizeof(float);
}

int KeyframeStore::add(TimeNs t, const Iso3d& T_world_sensor, PreparedCloud cloud, std::vector<float> descriptor) {
  const int id = static_cast<int>(keyframes_.size());
  Keyframe& kf = keyframes_.emplace_back();
  kf.id = id;
  kf.t = t;
  kf.T_world_sensor = T_world_sensor;
  kf.cloud = std::move(cloud);
  kf.descriptor = std::move(descriptor);
  // spans point at the descriptors' heap buffers, which stay put when keyframes_ reallocates
  infos_.push_back(KeyframeInfo{id, t, T_world_sensor, std::span<const float>(kf.descriptor)});
  return id;
}

void KeyframeStore::set_descriptor(int id, std::vector<float> descriptor) {
  Keyframe& kf = keyframes_[static_cast<std::size_t>(id)];
  kf.descriptor = std::move(descriptor);
  infos_[static_cast<std::size_t>(id)].descriptor = std::span<const float>(kf.descriptor);
}

std::size_t KeyframeStore::total_bytes() const {
  std::size_t total = 0;
  for (const Keyframe& kf : keyframes_) total += kf.bytes();
  return total;
}

// ---------------------------------------------------------------------------------------------------------------
// submap builder

const PreparedCloud& SubmapBuilder::build(const std::vector<int>& ids, const KeyframeStore& store) {
  rebuilt_ = tracker_.update(ids);
  if (!rebuilt_) return submap_;

  // drop the old tree before touching the buffer it reads
  submap_.tree = KdTree();
  PointCloud& merged = submap_.cloud;
  merged.points.clear();
  merged.covariances.clear();
  std::size_t total = 0;
  bool all_covariances = true;
  for (int id : ids) {
    const PointCloud& c = store[id].cloud.cloud;
    total += c.size();
    all_covariances = all_covariances && (c.empty() || c.has_covariances());
  }
  merged.points.reserve(total);
  if (all_covariances) merged.covariances.reserve(total);

  // world-frame points and rotated covariances, in id order
  for (int id : ids) {
    const Keyframe& kf = store[id];
    const Mat3d R = kf.T_world_sensor.linear();
    for (const Vec3d& p : kf.cloud.cloud.points) merged.points.push_back(kf.T_world_sensor * p);
    if (all_covariances)
      for (const Mat3d& C : kf.cloud.cloud.covariances) merged.covariances.push_back(R * C * R.transpose());
  }

  // one kd-tree over the merged buffer
  submap_.tree = KdTree(merged.points);
  submap_.stats = PreprocessStats{};
  submap_.stats.input_points = total;
  submap_.stats.output_points = total;
  return submap_;
}

}  // namespace kf
