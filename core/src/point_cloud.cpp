#include "kf/core/point_cloud.hpp"

#include "parallel_blocks.hpp"

#include <Eigen/Eigenvalues>
#include <nanoflann.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

namespace kf {

PointCloud transform_cloud(const PointCloud& cloud_a, const Iso3d& T_b_a) {
  PointCloud cloud_b;
  const Mat3d R = T_b_a.linear();
  cloud_b.points.reserve(cloud_a.points.size());
  for (const Vec3d& p : cloud_a.points) cloud_b.points.push_back(T_b_a * p);
  cloud_b.covariances.reserve(cloud_a.covariances.size());
  for (const Mat3d& C : cloud_a.covariances) cloud_b.covariances.push_back(R * C * R.transpose());
  return cloud_b;
}

// ---------------------------------------------------------------------------------------------------------------
// kd-tree

namespace {

// nanoflann dataset adaptor over a contiguous buffer of Vec3d
struct PointBuffer {
  const Vec3d* data = nullptr;
  std::size_t n = 0;
  std::size_t kdtree_get_point_count() const { return n; }
  double kdtree_get_pt(std::size_t i, std::size_t dim) const { return data[i][static_cast<Eigen::Index>(dim)]; }
  template <class BBox> bool kdtree_get_bbox(BBox&) const { return false; }
};

using NanoTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointBuffer>,
                                                     PointBuffer, 3, std::uint32_t>;

}  // namespace

struct KdTree::Impl {
  PointBuffer buffer;
  NanoTree index;  // holds a reference to buffer: Impl lives on the heap and never moves
  explicit Impl(const std::vector<Vec3d>& points)
      : buffer{points.data(), points.size()}, index(3, buffer, nanoflann::KDTreeSingleIndexAdaptorParams(10)) {}
};

KdTree::KdTree() = default;
KdTree::KdTree(const std::vector<Vec3d>& points) : impl_(std::make_unique<Impl>(points)) {}
KdTree::~KdTree() = default;
KdTree::KdTree(KdTree&&) noexcept = default;
KdTree& KdTree::operator=(KdTree&&) noexcept = default;

std::size_t KdTree::size() const { return impl_ ? impl_->buffer.n : 0; }

std::size_t KdTree::knn(const Vec3d& query, std::size_t k, std::uint32_t* indices, double* sq_dists) const {
  if (!impl_ || impl_->buffer.n == 0 || k == 0) return 0;
  return impl_->index.knnSearch(query.data(), k, indices, sq_dists);
}

bool KdTree::nearest(const Vec3d& query, double max_sq_dist, std::uint32_t* index, double* sq_dist) const {
  if (!impl_ || impl_->buffer.n == 0) return false;
  // a one-element result set whose initial worst distance is the radius prunes the search early
  nanoflann::KNNResultSet<double, std::uint32_t> result(1);
  std::uint32_t idx = 0;
  double d2 = 0.0;
  result.init(&idx, &d2);
  d2 = max_sq_dist;
  impl_->index.findNeighbors(result, query.data(), nanoflann::SearchParams());
  if (result.size() == 0) return false;
  *index = idx;
  *sq_dist = d2;
  return true;
}

std::size_t KdTree::knn_within(const Vec3d& query, std::size_t k, double max_sq_dist, std::uint32_t* indices,
                               double* sq_dists) const {
  if (!impl_ || impl_->buffer.n == 0 || k == 0) return 0;
  // as nearest(): the initial worst distance is the radius
  nanoflann::KNNResultSet<double, std::uint32_t> result(k);
  result.init(indices, sq_dists);
  sq_dists[k - 1] = max_sq_dist;
  impl_->index.findNeighbors(result, query.data(), nanoflann::SearchParams());
  return result.size();
}

namespace {

// squared distance summed as nanoflann's L2_Simple_Adaptor does (x, y, z in order), so range tests agree bitwise
double sq_dist_as_tree(const Vec3d& a, const Vec3d& b) {
  double r = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double d = a[i] - b[i];
    r += d * d;
  }
  return r;
}

}  // namespace

