#include "kf/sim/dataset.hpp"

#include "kf/core/metrics.hpp"

#include <embree3/rtcore_config.h>
#include <mujoco/mujoco.h>
#include <pcl/PCLPointCloud2.h>
#include <pcl/PolygonMesh.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/pcl_config.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>

namespace kf::sim {
namespace fs = std::filesystem;
namespace {

using Field = pcl::PCLPointField;

/// An empty organised PCLPointCloud2 with the given fields packed in order.
pcl::PCLPointCloud2 make_cloud(const std::vector<std::pair<const char*, std::uint8_t>>& fields, int width,
                               int height) {
  pcl::PCLPointCloud2 cloud;
  std::uint32_t offset = 0;
  for (const auto& [name, type] : fields) {
    Field f;
    f.name = name;
    f.offset = offset;
    f.datatype = type;
    f.count = 1;
    offset += static_cast<std::uint32_t>(pcl::getFieldSize(type));
    cloud.fields.push_back(f);
  }
  cloud.width = static_cast<std::uint32_t>(width);
  cloud.height = static_cast<std::uint32_t>(height);
  cloud.point_step = offset;
  cloud.row_step = offset * cloud.width;
  cloud.is_dense = false;
  cloud.data.resize(static_cast<std::size_t>(cloud.row_step) * cloud.height);
  return cloud;
}

/// Appends bytes of @p value at @p p and advances it.
template <class T>
void put(std::uint8_t*& p, T value) {
  std::memcpy(p, &value, sizeof(T));
  p += sizeof(T);
}

void write_pcd(const fs::path& file, const pcl::PCLPointCloud2& cloud) {
  pcl::PCDWriter writer;
  if (writer.writeBinary(file.string(), cloud) != 0) throw std::runtime_error(file.string() + ": cannot write PCD");
}

void write_tum_line(std::FILE* f, TimeNs t, const Iso3d& T) {
  std::fputs(tum_line(StampedPose{t, T}).c_str(), f);
}

nlohmann::json matrix16(const Iso3d& T, double translation_scale) {
  nlohmann::json m = nlohmann::json::array();
  const Eigen::Matrix4d M = T.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m.push_back(c == 3 && r < 3 ? M(r, c) * translation_scale : M(r, c));
  return m;
}

/// RGB per surface kind for exported meshes.
std::uint32_t kind_rgb(scenes::SurfaceKind kind) {
  using K = scenes::SurfaceKind;
  switch (kind) {
    case K::Terrain: return 0x7a6a4f;
    case K::Trunk: return 0x5b3a1e;
    case K::Canopy: return 0x2f7d32;
    case K::Shrub: return 0x558b2f;
    case K::Rock: return 0x8d8d8d;
    case K::Floor: return 0x9e9e9e;
    case K::Wall: return 0xe0ddd5;
    case K::Ceiling: return 0xf5f5f5;
    case K::Door: return 0x8d6e63;
    case K::Pillar: return 0xbdbdbd;
    case K::Building: return 0xc9b79c;
    case K::Window: return 0x4f83cc;
    case K::Sculpture: return 0xd84315;
    case K::Lamp: return 0x424242;
    case K::Bench: return 0x6d4c41;
    case K::Pavement: return 0xb0a999;
    case K::Other: return 0xffffff;
  }
  return 0xffffff;
}

}  // namespace

void check_output_dir(const fs::path& dir, bool force, const char* marker) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) {
    // missing parents are created later (like mkdir -p); the nearest existing one must be a writable folder
    fs::path parent = fs::absolute(dir).parent_path();
    while (!fs::exists(parent, ec) && parent.has_relative_path()) parent = parent.parent_path();
    if (!fs::is_directory(parent, ec))
      throw std::runtime_error(dir.string() + ": parent " + parent.string() + " is not a folder");
    if (::access(parent.c_str(), W_OK) != 0)
      throw std::runtime_error(dir.string() + ": parent folder " + parent.string() + " is not writable");
    return;
  }
  if (!fs::is_directory(dir, ec)) throw std::runtime_error(dir.string() + ": exists and is not a folder");
  if (fs::is_empty(dir, ec)) return;
  if (!force) throw std::runtime_error(dir.string() + ": exists and is not empty (use --force to replace it)");
  if (!fs::exists(dir / marker, ec))
    throw std::runtime_error(dir.string() + ": exists and is not a kfsim output (no " + marker +
                             "); refusing to replace it");
}

