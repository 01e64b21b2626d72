#include "kf/core/metrics.hpp"

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <array>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <ostream>

namespace kf {

namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

// rotation angle of R in [0, pi] [rad]
double rotation_angle(const Mat3d& R) { return Eigen::AngleAxisd(R).angle(); }

// associated pose pairs, in estimate order
struct MatchedPoses {
  std::vector<Iso3d> estimate;
  std::vector<Iso3d> ground_truth;
};

MatchedPoses match(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& ground_truth,
                   TimeNs max_dt_ns) {
  MatchedPoses out;
  const PoseAssociation pairs = associate_by_time(estimate, ground_truth, max_dt_ns);
  out.estimate.reserve(pairs.size());
  out.ground_truth.reserve(pairs.size());
  for (const auto& [i_est, i_gt] : pairs) {
    out.estimate.push_back(estimate[i_est].T);
    out.ground_truth.push_back(ground_truth[i_gt].T);
  }
  return out;
}

// voxel key floor(p / size) per axis; false for non-finite points or keys beyond +-2^52
bool voxel_key(const Vec3d& p, double inv_size, std::array<std::int64_t, 3>* key) {
  constexpr double kLimit = 4503599627370496.0;  // 2^52
  for (int a = 0; a < 3; ++a) {
    const double v = std::floor(p[a] * inv_size);
    if (!std::isfinite(v) || std::abs(v) > kLimit) return false;
    (*key)[static_cast<std::size_t>(a)] = static_cast<std::int64_t>(v);
  }
  return true;
}

// writes to a temporary name and renames it when complete
template <class Writer>
bool write_file(const std::string& path, const std::vector<StampedPose>& poses, Writer writer,
                std::string* error) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) {
      if (error) *error = "cannot open '" + tmp + "' for writing (trajectory file '" + path + "')";
      return false;
    }
    writer(out, poses);
    // closed here, not by the destructor: a failed close (a quota, NFS) sets failbit and is an error
    out.close();
    if (out.fail()) {
      if (error) *error = "write or close of '" + tmp + "' failed (trajectory file '" + path + "')";
      std::remove(tmp.c_str());
      return false;
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    if (error) *error = "cannot rename '" + tmp + "' to '" + path + "'";
    std::remove(tmp.c_str());
    return false;
  }
  return true;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// association

PoseAssociation associate_by_time(const std::vector<StampedPose>& estimate,
                                  const std::vector<StampedPose>& ground_truth, TimeNs max_dt_ns) {
  PoseAssociation pairs;
  std::vector<bool> used(ground_truth.size(), false);
  const auto by_time = [](const StampedPose& p, TimeNs t) { return p.t < t; };
  for (std::size_t i = 0; i < estimate.size(); ++i) {
    const TimeNs t = estimate[i].t;
    // the two ground-truth poses around t; the earlier one wins a tie
    const auto hi = std::lower_bound(ground_truth.begin(), ground_truth.end(), t, by_time);
    std::size_t best = ground_truth.size();
    TimeNs best_dt = 0;
    if (hi != ground_truth.begin()) {
      best = static_cast<std::size_t>(hi - ground_truth.begin()) - 1;
      best_dt = t - ground_truth[best].t;
    }
    if (hi != ground_truth.end() && (best == ground_truth.size() || hi->t - t < best_dt)) {
      best = static_cast<std::size_t>(hi - ground_truth.begin());
      best_dt = hi->t - t;
    }
    if (best == ground_truth.size() || best_dt > max_dt_ns || used[best]) continue;
    used[best] = true;
    pairs.emplace_back(i, best);
  }
  return pairs;
}

// ---------------------------------------------------------------------------------------------------------------
// absolute trajectory error

Iso3d align_rigid(const std::vector<Vec3d>& src, const std::vector<Vec3d>& dst) {
  Iso3d T = Iso3d::Identity();
  const std::size_t n = std::min(src.size(), dst.size());
  if (n == 0) return T;
  Eigen::Matrix3Xd A(3, static_cast<Eigen::Index>(n)), B(3, static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    A.col(static_cast<Eigen::Index>(i)) = src[i];
    B.col(static_cast<Eigen::Index>(i)) = dst[i];
  }
  T.matrix() = Eigen::umeyama(A, B, /*with_scaling=*/false);
  return T;
}