bool nearest_memo(const KdTree& tree, const std::vector<Vec3d>& points, const Vec3d& query, double max_sq_dist,
                  double search_radius_m, NearestMemo& memo, std::uint32_t* index, double* sq_dist,
                  bool* searched) {
  constexpr double kSlack = 1e-9;  // [m] margin for the rounding of the distances
  if (searched) *searched = false;
  if (memo.valid) {
    const double delta = (query - memo.query).norm();
    if (memo.index == NearestMemo::kNone) {
      // nothing was within the radius: nothing is within radius - delta now
      if (memo.d1_m - delta > std::sqrt(max_sq_dist) + kSlack) return false;
    } else if (memo.d1_m + 2.0 * delta + kSlack < memo.d2_m) {
      // the nearest moved by at most delta closer or farther, every other point stays farther: same unique nearest
      const double d2 = sq_dist_as_tree(query, points[memo.index]);
      if (!(d2 < max_sq_dist)) return false;
      *index = memo.index;
      *sq_dist = d2;
      return true;
    }
  }
  // a fresh search for the two nearest within the radius
  if (searched) *searched = true;
  std::array<std::uint32_t, 2> idx{};
  std::array<double, 2> d2{};
  const double radius = std::max(search_radius_m, std::sqrt(max_sq_dist));
  const std::size_t found = tree.knn_within(query, 2, radius * radius, idx.data(), d2.data());
  memo.valid = true;
  memo.query = query;
  memo.index = found > 0 ? idx[0] : NearestMemo::kNone;
  memo.d1_m = found > 0 ? std::sqrt(d2[0]) : radius;
  memo.d2_m = found > 1 ? std::sqrt(d2[1]) : radius;
  if (found == 0 || !(d2[0] < max_sq_dist)) return false;
  *index = idx[0];
  *sq_dist = d2[0];
  return true;
}

// ---------------------------------------------------------------------------------------------------------------
// filtering and downsampling

std::vector<Vec3d> filter_points(const std::vector<Vec3d>& points_sensor, const PreprocessConfig& config,
                                 PreprocessStats* stats) {
  PreprocessStats local;
  std::vector<Vec3d> kept;
  kept.reserve(points_sensor.size());
  const double min_sq = config.min_range_m * config.min_range_m;
  const double max_sq = config.max_range_m > 0.0 ? config.max_range_m * config.max_range_m : 0.0;
  for (const Vec3d& p : points_sensor) {
    // invalid coordinates
    if (!p.allFinite()) {
      ++local.non_finite;
      continue;
    }
    // range gate around the sensor origin
    const double r2 = p.squaredNorm();
    if (r2 < min_sq || (max_sq > 0.0 && r2 > max_sq)) {
      ++local.out_of_range;
      continue;
    }
    // the vehicle's own footprint
    if (config.crop_footprint && (p.array() >= config.footprint_min_m.array()).all() &&
        (p.array() <= config.footprint_max_m.array()).all()) {
      ++local.in_footprint;
      continue;
    }
    kept.push_back(p);
  }
  if (stats) {
    stats->input_points += points_sensor.size();
    stats->non_finite += local.non_finite;
    stats->out_of_range += local.out_of_range;
    stats->in_footprint += local.in_footprint;
  }
  return kept;
}