std::vector<int> pixel_shift_by_row(const SensorIntrinsics& in) {
  constexpr double kDeg = 180.0 / M_PI;
  std::vector<int> shift;
  for (double az : in.azimuth_rad) shift.push_back(static_cast<int>(std::lround(az * kDeg * in.columns / 360.0)));
  return shift;
}

std::FILE* DatasetWriter::open_text(const std::string& name) {
  std::FILE* f = std::fopen((tmp_ / name).c_str(), "w");
  if (!f) throw std::runtime_error((tmp_ / name).string() + ": cannot open for writing");
  return f;
}

DatasetWriter::DatasetWriter(const fs::path& dir, bool force, const Scenario& scenario,
                             const SensorIntrinsics& intrinsics, const scenes::Scene& scene)
    : dir_(dir),
      intrinsics_(intrinsics),
      shift_(pixel_shift_by_row(intrinsics)),
      destaggered_nan_(scenario.lidar.cloud_layout == "destaggered_nan"),
      force_(force),
      scenario_json_(to_json(scenario)) {
  check_output_dir(dir, force);

  // every pixel's beam origin and direction in the sensor frame, for the noiseless hit points
  const int W = intrinsics.columns;
  for (int i = 0; i < intrinsics.rows(); ++i)
    for (int m = 0; m < W; ++m) {
      const BeamRay ray = beam_ray(intrinsics, m, i);
      const Vec3d o = intrinsics.T_sensor_lidar * ray.origin, d = intrinsics.T_sensor_lidar.linear() * ray.direction;
      for (int a = 0; a < 3; ++a) {
        ray_origin_.push_back(static_cast<float>(o[a]));
        ray_direction_.push_back(static_cast<float>(d[a]));
      }
    }

  // create the temporary folder beside the target (and missing parents, like mkdir -p)
  tmp_ = fs::absolute(dir);
  tmp_ += ".partial-" + std::to_string(::getpid());
  std::error_code ec;
  fs::create_directories(tmp_.parent_path(), ec);
  if (ec) throw std::runtime_error(dir.string() + ": cannot create parent folder: " + ec.message());
  fs::remove_all(tmp_, ec);
  if (!fs::create_directories(tmp_ / "scans", ec) || !fs::create_directories(tmp_ / "truth", ec))
    throw std::runtime_error(tmp_.string() + ": cannot create folder: " + ec.message());

  // text streams written scan by scan
  tum_ = open_text("poses_tum.txt");
  kitti_ = open_text("poses_kitti.txt");
  times_ = open_text("times.txt");
  base_ = open_text("base_poses_tum.txt");
  imu_ = open_text("imu.csv");
  std::fprintf(tum_, "# timestamp tx ty tz qx qy qz qw  (ground-truth T_world_sensor at each scan stamp)\n");
  std::fprintf(base_, "# timestamp tx ty tz qx qy qz qw  (ground-truth T_world_base at the physics rate)\n");
  std::fprintf(imu_, "t_ns,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z\n");

  // sensor metadata and scene summary
  std::ofstream(tmp_ / "metadata.json")
      << ouster_metadata(intrinsics, scenario.vehicle.T_base_sensor(), scenario.lidar.cloud_layout).dump(2) << "\n";
  nlohmann::json s;
  s["type"] = scene.type;
  s["seed"] = scene.seed;
  s["triangles"] = scene.triangle_count();
  s["route"] = {{"mode", scenes::to_string(scene.route.mode)}, {"length_m", scene.route.length()}};
  for (const auto& w : scene.route.waypoints) s["route"]["waypoints"].push_back({w.x(), w.y()});
  if (scene.degenerate_axis) s["degenerate_axis"] = {scene.degenerate_axis->x(), scene.degenerate_axis->y(),
                                                     scene.degenerate_axis->z()};
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const auto& o = scene.objects[i];
    s["objects"].push_back({{"id", i + 1}, {"name", o.name}, {"kind", scenes::to_string(o.kind)},
                            {"reflectivity", o.reflectivity}, {"triangles", o.mesh.triangles.size()}});
  }
  std::ofstream(tmp_ / "scene.json") << s.dump(1) << "\n";
}

