// ROS 2 bags in MCAP (FILE.mcap): the messages of bag.hpp CDR-encoded as rosbag2 records them (profile "ros2",
// message encoding "cdr", schemas "ros2msg" holding each type's definition with its dependencies), in the
// container of kf/io/mcap.hpp. Needs no ROS library.
//
// CDR here is XCDR1 ("plain CDR") little endian, as Fast DDS and Cyclone DDS serialise ROS 2 messages: a 4-byte
// encapsulation header 00 01 00 00, then the fields in order, each primitive aligned to its size (8 at most)
// counted from the end of that header; strings as uint32 length (with the terminating NUL) + bytes + NUL;
// sequences as uint32 count + elements; fixed arrays as their elements.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "bag_internal.hpp"
#include "kf/io/mcap.hpp"
#include "kf/io/output.hpp"

namespace kf::io::detail {
namespace fs = std::filesystem;
namespace {

// ---------------------------------------------------------------------------------------------------------------
// message definitions (ros2msg): the type's fields, then each dependency after a line of 80 '=' and "MSG: TYPE"

const char* const kTime = "int32 sec\nuint32 nanosec\n";
const char* const kHeader = "builtin_interfaces/Time stamp\nstring frame_id\n";
const char* const kVector3 = "float64 x\nfloat64 y\nfloat64 z\n";
const char* const kPoint = "float64 x\nfloat64 y\nfloat64 z\n";
const char* const kQuaternion = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const char* const kPose = "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n";
const char* const kTransform = "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n";
const char* const kTwist = "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n";

/// One message type: its ROS 2 name and its ros2msg schema text.
struct MsgType {
  const char* name;
  std::string definition;
};

/// @p fields followed by the dependencies, each as "MSG: pkg/Type" and its fields.
std::string definition(const std::string& fields, const std::vector<std::pair<const char*, const char*>>& deps) {
  std::string d = fields;
  for (const auto& [type, text] : deps)
    d.append(std::string(80, '=')).append("\nMSG: ").append(type).append("\n").append(text);
  return d;
}

const MsgType& point_cloud2_type() {
  static const MsgType t{
      "sensor_msgs/msg/PointCloud2",
      definition("std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\n"
                 "bool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n",
                 {{"std_msgs/Header", kHeader},
                  {"builtin_interfaces/Time", kTime},
                  {"sensor_msgs/PointField",
                   "uint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\nuint8 UINT32=6\n"
                   "uint8 FLOAT32=7\nuint8 FLOAT64=8\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n"}})};
  return t;
}

const MsgType& imu_type() {
  static const MsgType t{
      "sensor_msgs/msg/Imu",
      definition("std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
                 "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
                 "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
                 {{"std_msgs/Header", kHeader},
                  {"builtin_interfaces/Time", kTime},
                  {"geometry_msgs/Quaternion", kQuaternion},
                  {"geometry_msgs/Vector3", kVector3}})};
  return t;
}

const MsgType& odometry_type() {
  static const MsgType t{
      "nav_msgs/msg/Odometry",
      definition("std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
                 "geometry_msgs/TwistWithCovariance twist\n",
                 {{"std_msgs/Header", kHeader},
                  {"builtin_interfaces/Time", kTime},
                  {"geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose pose\nfloat64[36] covariance\n"},
                  {"geometry_msgs/Pose", kPose},
                  {"geometry_msgs/Point", kPoint},
                  {"geometry_msgs/Quaternion", kQuaternion},
                  {"geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist twist\nfloat64[36] covariance\n"},
                  {"geometry_msgs/Twist", kTwist},
                  {"geometry_msgs/Vector3", kVector3}})};
  return t;
}

const MsgType& tf_message_type() {
  static const MsgType t{
      "tf2_msgs/msg/TFMessage",
      definition("geometry_msgs/TransformStamped[] transforms\n",
                 {{"geometry_msgs/TransformStamped",
                   "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"},
                  {"std_msgs/Header", kHeader},
                  {"builtin_interfaces/Time", kTime},
                  {"geometry_msgs/Transform", kTransform},
                  {"geometry_msgs/Vector3", kVector3},
                  {"geometry_msgs/Quaternion", kQuaternion}})};
  return t;
}

const MsgType& string_type() {
  static const MsgType t{"std_msgs/msg/String", "string data\n"};
  return t;
}

constexpr const char* kPoseStamped = "geometry_msgs/msg/PoseStamped";

// ---------------------------------------------------------------------------------------------------------------
// QoS as rosbag2 records a publisher's offered profile (channel metadata "offered_qos_profiles", a YAML list):
// history 1 keep last, reliability 1 reliable / 2 best effort, durability 1 transient local / 2 volatile,
// liveliness 1 automatic; durations infinite as rosbag2 (Humble) writes RMW_DURATION_INFINITE

std::string qos_yaml(int depth, bool reliable, bool transient_local) {
  const char* const infinite = "    sec: 9223372036\n    nsec: 854775807\n";
  return std::string("- history: 1\n  depth: ") + std::to_string(depth) + "\n  reliability: " +
         (reliable ? "1" : "2") + "\n  durability: " + (transient_local ? "1" : "2") + "\n  deadline:\n" + infinite +
         "  lifespan:\n" + infinite + "  liveliness: 1\n  liveliness_lease_duration:\n" + infinite +
         "  avoid_ros_namespace_conventions: false\n";
}

/// The QoS a topic is offered with: the driver's sensor data QoS (ouster-ros ROS 2: rclcpp::SensorDataQoS, best
/// effort, depth 5) for clouds and IMU, latched (transient local, reliable, depth 1) for /tf_static and the
/// metadata, the default (reliable, volatile, depth 10) for the ground truth.
std::string qos_for(const std::string& type, bool latched) {
  if (latched) return qos_yaml(1, true, true);
  if (type == point_cloud2_type().name || type == imu_type().name) return qos_yaml(5, false, false);
  return qos_yaml(10, true, false);
}

// ---------------------------------------------------------------------------------------------------------------
// CDR

/// Builds one CDR message (XCDR1, little endian).
class CdrWriter {
 public:
  CdrWriter() { buf_.assign("\x00\x01\x00\x00", 4); }
  void clear() { buf_.resize(4); }
  template <class T>
  void put(T v) {
    align(sizeof(T));
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));  // little-endian host (x86-64, aarch64)
    buf_.append(b, sizeof(T));
  }
  void str(const std::string& s) {
    put(static_cast<std::uint32_t>(s.size() + 1));
    buf_.append(s);
    buf_.push_back('\0');
  }
  void bytes(const std::uint8_t* p, std::size_t n) {
    put(static_cast<std::uint32_t>(n));
    buf_.append(reinterpret_cast<const char*>(p), n);
  }
  void time(TimeNs t) {
    put(static_cast<std::int32_t>(t / kNsPerSec));
    put(static_cast<std::uint32_t>(t % kNsPerSec));
  }
  void header(TimeNs stamp, const std::string& frame) {
    time(stamp);
    str(frame);
  }
  void vec3(const Vec3d& v) { put(v.x()), put(v.y()), put(v.z()); }
  void quaternion(const Eigen::Vector4d& q) { put(q[0]), put(q[1]), put(q[2]), put(q[3]); }
  const std::string& data() const { return buf_; }

