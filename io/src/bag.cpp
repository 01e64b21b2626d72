// bag.hpp with ROS 1's rosbag_storage and message headers. Compiled as C++17 (see bag.hpp); links
// rosbag_storage, roscpp_serialization, rostime, cpp_common, console_bridge (io/CMakeLists.txt).
// Facts about the driver's messages cite ouster-lidar/ouster-ros (ROS 1 branch, files at the commits the
// search tool holds): src/os_ros.cpp 00c47b1, src/lidar_packet_handler.h and src/point_cloud_processor.h 059cfb0,
// include/ouster_ros/os_point.h 177f40c, launch/sensor.launch 0421b1a.
#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/String.h>
#include <tf2_msgs/TFMessage.h>

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <map>
#include <optional>

#include "bag_internal.hpp"
#include "kf/io/bag.hpp"
#include "kf/io/output.hpp"

namespace kf::io {
namespace fs = std::filesystem;
using namespace detail;
namespace {

ros::Time to_ros(TimeNs t, const fs::path& file) {
  constexpr TimeNs kMax = static_cast<TimeNs>(std::numeric_limits<std::uint32_t>::max()) * kNsPerSec;
  if (t < 0 || t >= kMax)
    throw BagError(file.string() + ": time " + std::to_string(t) + " ns cannot be a ROS time (0 .. 2^32 s)");
  return ros::Time(static_cast<std::uint32_t>(t / kNsPerSec), static_cast<std::uint32_t>(t % kNsPerSec));
}

TimeNs from_ros(const ros::Time& t) { return static_cast<TimeNs>(t.sec) * kNsPerSec + static_cast<TimeNs>(t.nsec); }

/// The connection header rosbag records for a topic: what a publisher would send, with our callerid.
template <class M>
boost::shared_ptr<ros::M_string> connection_header(const std::string& topic, bool latched) {
  auto h = boost::make_shared<ros::M_string>();
  (*h)["topic"] = topic;
  (*h)["type"] = ros::message_traits::datatype<M>();
  (*h)["md5sum"] = ros::message_traits::md5sum<M>();
  (*h)["message_definition"] = ros::message_traits::definition<M>();
  (*h)["callerid"] = kCallerId;
  if (latched) (*h)["latching"] = "1";
  return h;
}

geometry_msgs::Quaternion to_msg(const Eigen::Vector4d& q) {
  geometry_msgs::Quaternion m;
  m.x = q[0], m.y = q[1], m.z = q[2], m.w = q[3];
  return m;
}

Iso3d from_msg(const geometry_msgs::Point& p, const geometry_msgs::Quaternion& q) {
  return pose_from_quaternion(Vec3d(p.x, p.y, p.z), Eigen::Vector4d(q.x, q.y, q.z, q.w));
}

sensor_msgs::PointField point_field(const char* name, std::uint32_t offset, std::uint8_t datatype) {
  sensor_msgs::PointField f;
  f.name = name;
  f.offset = offset;
  f.datatype = datatype;
  f.count = 1;
  return f;
}

/// Checks that @p file can be a bag before rosbag opens it: opening a FIFO would block, and rosbag says "no such
/// file" or "Error reading version line" for a folder, a device or a text file. Throws BagError naming it.
void check_bag_file(const fs::path& file) {
  check_regular_bag_file(file);

  // the version line rosbag reads first: V2.0, or V1.2 (which rosbag reads too)
  char head[16] = {};
  std::FILE* f = std::fopen(file.c_str(), "rb");
  if (f == nullptr) throw BagError(file.string() + ": cannot open: " + std::strerror(errno));
  const std::size_t n = std::fread(head, 1, sizeof(head) - 1, f);
  std::fclose(f);
  const std::string line(head, n);
  if (line.rfind("#ROSBAG V2.0\n", 0) != 0 && line.rfind("#ROSRECORD V1.2\n", 0) != 0)
    throw BagError(file.string() + ": is not a ROS bag: no '#ROSBAG V2.0' header in its first bytes");
}

rosbag::Bag open_for_reading(const fs::path& file) {
  check_bag_file(file);
  rosbag::Bag bag;
  try {
    bag.open(file.string(), rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    throw BagError(file.string() + ": not a ROS 1 bag (rosbag: " + e.what() + ")");
  }
  return bag;
}

std::vector<BagTopicInfo> list_topics(const rosbag::Bag& bag) {
  std::vector<BagTopicInfo> topics;
  rosbag::View all(bag);
  for (const rosbag::ConnectionInfo* c : all.getConnections()) {
    auto it = std::find_if(topics.begin(), topics.end(), [&](const BagTopicInfo& t) { return t.topic == c->topic; });
    if (it == topics.end()) topics.push_back({c->topic, c->datatype, 0});
  }
  for (BagTopicInfo& t : topics) t.messages = rosbag::View(bag, rosbag::TopicQuery(t.topic)).size();
  std::sort(topics.begin(), topics.end(), [](const auto& a, const auto& b) { return a.topic < b.topic; });
  return topics;
}

/// A pose message (nav_msgs/Odometry or geometry_msgs/PoseStamped) as a stamped pose; another type is an error
/// naming @p at_topic.
StampedPose pose_message(const rosbag::MessageInstance& mi, const std::string& at_topic) {
  StampedPose p;
  if (const auto o = mi.instantiate<nav_msgs::Odometry>()) {
    p.t = from_ros(o->header.stamp);
    p.T = from_msg(o->pose.pose.position, o->pose.pose.orientation);
  } else if (const auto s = mi.instantiate<geometry_msgs::PoseStamped>()) {
    p.t = from_ros(s->header.stamp);
    p.T = from_msg(s->pose.position, s->pose.orientation);
  } else {
    throw BagError(at_topic + ": not a nav_msgs/Odometry or geometry_msgs/PoseStamped");
  }
  return p;
}

/// Message @p index of a points topic as a scan, checked: a sensor_msgs/PointCloud2 stamped after the previous
/// one, not empty, with at least one return.
BagScan scan_message(const rosbag::MessageInstance& mi, const std::string& at_topic, std::size_t index,
                     StampOrder& order) {
  const auto cloud = mi.instantiate<sensor_msgs::PointCloud2>();
  if (!cloud) throw BagError(message_where(at_topic, index) + ": not a sensor_msgs/PointCloud2");
  CloudView view;
  view.stamp = from_ros(cloud->header.stamp);
  view.frame_id = cloud->header.frame_id;
  view.height = cloud->height, view.width = cloud->width;
  view.point_step = cloud->point_step, view.row_step = cloud->row_step;
  view.is_bigendian = cloud->is_bigendian != 0;
  for (const sensor_msgs::PointField& f : cloud->fields) view.fields.push_back({f.name, f.offset, f.datatype});
  view.data = cloud->data.data();
  view.size = cloud->data.size();
  return checked_scan(view, at_topic, index, order);
}

/// Message @p index of an IMU topic, checked: a sensor_msgs/Imu stamped no earlier than the previous one, with
/// finite readings.
BagImu imu_message(const rosbag::MessageInstance& mi, const std::string& at_topic, std::size_t index,
                   StampOrder& order) {
  const auto m = mi.instantiate<sensor_msgs::Imu>();
  if (!m) throw BagError(message_where(at_topic, index) + ": not a sensor_msgs/Imu");
  BagImu s;
  s.stamp = from_ros(m->header.stamp);
  s.frame_id = m->header.frame_id;
  s.acc = Vec3d(m->linear_acceleration.x, m->linear_acceleration.y, m->linear_acceleration.z);
  s.gyro = Vec3d(m->angular_velocity.x, m->angular_velocity.y, m->angular_velocity.z);
  s.acc_variance = m->linear_acceleration_covariance[0];
  s.gyro_variance = m->angular_velocity_covariance[0];
  return checked_imu(s, at_topic, index, order);
}

/// Runs @p read over an open bag, rosbag's and ROS's exceptions turned into BagErrors naming @p file.
template <class Read>
void reading_messages(const fs::path& file, Read&& read) {
  try {
    read();
  } catch (const rosbag::BagException& e) {
    throw BagError(file.string() + ": cannot read the bag (rosbag: " + e.what() + ")");
  } catch (const ros::Exception& e) {
    throw BagError(file.string() + ": cannot decode a message (" + e.what() + ")");
  }
}

/// What rosbag's open file is, found by the inode it opened: the descriptor under its FILE.
struct OpenedFile {
  int fd = -1;  // -1: not found (no /proc, or more than one descriptor on the file)
  dev_t dev = 0;
  ino_t ino = 0;
};

/// The one read-write descriptor of this process open on @p file, or none.
OpenedFile find_descriptor(const fs::path& file) {
  OpenedFile found;
  struct stat want {};
  if (::stat(file.c_str(), &want) != 0) return found;
  DIR* dir = ::opendir("/proc/self/fd");
  if (dir == nullptr) return found;
  int matches = 0;
  while (const dirent* e = ::readdir(dir)) {
    char* end = nullptr;
    const long fd = std::strtol(e->d_name, &end, 10);
    struct stat st {};
    if (end == e->d_name || *end != '\0' || fd == ::dirfd(dir) || ::fstat(static_cast<int>(fd), &st) != 0) continue;
    if (st.st_dev != want.st_dev || st.st_ino != want.st_ino) continue;
    if ((::fcntl(static_cast<int>(fd), F_GETFL) & O_ACCMODE) != O_RDWR) continue;
    ++matches;
    found = {static_cast<int>(fd), st.st_dev, st.st_ino};
  }
  ::closedir(dir);
  return matches == 1 ? found : OpenedFile{};
}

/// True while @p f.fd is still the descriptor found (fclose has not closed it, nothing reuses its number).
bool still_open(const OpenedFile& f) {
  struct stat st {};
  return f.fd >= 0 && ::fstat(f.fd, &st) == 0 && st.st_dev == f.dev && st.st_ino == f.ino;
}

/// Bags given up after an error whose own close could not run safely: kept reachable, never destroyed.
std::vector<rosbag::Bag*>& abandoned_bags() {
  static auto* bags = new std::vector<rosbag::Bag*>;
  return *bags;
}

/// " (the system's reason)" for @p error, "" for none.
std::string system_reason(int error) { return error == 0 ? "" : std::string(" (") + std::strerror(error) + ")"; }

/// BagWriter for ROS 1 bags.
class Ros1Writer : public FormatWriter {
 public:
  explicit Ros1Writer(const fs::path& file);
  ~Ros1Writer() override;
  void write_cloud(const std::string& topic, const OusterCloud& cloud, TimeNs record_time) override;
  void write_raw_cloud(const std::string& topic, const RawCloud& cloud, TimeNs record_time) override;
  void write_imu(const std::string& topic, const BagImu& imu) override;
  void write_odometry(const std::string& topic, TimeNs stamp, const std::string& frame, const std::string& child,
                      const Iso3d& T_frame_child) override;
  void write_static_tf(TimeNs stamp, const std::vector<BagTransform>& transforms) override;
  void write_string(const std::string& topic, TimeNs record_time, const std::string& text, bool latched) override;
  void close() override;
  void discard() noexcept override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  fs::path file_;
};

}  // namespace

bool detail::ros1_support() { return true; }
std::unique_ptr<FormatWriter> detail::ros1_writer(const fs::path& file) { return std::make_unique<Ros1Writer>(file); }

// ---------------------------------------------------------------------------------------------------------------
// writing

// rosbag::Bag closes from its destructor, and closing writes the index: after a write or close that threw, that
// second close writes again (throwing from a destructor: std::terminate), and after a failed fclose it seeks on a
// freed FILE. So the Bag is held by pointer and, after any error, abandoned: its descriptor is pointed at
// /dev/null and the Bag closed there (nothing reaches the disk, the FILE is freed, the file's space is released
// once its name is removed), or, when the descriptor is no longer rosbag's, the Bag is never touched again.
struct Ros1Writer::Impl {
  std::unique_ptr<rosbag::Bag> bag = std::make_unique<rosbag::Bag>();
  OpenedFile opened;
  std::string failure;             // the first error; the bag has been abandoned ("" = none)
  sensor_msgs::PointCloud2 cloud;  // reused: its data buffer keeps its size from scan to scan
  std::map<std::string, boost::shared_ptr<ros::M_string>> headers;