DatasetWriter::~DatasetWriter() {
  for (std::FILE* f : {tum_, kitti_, times_, base_, imu_})
    if (f) std::fclose(f);
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(tmp_, ec);
  }
}

void DatasetWriter::write(const SimulationStep& step) {
  const Scan& scan = step.scan;
  char name[32];
  std::snprintf(name, sizeof(name), "%06d", scan.index);

  // output pixel (row i, column c) shows measurement column c - shift_i (mod W) when destaggered, column c
  // otherwise; no return is NaN x y z (destaggered_nan) or zeros (staggered_zero)
  const int W = scan.columns;
  auto source = [&](int i, int c) {
    const int m = destaggered_nan_ ? ((c - shift_[static_cast<size_t>(i)]) % W + W) % W : c;
    return static_cast<std::size_t>(i) * static_cast<std::size_t>(W) + static_cast<std::size_t>(m);
  };
  const float none = destaggered_nan_ ? std::numeric_limits<float>::quiet_NaN() : 0.0f;

  // the scan, laid out as Ouster's ROS driver does (sensor frame, organised)
  pcl::PCLPointCloud2 cloud = make_cloud({{"x", Field::FLOAT32}, {"y", Field::FLOAT32}, {"z", Field::FLOAT32},
                                          {"intensity", Field::FLOAT32}, {"t", Field::UINT32},
                                          {"reflectivity", Field::UINT16}, {"ring", Field::UINT16},
                                          {"ambient", Field::UINT16}, {"range", Field::UINT32}},
                                         scan.columns, scan.rows);
  std::uint8_t* p = cloud.data.data();
  for (int i = 0; i < scan.rows; ++i)
    for (int c = 0; c < W; ++c) {
      const LidarPoint& q = scan.points[source(i, c)];
      const bool ok = q.range != 0;
      put(p, ok ? q.x : none), put(p, ok ? q.y : none), put(p, ok ? q.z : none), put(p, q.intensity), put(p, q.t);
      put(p, q.reflectivity), put(p, q.ring), put(p, q.ambient), put(p, q.range);
    }
  write_pcd(tmp_ / "scans" / (std::string(name) + ".pcd"), cloud);

  // per-pixel ground truth in the same layout: the noiseless hit point o + (range_true - n) d in the sensor
  // frame, range, world normal, ids
  pcl::PCLPointCloud2 truth = make_cloud({{"x", Field::FLOAT32}, {"y", Field::FLOAT32}, {"z", Field::FLOAT32},
                                          {"range_true", Field::FLOAT32}, {"normal_x", Field::FLOAT32},
                                          {"normal_y", Field::FLOAT32}, {"normal_z", Field::FLOAT32},
                                          {"object_id", Field::UINT32}, {"primitive_id", Field::UINT32}},
                                         scan.columns, scan.rows);
  p = truth.data.data();
  const auto n = static_cast<float>(intrinsics_.beam_origin_offset);
  for (int i = 0; i < scan.rows; ++i)
    for (int c = 0; c < W; ++c) {
      const std::size_t k = source(i, c);
      const PointTruth& g = scan.truth[k];
      for (int a = 0; a < 3; ++a)
        put(p, g.range > 0 ? ray_origin_[3 * k + static_cast<size_t>(a)] +
                                 (g.range - n) * ray_direction_[3 * k + static_cast<size_t>(a)]
                           : none);
      put(p, g.range), put(p, g.normal_world.x()), put(p, g.normal_world.y()), put(p, g.normal_world.z());
      put(p, g.object_id), put(p, g.primitive_id);
    }
  write_pcd(tmp_ / "truth" / (std::string(name) + ".pcd"), truth);

  // sensor pose of every column
  std::FILE* cols = open_text("truth/" + std::string(name) + "_columns.tum");
  for (int m = 0; m < scan.columns; ++m)  // row 0 holds each column's time offset
    write_tum_line(cols, scan.stamp + static_cast<TimeNs>(scan.points[static_cast<size_t>(m)].t),
                   scan.T_world_sensor[static_cast<size_t>(m)]);
  std::fclose(cols);

  // scan poses in TUM and KITTI form, physics-rate base poses, IMU
  write_tum_line(tum_, scan.stamp, step.T_world_sensor);
  std::fputs(kitti_line(step.T_world_sensor).c_str(), kitti_);
  std::fprintf(times_, "%.9f\n", to_sec(scan.stamp));
  for (const StampedPose& b : step.base_poses) write_tum_line(base_, b.t, b.T);
  for (const ImuSample& s : step.imu)
    std::fprintf(imu_, "%lld,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f\n", static_cast<long long>(s.t), s.acc.x(), s.acc.y(),
                 s.acc.z(), s.gyro.x(), s.gyro.y(), s.gyro.z());
}

