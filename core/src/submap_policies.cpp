#include "kf/core/submap_policies.hpp"

#include <Eigen/Eigenvalues>

// PCL is used here only (qhull-based hulls); its headers are slow to compile
#include <pcl/console/print.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/surface/concave_hull.h>
#include <pcl/surface/convex_hull.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <numeric>
#include <queue>
#include <stdexcept>
#include <utility>

namespace kf {

namespace {

// DLIO's pushSubmapIndices (src/dlio/odom.cc, OdomNode::pushSubmapIndices): dists[c] of each candidate c (an
// index into dists and ids), kth = the k-th smallest of them (the largest when there are fewer than k), and
// every candidate with dists[c] <= kth is pushed, ties and repeated candidates included. DLIO's max-heap of at most
// k elements gives that kth; k <= 0, undefined in DLIO (top() of an empty heap), pushes nothing here.
// include_ties = false instead pushes exactly min(k, n) candidates, nearest first, ties to the lower id.
void push_nearest(const std::vector<float>& dists, const std::vector<int>& ids, const std::vector<int>& candidates,
                  int k, bool include_ties, std::vector<int>* out) {
  if (k <= 0 || candidates.empty()) return;
  const auto dist = [&](int c) { return dists[static_cast<std::size_t>(c)]; };
  if (include_ties) {
    std::vector<float> d(candidates.size());
    for (std::size_t i = 0; i < candidates.size(); ++i) d[i] = dist(candidates[i]);
    const std::size_t kth = std::min(d.size(), static_cast<std::size_t>(k)) - 1;
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(kth), d.end());
    const float kth_dist = d[kth];
    for (int c : candidates)
      if (dist(c) <= kth_dist) out->push_back(ids[static_cast<std::size_t>(c)]);
    return;
  }
  std::vector<int> order = candidates;
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return dist(a) < dist(b) || (dist(a) == dist(b) && ids[static_cast<std::size_t>(a)] < ids[static_cast<std::size_t>(b)]);
  });
  const std::size_t count = std::min(order.size(), static_cast<std::size_t>(k));
  for (std::size_t i = 0; i < count; ++i) out->push_back(ids[static_cast<std::size_t>(order[i])]);
}

// keeps PCL's console and qhull's error stream (PCL hands qhull stderr) off the terminal while a hull is
// computed: PCL's verbosity is lowered to L_ALWAYS and file descriptor 2 points at /dev/null, both restored on
// exit. Process-wide state, so one lock serialises every hull computation.
class QuietStderr {
 public:
  QuietStderr() : lock_(mutex()), level_(pcl::console::getVerbosityLevel()) {
    pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
    std::fflush(stderr);
    const int null_fd = dev_null();
    saved_fd_ = null_fd >= 0 ? ::dup(STDERR_FILENO) : -1;
    if (saved_fd_ >= 0) ::dup2(null_fd, STDERR_FILENO);
  }
  ~QuietStderr() {
    std::fflush(stderr);
    if (saved_fd_ >= 0) {
      ::dup2(saved_fd_, STDERR_FILENO);
      ::close(saved_fd_);
    }
    pcl::console::setVerbosityLevel(level_);
  }
  QuietStderr(const QuietStderr&) = delete;
  QuietStderr& operator=(const QuietStderr&) = delete;

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  // opened once, kept open for the process
  static int dev_null() {
    static const int fd = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
    return fd;
  }
  std::lock_guard<std::mutex> lock_;
  pcl::console::VERBOSITY_LEVEL level_;
  int saved_fd_ = -1;
};

// DLIO's hull input: keyframe positions as float world coordinates, in keyframe order
pcl::PointCloud<pcl::PointXYZ>::Ptr float_cloud(const std::vector<Vec3d>& positions_world) {
  auto cloud = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  cloud->reserve(positions_world.size());
  for (const Vec3d& p : positions_world)
    cloud->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())));
  return cloud;
}

// setInputCloud, reconstruct, getHullPointIndices: the indices as PCL returns them (qhull order, not deduplicated).
// On a qhull failure PCL leaves the hull object's indices of its previous success.
template <class Hull>
std::vector<int> dlio_hull_indices(Hull& hull, const pcl::PointCloud<pcl::PointXYZ>::Ptr& cloud) {
  const QuietStderr quiet;
  hull.setInputCloud(cloud);
  pcl::PointCloud<pcl::PointXYZ> points;
  hull.reconstruct(points);
  pcl::PointIndices idx;
  hull.getHullPointIndices(idx);
  return std::vector<int>(idx.indices.begin(), idx.indices.end());
}