 private:
  void align(std::size_t n) {
    const std::size_t at = buf_.size() - 4;
    buf_.append((n - at % n) % n, '\0');
  }
  std::string buf_;
};

/// Reads one CDR message; any read past its end, or an encapsulation other than XCDR1 little endian, throws
/// BagError naming @p where.
class CdrReader {
 public:
  CdrReader(std::string_view data, std::string where) : data_(data), where_(std::move(where)) {
    if (data_.size() < 4) fail("shorter than the CDR header");
    if (data_[0] != 0 || data_[1] != 1)
      fail("CDR encapsulation " + std::to_string(static_cast<unsigned char>(data_[0])) + " " +
           std::to_string(static_cast<unsigned char>(data_[1])) + " is not plain CDR little endian (00 01)");
    at_ = 4;
  }
  template <class T>
  T get() {
    align(sizeof(T));
    need(sizeof(T));
    T v;
    std::memcpy(&v, data_.data() + at_, sizeof(T));
    at_ += sizeof(T);
    return v;
  }
  std::string str() {
    const auto n = get<std::uint32_t>();
    need(n);
    if (n == 0) return {};
    std::string s(data_.substr(at_, n - 1));  // without the NUL
    at_ += n;
    return s;
  }
  std::string_view bytes() {
    const auto n = get<std::uint32_t>();
    need(n);
    const std::string_view v = data_.substr(at_, n);
    at_ += n;
    return v;
  }
  TimeNs time() {
    const auto sec = get<std::int32_t>();
    const auto nsec = get<std::uint32_t>();
    return static_cast<TimeNs>(sec) * kNsPerSec + static_cast<TimeNs>(nsec);
  }
  Vec3d vec3() {
    const double x = get<double>(), y = get<double>(), z = get<double>();
    return {x, y, z};
  }
  Eigen::Vector4d quaternion() {
    const double x = get<double>(), y = get<double>(), z = get<double>(), w = get<double>();
    return {x, y, z, w};
  }
  void skip_doubles(int n) {
    for (int i = 0; i < n; ++i) (void)get<double>();
  }
  [[noreturn]] void fail(const std::string& what) const { throw BagError(where_ + ": " + what); }