std::string DatasetWriter::commit(const SimulationSummary& summary) {
  // close the streams, checking for write errors (a full disk must not look like success)
  for (std::FILE** f : {&tum_, &kitti_, &times_, &base_, &imu_}) {
    if (std::ferror(*f) || std::fclose(*f) != 0) throw std::runtime_error(tmp_.string() + ": write error");
    *f = nullptr;
  }

  // the manifest goes last: its presence marks a complete dataset
  const std::string hash = content_hash(tmp_);
  nlohmann::json m;
  m["format"] = "kfsim-dataset-1";
  m["scenario"] = scenario_json_;
  m["seed"] = scenario_json_["seed"];
  m["versions"] = {{"kfsim", KF_VERSION},
                   {"embree", RTC_VERSION_STRING},
                   {"mujoco", mj_version()},
                   {"pcl", PCL_VERSION_PRETTY},
                   {"eigen", std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
                                 std::to_string(EIGEN_MINOR_VERSION)}};
  m["counts"] = {{"scans", summary.scans}, {"points", summary.points}};
  m["sim_seconds"] = summary.sim_seconds;
  m["wall_seconds"] = summary.wall_seconds;
  m["vehicle"] = {{"finished", summary.vehicle.finished}, {"off_route", summary.vehicle.off_route},
                  {"stuck", summary.vehicle.stuck}, {"max_cross_track_m", summary.vehicle.max_cross_track},
                  {"distance_m", summary.vehicle.distance}, {"message", summary.vehicle.message}};
  m["content_hash"] = {{"algorithm", "XXH3-128 over sorted paths and bytes, manifest.json excluded"},
                       {"value", hash}};
  {
    std::ofstream out(tmp_ / "manifest.json");
    out << m.dump(2) << "\n";
    if (!out) throw std::runtime_error((tmp_ / "manifest.json").string() + ": write error");
  }

  // move into place; replace an older dataset only when forced
  std::error_code ec;
  if (fs::exists(dir_, ec)) {
    check_output_dir(dir_, force_);
    fs::remove_all(dir_, ec);
    if (ec) throw std::runtime_error(dir_.string() + ": cannot remove old dataset: " + ec.message());
  }
  fs::rename(tmp_, dir_, ec);
  if (ec) throw std::runtime_error(dir_.string() + ": cannot rename " + tmp_.string() + ": " + ec.message());
  committed_ = true;
  return hash;
}

