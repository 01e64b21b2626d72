#pragma once
/// @file bag.hpp
/// ROS bags in and out, without a ROS installation or a running master. The file's extension picks the format:
///   FILE.bag   ROS 1 (Debian's librosbag-dev and message headers; optional, see KF_WITH_ROSBAG in io/CMakeLists.txt)
///   FILE.mcap  ROS 2 as rosbag2 records it: MCAP (kf/io/mcap.hpp, written from the specification), profile ros2,
///              CDR messages, ros2msg schemas, offered_qos_profiles per channel (latched: transient local);
///              always built
/// and every function below works on both (BagWriter and the readers take any other extension as ROS 1;
/// require_bag_support refuses it). Generic: our types in, our types out; the simulator's converter is
/// kf/sim/bag_writer.hpp, the runner's reader kf/reports/bag_run.hpp.
///
/// Messages as Ouster's ROS 1 driver (ouster-lidar/ouster-ros) publishes them:
///   sensor_msgs/PointCloud2  organised rows x columns, point type "original" (ouster_ros::Point,
///                            include/ouster_ros/os_point.h:20-41): x y z float32 (+ 4 pad bytes), intensity
///                            float32, t uint32 [ns since the header stamp], reflectivity uint16, ring uint16,
///                            ambient uint16, range uint32 [mm]; 48 bytes a point (EIGEN_ALIGN16), little endian
///   sensor_msgs/Imu          one message per sample; orientation unknown (covariance -1, identity quaternion)
///   std_msgs/String          the metadata JSON, latched
///   tf2_msgs/TFMessage       /tf_static, latched
///   nav_msgs/Odometry        ground truth (not published by the driver; our own topics)
/// Every ROS 1 connection carries callerid "/kfsim", an MCAP file names kfsim as its library (is_kfsim_bag uses
/// them to refuse replacing a bag kfsim did not write). Bag times are int64 ns since the Unix epoch (ros::Time
/// sec/nsec); they must be >= 0 and < 2^32 s in ROS 1, < 2^31 s in ROS 2 (builtin_interfaces/Time: int32 sec).
///
/// This header is C++17 (the ROS 1 message headers use std::allocator<void>::rebind, gone in C++20, so the
/// translation unit that includes them is compiled as C++17): it includes only kf/core/geometry.hpp.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "kf/core/geometry.hpp"

