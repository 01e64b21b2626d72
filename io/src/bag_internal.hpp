#pragma once
// Internal to kf_io: what the two bag formats share and the interface bag.hpp's functions dispatch to by the
// file's extension (bag_format.cpp): ROS 1 bags (.bag: bag.cpp with rosbag_storage, or bag_unavailable.cpp) and
// ROS 2 bags in MCAP (.mcap: bag_mcap.cpp, always built). C++17, like bag.hpp (bag.cpp includes it).

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "kf/io/bag.hpp"

namespace kf::io::detail {

/// A bag file's format, from its extension.
enum class BagFormat { Ros1, Mcap };

/// .mcap: ROS 2 (MCAP); anything else ROS 1, whose reader says when a file is not a ROS 1 bag (unknown extensions
/// are refused by require_bag_support, which every command calls first).
BagFormat bag_format_of(const std::filesystem::path& file);

/// One format's writer behind BagWriter (the same calls, the same errors).
class FormatWriter {
 public:
  virtual ~FormatWriter() = default;
  virtual void write_cloud(const std::string& topic, const OusterCloud& cloud, TimeNs record_time) = 0;
  virtual void write_raw_cloud(const std::string& topic, const RawCloud& cloud, TimeNs record_time) = 0;
  virtual void write_imu(const std::string& topic, const BagImu& imu) = 0;
  virtual void write_odometry(const std::string& topic, TimeNs stamp, const std::string& frame,
                              const std::string& child, const Iso3d& T_frame_child) = 0;
  virtual void write_static_tf(TimeNs stamp, const std::vector<BagTransform>& transforms) = 0;
  virtual void write_string(const std::string& topic, TimeNs record_time, const std::string& text,
                            bool latched) = 0;
  virtual void close() = 0;
  virtual void discard() noexcept = 0;
};

// ROS 1 (bag.cpp; bag_unavailable.cpp throws BagError saying the build has no ROS 1 support)
bool ros1_support();
std::unique_ptr<FormatWriter> ros1_writer(const std::filesystem::path& file);
BagInfo ros1_inspect_bag(const std::filesystem::path& file, const BagTopics& topics);
void ros1_read_bag(const std::filesystem::path& file, const BagTopics& topics, const BagCallbacks& callbacks);
std::vector<StampedPose> ros1_read_bag_poses(const std::filesystem::path& file, const std::string& topic);
bool ros1_is_kfsim_bag(const std::filesystem::path& file);

// ROS 2 in MCAP (bag_mcap.cpp)
std::unique_ptr<FormatWriter> mcap_writer(const std::filesystem::path& file);
BagInfo mcap_inspect_bag(const std::filesystem::path& file, const BagTopics& topics);
void mcap_read_bag(const std::filesystem::path& file, const BagTopics& topics, const BagCallbacks& callbacks);
std::vector<StampedPose> mcap_read_bag_poses(const std::filesystem::path& file, const std::string& topic);
bool mcap_is_kfsim_bag(const std::filesystem::path& file);

// ---------------------------------------------------------------------------------------------------------------
// shared by both formats (bag_common.cpp)

/// The callerid of every connection of the ROS 1 bags kfsim writes (an MCAP bag names kfsim as its library).
inline constexpr const char* kCallerId = "/kfsim";

/// "S.NNNNNNNNN s".
std::string seconds_text(TimeNs t);
/// "FILE: topic T: message I (0-based within the topic)", @p at_topic being "FILE: topic T".
std::string message_where(const std::string& at_topic, std::size_t index);
/// "x, y, z" of a vector, non-finite values as nan, inf, -inf.
std::string vector_text(const Vec3d& v);
/// "the bag has /a (type, N) /b (type, M)".
std::string topics_text(const std::vector<BagTopicInfo>& topics);
/// Checks that @p name has messages of one of @p types; false if it is absent and @p optional. Throws BagError
/// naming @p file, the role and the topic, listing what the bag has.
bool check_topic(const std::filesystem::path& file, const std::vector<BagTopicInfo>& topics, const std::string& role,
                 const std::string& name, const std::vector<std::string>& types, bool optional);
/// Throws BagError naming @p file unless it is an existing regular file (never opened: a FIFO would block).
void check_regular_bag_file(const std::filesystem::path& file);

/// ouster_ros::Point's layout (include/ouster_ros/os_point.h:20-41): PCL_ADD_POINT4D puts x y z and a pad float
/// in the first 16 bytes; EIGEN_ALIGN16 rounds the 36 bytes of fields up to 48.
inline constexpr std::uint32_t kPointStep = 48;
/// The fields of an Ouster cloud, as the driver declares them (datatype per sensor_msgs/PointField).
std::vector<RawCloud::Field> ouster_fields();
/// @p cloud's points in ouster_ros::Point's layout (little endian), into @p data (resized).
void pack_ouster_points(const OusterCloud& cloud, std::vector<std::uint8_t>& data);

/// A sensor_msgs/PointCloud2 of either format, its data not copied.
struct CloudView {
  TimeNs stamp = 0;
  std::string frame_id;
  std::uint32_t height = 0, width = 0, point_step = 0, row_step = 0;
  bool is_bigendian = false;
  std::vector<RawCloud::Field> fields;
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;  ///< bytes at data
};

/// Fails unless stamps on one topic increase (strictly when @p strict).
class StampOrder {
 public:
  StampOrder(std::string where, bool strict) : where_(std::move(where)), strict_(strict) {}
  void check(TimeNs t);

 private:
  std::string where_;
  bool strict_;
  TimeNs last_ = 0;
  std::size_t count_ = 0;
};

/// Message @p index of a points topic as a scan (see read_bag), checked: stamped after the previous one (@p order),
/// not empty, with x y z and a time field, at least one return. Throws BagError naming @p at_topic and the index.
BagScan checked_scan(const CloudView& cloud, const std::string& at_topic, std::size_t index, StampOrder& order);
/// @p s, message @p index of an IMU topic, checked: stamped no earlier than the previous one, finite readings.
const BagImu& checked_imu(const BagImu& s, const std::string& at_topic, std::size_t index, StampOrder& order);

}  // namespace kf::io::detail
