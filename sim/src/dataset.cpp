#include "kf/sim/dataset.hpp"

#include "kf/core/metrics.hpp"

#include <embree3/rtcore_config.h>
#include <mujoco/mujoco.h>
#include <pcl/pcl_config.h>
#include <xxhash.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>

namespace kf::sim {
namespace fs = std::filesystem;
namespace {

/// One field of a binary PCD: name, PCD type letter (F, U) and size in bytes.
struct PcdField {
  const char* name;
  char type;
  int size;
};

/// A binary PCD (v0.7, organised width x height, not dense) built in memory: the header, then room for the
/// points, which the caller fills through data(). Written with checked calls, never through mmap.
class PcdBuffer {
 public:
  PcdBuffer(const std::vector<PcdField>& fields, int width, int height) {
    // the header, assembled by appending (GCC 12 warns falsely about chains of operator+ on strings)
    std::string names, sizes, types, counts;
    int step = 0;
    for (const PcdField& f : fields) {
      names.append(" ").append(f.name);
      sizes.append(" ").append(std::to_string(f.size));
      types.append(" ").push_back(f.type);
      counts.append(" 1");
      step += f.size;
    }
    const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
    bytes_.append("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS").append(names);
    bytes_.append("\nSIZE").append(sizes).append("\nTYPE").append(types).append("\nCOUNT").append(counts);
    bytes_.append("\nWIDTH ").append(std::to_string(width)).append("\nHEIGHT ").append(std::to_string(height));
    bytes_.append("\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS ").append(std::to_string(n)).append("\nDATA binary\n");
    header_ = bytes_.size();
    bytes_.resize(header_ + n * static_cast<std::size_t>(step));
  }
  std::uint8_t* data() { return reinterpret_cast<std::uint8_t*>(bytes_.data() + header_); }
  void write(const fs::path& file) const { io::write_file(file, bytes_); }