std::string content_hash(const fs::path& dir) {
  // sorted relative paths, so the hash does not depend on directory iteration order
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file() && e.path().filename() != "manifest.json") files.push_back(fs::relative(e.path(), dir));
  std::sort(files.begin(), files.end());

  XXH3_state_t* state = XXH3_createState();
  XXH3_128bits_reset(state);
  std::vector<char> buffer(1 << 20);
  for (const fs::path& rel : files) {
    const std::string name = rel.generic_string();
    XXH3_128bits_update(state, name.c_str(), name.size() + 1);
    std::ifstream in(dir / rel, std::ios::binary);
    while (in) {
      in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      XXH3_128bits_update(state, buffer.data(), static_cast<std::size_t>(in.gcount()));
    }
  }
  const XXH128_hash_t h = XXH3_128bits_digest(state);
  XXH3_freeState(state);
  char hex[33];
  std::snprintf(hex, sizeof(hex), "%016llx%016llx", static_cast<unsigned long long>(h.high64),
                static_cast<unsigned long long>(h.low64));
  return hex;
}

nlohmann::json ouster_metadata(const SensorIntrinsics& in, const Iso3d& T_base_sensor, const std::string& layout) {
  constexpr double kDeg = 180.0 / M_PI;
  nlohmann::json j;
  const bool os0 = in.model == "os0-32";
  const std::string mode = std::to_string(in.columns) + "x" + std::to_string(in.rate_hz);
  // the seven sections of Ouster's non-legacy metadata; prod_sn and initialization_id are numbers
  j["sensor_info"] = {{"prod_line", os0 ? "OS-0-32" : "OS-1-128"},
                      {"prod_pn", "kfsim"},
                      {"prod_sn", 0},
                      {"build_rev", std::string("kfsim-") + KF_VERSION},
                      {"image_rev", std::string("kfsim-") + KF_VERSION},
                      {"build_date", "1970-01-01T00:00:00Z"},
                      {"initialization_id", 0},
                      {"status", "RUNNING"}};
  j["config_params"] = {{"lidar_mode", mode},
                        {"azimuth_window", {0, 360000}},
                        {"udp_profile_lidar", "LEGACY"},
                        {"udp_profile_imu", "LEGACY"}};
  std::vector<double> alt, az;
  for (int i = 0; i < in.rows(); ++i) {
    alt.push_back(in.altitude_rad[static_cast<size_t>(i)] * kDeg);
    az.push_back(in.azimuth_rad[static_cast<size_t>(i)] * kDeg);
  }
  Iso3d T_lidar_beam = Iso3d::Identity();
  T_lidar_beam.translation().x() = in.beam_origin_offset;
  j["beam_intrinsics"] = {{"beam_altitude_angles", alt},
                          {"beam_azimuth_angles", az},
                          {"lidar_origin_to_beam_origin_mm", in.beam_origin_offset * 1000.0},
                          {"beam_to_lidar_transform", matrix16(T_lidar_beam, 1000.0)}};
  j["lidar_intrinsics"] = {{"lidar_to_sensor_transform", matrix16(in.T_sensor_lidar, 1000.0)}};
  // imu.csv is in the vehicle's base frame: "imu" here is that frame, 4x4 row-major, translation in mm
  j["imu_intrinsics"] = {{"imu_to_sensor_transform", matrix16(T_base_sensor.inverse(), 1000.0)},
                         {"kfsim_imu_frame", "base (imu.csv is in the vehicle's base frame)"}};
  j["lidar_data_format"] = {{"columns_per_frame", in.columns},
                            {"columns_per_packet", 16},
                            {"pixels_per_column", in.rows()},
                            {"column_window", {0, in.columns - 1}},
                            {"pixel_shift_by_row", pixel_shift_by_row(in)},
                            {"udp_profile_lidar", "LEGACY"},
                            {"udp_profile_imu", "LEGACY"},
                            {"fps", in.rate_hz}};
  j["calibration_status"] = {{"reflectivity", {{"valid", true}, {"timestamp", "1970-01-01T00:00:00"}}}};
  const std::string layout_text =
      layout == "staggered_zero"
          ? "organised rows x columns, staggered (measurement order), zeros for no return; index = row * columns + "
            "measurement column"
          : "organised rows x columns, destaggered (column c of row i holds measurement column c - "
            "pixel_shift_by_row[i] mod columns), NaN x y z for no return; index = row * columns + column";
  j["kfsim"] = {{"column_period_ns", in.column_period_ns()},
                {"scan_period_ns", in.scan_period_ns()},
                {"min_range_m", in.min_range},
                {"max_range_m", in.max_range},
                {"cloud_layout", layout},
                {"layout", layout_text}};
  return j;
}