std::vector<Vec3d> voxel_downsample(const std::vector<Vec3d>& points, double voxel_size_m,
                                    PreprocessStats* stats) {
  if (!(voxel_size_m > 0.0)) return points;
  // pack floor(p / voxel) into 21 bits per axis (x high, z low) so integer order is (x, y, z) order
  constexpr std::int64_t kBias = std::int64_t{1} << 20;
  const double inv = 1.0 / voxel_size_m;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed;
  keyed.reserve(points.size());
  std::size_t dropped = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Vec3d& p = points[i];
    std::array<std::uint64_t, 3> k{};
    bool ok = p.allFinite();
    for (int a = 0; a < 3 && ok; ++a) {
      const double c = std::floor(p[a] * inv);
      ok = c >= -static_cast<double>(kBias) && c < static_cast<double>(kBias);
      if (ok) k[static_cast<std::size_t>(a)] = static_cast<std::uint64_t>(static_cast<std::int64_t>(c) + kBias);
    }
    if (!ok) {
      ++dropped;
      continue;
    }
    keyed.emplace_back((k[0] << 42) | (k[1] << 21) | k[2], static_cast<std::uint32_t>(i));
  }
  // one sum per voxel, added in input order (an open-addressing table from key to voxel, grown at half load)
  std::size_t bits = 12;
  constexpr std::uint32_t kEmpty = 0xffffffffu;
  std::vector<std::uint64_t> table_key(std::size_t{1} << bits);
  std::vector<std::uint32_t> table_voxel(std::size_t{1} << bits, kEmpty);
  std::vector<std::pair<std::uint64_t, std::uint32_t>> voxels;  // (key, voxel) in order of first point
  std::vector<Vec3d> sums;
  std::vector<std::uint32_t> counts;
  const auto find = [&](std::uint64_t key) {
    const std::size_t mask = table_key.size() - 1;
    std::size_t h = static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ULL) >> (64 - bits));
    while (table_voxel[h] != kEmpty && table_key[h] != key) h = (h + 1) & mask;
    return h;
  };
  for (const auto& [key, i] : keyed) {
    std::size_t h = find(key);
    if (table_voxel[h] == kEmpty) {
      table_key[h] = key;
      table_voxel[h] = static_cast<std::uint32_t>(sums.size());
      voxels.emplace_back(key, static_cast<std::uint32_t>(sums.size()));
      sums.push_back(Vec3d::Zero());
      counts.push_back(0);
      if (2 * sums.size() > table_key.size()) {
        // regrow: reinsert every voxel
        ++bits;
        table_key.assign(std::size_t{1} << bits, 0);
        table_voxel.assign(std::size_t{1} << bits, kEmpty);
        for (const auto& [k, v] : voxels) {
          const std::size_t g = find(k);
          table_key[g] = k;
          table_voxel[g] = v;
        }
        h = find(key);
      }
    }
    const std::uint32_t v = table_voxel[h];
    sums[v] += points[i];
    ++counts[v];
  }
  // centroids in key order (keys are unique, so the order is total)
  std::sort(voxels.begin(), voxels.end());
  std::vector<Vec3d> out;
  out.reserve(voxels.size());
  for (const auto& [key, v] : voxels) out.push_back(sums[v] / static_cast<double>(counts[v]));
  if (stats) stats->out_of_voxel_grid += dropped;
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// covariances

namespace {

// partial sums for the density statistic
struct DensitySum {
  double sq_dist = 0.0;
  double k_sq_dist = 0.0;
  std::size_t count = 0;
  std::size_t degenerate = 0;
  std::size_t nonplanar = 0;
  DensitySum& operator+=(const DensitySum& o) {
    sq_dist += o.sq_dist;
    k_sq_dist += o.k_sq_dist;
    count += o.count;
    degenerate += o.degenerate;
    nonplanar += o.nonplanar;
    return *this;
  }
};

constexpr std::size_t kCovarianceBlock = 256;  // points per block (fixed: results do not depend on threads)
constexpr std::size_t kMaxNeighbors = 256;

}  // namespace

