#include "kf/core/submap_policies.hpp"

#include <Eigen/Eigenvalues>

// PCL is used here only (qhull-based hulls); its headers are slow to compile
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/surface/concave_hull.h>
#include <pcl/surface/convex_hull.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <utility>

namespace kf {

namespace {

// the k candidates nearest by distance (ties: lower id first; include_ties also keeps every candidate at the
// k-th distance, as DLIO's pushSubmapIndices does); candidates are indices into dists and ids
void push_nearest(const std::vector<double>& dists, const std::vector<int>& ids, const std::vector<int>& candidates,
                  int k, bool include_ties, std::vector<int>* out) {
  if (k <= 0 || candidates.empty()) return;
  std::vector<int> order = candidates;
  const auto closer = [&](int a, int b) {
    const double da = dists[static_cast<std::size_t>(a)], db = dists[static_cast<std::size_t>(b)];
    return da < db || (da == db && ids[static_cast<std::size_t>(a)] < ids[static_cast<std::size_t>(b)]);
  };
  std::sort(order.begin(), order.end(), closer);
  std::size_t count = std::min(order.size(), static_cast<std::size_t>(k));
  if (include_ties) {
    const double kth = dists[static_cast<std::size_t>(order[count - 1])];
    while (count < order.size() && dists[static_cast<std::size_t>(order[count])] <= kth) ++count;
  }
  for (std::size_t i = 0; i < count; ++i) out->push_back(ids[static_cast<std::size_t>(order[i])]);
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

KeyframeHulls keyframe_hulls(const std::vector<Vec3d>& positions_world, const DlioSubmapConfig& config) {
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

// ---------------------------------------------------------------------------------------------------------------
// submap baseline

std::vector<int> DlioSubmapPolicy::select(const Iso3d& T_world_sensor, const std::vector<KeyframeInfo>& keyframes) {
  hulls_ = KeyframeHulls{};
  std::vector<int> selected;
  if (keyframes.empty()) return selected;

  // distances from the scan position to every keyframe position
  const std::size_t n = keyframes.size();
  std::vector<Vec3d> positions(n);
  std::vector<double> dists(n);
  std::vector<int> ids(n), all(n);
  for (std::size_t i = 0; i < n; ++i) {
    positions[i] = keyframes[i].T_world_sensor.translation();
    dists[i] = (positions[i] - T_world_sensor.translation()).norm();
    ids[i] = keyframes[i].id;
    all[i] = static_cast<int>(i);
  }

  // k nearest, k nearest on the convex hull, k nearest on the concave hull
  push_nearest(dists, ids, all, config_.knn, config_.include_ties, &selected);
  hulls_ = keyframe_hulls(positions, config_);
  push_nearest(dists, ids, hulls_.convex, config_.convex_knn, config_.include_ties, &selected);
  push_nearest(dists, ids, hulls_.concave, config_.concave_knn, config_.include_ties, &selected);

  // hull members as keyframe ids for last_hulls()
  for (int& i : hulls_.convex) i = ids[static_cast<std::size_t>(i)];
  for (int& i : hulls_.concave) i = ids[static_cast<std::size_t>(i)];
  std::sort(hulls_.convex.begin(), hulls_.convex.end());
  std::sort(hulls_.concave.begin(), hulls_.concave.end());

  std::sort(selected.begin(), selected.end());
  selected.erase(std::unique(selected.begin(), selected.end()), selected.end());
  return selected;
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

SubmodularSubmapPolicy::SubmodularSubmapPolicy(const SubmodularSubmapConfig& config, const GicpConfig& gicp)
    : config_(config), gicp_(gicp) {
  validate(config_);
}

SubmapSelection SubmodularSubmapPolicy::select(const SubmapQuery& query, const KeyframeStore& store) {
  SubmapSelection out;
  if (store.empty()) return out;
  const SubmapGeneration g =
      generate_submap(query.scan, query.T_world_sensor_predicted, store, config_, gicp_, query.scan_index);
  out.ids = g.ids;
  out.stop_reason = to_string(g.stop_reason);
  out.candidates = g.candidates;
  out.evaluations = g.evaluations;
  out.evaluations_pruned = g.evaluations_pruned;
  out.lambda_min = g.lambda_min;
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// the name table

const std::vector<std::string>& submap_policy_names() {
  static const std::vector<std::string> names = {"dlio", "submodular"};
  return names;
}

std::unique_ptr<SubmapPolicy> make_submap_policy(const std::string& name, const SubmapPolicyConfigs& configs,
                                                 const std::string& key) {
  if (name == "dlio") return std::make_unique<DlioSubmapPolicy>(configs.dlio);
  if (name == "submodular") return std::make_unique<SubmodularSubmapPolicy>(configs.submodular, configs.gicp);
  std::string allowed;
  for (const std::string& n : submap_policy_names()) allowed += (allowed.empty() ? "\"" : ", \"") + n + "\"";
  throw std::invalid_argument(key + ": '" + name + "' is not one of " + allowed);
}

}  // namespace kf