void export_scene_ply(const scenes::Scene& scene, const fs::path& file) {
  // vertices with colour by surface kind; the route as a 0.3 m ribbon 5 cm above the terrain
  constexpr double kRibbonHalfWidth = 0.15, kRibbonLift = 0.05;
  std::vector<std::pair<Vec3f, std::uint32_t>> vertices;
  std::vector<pcl::Vertices> polygons;
  for (const auto& o : scene.objects) {
    const auto base = static_cast<pcl::index_t>(vertices.size());
    for (const Vec3f& v : o.mesh.vertices) vertices.emplace_back(v, kind_rgb(o.kind));
    for (const auto& t : o.mesh.triangles) {
      pcl::Vertices poly;
      poly.vertices = {base + t[0], base + t[1], base + t[2]};
      polygons.push_back(poly);
    }
  }
  const auto& w = scene.route.waypoints;
  const std::size_t legs = scene.route.mode == scenes::RouteMode::Loop ? w.size() : w.size() - 1;
  for (std::size_t i = 0; w.size() >= 2 && i < legs; ++i) {
    const Vec2d a = w[i], b = w[(i + 1) % w.size()];
    const Vec2d n = Vec2d(-(b - a).y(), (b - a).x()).normalized() * kRibbonHalfWidth;
    const auto base = static_cast<pcl::index_t>(vertices.size());
    for (const Vec2d& q : {Vec2d(a + n), Vec2d(a - n), Vec2d(b - n), Vec2d(b + n)})
      vertices.emplace_back(Vec3f(static_cast<float>(q.x()), static_cast<float>(q.y()),
                                  static_cast<float>(scene.terrain.height(q.x(), q.y()) + kRibbonLift)),
                            0xffeb3bu);
    pcl::Vertices t1, t2;
    t1.vertices = {base, base + 1, base + 2};
    t2.vertices = {base, base + 2, base + 3};
    polygons.push_back(t1);
    polygons.push_back(t2);
  }

  pcl::PolygonMesh mesh;
  mesh.cloud = make_cloud({{"x", Field::FLOAT32}, {"y", Field::FLOAT32}, {"z", Field::FLOAT32},
                           {"rgb", Field::FLOAT32}},
                          static_cast<int>(vertices.size()), 1);
  std::uint8_t* p = mesh.cloud.data.data();
  for (const auto& [v, rgb] : vertices) put(p, v.x()), put(p, v.y()), put(p, v.z()), put(p, rgb);
  mesh.polygons = std::move(polygons);

  // write beside the target, then rename
  const fs::path tmp = fs::path(file.string() + ".partial-" + std::to_string(::getpid()) + ".ply");
  if (pcl::io::savePLYFileBinary(tmp.string(), mesh) != 0) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw std::runtime_error(file.string() + ": cannot write PLY");
  }
  std::error_code ec;
  fs::rename(tmp, file, ec);
  if (ec) throw std::runtime_error(file.string() + ": cannot rename from " + tmp.string() + ": " + ec.message());
}

}  // namespace kf::sim