Iso3d align_position_yaw(const std::vector<Vec3d>& src, const std::vector<Vec3d>& dst) {
  Iso3d T = Iso3d::Identity();
  const std::size_t n = std::min(src.size(), dst.size());
  if (n == 0) return T;
  // centroids
  Vec3d c_src = Vec3d::Zero(), c_dst = Vec3d::Zero();
  for (std::size_t i = 0; i < n; ++i) c_src += src[i], c_dst += dst[i];
  c_src /= static_cast<double>(n);
  c_dst /= static_cast<double>(n);
  // yaw maximising sum dst_xy . Rz src_xy of the centred points: atan2(sum cross, sum dot)
  double s_cross = 0.0, s_dot = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3d a = src[i] - c_src, b = dst[i] - c_dst;
    s_cross += a.x() * b.y() - a.y() * b.x();
    s_dot += a.x() * b.x() + a.y() * b.y();
  }
  const double yaw = (s_cross == 0.0 && s_dot == 0.0) ? 0.0 : std::atan2(s_cross, s_dot);
  T.linear() = Eigen::AngleAxisd(yaw, Vec3d::UnitZ()).toRotationMatrix();
  T.translation() = c_dst - T.linear() * c_src;
  return T;
}

AteResult absolute_trajectory_error(const std::vector<StampedPose>& estimate,
                                    const std::vector<StampedPose>& ground_truth, const AteConfig& config,
                                    std::vector<PoseErrorSample>* samples) {
  AteResult result;
  const PoseAssociation pairs = associate_by_time(estimate, ground_truth, config.max_dt_ns);
  const MatchedPoses m = match(estimate, ground_truth, config.max_dt_ns);
  const std::size_t n = m.estimate.size();
  result.num_matched = n;
  if (samples) samples->clear();
  if (n == 0) return result;

  // alignment of the estimate's positions onto the ground truth (none, position + yaw, or SE(3))
  if (config.alignment != AteAlignment::kNone) {
    std::vector<Vec3d> p_est(n), p_gt(n);
    for (std::size_t i = 0; i < n; ++i) {
      p_est[i] = m.estimate[i].translation();
      p_gt[i] = m.ground_truth[i].translation();
    }
    result.T_gt_est = config.alignment == AteAlignment::kSE3 ? align_rigid(p_est, p_gt)
                                                             : align_position_yaw(p_est, p_gt);
  }

  // position, rotation and tilt errors of the aligned estimate
  std::vector<double> errors(n);
  double sum_sq = 0.0, sum = 0.0, sum_sq_rot = 0.0, sum_sq_tilt = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Iso3d T_gt_sensor_est = result.T_gt_est * m.estimate[i];
    errors[i] = (m.ground_truth[i].translation() - T_gt_sensor_est.translation()).norm();
    sum_sq += errors[i] * errors[i];
    sum += errors[i];
    const double angle = rotation_angle(m.ground_truth[i].linear().transpose() * T_gt_sensor_est.linear());
    sum_sq_rot += angle * angle;
    // tilt: world "up" seen from the estimated body against the true one
    const Vec3d up_est = T_gt_sensor_est.linear().transpose() * Vec3d::UnitZ();
    const Vec3d up_gt = m.ground_truth[i].linear().transpose() * Vec3d::UnitZ();
    const double tilt = std::atan2(up_est.cross(up_gt).norm(), up_est.dot(up_gt)) * kRadToDeg;
    sum_sq_tilt += tilt * tilt;
    result.tilt_max_deg = std::max(result.tilt_max_deg, tilt);
    if (samples) samples->push_back(PoseErrorSample{estimate[pairs[i].first].t, errors[i], tilt});
  }
  const double dn = static_cast<double>(n);
  result.tilt_rmse_deg = std::sqrt(sum_sq_tilt / dn);
  result.rmse_m = std::sqrt(sum_sq / dn);
  result.mean_m = sum / dn;
  result.max_m = *std::max_element(errors.begin(), errors.end());
  result.median_m = percentile(std::move(errors), 0.5);
  result.rotation_rmse_deg = std::sqrt(sum_sq_rot / dn) * kRadToDeg;
  return result;
}