 private:
  void align(std::size_t n) { at_ += (n - (at_ - 4) % n) % n; }
  void need(std::size_t n) const {
    if (at_ > data_.size() || n > data_.size() - at_)
      fail("CDR data ends early (needs " + std::to_string(n) + " bytes at byte " + std::to_string(at_) + " of " +
           std::to_string(data_.size()) + ")");
  }
  std::string_view data_;
  std::size_t at_ = 0;
  std::string where_;
};

// ---------------------------------------------------------------------------------------------------------------
// writing

/// ROS 2 time: int32 seconds and uint32 nanoseconds, so 0 <= t < 2^31 s.
void check_ros2_time(TimeNs t, const fs::path& file) {
  constexpr TimeNs kMax = static_cast<TimeNs>(std::numeric_limits<std::int32_t>::max()) * kNsPerSec;
  if (t < 0 || t >= kMax)
    throw BagError(file.string() + ": time " + std::to_string(t) + " ns cannot be a ROS 2 time (0 .. 2^31 s)");
}

class McapBagWriter : public FormatWriter {
 public:
  explicit McapBagWriter(const fs::path& file) : file_(file), mcap_(file) {}

  void write_cloud(const std::string& topic, const OusterCloud& in, TimeNs record_time) override {
    if (in.points.size() != static_cast<std::size_t>(in.rows) * static_cast<std::size_t>(in.columns))
      throw BagError(file_.string() + ": topic " + topic + ": cloud of " + std::to_string(in.points.size()) +
                     " points is not rows x columns");
    // as bag.cpp writes the ROS 1 cloud: the driver's header, layout and point type
    pack_ouster_points(in, points_);
    if (ouster_fields_.empty()) ouster_fields_ = ouster_fields();
    cloud(topic, in.stamp, in.frame_id, static_cast<std::uint32_t>(in.rows), static_cast<std::uint32_t>(in.columns),
          kPointStep, ouster_fields_, points_.data(), points_.size(), record_time);
  }

  void write_raw_cloud(const std::string& topic, const RawCloud& in, TimeNs record_time) override {
    cloud(topic, in.stamp, in.frame_id, in.height, in.width, in.point_step, in.fields, in.data.data(), in.data.size(),
          record_time);
  }