std::vector<int> sorted_unique(std::vector<int> v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  return v;
}

void check_hull_mode(const DlioSubmapConfig& config) {
  for (const char* name : kDlioHullModeNames)
    if (config.hull_mode == name) return;
  std::string allowed;
  for (const char* name : kDlioHullModeNames) allowed += (allowed.empty() ? "\"" : ", \"") + std::string(name) + "\"";
  throw std::invalid_argument("dlio_submap.hull_mode: '" + config.hull_mode + "' is not one of " + allowed);
}

// 2-D convex hull vertices (Andrew's monotone chain) of uv; points within a relative tolerance of an edge and
// duplicates (all but the lowest index) are not vertices; returns indices, ascending
std::vector<int> convex_hull_2d(const std::vector<Vec2d>& uv) {
  std::vector<int> order(uv.size());
  std::iota(order.begin(), order.end(), 0);
  const auto at = [&](int i) -> const Vec2d& { return uv[static_cast<std::size_t>(i)]; };
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    if (at(a).x() != at(b).x()) return at(a).x() < at(b).x();
    if (at(a).y() != at(b).y()) return at(a).y() < at(b).y();
    return a < b;
  });
  order.erase(std::unique(order.begin(), order.end(), [&](int a, int b) { return at(a) == at(b); }), order.end());
  if (order.size() < 3) return order;

  // collinearity tolerance: cross products below this (relative to the layout's extent squared) count as zero
  double extent = 0.0;
  for (int i : order) extent = std::max(extent, at(i).cwiseAbs().maxCoeff());
  const double eps = 1e-12 * extent * extent;
  const auto cross = [&](int o, int a, int b) {
    const Vec2d oa = at(a) - at(o), ob = at(b) - at(o);
    return oa.x() * ob.y() - oa.y() * ob.x();
  };

  // lower then upper chain, counter-clockwise, dropping non-left turns
  std::vector<int> hull(2 * order.size());
  std::size_t k = 0;
  for (int i : order) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], i) <= eps) --k;
    hull[k++] = i;
  }
  for (std::size_t j = order.size() - 1, lower = k + 1; j-- > 0;) {
    const int i = order[j];
    while (k >= lower && cross(hull[k - 2], hull[k - 1], i) <= eps) --k;
    hull[k++] = i;
  }
  hull.resize(k - 1);  // the last point repeats the first
  std::sort(hull.begin(), hull.end());
  return hull;
}

