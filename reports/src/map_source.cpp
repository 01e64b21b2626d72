#include "kf/reports/map_source.hpp"

#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "kf/core/metrics.hpp"
#include "kf/core/point_cloud.hpp"

namespace kf::reports {
namespace fs = std::filesystem;
namespace {

// "123.000000456" -> 123000000456 ns, exactly; false for anything else
bool parse_stamp_ns(const std::string& text, TimeNs* out) {
  const std::size_t dot = text.find('.');
  const std::string sec = text.substr(0, dot), frac = dot == std::string::npos ? "" : text.substr(dot + 1);
  if (sec.empty() || sec.size() > 10 || frac.size() > 9) return false;
  const bool negative = sec[0] == '-';
  const std::string digits = negative ? sec.substr(1) : sec;
  if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos ||
      frac.find_first_not_of("0123456789") != std::string::npos)
    return false;
  TimeNs ns = std::stoll(digits) * 1000000000LL;
  if (!frac.empty()) ns += std::stoll(frac + std::string(9 - frac.size(), '0'));
  *out = negative ? -ns : ns;
  return true;
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string item;
  std::istringstream in(line);
  while (std::getline(in, item, sep)) out.push_back(item);
  return out;
}

void require_file(const fs::path& file, const std::string& what) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw MapSourceError(file.string() + ": missing (" + what + ")");
}

// T_gt_est as the ATE computes it: position + yaw ("yaw") or rigid ("se3"), over poses matched by stamp
Iso3d alignment(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& ground_truth,
                const std::string& align) {
  if (align == "none") return Iso3d::Identity();
  std::vector<Vec3d> src, dst;
  for (const auto& [i_est, i_gt] : associate_by_time(estimate, ground_truth)) {
    src.push_back(estimate[i_est].T.translation());
    dst.push_back(ground_truth[i_gt].T.translation());
  }
  return align == "se3" ? align_rigid(src, dst) : align_position_yaw(src, dst);
}

// the keyframe stamps of a scans.csv with stamp_ns and keyframe_added columns; none when it lacks them
std::vector<TimeNs> keyframe_stamps(const fs::path& csv) {
  std::ifstream in(csv);
  std::string line;
  if (!in || !std::getline(in, line)) return {};
  const std::vector<std::string> header = split(line, ',');
  const auto col = [&](const char* name) {
    return static_cast<std::ptrdiff_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const std::ptrdiff_t c_stamp = col("stamp_ns"), c_kf = col("keyframe_added");
  const auto n = static_cast<std::ptrdiff_t>(header.size());
  if (c_stamp >= n || c_kf >= n) return {};
  std::vector<TimeNs> stamps;
  for (int row = 2; std::getline(in, line); ++row) {
    const std::vector<std::string> cells = split(line, ',');
    if (static_cast<std::ptrdiff_t>(cells.size()) <= std::max(c_stamp, c_kf)) continue;
    if (cells[static_cast<std::size_t>(c_kf)] != "1") continue;
    try {
      stamps.push_back(std::stoll(cells[static_cast<std::size_t>(c_stamp)]));
    } catch (const std::exception&) {
      throw MapSourceError(csv.string() + ": line " + std::to_string(row) + ": stamp_ns '" +
                           cells[static_cast<std::size_t>(c_stamp)] + "' is not an integer");
    }
  }
  return stamps;
}

// PCL's reader can crash on a file that is not PCD, so the header is checked first: FIELDS with x y z, sizes
// and types for each, WIDTH x HEIGHT = POINTS, a known DATA kind, and for binary data enough bytes
void check_pcd_header(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw MapSourceError(file.string() + ": cannot open");
  const auto bad = [&](const std::string& why) {
    return MapSourceError(file.string() + ": not a readable PCD file (" + why + ")");
  };
  std::vector<std::string> fields;
  std::vector<long> sizes, counts;
  std::size_t types = 0;
  long width = -1, height = 1, points = -1;
  std::string data, line;
  for (int n = 0; n < 64 && data.empty() && std::getline(in, line); ++n) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream words(line);
    std::string key, word;
    words >> key;
    std::vector<std::string> rest;
    while (words >> word) rest.push_back(word);
    try {
      if (key == "FIELDS") fields = rest;
      else if (key == "SIZE") for (const auto& w : rest) sizes.push_back(std::stol(w));
      else if (key == "TYPE") types = rest.size();
      else if (key == "COUNT") for (const auto& w : rest) counts.push_back(std::stol(w));
      else if (key == "WIDTH" && rest.size() == 1) width = std::stol(rest[0]);
      else if (key == "HEIGHT" && rest.size() == 1) height = std::stol(rest[0]);
      else if (key == "POINTS" && rest.size() == 1) points = std::stol(rest[0]);
      else if (key == "DATA" && rest.size() == 1) data = rest[0];
      else if (key != "VERSION" && key != "VIEWPOINT") throw bad("unexpected header line '" + line + "'");
    } catch (const std::logic_error&) {
      throw bad("bad number in '" + line + "'");
    }
  }
  for (const char* axis : {"x", "y", "z"})
    if (std::find(fields.begin(), fields.end(), axis) == fields.end()) throw bad("no field " + std::string(axis));
  if (counts.empty()) counts.assign(fields.size(), 1);
  if (sizes.size() != fields.size() || types != fields.size() || counts.size() != fields.size())
    throw bad("SIZE, TYPE and COUNT must list one value per field");
  if (points < 0) points = width * height;
  if (width < 0 || height < 1 || width * height != points) throw bad("WIDTH x HEIGHT is not POINTS");
  if (data != "ascii" && data != "binary" && data != "binary_compressed") throw bad("DATA is not ascii or binary");
  long point_bytes = 0;
  for (std::size_t i = 0; i < sizes.size(); ++i) point_bytes += sizes[i] * counts[i];
  std::error_code ec;
  const auto file_bytes = static_cast<long>(fs::file_size(file, ec));
  const auto header_bytes = static_cast<long>(in.tellg());
  if (data == "binary" && (ec || file_bytes - header_bytes < points * point_bytes))
    throw bad("truncated: " + std::to_string(points) + " points need " + std::to_string(points * point_bytes) +
              " bytes");
  if (data == "binary_compressed" && points > 0 && (ec || file_bytes - header_bytes < 8)) throw bad("truncated");
}