  void write_imu(const std::string& topic, const BagImu& in) override {
    // the driver's message: no orientation (covariance -1, identity quaternion), our noise variances diagonal
    check_ros2_time(in.stamp, file_);
    cdr_.clear();
    cdr_.header(in.stamp, in.frame_id);
    cdr_.quaternion(Eigen::Vector4d(0, 0, 0, 1));
    for (int i = 0; i < 9; ++i) cdr_.put(-1.0);
    cdr_.vec3(in.gyro);
    for (int i = 0; i < 9; ++i) cdr_.put(i % 4 == 0 ? in.gyro_variance : 0.0);
    cdr_.vec3(in.acc);
    for (int i = 0; i < 9; ++i) cdr_.put(i % 4 == 0 ? in.acc_variance : 0.0);
    write(topic, imu_type(), false, in.stamp);
  }

  void write_odometry(const std::string& topic, TimeNs stamp, const std::string& frame, const std::string& child,
                      const Iso3d& T_frame_child) override {
    check_ros2_time(stamp, file_);
    cdr_.clear();
    cdr_.header(stamp, frame);
    cdr_.str(child);
    cdr_.vec3(T_frame_child.translation());
    cdr_.quaternion(quaternion_of(T_frame_child));
    for (int i = 0; i < 36; ++i) cdr_.put(0.0);
    for (int i = 0; i < 6 + 36; ++i) cdr_.put(0.0);  // twist, covariance
    write(topic, odometry_type(), false, stamp);
  }

  void write_static_tf(TimeNs stamp, const std::vector<BagTransform>& transforms) override {
    check_ros2_time(stamp, file_);
    cdr_.clear();
    cdr_.put(static_cast<std::uint32_t>(transforms.size()));
    for (const BagTransform& x : transforms) {
      cdr_.header(stamp, x.parent);
      cdr_.str(x.child);
      cdr_.vec3(x.T_parent_child.translation());
      cdr_.quaternion(quaternion_of(x.T_parent_child));
    }
    write("/tf_static", tf_message_type(), true, stamp);
  }

  void write_string(const std::string& topic, TimeNs record_time, const std::string& text, bool latched) override {
    check_ros2_time(record_time, file_);
    cdr_.clear();
    cdr_.str(text);
    write(topic, string_type(), latched, record_time);
  }

  void close() override { mcap_.close(); }
  void discard() noexcept override { mcap_.discard(); }

 private:
  void cloud(const std::string& topic, TimeNs stamp, const std::string& frame, std::uint32_t height,
             std::uint32_t width, std::uint32_t point_step, const std::vector<RawCloud::Field>& fields,
             const std::uint8_t* data, std::size_t size, TimeNs record_time) {
    check_ros2_time(stamp, file_);
    cdr_.clear();
    cdr_.header(stamp, frame);
    cdr_.put(height);
    cdr_.put(width);
    cdr_.put(static_cast<std::uint32_t>(fields.size()));
    for (const RawCloud::Field& f : fields) {
      cdr_.str(f.name);
      cdr_.put(f.offset);
      cdr_.put(f.datatype);
      cdr_.put(std::uint32_t{1});  // count
    }
    cdr_.put(std::uint8_t{0});  // is_bigendian
    cdr_.put(point_step);
    cdr_.put(point_step * width);  // row_step
    cdr_.bytes(data, size);
    cdr_.put(std::uint8_t{0});  // is_dense: no-return pixels are kept (NaN or zero)
    write(topic, point_cloud2_type(), false, record_time);
  }