void estimate_covariances(PointCloud& cloud, const KdTree& tree, const PreprocessConfig& config,
                          PreprocessStats* stats) {
  const std::size_t n = cloud.points.size();
  cloud.covariances.assign(n, Mat3d::Identity());
  const std::size_t k = std::clamp<std::size_t>(static_cast<std::size_t>(std::max(config.num_neighbors, 1)), 1,
                                                kMaxNeighbors);

  const DensitySum total = detail::reduce_blocks<DensitySum>(
      n, kCovarianceBlock, config.num_threads, [&](std::size_t i, DensitySum& acc) {
        std::array<std::uint32_t, kMaxNeighbors> idx;  // uninitialised: only the found entries are read
        std::array<double, kMaxNeighbors> d2;
        const std::size_t found = tree.knn(cloud.points[i], k, idx.data(), d2.data());
        // density: squared distance to the nearest other point (the first hit is the point itself)
        if (found >= 2) {
          acc.sq_dist += d2[1];
          // dlio's density: the k - 1 other neighbours, normalised by (k - 1)(k + 2) / 2
          double sum = 0.0;
          for (std::size_t j = 1; j < found; ++j) sum += d2[j];
          acc.k_sq_dist += sum / (0.5 * static_cast<double>((found - 1) * (found + 2)));
          ++acc.count;
        }
        // too few neighbours for a plane: keep the identity
        if (found < 3) {
          ++acc.degenerate;
          return;
        }
        // sample mean and covariance of the neighbourhood (the lower triangle: all the solver reads)
        Vec3d mean = Vec3d::Zero();
        for (std::size_t j = 0; j < found; ++j) mean += cloud.points[idx[j]];
        mean /= static_cast<double>(found);
        double c00 = 0, c10 = 0, c20 = 0, c11 = 0, c21 = 0, c22 = 0;
        for (std::size_t j = 0; j < found; ++j) {
          const Vec3d d = cloud.points[idx[j]] - mean;
          c00 += d.x() * d.x();
          c10 += d.y() * d.x();
          c20 += d.z() * d.x();
          c11 += d.y() * d.y();
          c21 += d.z() * d.y();
          c22 += d.z() * d.z();
        }
        const double inv_found = 1.0 / static_cast<double>(found);
        Mat3d C;
        C << c00, c10, c20, c10, c11, c21, c20, c21, c22;
        C *= inv_found;
        // plane regularisation: eigenvalues (eps, 1, 1) with eps along the normal n, i.e. I - (1 - eps) n n^T;
        // the closed-form 3x3 solver (a third of the iterative one's time; only the normal's direction is kept)
        Eigen::SelfAdjointEigenSolver<Mat3d> eig;
        eig.computeDirect(C);
        if (eig.info() != Eigen::Success) {
          ++acc.degenerate;
          return;
        }
        // not a plane (PreprocessConfig::max_plane_ratio): keep the identity
        if (config.max_plane_ratio > 0.0 && eig.eigenvalues()(0) > config.max_plane_ratio * eig.eigenvalues()(1)) {
          ++acc.nonplanar;
          return;
        }
        const Vec3d normal = eig.eigenvectors().col(0);  // columns sorted by increasing eigenvalue
        cloud.covariances[i] = Mat3d::Identity() - (1.0 - config.plane_epsilon) * normal * normal.transpose();
      });

  if (stats) {
    stats->degenerate_covariances = total.degenerate;
    stats->nonplanar_covariances = total.nonplanar;
    stats->mean_nn_sq_dist_m2 = total.count > 0 ? total.sq_dist / static_cast<double>(total.count) : 0.0;
    stats->density_m2 = total.count > 0 ? total.k_sq_dist / static_cast<double>(total.count) : 0.0;
    stats->output_points = n;
  }
}

PreparedCloud prepare_cloud(std::vector<Vec3d> points, const PreprocessConfig& config) {
  PreparedCloud out;
  out.stats.input_points = points.size();
  out.cloud.points = std::move(points);
  out.tree = KdTree(out.cloud.points);
  estimate_covariances(out.cloud, out.tree, config, &out.stats);
  return out;
}

PreparedCloud preprocess(const std::vector<Vec3d>& points_sensor, const PreprocessConfig& config) {
  PreprocessStats stats;
  // drop invalid points and the footprint, then downsample
  std::vector<Vec3d> kept = filter_points(points_sensor, config, &stats);
  kept = voxel_downsample(kept, config.voxel_size_m, &stats);
  // one kd-tree for the cloud, then covariances from it
  PreparedCloud out;
  out.cloud.points = std::move(kept);
  out.tree = KdTree(out.cloud.points);
  estimate_covariances(out.cloud, out.tree, config, &stats);
  out.stats = stats;
  return out;
}

}  // namespace kf