// ---------------------------------------------------------------------------------------------------------------
// errors along a degenerate direction

namespace {

// per matched pose (in estimate order): its estimate index and the origin-aligned error split by the axis field
// (a null field: along 0, cross = |error|)
std::vector<std::pair<std::size_t, AxisErrorSample>> axis_samples(const std::vector<StampedPose>& estimate,
                                                                  const std::vector<StampedPose>& ground_truth,
                                                                  const AxisField* axis_at) {
  std::vector<std::pair<std::size_t, AxisErrorSample>> out;
  const PoseAssociation pairs = associate_by_time(estimate, ground_truth);
  if (pairs.empty()) return out;
  // the first matched poses coincide
  const Iso3d T_gt_est = ground_truth[pairs.front().second].T * estimate[pairs.front().first].T.inverse();
  double distance = 0.0;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const auto [i_est, i_gt] = pairs[k];
    const Vec3d p_gt = ground_truth[i_gt].T.translation();
    if (k > 0) distance += (p_gt - ground_truth[pairs[k - 1].second].T.translation()).norm();
    AxisErrorSample s;
    s.t = estimate[i_est].t;
    s.distance_m = distance;
    s.error_m = p_gt - T_gt_est * estimate[i_est].T.translation();
    const Vec3d axis = axis_at != nullptr ? Vec3d((*axis_at)(p_gt).normalized()) : Vec3d::Zero();
    s.along_m = s.error_m.dot(axis);
    s.cross_m = (s.error_m - s.along_m * axis).norm();
    out.push_back({i_est, s});
  }
  return out;
}

}  // namespace

AxisErrorResult axis_errors(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& ground_truth,
                            const AxisField& axis_at, std::vector<AxisErrorSample>* samples) {
  AxisErrorResult r;
  const auto matched = axis_samples(estimate, ground_truth, &axis_at);
  if (samples != nullptr) samples->clear();
  if (matched.empty()) return r;
  double sum_sq_along = 0.0, sum_sq_cross = 0.0;
  for (const auto& [i_est, s] : matched) {
    r.along_max_m = std::max(r.along_max_m, std::abs(s.along_m));
    r.cross_max_m = std::max(r.cross_max_m, s.cross_m);
    sum_sq_along += s.along_m * s.along_m;
    sum_sq_cross += s.cross_m * s.cross_m;
    if (samples != nullptr) samples->push_back(s);
  }
  const AxisErrorSample& last = matched.back().second;
  const double n = static_cast<double>(matched.size());
  r.num_matched = matched.size();
  r.distance_m = last.distance_m;
  r.along_final_m = std::abs(last.along_m);
  r.cross_final_m = last.cross_m;
  r.along_rms_m = std::sqrt(sum_sq_along / n);
  r.cross_rms_m = std::sqrt(sum_sq_cross / n);
  if (r.distance_m > 0.0) {
    r.along_drift_percent = 100.0 * r.along_final_m / r.distance_m;
    r.cross_drift_percent = 100.0 * r.cross_final_m / r.distance_m;
  }
  return r;
}