// the cloud's points mapped by @p T, voxel-filtered, appended to @p map
void add_to_map(const std::vector<Vec3d>& points, const Iso3d& T, double voxel, std::vector<Vec3d>* map) {
  std::vector<Vec3d> world;
  world.reserve(points.size());
  for (const Vec3d& p : points) world.push_back(T * p);
  const std::vector<Vec3d> kept = voxel_downsample(world, voxel);
  map->insert(map->end(), kept.begin(), kept.end());
}

MapSource load_dataset(const fs::path& dir, const MapSourceOptions& o) {
  MapSource out;
  out.kind = "dataset";
  const std::vector<StampedPose> poses = read_tum(dir / "poses_tum.txt");
  if (poses.empty()) throw MapSourceError((dir / "poses_tum.txt").string() + ": no poses");
  // one scan per pose, in order
  int scans = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir / "scans", ec))
    if (e.path().extension() == ".pcd") ++scans;
  if (ec) throw MapSourceError((dir / "scans").string() + ": cannot list (" + ec.message() + ")");
  if (scans != static_cast<int>(poses.size()))
    throw MapSourceError(dir.string() + ": poses_tum.txt has " + std::to_string(poses.size()) +
                         " poses but scans/ holds " + std::to_string(scans) + " .pcd files");
  out.scans_total = scans;

  // every k-th scan, transformed by its ground-truth pose
  const int n = scans;
  const int k = o.every > 0 ? o.every : std::max(1, (n + o.max_keyframes - 1) / o.max_keyframes);
  std::vector<Vec3d> map;
  for (int i = 0; i < n; i += k) {
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.pcd", i);
    std::vector<Vec3d> pts = read_pcd_points(dir / "scans" / name);
    std::erase_if(pts, [&](const Vec3d& p) { return p.norm() < o.min_range_m; });
    add_to_map(pts, poses[static_cast<std::size_t>(i)].T, o.voxel_size_m, &map);
    out.input.keyframes_T_world_sensor.push_back(poses[static_cast<std::size_t>(i)].T);
    ++out.scans_used;
  }
  out.input.points_world = voxel_downsample(map, o.voxel_size_m);
  out.points = out.input.points_world.size();
  for (const StampedPose& p : poses) out.input.ground_truth.push_back(p.T.translation());
  return out;
}