  /// Throws OutputError once an earlier error gave the bag up, or once it is closed.
  void check_usable(const fs::path& file) const {
    if (!failure.empty())
      throw OutputError(file.string() + ": not written after an earlier error (" + failure + ")");
    if (!bag) throw OutputError(file.string() + ": written after close()");
  }

  /// Gives the bag up after an error; never throws.
  void abandon() noexcept {
    if (!bag) return;
    if (!bag->isOpen()) {
      bag.reset();
      return;
    }
    if (still_open(opened)) {
      const int null = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
      const bool redirected = null >= 0 && ::dup2(null, opened.fd) == opened.fd;
      if (null >= 0) ::close(null);
      if (redirected) {
        try {
          bag->close();
          bag.reset();
          return;
        } catch (...) {
          // closing into /dev/null failed: given up below
        }
      }
    }
    try {
      abandoned_bags().push_back(bag.get());
    } catch (...) {
      // out of memory: leaked unreachable, which is still safe
    }
    (void)bag.release();
  }

  /// Records @p what as the failure, abandons the bag and throws OutputError naming @p file.
  [[noreturn]] void fail(const fs::path& file, const std::string& what, int error) {
    if (failure.empty()) failure = what + system_reason(error);
    abandon();
    throw OutputError(file.string() + ": " + what + system_reason(error));
  }

