#pragma once
/// @file keyframe_store.hpp
/// The keyframes: KeyframeStore owns them (cloud, kd-tree, pose, descriptor) and counts their bytes;
/// SubmapBuilder merges a selection into one world-frame cloud with one kd-tree, rebuilt only when the selection
/// changes. Frames follow geometry.hpp: T_world_sensor maps sensor-frame points into the world frame.

#include "kf/core/geometry.hpp"
#include "kf/core/point_cloud.hpp"

#include <cstddef>
#include <span>
#include <vector>

namespace kf {

/// A keyframe as the policies see it (no points).
struct KeyframeInfo {
  int id = -1;                                ///< index in the KeyframeStore
  TimeNs t = 0;                               ///< time stamp of the keyframe's scan [ns]
  Iso3d T_world_sensor = Iso3d::Identity();   ///< pose of the keyframe's scan
  std::span<const float> descriptor;          ///< phi(K); empty until descriptors exist
};


/// Remembers the last submap id set and says whether a new one differs (so the merged cloud and kd-tree are
/// rebuilt only on change).
class SubmapSetTracker {
 public:
  /// Stores @p ids (sorted, unique) and returns true when they differ from the previous call's (true on the
  /// first call).
  bool update(const std::vector<int>& ids);
  const std::vector<int>& ids() const { return ids_; }
  /// Forgets the set, so the next update reports a change (e.g. after keyframe poses were corrected).
  void reset() { ids_.clear(), valid_ = false; }

 private:
  std::vector<int> ids_;
  bool valid_ = false;
};

// ---------------------------------------------------------------------------------------------------------------
// keyframe store

/// One keyframe: the preprocessed scan in its sensor frame with its kd-tree, the pose and the descriptor.
struct Keyframe {
  int id = -1;
  TimeNs t = 0;                               ///< [ns]
  Iso3d T_world_sensor = Iso3d::Identity();
  PreparedCloud cloud;                        ///< sensor frame; points, covariances, kd-tree
  std::vector<float> descriptor;              ///< phi(K); empty until descriptors exist

  /// Bytes held: sizeof(Keyframe) + capacity() * element size of points, covariances and descriptor +
  /// kdtree_bytes_estimate(cloud.tree.size()).
  std::size_t bytes() const;
};

/// Estimated heap bytes of the nanoflann index KdTree builds (leaf size 10, uint32 indices) over @p num_points
/// points: the index array (4 B per point) plus its nodes, 48 B each as allocated, 2 ceil(n / 7) - 1 of them
/// (1 for n <= 10; nanoflann 1.4.2's middle split leaves about 7 points per leaf, within 3% on uniform and
/// voxel-grid clouds of 100..20000 points), rounded up to whole 8 KiB pool blocks (8 B of which are the block
/// header); 0 for an empty tree. The tree object itself (a few hundred bytes) is not counted.
std::size_t kdtree_bytes_estimate(std::size_t num_points);

/// Bytes of a prepared cloud's buffers: capacity() * element size of points and covariances plus
/// kdtree_bytes_estimate(tree.size()).
std::size_t prepared_cloud_bytes(const PreparedCloud& cloud);

/// Owns the keyframes. Ids are insertion indices (0, 1, ...) and are never reused.
class KeyframeStore {
 public:
  /// Adds a keyframe and returns its id. The cloud must be in the sensor frame and own its tree.
  int add(TimeNs t, const Iso3d& T_world_sensor, PreparedCloud cloud, std::vector<float> descriptor = {});
  /// Replaces a keyframe's descriptor (e.g. computed later).
  void set_descriptor(int id, std::vector<float> descriptor);

  std::size_t size() const { return keyframes_.size(); }
  bool empty() const { return keyframes_.empty(); }
  const Keyframe& operator[](int id) const { return keyframes_[static_cast<std::size_t>(id)]; }
  /// The policies' view of all keyframes, index = id (spans point into the store's descriptors).
  const std::vector<KeyframeInfo>& infos() const { return infos_; }
  /// Sum of Keyframe::bytes() over all keyframes [B].
  std::size_t total_bytes() const;

 private:
  std::vector<Keyframe> keyframes_;
  std::vector<KeyframeInfo> infos_;
};

// ---------------------------------------------------------------------------------------------------------------
// submap builder

/// Merges selected keyframes into one world-frame cloud (p_w = T_world_sensor p, C_w = R C R^T) with one
/// kd-tree, cached by the id set.
class SubmapBuilder {
 public:
  /// The submap of @p ids (sorted, unique, valid in @p store), in id order. Rebuilt only when the ids differ
  /// from the previous call's (see rebuilt()). Covariances are merged only when every selected keyframe has
  /// them; otherwise the submap has none. The reference stays valid until the next build call.
  const PreparedCloud& build(const std::vector<int>& ids, const KeyframeStore& store);
  /// Whether the last build call rebuilt the cloud and tree.
  bool rebuilt() const { return rebuilt_; }
  /// Ids of the cached submap.
  const std::vector<int>& ids() const { return tracker_.ids(); }
  /// Forces a rebuild on the next call (e.g. keyframe poses changed).
  void invalidate() { tracker_.reset(); }
  /// prepared_cloud_bytes of the cached submap [B].
  std::size_t bytes() const { return prepared_cloud_bytes(submap_); }

 private:
  SubmapSetTracker tracker_;
  PreparedCloud submap_;
  bool rebuilt_ = false;
};

}  // namespace kf