  /// Writes the built message on @p topic (its channel and schema added at first use), logged at @p record_time.
  void write(const std::string& topic, const MsgType& type, bool latched, TimeNs record_time) {
    check_ros2_time(record_time, file_);
    auto it = channels_.find(topic);
    if (it == channels_.end()) {
      auto schema = schemas_.find(type.name);
      if (schema == schemas_.end())
        schema = schemas_.emplace(type.name, mcap_.add_schema(type.name, "ros2msg", type.definition)).first;
      const std::uint16_t id = mcap_.add_channel(schema->second, topic, "cdr",
                                                 {{"offered_qos_profiles", qos_for(type.name, latched)}});
      it = channels_.emplace(topic, id).first;
    }
    const auto t = static_cast<std::uint64_t>(record_time);
    try {
      mcap_.write_message(it->second, t, t, cdr_.data());
    } catch (const OutputError& e) {
      throw OutputError(std::string(e.what()) + " (topic " + topic + ")");
    }
  }

  fs::path file_;
  mcap::Writer mcap_;
  std::map<std::string, std::uint16_t> schemas_, channels_;
  CdrWriter cdr_;                              // reused: keeps its capacity from message to message
  std::vector<std::uint8_t> points_;           // reused
  std::vector<RawCloud::Field> ouster_fields_;
};

// ---------------------------------------------------------------------------------------------------------------
// reading

/// An open ROS 2 MCAP bag: its topics by name with their channel and type.
struct OpenBag {
  std::unique_ptr<mcap::Reader> reader;
  std::vector<BagTopicInfo> topics;           // sorted by topic
  std::map<std::string, std::uint16_t> channel_of;

  /// The channel ids of @p topics that the bag has.
  std::vector<std::uint16_t> channels(const std::vector<std::string>& names) const {
    std::vector<std::uint16_t> ids;
    for (const std::string& n : names) {
      const auto it = channel_of.find(n);
      if (it != channel_of.end()) ids.push_back(it->second);
    }
    return ids;
  }
  const std::string& topic_of(std::uint16_t channel) const { return reader->channels().at(channel).topic; }
  const std::string& type_of(const std::string& topic) const {
    static const std::string none;
    for (const BagTopicInfo& t : topics)
      if (t.topic == topic) return t.type;
    return none;
  }
};

OpenBag open_bag(const fs::path& file) {
  check_regular_bag_file(file);
  OpenBag bag;
  bag.reader = std::make_unique<mcap::Reader>(file);
  const mcap::Reader& r = *bag.reader;
  for (const auto& [id, c] : r.channels()) {
    if (c.message_encoding != "cdr")
      throw BagError(file.string() + ": topic " + c.topic + ": message encoding '" + c.message_encoding +
                     "', expected cdr (a ROS 2 bag)");
    const auto schema = r.schemas().find(c.schema_id);
    const std::string type = schema == r.schemas().end() ? "(no schema)" : schema->second.name;
    const auto count = r.statistics().channel_message_counts.find(id);
    const std::uint64_t n = count == r.statistics().channel_message_counts.end() ? 0 : count->second;
    const auto known = std::find_if(bag.topics.begin(), bag.topics.end(),
                                    [&](const BagTopicInfo& t) { return t.topic == c.topic; });
    if (known != bag.topics.end())
      throw BagError(file.string() + ": topic " + c.topic + " is on more than one channel (not supported)");
    bag.topics.push_back({c.topic, type, n});
    bag.channel_of[c.topic] = id;
  }
  std::sort(bag.topics.begin(), bag.topics.end(), [](const auto& a, const auto& b) { return a.topic < b.topic; });
  return bag;
}

/// Skips a std_msgs/Header, returning its stamp and frame.
std::pair<TimeNs, std::string> header(CdrReader& c) {
  const TimeNs t = c.time();
  return {t, c.str()};
}

