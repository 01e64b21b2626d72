#pragma once
/// @file bag_writer.hpp
/// A simulated run as a ROS 1 bag (FILE.bag) or a ROS 2 bag (FILE.mcap: the same topics, frames and fields,
/// ROS 2 types, io/bag.hpp), with the topics and frames of Ouster's ROS 1 driver (ouster-lidar/ouster-ros,
/// launch/sensor.launch: sensor_frame os_sensor, lidar_frame os_lidar, imu_frame os_imu; topics of the "ouster"
/// namespace), so a ROS LiDAR-inertial system replays it as it would a recording (README "ROS bags"):
///   /ouster/points        sensor_msgs/PointCloud2, one per scan, organised rows x columns in lidar.cloud_layout,
///                         frame os_sensor (the driver's point_cloud_frame:=os_sensor: our points are in the
///                         sensor frame), stamp = the first column's time, t = ns since the stamp
///   /ouster/points2       the second returns (lidar.footprint with dual_returns only), laid out as /ouster/points:
///                         ouster-ros publishes return i on topic_for_return("points", i), "points2" for the
///                         second (src/os_ros.cpp l.47-49, src/os_cloud_nodelet.cpp l.134 at 8cd6278)
///   /ouster/imu           sensor_msgs/Imu, one per sample at imu.rate_hz, frame os_imu (the vehicle's base: our
///                         IMU sits at the base origin), covariances from the IMU model's noise densities
///   /ouster/metadata      std_msgs/String, the metadata.json text (latched), with kfsim.bag_time_offset_ns
///   /tf_static            os_sensor -> os_lidar and os_sensor -> os_imu (latched)
///   /ground_truth/sensor  nav_msgs/Odometry world -> os_sensor at every scan stamp
///   /ground_truth/base    nav_msgs/Odometry world -> base_link at the physics rate
/// Times are the simulation's plus kBagTimeOffsetNs (ROS time 0 means "unset"). Streamed message by message and
/// written under FILE.partial-PID, renamed when complete.

#include <filesystem>
#include <memory>

#include "kf/io/bag.hpp"
#include "kf/io/output.hpp"
#include "kf/sim/scenario.hpp"
#include "kf/sim/simulation.hpp"

namespace kf::sim {

/// Added to every simulated time in a bag [ns]: 1.7e9 s, 2023-11-14T22:13:20Z (recorded bags carry Unix times
/// too). Readers subtract it (metadata kfsim.bag_time_offset_ns).
inline constexpr TimeNs kBagTimeOffsetNs = 1'700'000'000LL * kNsPerSec;

/// The topics a simulated bag carries (README "ROS bags"); io::BagTopics' defaults are the same.
inline constexpr const char* kBagPointsTopic = "/ouster/points";
inline constexpr const char* kBagPoints2Topic = "/ouster/points2";  ///< second returns (dual returns only)
inline constexpr const char* kBagImuTopic = "/ouster/imu";
inline constexpr const char* kBagMetadataTopic = "/ouster/metadata";
inline constexpr const char* kBagTruthSensorTopic = "/ground_truth/sensor";
inline constexpr const char* kBagTruthBaseTopic = "/ground_truth/base";

/// Checks a bag target before any work: it must not collide with the dataset folder @p dataset written beside it
/// (io::check_bag_and_folder_apart; "" = none), and an existing FILE is replaced only with @p force, and only if
/// kfsim wrote it (io::is_kfsim_bag). Throws OutputError naming the path, or io::BagError when this build has no
/// bag support.
void check_output_bag(const std::filesystem::path& file, bool force, const std::filesystem::path& dataset = {});

/// Streams one simulated run into a bag. Any write or close error (a full disk) is an OutputError naming FILE;
/// output not committed, after an error or not, is given up and removed by the destructor, which never throws.
class BagDatasetWriter {
 public:
  /// Stages FILE.partial-PID and writes the metadata and static transforms. Throws OutputError or io::BagError.
  BagDatasetWriter(const std::filesystem::path& file, bool force, const Scenario& scenario,
                   const SensorIntrinsics& intrinsics);
  ~BagDatasetWriter();
  BagDatasetWriter(const BagDatasetWriter&) = delete;
  BagDatasetWriter& operator=(const BagDatasetWriter&) = delete;

  /// Writes one step: its IMU samples and base poses, the scan's ground truth, the cloud (recorded when the
  /// sweep ends). Throws OutputError, io::BagError, or Interrupted once SIGINT or SIGTERM arrived.
  void write(const SimulationStep& step);
  /// Closes the bag and renames it into place. Throws OutputError or Interrupted.
  void commit();

 private:
  void write_header(const Scenario& scenario, const SensorIntrinsics& intrinsics);
  void write_step(const SimulationStep& step);
  /// @p e (naming the staging file) as an error of FILE.
  io::OutputError named(const io::OutputError& e) const;

  io::StagedOutput staged_;
  std::unique_ptr<io::BagWriter> bag_;
  SensorIntrinsics intrinsics_;
  std::vector<int> shift_;        // per row, applied when destaggering
  bool destaggered_nan_ = true;   // lidar.cloud_layout
  double acc_variance_ = 0.0, gyro_variance_ = 0.0;
  io::OusterCloud cloud_;         // reused from scan to scan
  bool committed_ = false;
};

}  // namespace kf::sim