// hull vertex indices reported by a PCL hull, ascending and unique
template <class Hull>
std::vector<int> pcl_hull_indices(Hull& hull, const pcl::PointCloud<pcl::PointXYZ>::Ptr& cloud) {
  const QuietStderr quiet;
  hull.setInputCloud(cloud);
  pcl::PointCloud<pcl::PointXYZ> vertices;
  hull.reconstruct(vertices);
  pcl::PointIndices indices;
  hull.getHullPointIndices(indices);
  std::vector<int> out(indices.indices.begin(), indices.indices.end());
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// hulls

namespace {

// hull_mode "layout_aware": hulls in the layout's own affine dimension
KeyframeHulls layout_aware_hulls(const std::vector<Vec3d>& positions_world, const DlioSubmapConfig& config) {
  KeyframeHulls hulls;
  const std::size_t n = positions_world.size();
  if (n == 0) return hulls;

  // affine dimension of the layout from the position covariance (demeaned, so floats keep precision below)
  Vec3d centroid = Vec3d::Zero();
  for (const Vec3d& p : positions_world) centroid += p;
  centroid /= static_cast<double>(n);
  Mat3d cov = Mat3d::Zero();
  for (const Vec3d& p : positions_world) cov += (p - centroid) * (p - centroid).transpose();
  cov /= static_cast<double>(n);
  const Eigen::SelfAdjointEigenSolver<Mat3d> eig(cov);
  const Vec3d l = eig.eigenvalues();  // ascending
  const Mat3d E = eig.eigenvectors();
  constexpr double kCoincidentVar = 1e-18;  // all positions within ~1 nm of each other [m^2]
  if (!(l[2] > kCoincidentVar)) hulls.dimension = 0;
  else if (l[1] < config.flat_ratio * l[2]) hulls.dimension = 1;
  else if (l[0] < config.flat_ratio * l[2]) hulls.dimension = 2;
  else hulls.dimension = 3;

  const bool want_convex = static_cast<int>(n) >= config.min_keyframes_convex;
  const bool want_concave = static_cast<int>(n) >= config.min_keyframes_concave && config.concave_alpha_m > 0.0;

  if (hulls.dimension == 1 && want_convex) {
    // a line: the two extreme points along it (ties: lowest index)
    std::size_t lo = 0, hi = 0;
    double s_lo = 0.0, s_hi = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double s = E.col(2).dot(positions_world[i] - centroid);
      if (i == 0 || s < s_lo) lo = i, s_lo = s;
      if (i == 0 || s > s_hi) hi = i, s_hi = s;
    }
    hulls.convex = {static_cast<int>(std::min(lo, hi)), static_cast<int>(std::max(lo, hi))};
  } else if (hulls.dimension == 2 && (want_convex || want_concave)) {
    // a plane: coordinates along the two principal in-plane axes
    std::vector<Vec2d> uv(n);
    auto cloud = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    cloud->reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3d d = positions_world[i] - centroid;
      uv[i] = Vec2d(E.col(2).dot(d), E.col(1).dot(d));
      cloud->push_back(pcl::PointXYZ(static_cast<float>(uv[i].x()), static_cast<float>(uv[i].y()), 0.0f));
    }
    if (want_convex) hulls.convex = convex_hull_2d(uv);
    if (want_concave) {
      pcl::ConcaveHull<pcl::PointXYZ> concave;
      concave.setDimension(2);
      concave.setAlpha(config.concave_alpha_m);
      concave.setKeepInformation(true);
      hulls.concave = pcl_hull_indices(concave, cloud);
    }
  } else if (hulls.dimension == 3 && (want_convex || want_concave)) {
    auto cloud = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    cloud->reserve(n);
    for (const Vec3d& p : positions_world) {
      const Vec3d d = p - centroid;
      cloud->push_back(pcl::PointXYZ(static_cast<float>(d.x()), static_cast<float>(d.y()), static_cast<float>(d.z())));
    }
    if (want_convex) {
      pcl::ConvexHull<pcl::PointXYZ> convex;
      convex.setDimension(3);
      hulls.convex = pcl_hull_indices(convex, cloud);
    }
    if (want_concave) {
      pcl::ConcaveHull<pcl::PointXYZ> concave;
      concave.setDimension(3);
      concave.setAlpha(config.concave_alpha_m);
      concave.setKeepInformation(true);
      hulls.concave = pcl_hull_indices(concave, cloud);
    }
  }
  return hulls;
}

}  // namespace

KeyframeHulls keyframe_hulls(const std::vector<Vec3d>& positions_world, const DlioSubmapConfig& config) {
  check_hull_mode(config);
  if (config.hull_mode == "layout_aware") return layout_aware_hulls(positions_world, config);
  // dlio: fresh 3-D hull objects, as DLIO's constructor sets them up
  KeyframeHulls hulls;
  hulls.dimension = 3;
  const int n = static_cast<int>(positions_world.size());
  const auto cloud = float_cloud(positions_world);
  if (n >= config.min_keyframes_convex) {
    pcl::ConvexHull<pcl::PointXYZ> convex;
    convex.setDimension(3);
    hulls.convex = sorted_unique(dlio_hull_indices(convex, cloud));
  }
  if (n >= config.min_keyframes_concave) {
    pcl::ConcaveHull<pcl::PointXYZ> concave;
    concave.setDimension(3);
    concave.setAlpha(config.concave_alpha_m);
    concave.setKeepInformation(true);
    hulls.concave = sorted_unique(dlio_hull_indices(concave, cloud));
  }
  return hulls;
}

// ---------------------------------------------------------------------------------------------------------------
// submap baseline

// DLIO's hull members (src/dlio/odom.cc, OdomNode::OdomNode: convex_hull.setDimension(3),
// concave_hull.setDimension(3), concave_hull.setKeepInformation(true)) and its keyframe_convex / keyframe_concave
struct DlioSubmapPolicy::DlioHulls {
  pcl::ConvexHull<pcl::PointXYZ> convex_hull;
  pcl::ConcaveHull<pcl::PointXYZ> concave_hull;
  std::vector<int> keyframe_convex;   // keyframe indices, as PCL returned them
  std::vector<int> keyframe_concave;
  DlioHulls() {
    convex_hull.setDimension(3);
    concave_hull.setDimension(3);
    concave_hull.setKeepInformation(true);
  }
};