/// A sensor_msgs/msg/PointCloud2 as a view of its CDR bytes.
CloudView cloud_view(CdrReader& c) {
  CloudView v;
  std::tie(v.stamp, v.frame_id) = header(c);
  v.height = c.get<std::uint32_t>();
  v.width = c.get<std::uint32_t>();
  const auto n = c.get<std::uint32_t>();
  for (std::uint32_t i = 0; i < n; ++i) {
    RawCloud::Field f;
    f.name = c.str();
    f.offset = c.get<std::uint32_t>();
    f.datatype = c.get<std::uint8_t>();
    (void)c.get<std::uint32_t>();  // count
    v.fields.push_back(std::move(f));
  }
  v.is_bigendian = c.get<std::uint8_t>() != 0;
  v.point_step = c.get<std::uint32_t>();
  v.row_step = c.get<std::uint32_t>();
  const std::string_view data = c.bytes();
  v.data = reinterpret_cast<const std::uint8_t*>(data.data());
  v.size = data.size();
  return v;
}

BagImu imu_of(CdrReader& c) {
  BagImu s;
  std::tie(s.stamp, s.frame_id) = header(c);
  (void)c.quaternion();
  c.skip_doubles(9);
  s.gyro = c.vec3();
  s.gyro_variance = c.get<double>();
  c.skip_doubles(8);
  s.acc = c.vec3();
  s.acc_variance = c.get<double>();
  return s;
}

/// nav_msgs/msg/Odometry or geometry_msgs/msg/PoseStamped as a stamped pose.
StampedPose pose_of(CdrReader& c, const std::string& type) {
  StampedPose p;
  p.t = header(c).first;
  if (type != kPoseStamped) (void)c.str();  // child_frame_id
  const Vec3d t = c.vec3();
  p.T = pose_from_quaternion(t, c.quaternion());
  return p;
}

std::vector<BagTransform> transforms_of(CdrReader& c) {
  std::vector<BagTransform> out;
  const auto n = c.get<std::uint32_t>();
  for (std::uint32_t i = 0; i < n; ++i) {
    BagTransform x;
    x.parent = header(c).second;
    x.child = c.str();
    const Vec3d t = c.vec3();
    x.T_parent_child = pose_from_quaternion(t, c.quaternion());
    out.push_back(std::move(x));
  }
  return out;
}

const std::vector<std::string>& pose_types() {
  static const std::vector<std::string> t{odometry_type().name, kPoseStamped};
  return t;
}

}  // namespace

std::unique_ptr<FormatWriter> mcap_writer(const fs::path& file) { return std::make_unique<McapBagWriter>(file); }

BagInfo mcap_inspect_bag(const fs::path& file, const BagTopics& topics) {
  OpenBag bag = open_bag(file);
  BagInfo info;
  info.topics = bag.topics;

  // the two topics the odometry needs, and the optional ones checked for type
  check_topic(file, info.topics, "points", topics.points, {point_cloud2_type().name}, false);
  check_topic(file, info.topics, "imu", topics.imu, {imu_type().name}, false);
  info.has_truth = !topics.truth.empty() && check_topic(file, info.topics, "truth", topics.truth, pose_types(), true);
  const bool has_tf = !topics.tf_static.empty() &&
                      check_topic(file, info.topics, "tf_static", topics.tf_static, {tf_message_type().name}, true);
  const bool has_metadata = !topics.metadata.empty() &&
                            check_topic(file, info.topics, "metadata", topics.metadata, {string_type().name}, true);

  // static transforms and metadata (small, latched: the chunks holding them only), then the frames of the first
  // cloud and the first IMU message (reading stops there)
  const std::string at = file.string() + ": topic ";
  std::vector<std::string> latched;
  if (has_tf) latched.push_back(topics.tf_static);
  if (has_metadata) latched.push_back(topics.metadata);
  std::map<std::string, std::size_t> index;
  if (!latched.empty())
    bag.reader->read_messages(bag.channels(latched), [&](const mcap::Message& m) {
      const std::string& topic = bag.topic_of(m.channel_id);
      CdrReader c(m.data, message_where(at + topic, index[topic]++));
      if (topic == topics.tf_static)
        for (BagTransform& x : transforms_of(c)) info.static_transforms.push_back(std::move(x));
      else
        info.metadata = c.str();
      return true;
    });
  bag.reader->read_messages(bag.channels({topics.points}), [&](const mcap::Message& m) {
    CdrReader c(m.data, message_where(at + topics.points, 0));
    std::tie(info.first_points_stamp, info.points_frame) = header(c);
    return false;
  });
  bag.reader->read_messages(bag.channels({topics.imu}), [&](const mcap::Message& m) {
    CdrReader c(m.data, message_where(at + topics.imu, 0));
    info.imu_frame = header(c).second;
    return false;
  });
  return info;
}

