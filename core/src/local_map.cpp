#include "kf/core/local_map.hpp"

// GCC 12 reports nanoflann 1.4.3's dynamic index as copying an uninitialised root_bbox when it fills its vector of
// empty trees (KDTreeSingleIndexDynamicAdaptor::init); the trees are built before any search reads it. Silenced
// for this file only, where the index is instantiated.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace kf {

namespace {

// nanoflann dataset adaptor over the map's growing point vector (read through the pointer, so it sees appends)
struct MapBuffer {
  const std::vector<Vec3d>* points = nullptr;
  std::size_t kdtree_get_point_count() const { return points->size(); }
  double kdtree_get_pt(std::size_t i, std::size_t dim) const { return (*points)[i][static_cast<Eigen::Index>(dim)]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};

using DynamicTree = nanoflann::KDTreeSingleIndexDynamicAdaptor<nanoflann::L2_Simple_Adaptor<double, MapBuffer>,
                                                               MapBuffer, 3, std::uint32_t>;
constexpr std::size_t kTreeCapacity = std::size_t{1} << 31;  // the most points the index is sized for
constexpr std::size_t kMinCompaction = 4096;                 // deleted slots before a compaction is considered

// a voxel's integer coordinates packed into one key (21 bits each, two's complement: +-2^20 voxels per axis)
std::uint64_t voxel_key(const Eigen::Vector3i& v) {
  auto bits = [](int c) { return static_cast<std::uint64_t>(static_cast<std::uint32_t>(c) & 0x1fffffu); };
  return bits(v.x()) | (bits(v.y()) << 21) | (bits(v.z()) << 42);
}

void check(bool ok, const char* field, double value, const char* rule) {
  if (!ok)
    throw std::invalid_argument(std::string("moving_cube_map.") + field + ": " + std::to_string(value) + " " + rule);
}

}  // namespace

struct MovingCubeMap::Impl {
  MovingCubeMapConfig config;
  std::vector<Vec3d> points;  // every slot ever inserted since the last compaction
  std::vector<Mat3d> covariances;
  std::vector<std::uint8_t> alive;
  std::size_t live = 0;
  std::unordered_map<std::uint64_t, std::uint32_t> voxels;  // voxel -> its point's slot
  MapBuffer buffer{&points};
  std::unique_ptr<DynamicTree> tree = make_tree();
  Eigen::AlignedBox3d cube;  // empty until the first follow()
  std::size_t moves = 0;

  std::unique_ptr<DynamicTree> make_tree() {
    return std::make_unique<DynamicTree>(3, buffer, nanoflann::KDTreeSingleIndexAdaptorParams(10), kTreeCapacity);
  }
  Eigen::Vector3i voxel_of(const Vec3d& p) const { return (p / config.voxel_m).array().floor().cast<int>(); }
  Vec3d centre_of(const Eigen::Vector3i& v) const { return (v.cast<double>().array() + 0.5) * config.voxel_m; }

  void remove(std::uint32_t slot) {
    alive[slot] = 0;
    --live;
    tree->removePoint(slot);
  }
  // a new slot at the end of the buffers, indexed (slots are added one after another, as nanoflann expects)
  std::uint32_t append(const Vec3d& p, const Mat3d& C) {
    const auto slot = static_cast<std::uint32_t>(points.size());
    points.push_back(p);
    covariances.push_back(C);
    alive.push_back(1);
    ++live;
    return slot;
  }
  // rebuild the buffers, the voxel table and the index from the live points, in slot order
  void compact() {
    std::vector<Vec3d> p;
    std::vector<Mat3d> C;
    p.reserve(live);
    C.reserve(live);
    for (std::size_t i = 0; i < points.size(); ++i)
      if (alive[i]) p.push_back(points[i]), C.push_back(covariances[i]);
    points = std::move(p);
    covariances = std::move(C);
    alive.assign(points.size(), 1);
    voxels.clear();
    for (std::size_t i = 0; i < points.size(); ++i)
      voxels[voxel_key(voxel_of(points[i]))] = static_cast<std::uint32_t>(i);
    tree = make_tree();  // the constructor indexes every point of the buffer
  }
};

MovingCubeMap::MovingCubeMap(const MovingCubeMapConfig& config) : impl_(std::make_unique<Impl>()) {
  check(std::isfinite(config.voxel_m) && config.voxel_m > 0, "voxel", config.voxel_m, "must be > 0 m");
  check(std::isfinite(config.cube_side_m) && config.cube_side_m > 0, "cube_side", config.cube_side_m, "must be > 0 m");
  check(std::isfinite(config.detection_range_m) && config.detection_range_m > 0, "detection_range",
        config.detection_range_m, "must be > 0 m");
  check(std::isfinite(config.move_threshold) && config.move_threshold >= 1, "move_threshold", config.move_threshold,
        "must be >= 1");
  impl_->config = config;
}

MovingCubeMap::~MovingCubeMap() = default;

bool MovingCubeMap::follow(const Vec3d& p) {
  Impl& m = *impl_;
  const MovingCubeMapConfig& c = m.config;
  // the first position centres the cube (lasermap_fov_segment, Localmap_Initialized)
  if (m.cube.isEmpty()) {
    m.cube = Eigen::AlignedBox3d(p - Vec3d::Constant(c.cube_side_m / 2), p + Vec3d::Constant(c.cube_side_m / 2));
    return false;
  }
  // a face within thr of the sensor moves the cube by mov_dist along that axis, away from the face
  const double thr = c.move_threshold * c.detection_range_m;
  const double mov_dist =
      std::max((c.cube_side_m - 2.0 * thr) * 0.5 * 0.9, c.detection_range_m * (c.move_threshold - 1));
  Eigen::AlignedBox3d moved = m.cube;
  bool move = false;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(p[i] - m.cube.min()[i]) <= thr) {
      moved.min()[i] -= mov_dist, moved.max()[i] -= mov_dist, move = true;
    } else if (std::abs(p[i] - m.cube.max()[i]) <= thr) {
      moved.min()[i] += mov_dist, moved.max()[i] += mov_dist, move = true;
    }
  }
  if (!move) return false;
  m.cube = moved;
  ++m.moves;
  // box delete: every live point outside the new cube, its voxel freed
  for (std::size_t i = 0; i < m.points.size(); ++i) {
    if (!m.alive[i] || m.cube.contains(m.points[i])) continue;
    m.voxels.erase(voxel_key(m.voxel_of(m.points[i])));
    m.remove(static_cast<std::uint32_t>(i));
  }
  if (m.points.size() - m.live > std::max(kMinCompaction, m.live)) m.compact();
  return true;
}