namespace kf::io {

/// True when this build reads and writes ROS 1 bags (librosbag found at configure time); every other function
/// here throws BagError saying so for a ROS 1 bag when it is false. ROS 2 bags (FILE.mcap) need nothing.
bool bag_support();

/// Bad bag input (or bag support missing from this build); the message names the file and, where there is one,
/// the topic and the message. A failed write is an OutputError (kf/io/output.hpp) instead.
class BagError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Throws BagError naming @p file when its extension is neither .bag nor .mcap, when it exists and is not a
/// regular file, or when it is a ROS 1 bag and this build has no ROS 1 support; does nothing otherwise. Every
/// command calls it before any work.
void require_bag_support(const std::filesystem::path& file);

/// The quaternion a pose is written with (x, y, z, w; normalised), and the pose read back from one. The one
/// pair of functions both the bag writer and every consumer of its poses use, so a pose that went through a bag
/// and one that did not are bit-identical after pose_from_quaternion(quaternion_of(T)).
Eigen::Vector4d quaternion_of(const Iso3d& T);
Iso3d pose_from_quaternion(const Vec3d& translation, const Eigen::Vector4d& xyzw);
/// T as a bag consumer reads it back: pose_from_quaternion(T.translation(), quaternion_of(T)).
Iso3d as_written_to_bag(const Iso3d& T);

// ---------------------------------------------------------------------------------------------------------------
// writing

/// One point of ouster_ros::Point ("original" point type), without its padding.
struct OusterPoint {
  float x = 0, y = 0, z = 0;       ///< [m], in the cloud's frame; NaN or 0 for no return
  float intensity = 0;             ///< signal [photons]
  std::uint32_t t = 0;             ///< [ns] since the cloud's header stamp
  std::uint16_t reflectivity = 0;  ///< calibrated reflectivity
  std::uint16_t ring = 0;          ///< beam (row) index
  std::uint16_t ambient = 0;       ///< ambient (near-IR) photons
  std::uint32_t range = 0;         ///< [mm], 0 for no return
};

/// An organised cloud: rows x columns points, row-major.
struct OusterCloud {
  TimeNs stamp = 0;                  ///< header stamp: the first column's time [ns since the Unix epoch]
  std::string frame_id = "os_sensor";
  int rows = 0, columns = 0;
  std::vector<OusterPoint> points;   ///< rows * columns
};

/// Any sensor_msgs/PointCloud2, field by field (for clouds that are not Ouster's: other sensors, tests).
struct RawCloud {
  struct Field {
    std::string name;
    std::uint32_t offset = 0;
    std::uint8_t datatype = 7;  ///< sensor_msgs/PointField: 1 int8, 2 uint8, 3 int16, 4 uint16, 5 int32, 6 uint32,
                                ///< 7 float32, 8 float64
  };
  TimeNs stamp = 0;             ///< [ns since the Unix epoch]
  std::string frame_id;
  std::uint32_t height = 1, width = 0, point_step = 0;
  std::vector<Field> fields;
  std::vector<std::uint8_t> data;  ///< height * width * point_step bytes, little endian
};

/// One IMU sample as a message.
struct BagImu {
  TimeNs stamp = 0;                  ///< [ns since the Unix epoch]
  std::string frame_id = "os_imu";
  Vec3d acc = Vec3d::Zero();         ///< linear_acceleration: specific force [m/s^2]
  Vec3d gyro = Vec3d::Zero();        ///< angular_velocity [rad/s]
  double acc_variance = 0.0;         ///< per axis, the diagonal of linear_acceleration_covariance [(m/s^2)^2]
  double gyro_variance = 0.0;        ///< per axis, the diagonal of angular_velocity_covariance [(rad/s)^2]
};

/// A transform of the TF tree: T_parent_child maps child-frame points into the parent frame.
struct BagTransform {
  std::string parent, child;
  Iso3d T_parent_child = Iso3d::Identity();
};

/// Writes one bag file, message by message (rosbag writes chunks as they fill: memory stays flat). Not staged:
/// the caller writes under a temporary name and renames (StagedOutput).
///
/// Any failed write or close (a full disk, an I/O error) throws OutputError naming the file, the topic and the
/// system's reason, and gives the file up: rosbag's descriptor is let go (pointed at /dev/null, so removing the
/// file frees its space) and rosbag never writes to it again; later calls throw OutputError saying so. Nothing
/// here aborts the program (rosbag::Bag alone would: its destructor closes again after a failed close).
class BagWriter {
 public:
  /// Creates (truncates) @p file. Throws OutputError naming it.
  explicit BagWriter(const std::filesystem::path& file);
  /// Closes the bag if close() did not (errors swallowed: the caller removes an unfinished file).
  ~BagWriter();
  BagWriter(const BagWriter&) = delete;
  BagWriter& operator=(const BagWriter&) = delete;