DegenerateStretchResult degenerate_stretches(const std::vector<StampedPose>& estimate,
                                             const std::vector<StampedPose>& ground_truth,
                                             const std::vector<bool>& flagged, const AxisField* axis_at) {
  DegenerateStretchResult r;
  const auto matched = axis_samples(estimate, ground_truth, axis_at);
  const auto is_flagged = [&](std::size_t k) {
    const std::size_t i = matched[k].first;
    return i < flagged.size() && flagged[i];
  };
  for (std::size_t k = 0; k < matched.size();) {
    if (!is_flagged(k)) {
      ++k;
      continue;
    }
    // a stretch: from the pose before its first flagged one to its last flagged one
    const std::size_t begin = k > 0 ? k - 1 : k;
    std::size_t end = k;
    while (end + 1 < matched.size() && is_flagged(end + 1)) ++end;
    const AxisErrorSample &a = matched[begin].second, &b = matched[end].second;
    const double growth = (b.error_m - a.error_m).norm();
    ++r.stretches;
    r.poses += static_cast<int>(end - k + 1);
    r.time_s += to_sec(b.t - a.t);
    r.distance_m += b.distance_m - a.distance_m;
    r.error_growth_m += growth;
    r.max_error_growth_m = std::max(r.max_error_growth_m, growth);
    r.along_growth_m += std::abs(b.along_m - a.along_m);
    k = end + 1;
  }
  return r;
}

// ---------------------------------------------------------------------------------------------------------------
// relative pose error

RpeResult relative_pose_error(const std::vector<StampedPose>& estimate,
                              const std::vector<StampedPose>& ground_truth, const RpeConfig& config) {
  RpeResult result;
  const MatchedPoses m = match(estimate, ground_truth, config.max_dt_ns);
  const std::size_t n = m.estimate.size();

  // distance travelled along the ground truth [m]
  std::vector<double> dist(n, 0.0);
  for (std::size_t i = 1; i < n; ++i)
    dist[i] = dist[i - 1] + (m.ground_truth[i].translation() - m.ground_truth[i - 1].translation()).norm();

  // every segment of every length: first pose i, last pose j with dist[j] >= dist[i] + L
  const std::size_t step = static_cast<std::size_t>(std::max(1, config.step_frames));
  double total_t = 0.0, total_r = 0.0;
  for (int l = 0; l < config.num_lengths; ++l) {
    RpeSegmentStats stats;
    stats.length_m = config.first_length_m + static_cast<double>(l) * config.length_step_m;
    const double length = stats.length_m;
    double sum_t = 0.0, sum_r = 0.0;
    for (std::size_t i = 0; i < n; i += step) {
      // 1 nm slack so that evenly sampled paths hit their nominal lengths despite summation rounding
      const double target = dist[i] + length - 1e-9;
      const auto it = std::lower_bound(dist.begin() + static_cast<std::ptrdiff_t>(i), dist.end(), target);
      if (it == dist.end()) break;  // dist is non-decreasing: later starts cannot reach either
      const std::size_t j = static_cast<std::size_t>(it - dist.begin());
      const Iso3d delta_gt = m.ground_truth[i].inverse() * m.ground_truth[j];
      const Iso3d delta_est = m.estimate[i].inverse() * m.estimate[j];
      const Iso3d error = delta_est.inverse() * delta_gt;
      sum_t += error.translation().norm() / length;
      sum_r += rotation_angle(error.linear()) / length;
      ++stats.num_segments;
    }
    if (stats.num_segments > 0) {
      const double ns = static_cast<double>(stats.num_segments);
      stats.translation_percent = 100.0 * sum_t / ns;
      stats.rotation_deg_per_m = kRadToDeg * sum_r / ns;
    }
    total_t += sum_t;
    total_r += sum_r;
    result.num_segments += stats.num_segments;
    result.per_length.push_back(stats);
  }
  if (result.num_segments > 0) {
    const double ns = static_cast<double>(result.num_segments);
    result.translation_percent = 100.0 * total_t / ns;
    result.rotation_deg_per_m = kRadToDeg * total_r / ns;
  }
  return result;
}

// ---------------------------------------------------------------------------------------------------------------
// time statistics

double percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(values.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  return values[lo] + frac * (values[hi] - values[lo]);
}

TimeStats time_stats(const std::vector<double>& samples) {
  TimeStats stats;
  stats.count = samples.size();
  if (samples.empty()) return stats;
  double sum = 0.0;
  for (double s : samples) sum += s;
  stats.mean = sum / static_cast<double>(samples.size());
  stats.median = percentile(samples, 0.5);
  stats.p95 = percentile(samples, 0.95);
  stats.max = *std::max_element(samples.begin(), samples.end());
  return stats;
}