 private:
  std::string bytes_;
  std::size_t header_ = 0;
};

/// Appends bytes of @p value at @p p and advances it.
template <class T>
void put(std::uint8_t*& p, T value) {
  std::memcpy(p, &value, sizeof(T));
  p += sizeof(T);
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
  io::check_output(io::normalise_output_path(dir), force, io::OutputKind::Folder, marker);
}

std::vector<int> pixel_shift_by_row(const SensorIntrinsics& in) {
  constexpr double kDeg = 180.0 / M_PI;
  std::vector<int> shift;
  for (double az : in.azimuth_rad) shift.push_back(static_cast<int>(std::lround(az * kDeg * in.columns / 360.0)));
  return shift;
}

DatasetWriter::DatasetWriter(const fs::path& dir, bool force, const Scenario& scenario,
                             const SensorIntrinsics& intrinsics, const scenes::Scene& scene)
    : staged_(dir, force, io::OutputKind::Folder, "dataset"),
      intrinsics_(intrinsics),
      shift_(pixel_shift_by_row(intrinsics)),
      destaggered_nan_(scenario.lidar.cloud_layout == "destaggered_nan"),
      scenario_json_(to_json(scenario)) {
  const fs::path& tmp = staged_.staging();
  std::error_code ec;
  if (!fs::create_directory(tmp / "scans", ec) || !fs::create_directory(tmp / "truth", ec))
    throw io::OutputError(tmp.string() + ": cannot create folder: " + ec.message());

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

  // text streams written scan by scan
  tum_ = io::OutFile(tmp / "poses_tum.txt");
  kitti_ = io::OutFile(tmp / "poses_kitti.txt");
  times_ = io::OutFile(tmp / "times.txt");
  base_ = io::OutFile(tmp / "base_poses_tum.txt");
  imu_ = io::OutFile(tmp / "imu.csv");
  tum_.write("# timestamp tx ty tz qx qy qz qw  (ground-truth T_world_sensor at each scan stamp)\n");
  base_.write("# timestamp tx ty tz qx qy qz qw  (ground-truth T_world_base at the physics rate)\n");
  imu_.write("t_ns,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z\n");

  // sensor metadata and scene summary
  io::write_file(tmp / "metadata.json",
             ouster_metadata(intrinsics, scenario.vehicle.T_base_sensor(), scenario.lidar.cloud_layout).dump(2) + "\n");
  nlohmann::json s;
  s["type"] = scene.type;
  s["seed"] = scene.seed;
  s["triangles"] = scene.triangle_count();
  s["route"] = {{"mode", scenes::to_string(scene.route.mode)}, {"length_m", scene.route.length()}};
  for (const auto& w : scene.route.waypoints) s["route"]["waypoints"].push_back({w.x(), w.y()});
  if (const auto& d = scene.degenerate_axis) {
    // the axis (a bend's: its tangent where the bend starts); a bend adds its radius and centre, legs joined at
    // corners their centre line's vertices and the radius of its rounded turns
    s["degenerate_axis"] = {d->axis.x(), d->axis.y(), d->axis.z()};
    if (d->bend_radius > 0.0)
      s["degenerate_bend"] = {{"radius_m", d->bend_radius}, {"centre", {d->centre.x(), d->centre.y()}}};
    if (!d->centre_line.empty()) {
      nlohmann::json& c = s["degenerate_corners"];
      for (const Vec2d& p : d->centre_line) c["centre_line"].push_back({p.x(), p.y()});
      c["turn_radius_m"] = d->turn_radius;
    }
  }
  std::size_t porous_crowns = 0;
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const auto& o = scene.objects[i];
    s["objects"].push_back({{"id", i + 1}, {"name", o.name}, {"kind", scenes::to_string(o.kind)},
                            {"reflectivity", o.reflectivity}, {"triangles", o.mesh.triangles.size()}});
    if (o.volume) {
      // a porous crown (written only then, so datasets with solid crowns are as before)
      const scenes::CrownVolume& v = *o.volume;
      nlohmann::json volume = {{"shape", v.shape == scenes::CrownVolume::Shape::Sphere ? "sphere" : "cone"},
                               {"centre", {v.centre.x(), v.centre.y(), v.centre.z()}}, {"radius_m", v.radius},
                               {"plant_area_density_m2_per_m3", v.plant_area_density},
                               {"leaf_angle", scenes::to_string(v.leaf_angle)}};
      if (v.shape == scenes::CrownVolume::Shape::Cone) volume["height_m"] = v.height;
      s["objects"].back()["porous_crown"] = volume;
      ++porous_crowns;
    }
    if (o.glass)  // a glass pane (written only then, so datasets without glass are as before)
      s["objects"].back()["glass"] = {{"specular_angle_deg", o.glass->specular_angle_deg},
                                      {"specular_return", o.glass->specular_return},
                                      {"transmission", o.glass->transmission}};
  }
  if (porous_crowns > 0) s["crowns"] = {{"model", "porous"}, {"count", porous_crowns}};
  io::write_file(tmp / "scene.json", s.dump(1) + "\n");
}

DatasetWriter::~DatasetWriter() = default;  // the files close once, then the staging is removed unless committed

void DatasetWriter::write(const SimulationStep& step) {
  io::throw_if_interrupted();
  const fs::path& tmp = staged_.staging();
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

  // the scan, laid out as Ouster's ROS driver does (sensor frame, organised); with dual returns (scan.points2) the
  // second return's fields after them, named as the first's with a 2 (intensity2, reflectivity2, range2: ouster-sdk's
  // SIGNAL2, REFLECTIVITY2, RANGE2) and its point x2 y2 z2
  const bool dual = !scan.points2.empty();
  std::vector<PcdField> fields = {{"x", 'F', 4},         {"y", 'F', 4},    {"z", 'F', 4},
                                  {"intensity", 'F', 4}, {"t", 'U', 4},    {"reflectivity", 'U', 2},
                                  {"ring", 'U', 2},      {"ambient", 'U', 2}, {"range", 'U', 4}};
  if (dual)
    fields.insert(fields.end(), {{"x2", 'F', 4}, {"y2", 'F', 4}, {"z2", 'F', 4}, {"intensity2", 'F', 4},
                                 {"reflectivity2", 'U', 2}, {"range2", 'U', 4}});
  PcdBuffer cloud(fields, scan.columns, scan.rows);
  std::uint8_t* p = cloud.data();
  for (int i = 0; i < scan.rows; ++i)
    for (int c = 0; c < W; ++c) {
      const LidarPoint& q = scan.points[source(i, c)];
      const bool ok = q.range != 0;
      put(p, ok ? q.x : none), put(p, ok ? q.y : none), put(p, ok ? q.z : none), put(p, q.intensity), put(p, q.t);
      put(p, q.reflectivity), put(p, q.ring), put(p, q.ambient), put(p, q.range);
      if (!dual) continue;
      const LidarPoint& q2 = scan.points2[source(i, c)];
      const bool ok2 = q2.range != 0;
      put(p, ok2 ? q2.x : none), put(p, ok2 ? q2.y : none), put(p, ok2 ? q2.z : none), put(p, q2.intensity);
      put(p, q2.reflectivity), put(p, q2.range);
    }
  cloud.write(tmp / "scans" / (std::string(name) + ".pcd"));

  // per-pixel ground truth in the same layout: the noiseless hit point o + (range_true - n) d in the sensor
  // frame, range, world normal, ids (with a footprint: of the first return); with dual returns the second return's
  // noiseless range and ids after them (range_true2 0: none)
  std::vector<PcdField> truth_fields = {{"x", 'F', 4},          {"y", 'F', 4},        {"z", 'F', 4},
                                        {"range_true", 'F', 4}, {"normal_x", 'F', 4}, {"normal_y", 'F', 4},
                                        {"normal_z", 'F', 4},   {"object_id", 'U', 4}, {"primitive_id", 'U', 4}};
  if (dual) truth_fields.insert(truth_fields.end(), {{"range_true2", 'F', 4}, {"object_id2", 'U', 4}, {"primitive_id2", 'U', 4}});
  PcdBuffer truth(truth_fields, scan.columns, scan.rows);
  p = truth.data();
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
      if (dual) put(p, scan.truth2[k].range), put(p, scan.truth2[k].object_id), put(p, scan.truth2[k].primitive_id);
    }
  truth.write(tmp / "truth" / (std::string(name) + ".pcd"));