  /// sensor_msgs/PointCloud2 on @p topic, recorded at @p record_time (a driver publishes after the sweep).
  void write_cloud(const std::string& topic, const OusterCloud& cloud, TimeNs record_time);
  /// sensor_msgs/PointCloud2 as given, on @p topic, recorded at @p record_time.
  void write_raw_cloud(const std::string& topic, const RawCloud& cloud, TimeNs record_time);
  /// sensor_msgs/Imu on @p topic, recorded at its stamp.
  void write_imu(const std::string& topic, const BagImu& imu);
  /// nav_msgs/Odometry on @p topic: pose T_frame_child at @p stamp, recorded then; twist and covariances zero.
  void write_odometry(const std::string& topic, TimeNs stamp, const std::string& frame, const std::string& child,
                      const Iso3d& T_frame_child);
  /// One tf2_msgs/TFMessage on /tf_static holding @p transforms (latched), stamped and recorded at @p stamp.
  void write_static_tf(TimeNs stamp, const std::vector<BagTransform>& transforms);
  /// std_msgs/String on @p topic at @p record_time, latched when @p latched.
  void write_string(const std::string& topic, TimeNs record_time, const std::string& text, bool latched);
  /// Writes the index and closes the file; throws OutputError. Closing twice does nothing.
  void close();
  /// Gives the file up unfinished, without writing its index (for output that is being removed); never throws.
  void discard() noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::filesystem::path file_;
};

// ---------------------------------------------------------------------------------------------------------------
// reading

/// Which topics to read. Empty truth = do not score.
struct BagTopics {
  std::string points = "/ouster/points";       ///< sensor_msgs/PointCloud2 with a per-point time field
  std::string imu = "/ouster/imu";             ///< sensor_msgs/Imu
  std::string truth = "/ground_truth/sensor";  ///< nav_msgs/Odometry or geometry_msgs/PoseStamped of the cloud frame
  std::string metadata = "/ouster/metadata";   ///< std_msgs/String (optional)
  std::string tf_static = "/tf_static";        ///< tf2_msgs/TFMessage (optional)
};

/// One topic of a bag.
struct BagTopicInfo {
  std::string topic, type;
  std::uint64_t messages = 0;
};

/// What a first, cheap look at a bag finds: its topics, its static transforms, its metadata text.
struct BagInfo {
  std::vector<BagTopicInfo> topics;
  std::vector<BagTransform> static_transforms;  ///< every transform of every message on topics.tf_static
  std::string metadata;                         ///< the last message on topics.metadata ("" if none)
  std::string points_frame, imu_frame;          ///< frame_id of the first cloud and of the first IMU message
  TimeNs first_points_stamp = 0;                ///< header stamp of the first cloud [ns since the Unix epoch]
  bool has_truth = false;                       ///< topics.truth has messages
};

/// Opens @p file, lists its topics and reads the static transforms, metadata and the two frames. Throws
/// BagError naming the file for a missing file, a folder, anything but a regular file (never opened: a FIFO would
/// block), a file without a bag's version line, and (naming the topic, listing what the bag has) a points or imu
/// topic without messages or with the wrong type, or a truth topic of the wrong type.
BagInfo inspect_bag(const std::filesystem::path& file, const BagTopics& topics);

/// A cloud as the odometry reads it: its returns only, with their times.
struct BagScan {
  TimeNs stamp = 0;                        ///< header stamp [ns since the Unix epoch], or the earliest point's time
  std::string frame_id;
  std::vector<Vec3f> points;               ///< [m], the cloud's frame
  std::vector<std::uint32_t> t_offset_ns;  ///< per point, [ns] since stamp
};

/// What read_bag hands out, in bag order.
struct BagCallbacks {
  std::function<void(const BagScan&)> on_scan;
  std::function<void(const BagImu&)> on_imu;
  std::function<void(const StampedPose&)> on_truth;  ///< T_world_frame at its stamp [ns since the Unix epoch]
};

/// Streams the points, imu and truth topics of @p file in bag (record time) order. A cloud's returns are its
/// points with finite, not all-zero x y z; an organised cloud's are handed out row by row, each row in time
/// order (a destaggered Ouster cloud comes out in measurement order). Per-point time from the field t (uint32 ns
/// since the stamp: Ouster), time (float32 s since the stamp: Velodyne, LIO-SAM) or timestamp (float64 s since
/// the epoch: Hesai). Throws BagError naming the file, the topic and the message (its 0-based index on that topic)
/// for a cloud without x y z or a time field, an empty cloud (no points, or no return among them), an IMU sample
/// with a non-finite linear_acceleration or angular_velocity, and stamps that do not increase on a topic (both
/// stamps); and for what inspect_bag rejects as a file.
void read_bag(const std::filesystem::path& file, const BagTopics& topics, const BagCallbacks& callbacks);

/// Every pose on @p topic (nav_msgs/Odometry or geometry_msgs/PoseStamped: T_frame_child at its header stamp [ns
/// since the Unix epoch]), in bag order, read without touching the other topics (kfsim score reads an external
/// system's estimate, or a bag's ground truth, this way). Throws BagError naming the file and the topic for a topic
/// without messages or of another type (listing what the bag has), a pose that is not finite, and stamps that
/// do not increase strictly.
std::vector<StampedPose> read_bag_poses(const std::filesystem::path& file, const std::string& topic);

/// Checks that a bag and a folder given together (kfsim simulate --bag B --out D, kfsim run --bag B --out D) do
/// not collide: after normalisation (absolute, lexically normal, symbolic links resolved where the path exists)
/// they are not one path, and neither lies inside the other (the folder is written whole and swapped into place,
/// replacing what was there). @p folder_role names the folder in the message ("dataset folder", "run folder").
/// Throws OutputError naming both paths; does nothing when either is empty. Needs no bag support.
void check_bag_and_folder_apart(const std::filesystem::path& bag, const std::filesystem::path& folder,
                                const std::string& folder_role);

/// True when @p file is a bag whose connections kfsim wrote (callerid "/kfsim"); false for anything else.
bool is_kfsim_bag(const std::filesystem::path& file);

/// T_a_b from @p transforms (each edge usable both ways); false if the frames are not connected.
bool find_transform(const std::vector<BagTransform>& transforms, const std::string& a, const std::string& b,
                    Iso3d& T_a_b);

}  // namespace kf::io