std::size_t MovingCubeMap::insert(const PointCloud& cloud) {
  Impl& m = *impl_;
  const bool has_cov = cloud.has_covariances();
  const std::size_t first_new = m.points.size();
  std::size_t added = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Vec3d& p = cloud.points[i];
    if (!p.allFinite() || (has_cov && !cloud.covariances[i].allFinite())) continue;
    const Eigen::Vector3i v = m.voxel_of(p);
    const Vec3d centre = m.centre_of(v);
    const auto [it, fresh] = m.voxels.try_emplace(voxel_key(v), 0u);
    // Add_Points with downsample: of the voxel's points only the one nearest its centre stays
    if (!fresh) {
      if ((p - centre).squaredNorm() >= (m.points[it->second] - centre).squaredNorm()) continue;
      m.remove(it->second);
    }
    it->second = m.append(p, has_cov ? cloud.covariances[i] : Mat3d::Identity());
    ++added;
  }
  // index the new slots in one call (nanoflann merges its static trees as the count grows)
  if (m.points.size() > first_new)
    m.tree->addPoints(static_cast<std::uint32_t>(first_new), static_cast<std::uint32_t>(m.points.size() - 1));
  // slots that were replaced within this call are marked in the index only now that it knows them
  for (std::size_t i = first_new; i < m.points.size(); ++i)
    if (!m.alive[i]) m.tree->removePoint(i);
  if (m.points.size() - m.live > std::max(kMinCompaction, m.live)) m.compact();
  return added;
}

bool MovingCubeMap::nearest(const Vec3d& query, double max_sq_dist, std::uint32_t* index, double* sq_dist) const {
  if (impl_->live == 0) return false;
  // as KdTree::nearest: a one-element result set whose initial worst distance is the radius
  nanoflann::KNNResultSet<double, std::uint32_t> result(1);
  std::uint32_t idx = 0;
  double d2 = 0.0;
  result.init(&idx, &d2);
  d2 = max_sq_dist;
  impl_->tree->findNeighbors(result, query.data(), nanoflann::SearchParams());
  if (result.size() == 0) return false;
  *index = idx;
  *sq_dist = d2;
  return true;
}

const Vec3d& MovingCubeMap::point(std::uint32_t index) const { return impl_->points[index]; }
const Mat3d& MovingCubeMap::covariance(std::uint32_t index) const { return impl_->covariances[index]; }
std::size_t MovingCubeMap::size() const { return impl_->live; }
const Eigen::AlignedBox3d& MovingCubeMap::cube() const { return impl_->cube; }
std::size_t MovingCubeMap::moves() const { return impl_->moves; }
const MovingCubeMapConfig& MovingCubeMap::config() const { return impl_->config; }

std::vector<Vec3d> MovingCubeMap::points() const {
  std::vector<Vec3d> out;
  out.reserve(impl_->live);
  for (std::size_t i = 0; i < impl_->points.size(); ++i)
    if (impl_->alive[i]) out.push_back(impl_->points[i]);
  return out;
}

std::size_t MovingCubeMap::bytes() const {
  const Impl& m = *impl_;
  const std::size_t slots = m.points.capacity();
  // per slot: point, covariance, alive flag, nanoflann's tree index (int) and index entry (uint32); per voxel a
  // hash node (key, value, next pointer) and a bucket pointer
  const std::size_t per_slot = sizeof(Vec3d) + sizeof(Mat3d) + 1 + sizeof(int) + sizeof(std::uint32_t);
  const std::size_t per_voxel = sizeof(std::uint64_t) + sizeof(std::uint32_t) + 2 * sizeof(void*) + sizeof(void*);
  return slots * per_slot + m.voxels.size() * per_voxel;
}

}  // namespace kf