  // sensor pose of every column (row 0 of the in-memory scan, measurement order, holds each column's time)
  std::string columns;
  for (int m = 0; m < scan.columns; ++m)
    columns += tum_line(StampedPose{scan.stamp + static_cast<TimeNs>(scan.points[static_cast<size_t>(m)].t),
                                    scan.T_world_sensor[static_cast<size_t>(m)]});
  io::write_file(tmp / "truth" / (std::string(name) + "_columns.tum"), columns);

  // scan poses in TUM and KITTI form, physics-rate base poses, IMU
  tum_.write(tum_line(StampedPose{scan.stamp, step.T_world_sensor}));
  kitti_.write(kitti_line(step.T_world_sensor));
  char line[256];
  std::snprintf(line, sizeof(line), "%.9f\n", to_sec(scan.stamp));
  times_.write(line);
  for (const StampedPose& b : step.base_poses) base_.write(tum_line(b));
  for (const ImuSample& s : step.imu) {
    std::snprintf(line, sizeof(line), "%lld,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f\n", static_cast<long long>(s.t), s.acc.x(),
                  s.acc.y(), s.acc.z(), s.gyro.x(), s.gyro.y(), s.gyro.z());
    imu_.write(line);
  }
}

std::string DatasetWriter::commit(const SimulationSummary& summary) {
  // close the streams, each checked (a full disk must not look like success)
  io::throw_if_interrupted();
  for (io::OutFile* f : {&tum_, &kitti_, &times_, &base_, &imu_}) f->close();

  // the manifest goes last: its presence marks a complete dataset
  const std::string hash = content_hash(staged_.staging());
  nlohmann::json m;
  // version 2 only for the dual-return layout (extra PCD fields); every other dataset stays version 1, as before
  m["format"] = intrinsics_.dual_returns && intrinsics_.footprint_sub_rays > 0 ? "kfsim-dataset-2" : "kfsim-dataset-1";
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
  m["content_hash"] = {{"algorithm", "XXH3-128 over sorted paths and bytes, manifest.json and .kfsim-output excluded"},
                       {"value", hash}};
  io::write_file(staged_.staging() / "manifest.json", m.dump(2) + "\n");

  // swap into place; an older dataset is replaced only when forced, and never lost
  staged_.commit();
  return hash;
}

std::string content_hash(const fs::path& dir) {
  // sorted relative paths, so the hash does not depend on directory iteration order
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file() && e.path().filename() != "manifest.json" && e.path().filename() != io::kOutputMarkerFile)
      files.push_back(fs::relative(e.path(), dir));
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
    if (in.bad() || !in.eof()) {
      XXH3_freeState(state);
      throw io::OutputError((dir / rel).string() + ": read error while hashing");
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
  const std::string mode = std::to_string(in.columns) + "x" + std::to_string(in.rate_hz);
  // the seven sections of Ouster's non-legacy metadata; prod_sn is a string (as a sensor writes it, e.g.
  // "992109000253"), initialization_id a number
  j["sensor_info"] = {{"prod_line", in.prod_line},
                      {"prod_pn", "kfsim"},
                      {"prod_sn", "0"},
                      {"build_rev", std::string("kfsim-") + KF_VERSION},
                      {"image_rev", std::string("kfsim-") + KF_VERSION},
                      {"build_date", "1970-01-01T00:00:00Z"},
                      {"initialization_id", 0},
                      {"status", "RUNNING"}};
  // the lidar profile: LEGACY, or with a footprint's dual returns Ouster's dual-return profile (ouster-sdk at
  // 46b7bce, ouster_core/src/data_format.cpp l.31; read from $.config_params and $.lidar_data_format,
  // ouster_core/src/metadata.cpp l.316 and l.538) with its default return order (l.332; sensor_config.cpp l.66)
  const bool dual = in.dual_returns && in.footprint_sub_rays > 0;
  const char* profile = dual ? "RNG19_RFL8_SIG16_NIR16_DUAL" : "LEGACY";
  j["config_params"] = {{"lidar_mode", mode},
                        {"azimuth_window", {0, 360000}},
                        {"udp_profile_lidar", profile},
                        {"udp_profile_imu", "LEGACY"}};
  if (dual) j["config_params"]["return_order"] = "STRONGEST_TO_WEAKEST";
  // the firmware's minimum range threshold where lidar.range_model sets one (the key newer firmware writes and
  // ouster-sdk reads, $.config_params.min_range_threshold_cm: ouster_client/src/metadata.cpp at 019a931,
  // parse_and_validate_config_params); left out otherwise, as before the option
  if (in.min_range_threshold_cm >= 0) j["config_params"]["min_range_threshold_cm"] = in.min_range_threshold_cm;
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
                            {"udp_profile_lidar", profile},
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
  // the range model where lidar.range_model is given (left out: the simple model, as before the option)
  if (in.min_range_threshold_cm >= 0) {
    j["kfsim"]["range_model"] = in.datasheet ? "datasheet" : "simple";
    if (in.datasheet) j["kfsim"]["ambient_klx"] = in.ambient_klx;
  }
  // the beam footprint where lidar.footprint is given (left out: one centre ray per pixel, as before the option)
  if (in.footprint_sub_rays > 0)
    j["kfsim"]["footprint"] = {{"sub_rays", in.footprint_sub_rays},
                               {"beam_divergence_fwhm_deg", in.beam_divergence * kDeg},
                               {"aperture_mm", in.aperture * 1000.0},
                               {"dual_returns", in.dual_returns},
                               {"min_separation_m", in.min_separation}};
  return j;
}