  template <class M>
  void write(const fs::path& file, const std::string& topic, TimeNs record_time, const M& message, bool latched) {
    check_usable(file);
    auto& h = headers[topic];
    if (!h) h = connection_header<M>(topic, latched);
    const ros::Time time = to_ros(record_time, file);
    errno = 0;
    try {
      bag->write(topic, time, message, h);
    } catch (const rosbag::BagException& e) {
      const int error = errno;
      fail(file, "topic " + topic + ": cannot write: " + e.what(), error);
    }
  }
};

Ros1Writer::Ros1Writer(const fs::path& file) : impl_(std::make_unique<Impl>()), file_(file) {
  errno = 0;
  try {
    impl_->bag->open(file.string(), rosbag::bagmode::Write);
  } catch (const rosbag::BagException& e) {
    const int error = errno;
    impl_->opened = find_descriptor(file);  // fopen may have succeeded, the first write failed
    impl_->fail(file, std::string("cannot create the bag: ") + e.what(), error);
  }
  impl_->opened = find_descriptor(file);
}

Ros1Writer::~Ros1Writer() {
  if (!impl_ || !impl_->bag) return;
  try {
    if (impl_->bag->isOpen()) impl_->bag->close();
  } catch (...) {
    // the unfinished file is removed by its StagedOutput
    impl_->abandon();
  }
}

void Ros1Writer::discard() noexcept {
  if (!impl_) return;
  if (impl_->failure.empty()) impl_->failure = "discarded";
  impl_->abandon();
}

void Ros1Writer::write_cloud(const std::string& topic, const OusterCloud& in, TimeNs record_time) {
  // header and layout as the driver sets them: the stamp is the first column's time (lidar_packet_handler.h
  // compute_scan_ts_0/_n), t is each column's time minus that stamp (point_cloud_compose.h, scan_to_cloud_f),
  // the frame is the cloud's (point_cloud_processor.h process(): header.stamp = msg_ts, header.frame_id = frame)
  sensor_msgs::PointCloud2& m = impl_->cloud;
  m.header.stamp = to_ros(in.stamp, file_);
  m.header.frame_id = in.frame_id;
  m.height = static_cast<std::uint32_t>(in.rows);
  m.width = static_cast<std::uint32_t>(in.columns);
  if (m.fields.empty())
    for (const RawCloud::Field& f : ouster_fields())
      m.fields.push_back(point_field(f.name.c_str(), f.offset, f.datatype));
  m.is_bigendian = false;
  m.point_step = kPointStep;
  m.row_step = kPointStep * m.width;
  m.is_dense = false;  // no-return pixels are kept (NaN or zero)
  if (in.points.size() != static_cast<std::size_t>(in.rows) * static_cast<std::size_t>(in.columns))
    throw BagError(file_.string() + ": topic " + topic + ": cloud of " + std::to_string(in.points.size()) +
                   " points is not rows x columns");
  pack_ouster_points(in, m.data);
  impl_->write(file_, topic, record_time, m, false);
}

void Ros1Writer::write_raw_cloud(const std::string& topic, const RawCloud& in, TimeNs record_time) {
  sensor_msgs::PointCloud2 m;
  m.header.stamp = to_ros(in.stamp, file_);
  m.header.frame_id = in.frame_id;
  m.height = in.height;
  m.width = in.width;
  for (const RawCloud::Field& f : in.fields) m.fields.push_back(point_field(f.name.c_str(), f.offset, f.datatype));
  m.is_bigendian = false;
  m.point_step = in.point_step;
  m.row_step = in.point_step * in.width;
  m.is_dense = false;
  m.data = in.data;
  impl_->write(file_, topic, record_time, m, false);
}

void Ros1Writer::write_imu(const std::string& topic, const BagImu& in) {
  // the driver's message (src/os_ros.cpp packet_to_imu_msgs, lines 77-84): no orientation (covariance all -1,
  // identity quaternion); it fills fixed covariances, linear_acceleration diag 0.01 and angular_velocity diag
  // 6e-4, where we put our IMU model's per-sample white-noise variances (the caller's acc/gyro_variance)
  sensor_msgs::Imu m;
  m.header.stamp = to_ros(in.stamp, file_);
  m.header.frame_id = in.frame_id;
  m.orientation.w = 1.0;
  m.orientation_covariance.fill(-1.0);
  m.linear_acceleration.x = in.acc.x(), m.linear_acceleration.y = in.acc.y(), m.linear_acceleration.z = in.acc.z();
  m.angular_velocity.x = in.gyro.x(), m.angular_velocity.y = in.gyro.y(), m.angular_velocity.z = in.gyro.z();
  m.linear_acceleration_covariance.fill(0.0);
  m.angular_velocity_covariance.fill(0.0);
  for (int i = 0; i < 3; ++i) {
    m.linear_acceleration_covariance[static_cast<std::size_t>(4 * i)] = in.acc_variance;
    m.angular_velocity_covariance[static_cast<std::size_t>(4 * i)] = in.gyro_variance;
  }
  impl_->write(file_, topic, in.stamp, m, false);
}

void Ros1Writer::write_odometry(const std::string& topic, TimeNs stamp, const std::string& frame,
                               const std::string& child, const Iso3d& T_frame_child) {
  nav_msgs::Odometry m;
  m.header.stamp = to_ros(stamp, file_);
  m.header.frame_id = frame;
  m.child_frame_id = child;
  const Vec3d t = T_frame_child.translation();
  m.pose.pose.position.x = t.x(), m.pose.pose.position.y = t.y(), m.pose.pose.position.z = t.z();
  m.pose.pose.orientation = to_msg(quaternion_of(T_frame_child));
  impl_->write(file_, topic, stamp, m, false);
}

void Ros1Writer::write_static_tf(TimeNs stamp, const std::vector<BagTransform>& transforms) {
  // as the driver's static broadcaster sends them (src/os_transforms_broadcaster.h; transform_to_tf_msg in
  // src/os_ros.cpp turns the metadata's 4x4 matrices, translation in mm, into metres)
  tf2_msgs::TFMessage m;
  for (const BagTransform& x : transforms) {
    geometry_msgs::TransformStamped s;
    s.header.stamp = to_ros(stamp, file_);
    s.header.frame_id = x.parent;
    s.child_frame_id = x.child;
    const Vec3d t = x.T_parent_child.translation();
    s.transform.translation.x = t.x(), s.transform.translation.y = t.y(), s.transform.translation.z = t.z();
    s.transform.rotation = to_msg(quaternion_of(x.T_parent_child));
    m.transforms.push_back(s);
  }
  impl_->write(file_, "/tf_static", stamp, m, true);
}

void Ros1Writer::write_string(const std::string& topic, TimeNs record_time, const std::string& text, bool latched) {
  std_msgs::String m;
  m.data = text;
  impl_->write(file_, topic, record_time, m, latched);
}

void Ros1Writer::close() {
  if (!impl_->bag && impl_->failure.empty()) return;  // closed already
  impl_->check_usable(file_);
  errno = 0;
  try {
    impl_->bag->close();
    impl_->bag.reset();
  } catch (const rosbag::BagException& e) {
    const int error = errno;
    impl_->fail(file_, std::string("cannot finish the bag: ") + e.what(), error);
  }
}

// ---------------------------------------------------------------------------------------------------------------
// reading

BagInfo detail::ros1_inspect_bag(const fs::path& file, const BagTopics& topics) {
  rosbag::Bag bag = open_for_reading(file);
  BagInfo info;
  info.topics = list_topics(bag);

  // the two topics the odometry needs, and the optional ones checked for type
  check_topic(file, info.topics, "points", topics.points, {"sensor_msgs/PointCloud2"}, false);
  check_topic(file, info.topics, "imu", topics.imu, {"sensor_msgs/Imu"}, false);
  info.has_truth = !topics.truth.empty() &&
                   check_topic(file, info.topics, "truth", topics.truth,
                               {"nav_msgs/Odometry", "geometry_msgs/PoseStamped"}, true);
  const bool has_tf = !topics.tf_static.empty() &&
                      check_topic(file, info.topics, "tf_static", topics.tf_static, {"tf2_msgs/TFMessage"}, true);
  const bool has_metadata = !topics.metadata.empty() &&
                            check_topic(file, info.topics, "metadata", topics.metadata, {"std_msgs/String"}, true);

  // static transforms and metadata (small, latched), the frames of the first cloud and imu message
  if (has_tf)
    for (const rosbag::MessageInstance& mi : rosbag::View(bag, rosbag::TopicQuery(topics.tf_static))) {
      // the message held while its transforms are read (a member of the temporary would be freed first)
      const auto message = mi.instantiate<tf2_msgs::TFMessage>();
      if (!message) continue;
      for (const auto& s : message->transforms) {
        const auto& t = s.transform.translation;
        const auto& q = s.transform.rotation;
        info.static_transforms.push_back(
            {s.header.frame_id, s.child_frame_id,
             pose_from_quaternion(Vec3d(t.x, t.y, t.z), Eigen::Vector4d(q.x, q.y, q.z, q.w))});
      }
    }
  if (has_metadata)
    for (const rosbag::MessageInstance& mi : rosbag::View(bag, rosbag::TopicQuery(topics.metadata)))
      info.metadata = mi.instantiate<std_msgs::String>()->data;
  for (const rosbag::MessageInstance& mi : rosbag::View(bag, rosbag::TopicQuery(topics.points))) {
    const auto cloud = mi.instantiate<sensor_msgs::PointCloud2>();
    info.points_frame = cloud->header.frame_id;
    info.first_points_stamp = from_ros(cloud->header.stamp);
    break;
  }
  for (const rosbag::MessageInstance& mi : rosbag::View(bag, rosbag::TopicQuery(topics.imu))) {
    info.imu_frame = mi.instantiate<sensor_msgs::Imu>()->header.frame_id;
    break;
  }
  return info;
}

void detail::ros1_read_bag(const fs::path& file, const BagTopics& topics, const BagCallbacks& callbacks) {
  rosbag::Bag bag = open_for_reading(file);
  std::vector<std::string> wanted{topics.points, topics.imu};
  if (!topics.truth.empty()) wanted.push_back(topics.truth);
  const std::string at = file.string() + ": topic ";
  StampOrder points_order(at + topics.points, true), imu_order(at + topics.imu, false),
      truth_order(at + topics.truth, false);

  // one pass in record-time order; each message checked (stamp, values), converted and handed out; the indices
  // count messages per topic, from 0, for errors
  std::size_t points_index = 0, imu_index = 0;
  reading_messages(file, [&] {
    for (const rosbag::MessageInstance& mi : rosbag::View(bag, rosbag::TopicQuery(wanted))) {
      const std::string& topic = mi.getTopic();
      if (topic == topics.points) {
        // checked also when nobody listens
        const BagScan scan = scan_message(mi, at + topic, points_index++, points_order);
        if (callbacks.on_scan) callbacks.on_scan(scan);
      } else if (topic == topics.imu) {
        const BagImu s = imu_message(mi, at + topic, imu_index++, imu_order);
        if (callbacks.on_imu) callbacks.on_imu(s);
      } else if (topic == topics.truth) {
        const StampedPose p = pose_message(mi, at + topic);
        truth_order.check(p.t);
        if (callbacks.on_truth) callbacks.on_truth(p);
      }
    }
  });
}

std::vector<StampedPose> detail::ros1_read_bag_poses(const fs::path& file, const std::string& topic) {
  rosbag::Bag bag = open_for_reading(file);
  check_topic(file, list_topics(bag), "poses", topic, {"nav_msgs/Odometry", "geometry_msgs/PoseStamped"}, false);
  const std::string at = file.string() + ": topic ";
  StampOrder order(at + topic, true);
  std::vector<StampedPose> poses;
  reading_messages(file, [&] {
    for (const rosbag::MessageInstance& mi : rosbag::View(bag, rosbag::TopicQuery(topic))) {
      const StampedPose p = pose_message(mi, at + topic);
      if (!p.T.matrix().allFinite())
        throw BagError(message_where(at + topic, poses.size()) + ": the pose is not finite");
      order.check(p.t);
      poses.push_back(p);
    }
  });
  return poses;
}

bool detail::ros1_is_kfsim_bag(const fs::path& file) {
  try {
    rosbag::Bag bag;
    bag.open(file.string(), rosbag::bagmode::Read);
    rosbag::View all(bag);
    const auto connections = all.getConnections();
    if (connections.empty()) return false;
    for (const rosbag::ConnectionInfo* c : connections) {
      if (!c->header) return false;
      const auto it = c->header->find("callerid");
      if (it == c->header->end() || it->second != kCallerId) return false;
    }
    return true;
  } catch (...) {
    return false;
  }
}

}  // namespace kf::io