// ---------------------------------------------------------------------------------------------------------------
// Jaccard overlap

double jaccard_overlap(const std::vector<Vec3d>& points_world_a, const std::vector<Vec3d>& points_world_b,
                       double voxel_size_m) {
  return jaccard_overlap(points_world_a, Iso3d::Identity(), points_world_b, Iso3d::Identity(), voxel_size_m);
}

double jaccard_overlap(const std::vector<Vec3d>& points_a, const Iso3d& T_world_a,
                       const std::vector<Vec3d>& points_b, const Iso3d& T_world_b, double voxel_size_m) {
  if (!(voxel_size_m > 0.0)) return 0.0;
  return jaccard_index(voxel_keys(points_a, T_world_a, voxel_size_m), voxel_keys(points_b, T_world_b, voxel_size_m));
}

std::vector<VoxelKey> voxel_keys(const std::vector<Vec3d>& points, const Iso3d& T_world_cloud, double voxel_size_m) {
  std::vector<VoxelKey> keys;
  keys.reserve(points.size());
  const double inv_size = 1.0 / voxel_size_m;
  VoxelKey key{};
  for (const Vec3d& p : points) {
    if (voxel_key(T_world_cloud * p, inv_size, &key)) keys.push_back(key);
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  keys.shrink_to_fit();  // a kept sample holds its voxels, not room for every point (3 MB for an OS1-128 scan)
  return keys;
}

double jaccard_index(const std::vector<VoxelKey>& a, const std::vector<VoxelKey>& b) {
  // count the intersection by merging the two sorted key lists
  std::size_t common = 0;
  for (std::size_t i = 0, j = 0; i < a.size() && j < b.size();) {
    if (a[i] < b[j]) ++i;
    else if (b[j] < a[i]) ++j;
    else ++common, ++i, ++j;
  }
  const std::size_t united = a.size() + b.size() - common;
  return united == 0 ? 0.0 : static_cast<double>(common) / static_cast<double>(united);
}

// ---------------------------------------------------------------------------------------------------------------
// trajectory files

std::string tum_line(const StampedPose& pose) {
  // exact seconds from integer nanoseconds
  const bool negative = pose.t < 0;
  const std::uint64_t abs_t =
      negative ? static_cast<std::uint64_t>(-(pose.t + 1)) + 1u : static_cast<std::uint64_t>(pose.t);
  Eigen::Quaterniond q(pose.T.linear());
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Vec3d& p = pose.T.translation();
  char line[256];
  std::snprintf(line, sizeof(line), "%s%" PRIu64 ".%09" PRIu64 " %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n",
                negative ? "-" : "", abs_t / 1000000000u, abs_t % 1000000000u, p.x(), p.y(), p.z(), q.x(), q.y(),
                q.z(), q.w());
  return line;
}

std::string kitti_line(const Iso3d& T) {
  const Eigen::Matrix4d M = T.matrix();
  char line[512];
  std::snprintf(line, sizeof(line), "%.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e\n", M(0, 0), M(0, 1),
                M(0, 2), M(0, 3), M(1, 0), M(1, 1), M(1, 2), M(1, 3), M(2, 0), M(2, 1), M(2, 2), M(2, 3));
  return line;
}

void write_tum(std::ostream& out, const std::vector<StampedPose>& poses) {
  for (const StampedPose& pose : poses) out << tum_line(pose);
}

void write_kitti(std::ostream& out, const std::vector<StampedPose>& poses) {
  for (const StampedPose& pose : poses) out << kitti_line(pose.T);
}

bool write_tum_file(const std::string& path, const std::vector<StampedPose>& poses, std::string* error) {
  return write_file(path, poses, [](std::ostream& o, const std::vector<StampedPose>& p) { write_tum(o, p); },
                    error);
}

bool write_kitti_file(const std::string& path, const std::vector<StampedPose>& poses, std::string* error) {
  return write_file(path, poses, [](std::ostream& o, const std::vector<StampedPose>& p) { write_kitti(o, p); },
                    error);
}

}  // namespace kf