void export_scene_ply(const scenes::Scene& scene, const fs::path& file, bool force) {
  io::StagedOutput staged(file, force, io::OutputKind::File, kPlyMarker);

  // vertices with colour by surface kind; the route as a 0.3 m ribbon 5 cm above the terrain
  constexpr double kRibbonHalfWidth = 0.15, kRibbonLift = 0.05;
  std::vector<std::pair<Vec3f, std::uint32_t>> vertices;
  std::vector<std::array<std::int32_t, 3>> faces;
  for (const auto& o : scene.objects) {
    const auto base = static_cast<std::int32_t>(vertices.size());
    for (const Vec3f& v : o.mesh.vertices) vertices.emplace_back(v, kind_rgb(o.kind));
    for (const auto& t : o.mesh.triangles)
      faces.push_back({base + static_cast<std::int32_t>(t[0]), base + static_cast<std::int32_t>(t[1]),
                       base + static_cast<std::int32_t>(t[2])});
  }
  const auto& w = scene.route.waypoints;
  const std::size_t legs = scene.route.mode == scenes::RouteMode::Loop ? w.size() : w.size() - 1;
  for (std::size_t i = 0; w.size() >= 2 && i < legs; ++i) {
    const Vec2d a = w[i], b = w[(i + 1) % w.size()];
    const Vec2d n = Vec2d(-(b - a).y(), (b - a).x()).normalized() * kRibbonHalfWidth;
    const auto base = static_cast<std::int32_t>(vertices.size());
    for (const Vec2d& q : {Vec2d(a + n), Vec2d(a - n), Vec2d(b - n), Vec2d(b + n)})
      vertices.emplace_back(Vec3f(static_cast<float>(q.x()), static_cast<float>(q.y()),
                                  static_cast<float>(scene.terrain.height(q.x(), q.y()) + kRibbonLift)),
                            0xffeb3bu);
    faces.push_back({base, base + 1, base + 2});
    faces.push_back({base, base + 2, base + 3});
  }

  // binary little-endian PLY: x y z as float, red green blue as uchar, faces as uchar count + int indices
  std::string bytes = std::string("ply\nformat binary_little_endian 1.0\n") + kPlyMarker + "\nelement vertex " +
                      std::to_string(vertices.size()) +
                      "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n"
                      "property uchar green\nproperty uchar blue\nelement face " +
                      std::to_string(faces.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  const std::size_t header = bytes.size();
  bytes.resize(header + vertices.size() * 15 + faces.size() * 13);
  auto* p = reinterpret_cast<std::uint8_t*>(bytes.data() + header);
  for (const auto& [v, rgb] : vertices) {
    put(p, v.x()), put(p, v.y()), put(p, v.z());
    put(p, static_cast<std::uint8_t>(rgb >> 16)), put(p, static_cast<std::uint8_t>(rgb >> 8)),
        put(p, static_cast<std::uint8_t>(rgb));
  }
  for (const auto& f : faces) put(p, std::uint8_t{3}), put(p, f[0]), put(p, f[1]), put(p, f[2]);
  io::write_file(staged.staging(), bytes);
  staged.commit();
}

}  // namespace kf::sim