void mcap_read_bag(const fs::path& file, const BagTopics& topics, const BagCallbacks& callbacks) {
  OpenBag bag = open_bag(file);
  std::vector<std::string> wanted{topics.points, topics.imu};
  if (!topics.truth.empty()) wanted.push_back(topics.truth);
  const std::string at = file.string() + ": topic ";
  StampOrder points_order(at + topics.points, true), imu_order(at + topics.imu, false),
      truth_order(at + topics.truth, false);
  const std::string& truth_type = bag.type_of(topics.truth);

  // one pass in log-time order; each message checked (type, stamp, values), converted and handed out
  const std::vector<std::uint16_t> channels = bag.channels(wanted);
  if (channels.empty()) return;  // none of the topics (an empty list would read every channel)
  std::size_t points_index = 0, imu_index = 0, truth_index = 0;
  bag.reader->read_messages(channels, [&](const mcap::Message& m) {
    const std::string& topic = bag.topic_of(m.channel_id);
    const std::string& type = bag.type_of(topic);
    if (topic == topics.points) {
      const std::string where = message_where(at + topic, points_index);
      if (type != point_cloud2_type().name) throw BagError(where + ": not a sensor_msgs/msg/PointCloud2");
      CdrReader c(m.data, where);
      const BagScan scan = checked_scan(cloud_view(c), at + topic, points_index++, points_order);
      if (callbacks.on_scan) callbacks.on_scan(scan);
    } else if (topic == topics.imu) {
      const std::string where = message_where(at + topic, imu_index);
      if (type != imu_type().name) throw BagError(where + ": not a sensor_msgs/msg/Imu");
      CdrReader c(m.data, where);
      const BagImu s = checked_imu(imu_of(c), at + topic, imu_index++, imu_order);
      if (callbacks.on_imu) callbacks.on_imu(s);
    } else if (topic == topics.truth) {
      const std::string where = message_where(at + topic, truth_index++);
      if (std::find(pose_types().begin(), pose_types().end(), truth_type) == pose_types().end())
        throw BagError(where + ": not a nav_msgs/msg/Odometry or geometry_msgs/msg/PoseStamped");
      CdrReader c(m.data, where);
      const StampedPose p = pose_of(c, truth_type);
      truth_order.check(p.t);
      if (callbacks.on_truth) callbacks.on_truth(p);
    }
    return true;
  });
}

std::vector<StampedPose> mcap_read_bag_poses(const fs::path& file, const std::string& topic) {
  OpenBag bag = open_bag(file);
  check_topic(file, bag.topics, "poses", topic, pose_types(), false);
  const std::string at = file.string() + ": topic ";
  const std::string& type = bag.type_of(topic);
  StampOrder order(at + topic, true);
  std::vector<StampedPose> poses;
  bag.reader->read_messages(bag.channels({topic}), [&](const mcap::Message& m) {
    CdrReader c(m.data, message_where(at + topic, poses.size()));
    const StampedPose p = pose_of(c, type);
    if (!p.T.matrix().allFinite())
      throw BagError(message_where(at + topic, poses.size()) + ": the pose is not finite");
    order.check(p.t);
    poses.push_back(p);
    return true;
  });
  return poses;
}

bool mcap_is_kfsim_bag(const fs::path& file) {
  try {
    check_regular_bag_file(file);
    const mcap::Reader r(file);
    return r.library() == mcap::WriterOptions{}.library && r.profile() == "ros2";
  } catch (...) {
    return false;
  }
}

}  // namespace kf::io::detail