DlioSubmapPolicy::DlioSubmapPolicy(const DlioSubmapConfig& config)
    : config_(config), dlio_(std::make_unique<DlioHulls>()) {
  check_hull_mode(config_);
}
DlioSubmapPolicy::~DlioSubmapPolicy() = default;
DlioSubmapPolicy::DlioSubmapPolicy(DlioSubmapPolicy&&) noexcept = default;
DlioSubmapPolicy& DlioSubmapPolicy::operator=(DlioSubmapPolicy&&) noexcept = default;

std::vector<int> DlioSubmapPolicy::select(const Iso3d& T_world_sensor, const std::vector<KeyframeInfo>& keyframes) {
  hulls_ = KeyframeHulls{};
  std::vector<int> selected;
  const std::size_t n = keyframes.size();

  // distances from the scan position to every keyframe position, in float as DLIO's (Eigen::Vector3f positions,
  // std::vector<float> ds; OdomNode::buildSubmap)
  const Eigen::Vector3f p = T_world_sensor.translation().cast<float>();
  std::vector<Vec3d> positions(n);
  std::vector<float> ds(n);
  std::vector<int> ids(n), all(n);
  for (std::size_t i = 0; i < n; ++i) {
    positions[i] = keyframes[i].T_world_sensor.translation();
    const Eigen::Vector3f kp = positions[i].cast<float>();
    ds[i] = static_cast<float>(std::sqrt(std::pow(p[0] - kp[0], 2) + std::pow(p[1] - kp[1], 2) + std::pow(p[2] - kp[2], 2)));
    ids[i] = keyframes[i].id;
    all[i] = static_cast<int>(i);
  }
  if (n == 0) return selected;

  // k nearest
  push_nearest(ds, ids, all, config_.knn, config_.include_ties, &selected);

  // hull vertices (indices into keyframes)
  std::vector<int> convex, concave;
  if (config_.hull_mode == "dlio") {
    // DLIO's computeConvexHull / computeConcaveHull: recomputed from 4 / 5 keyframes on, else the previous lists
    const int count = static_cast<int>(n);
    if (count >= config_.min_keyframes_convex || count >= config_.min_keyframes_concave) {
      const auto cloud = float_cloud(positions);
      if (count >= config_.min_keyframes_convex)
        dlio_->keyframe_convex = dlio_hull_indices(dlio_->convex_hull, cloud);
      if (count >= config_.min_keyframes_concave) {
        dlio_->concave_hull.setAlpha(config_.concave_alpha_m);
        dlio_->keyframe_concave = dlio_hull_indices(dlio_->concave_hull, cloud);
      }
    }
    // DLIO's list only grows; vertices of a longer earlier list are ignored
    for (int c : dlio_->keyframe_convex)
      if (c >= 0 && c < count) convex.push_back(c);
    for (int c : dlio_->keyframe_concave)
      if (c >= 0 && c < count) concave.push_back(c);
    hulls_.dimension = 3;
  } else {
    const KeyframeHulls h = layout_aware_hulls(positions, config_);
    convex = h.convex, concave = h.concave, hulls_.dimension = h.dimension;
  }

  // k nearest on the convex hull, k nearest on the concave hull
  push_nearest(ds, ids, convex, config_.convex_knn, config_.include_ties, &selected);
  push_nearest(ds, ids, concave, config_.concave_knn, config_.include_ties, &selected);

  // hull members as keyframe ids for last_hulls()
  for (int c : convex) hulls_.convex.push_back(ids[static_cast<std::size_t>(c)]);
  for (int c : concave) hulls_.concave.push_back(ids[static_cast<std::size_t>(c)]);
  hulls_.convex = sorted_unique(std::move(hulls_.convex));
  hulls_.concave = sorted_unique(std::move(hulls_.concave));
  return sorted_unique(std::move(selected));
}