MapSource load_run(const fs::path& dir, const MapSourceOptions& o) {
  MapSource out;
  out.kind = "run";
  const std::vector<StampedPose> estimate = read_tum(dir / "estimate_tum.txt");
  const std::vector<StampedPose> ground_truth = read_tum(dir / "groundtruth_tum.txt");
  const Iso3d T_gt_est = alignment(estimate, ground_truth, o.align);

  // trajectories
  for (const StampedPose& p : ground_truth) out.input.ground_truth.push_back(p.T.translation());
  for (const StampedPose& p : estimate) out.input.estimate.push_back(T_gt_est * p.T.translation());

  // keyframe axes from scans.csv, at the estimate's poses
  std::map<TimeNs, Iso3d> estimate_at;
  for (const StampedPose& p : estimate) estimate_at[p.t] = p.T;
  if (fs::is_regular_file(dir / "scans.csv"))
    for (TimeNs t : keyframe_stamps(dir / "scans.csv"))
      if (const auto it = estimate_at.find(t); it != estimate_at.end())
        out.input.keyframes_T_world_sensor.push_back(T_gt_est * it->second);

  // the keyframe map, when the run kept one
  std::vector<fs::path> clouds;
  std::error_code ec;
  if (fs::is_directory(dir / "keyframes", ec)) {
    for (const auto& e : fs::directory_iterator(dir / "keyframes", ec))
      if (e.path().extension() == ".pcd") clouds.push_back(e.path());
    if (ec) throw MapSourceError((dir / "keyframes").string() + ": cannot list (" + ec.message() + ")");
  }
  std::sort(clouds.begin(), clouds.end());
  std::vector<Vec3d> map;
  for (const fs::path& file : clouds) {
    Iso3d T_viewpoint;
    const std::vector<Vec3d> pts = read_pcd_points(file, &T_viewpoint);
    add_to_map(pts, T_gt_est * T_viewpoint, o.voxel_size_m, &map);
    ++out.scans_used;
  }
  out.scans_total = static_cast<int>(clouds.size());
  out.input.points_world = voxel_downsample(map, o.voxel_size_m);
  out.points = out.input.points_world.size();
  return out;
}

}  // namespace

std::vector<StampedPose> read_tum(const fs::path& file) {
  require_file(file, "a TUM trajectory file");
  std::ifstream in(file);
  if (!in) throw MapSourceError(file.string() + ": cannot open");
  std::vector<StampedPose> poses;
  std::string line;
  for (int row = 1; std::getline(in, line); ++row) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string stamp;
    double v[7];
    fields >> stamp;
    for (double& x : v) fields >> x;
    std::string rest;
    StampedPose p;
    const bool ok = !fields.fail() && !(fields >> rest) && parse_stamp_ns(stamp, &p.t);
    const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
    if (!ok || !std::isfinite(q.norm()) || std::abs(q.norm() - 1.0) > 1e-3)
      throw MapSourceError(file.string() + ": line " + std::to_string(row) +
                           ": expected 't tx ty tz qx qy qz qw' with a unit quaternion, got '" + line + "'");
    if (!poses.empty() && p.t <= poses.back().t)
      throw MapSourceError(file.string() + ": line " + std::to_string(row) + ": stamp " + stamp +
                           " does not increase");
    p.T = Iso3d::Identity();
    p.T.linear() = q.normalized().toRotationMatrix();
    p.T.translation() = Vec3d(v[0], v[1], v[2]);
    poses.push_back(p);
  }
  return poses;
}

std::vector<Vec3d> read_pcd_points(const fs::path& file, Iso3d* T_viewpoint) {
  require_file(file, "a PCD point cloud");
  check_pcd_header(file);
  pcl::PointCloud<pcl::PointXYZ> cloud;
  if (pcl::io::loadPCDFile(file.string(), cloud) != 0)
    throw MapSourceError(file.string() + ": not a readable PCD file with fields x y z");
  std::vector<Vec3d> pts;
  pts.reserve(cloud.size());
  for (const auto& p : cloud.points) {
    const Vec3d q(p.x, p.y, p.z);
    if (q.allFinite() && q.squaredNorm() > 0.0) pts.push_back(q);
  }
  if (T_viewpoint != nullptr) {
    *T_viewpoint = Iso3d::Identity();
    T_viewpoint->linear() = cloud.sensor_orientation_.cast<double>().normalized().toRotationMatrix();
    T_viewpoint->translation() = cloud.sensor_origin_.head<3>().cast<double>();
  }
  return pts;
}

MapSource load_map_source(const fs::path& dir, const MapSourceOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw MapSourceError(dir.string() + ": not a folder");
  if (options.align != "yaw" && options.align != "se3" && options.align != "none")
    throw MapSourceError("align '" + options.align + "' is not one of yaw, se3, none");
  if (options.max_keyframes < 1) throw MapSourceError("max_keyframes must be at least 1");
  if (fs::exists(dir / "estimate_tum.txt")) return load_run(dir, options);
  if (fs::exists(dir / "poses_tum.txt")) return load_dataset(dir, options);
  throw MapSourceError(dir.string() +
                       ": neither a run folder (estimate_tum.txt) nor a dataset folder (poses_tum.txt, scans/)");
}

}  // namespace kf::reports
