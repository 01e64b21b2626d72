#pragma once
/// @file dataset.hpp
/// A dataset folder a SLAM engineer can open with ordinary tools:
///   scans/NNNNNN.pcd          organised scan (rows x columns), fields x y z intensity t reflectivity ring ambient
///                             range, sensor frame, binary PCD, laid out as lidar.cloud_layout says:
///                             destaggered_nan (Ouster ROS driver >= 0.13: columns aligned in azimuth, NaN x y z
///                             for no return) or staggered_zero (driver <= 0.9: measurement order, zeros)
///   truth/NNNNNN.pcd          per pixel, same layout: x y z (noiseless hit point, sensor frame; NaN or zero for
///                             a miss) range_true normal_x normal_y normal_z (world) object_id primitive_id
///   truth/NNNNNN_columns.tum  T_world_sensor at every column time
///   poses_tum.txt, poses_kitti.txt, times.txt   ground-truth T_world_sensor at each scan stamp
///   base_poses_tum.txt        ground-truth T_world_base at the physics rate
///   imu.csv                   IMU samples (base frame)
///   metadata.json             Ouster-style sensor metadata
///   scene.json                scene summary (objects, degenerate axis, route)
///   manifest.json             scenario, seed, versions, counts, vehicle status, content hash (written last)
/// Everything is written under DIR.partial-PID and swapped into place only when complete (see output.hpp);
/// every write and close is checked, and any failure (a full disk) fails the run, naming the file.

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "kf/io/output.hpp"
#include "kf/sim/scenario.hpp"
#include "kf/sim/simulation.hpp"

namespace kf::sim {

/// Checks an output folder before any work: check_output(normalise_output_path(dir), force, Folder, marker).
/// Refuses an existing non-empty DIR unless @p force, and a folder without the kfsim @p marker file (not one of
/// our outputs) even with force. Throws OutputError naming the path.
void check_output_dir(const std::filesystem::path& dir, bool force, const char* marker = "dataset");

/// Ouster's destaggering shift of each row, round(azimuth_i [deg] * W / 360) [columns]: pixel (row i, measurement
/// column m) goes to column (m + shift_i) mod W, so that every column of the destaggered image looks along one
/// azimuth.
std::vector<int> pixel_shift_by_row(const SensorIntrinsics& intrinsics);

/// Streams one dataset to disk. Not committed output is removed by the destructor.
class DatasetWriter {
 public:
  /// Creates DIR.partial-PID next to @p dir and writes metadata.json and scene.json. Throws OutputError.
  DatasetWriter(const std::filesystem::path& dir, bool force, const Scenario& scenario,
                const SensorIntrinsics& intrinsics, const scenes::Scene& scene);
  ~DatasetWriter();
  DatasetWriter(const DatasetWriter&) = delete;
  DatasetWriter& operator=(const DatasetWriter&) = delete;

  /// Writes one step's scan, truth, poses and IMU samples. Throws OutputError, or Interrupted once SIGINT or
  /// SIGTERM arrived.
  void write(const SimulationStep& step);
  /// Closes the streams, writes manifest.json (with the content hash) and swaps the folder into place.
  /// Returns the hash. Throws OutputError or Interrupted.
  std::string commit(const SimulationSummary& summary);

 private:
  io::StagedOutput staged_;
  SensorIntrinsics intrinsics_;
  std::vector<int> shift_;                 // per row, applied when destaggering
  bool destaggered_nan_ = true;            // lidar.cloud_layout
  std::vector<float> ray_origin_, ray_direction_;  // per measurement pixel, sensor frame, xyz interleaved
  nlohmann::json scenario_json_;
  io::OutFile tum_, kitti_, times_, base_, imu_;
};

/// Content hash (XXH3-128, hex) of every file under @p dir except manifest.json, in sorted path order, over
/// paths and bytes.
std::string content_hash(const std::filesystem::path& dir);

/// Ouster-style metadata (non-legacy format, the seven sections Ouster's SDK requires) for a sensor mounted at
/// @p T_base_sensor; imu.csv is in the base frame, so imu_to_sensor_transform is T_sensor_base. @p cloud_layout
/// (lidar.cloud_layout) is recorded in the "kfsim" section.
nlohmann::json ouster_metadata(const SensorIntrinsics& intrinsics, const Iso3d& T_base_sensor,
                               const std::string& cloud_layout = "destaggered_nan");

/// The comment line every PLY kfsim writes carries; an existing file is replaced (with force) only if it has it.
inline constexpr const char* kPlyMarker = "comment kfsim scene export";

/// Writes the scene's triangles (coloured by surface kind) and its route (a thin raised ribbon) as binary PLY
/// (vertex x y z red green blue, triangle faces), staged under FILE.partial-PID. An existing @p file is replaced
/// only with @p force and only if kfsim wrote it. Throws OutputError or Interrupted.
void export_scene_ply(const scenes::Scene& scene, const std::filesystem::path& file, bool force);

}  // namespace kf::sim