SubmapSelection DlioSubmapPolicy::select(const SubmapQuery& query, const KeyframeStore& store) {
  // dlio couples the concave-hull alpha to its keyframe distance threshold
  if (config_.couple_concave_alpha && query.keyframe_distance_m > 0.0)
    config_.concave_alpha_m = std::max(1e-3, query.keyframe_distance_m);
  SubmapSelection out;
  out.ids = select(query.T_world_sensor_latest, store.infos());
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// the paper's Alg. 2

SubmodularSubmapPolicy::SubmodularSubmapPolicy(const SubmodularSubmapConfig& config, const GicpConfig& gicp,
                                               bool steady)
    : config_(resolve_policy_defaults(config, steady)), gicp_(gicp), steady_(steady) {
  validate(config_);
}

bool SubmodularSubmapPolicy::keeps(const Iso3d& T_world_sensor, const KeyframeStore& store) const {
  // only with the rule on, after a generation, with no keyframe added since
  if (!(config_.keep_distance_m > 0.0) || last_store_size_ == 0 || store.size() != last_store_size_) return false;
  // the pose moved little since
  const double moved_m = (T_world_sensor.translation() - last_pose_.translation()).norm();
  const double turned_deg =
      Eigen::AngleAxisd(last_pose_.linear().transpose() * T_world_sensor.linear()).angle() * 180.0 / M_PI;
  return moved_m <= config_.keep_distance_m && turned_deg <= config_.keep_angle_deg;
}

SubmapSelection SubmodularSubmapPolicy::select(const SubmapQuery& query, const KeyframeStore& store) {
  SubmapSelection out;
  if (store.empty()) return out;
  // the keep rule: the previous submap, no generation
  if (keeps(query.T_world_sensor_predicted, store)) {
    out = last_;
    out.stop_reason = "kept";
    out.evaluations = out.evaluations_pruned = out.queries = 0;
    return out;
  }
  // Alg. 2, with the keyframes' bounds kept across scans
  const SubmapGeneration g = generate_submap(query.scan, query.T_world_sensor_predicted, store, config_, gicp_,
                                             query.scan_index, &cache_);
  out.ids = g.ids;
  out.stop_reason = to_string(g.stop_reason);
  out.candidates = g.candidates;
  out.evaluations = g.evaluations;
  out.evaluations_pruned = g.evaluations_pruned;
  out.lambda_min = g.lambda_min;
  out.queries = g.queries;
  // remembered for the keep rule
  last_ = out;
  last_pose_ = query.T_world_sensor_predicted;
  last_store_size_ = store.size();
  ++generations_;
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// the name table

SubmapPolicyRegistry& submap_policies() {
  using R = SubmapPolicyRegistry;
  static R table(
      "submap_policy",
      {R::of<DlioSubmapPolicy>("DLIO's submap: k nearest, k nearest convex-hull and k nearest concave-hull keyframes",
                               "dlio_submap", &SubmapPolicyConfigs::dlio),
       // Alg. 2 matches points as the alignment will, so it reads the GICP options too
       {SubmodularSubmapPolicy::kName,
        "the paper's Alg. 2: greedy keyframes maximising the alignment's information (lambda_min of H_tt)",
        options_of<SubmodularSubmapConfig>("submodular_submap"), [](const SubmapPolicyConfigs& c) {
          return std::make_unique<SubmodularSubmapPolicy>(c.submodular, c.gicp);
        }},
       // beyond the paper: the same greedy on a fixed-size sample, keeping its last submap unless clearly beaten
       {SubmodularSubmapPolicy::kSteadyName,
        "Alg. 2 with a 300-point sample and the steady rule (beyond the paper: keeps its last submap unless the "
        "greedy's is 10 % better)",
        options_of<SubmodularSubmapConfig>("submodular_submap"), [](const SubmapPolicyConfigs& c) {
          return std::make_unique<SubmodularSubmapPolicy>(c.submodular, c.gicp, true);
        }},
       R::of<MovingCubeSubmapPolicy>("no keyframes: FAST-LIO2's incremental voxel map in a moving cube, with our GICP",
                                     "moving_cube_map", &SubmapPolicyConfigs::moving_cube)});
  return table;
}

const std::vector<std::string>& submap_policy_names() { return submap_policies().names(); }

std::unique_ptr<SubmapPolicy> make_submap_policy(const std::string& name, const SubmapPolicyConfigs& configs,
                                                 const std::string& key) {
  return submap_policies().at(name, key).make(configs);
}

}  // namespace kf
