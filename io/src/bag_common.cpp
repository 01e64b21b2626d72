// The parts of bag.hpp that need no ROS library: pose <-> quaternion, TF lookups, path checks, and what the ROS 1
// and ROS 2 formats share (bag_internal.hpp): checks, messages, cloud decoding.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <limits>
#include <map>

#include "bag_internal.hpp"
#include "kf/io/bag.hpp"
#include "kf/io/output.hpp"

namespace kf::io {

Eigen::Vector4d quaternion_of(const Iso3d& T) {
  const Eigen::Quaterniond q = Eigen::Quaterniond(T.linear()).normalized();
  return {q.x(), q.y(), q.z(), q.w()};
}

Iso3d pose_from_quaternion(const Vec3d& translation, const Eigen::Vector4d& xyzw) {
  Iso3d T = Iso3d::Identity();
  T.linear() = Eigen::Quaterniond(xyzw[3], xyzw[0], xyzw[1], xyzw[2]).normalized().toRotationMatrix();
  T.translation() = translation;
  return T;
}

Iso3d as_written_to_bag(const Iso3d& T) { return pose_from_quaternion(T.translation(), quaternion_of(T)); }

bool find_transform(const std::vector<BagTransform>& transforms, const std::string& a, const std::string& b,
                    Iso3d& T_a_b) {
  // breadth-first from a over edges in both directions, carrying T_a_frame
  std::map<std::string, Iso3d> T_a;
  T_a.emplace(a, Iso3d::Identity());
  std::deque<std::string> queue{a};
  while (!queue.empty()) {
    const std::string frame = queue.front();
    queue.pop_front();
    if (frame == b) {
      T_a_b = T_a.at(b);
      return true;
    }
    for (const BagTransform& e : transforms) {
      const bool forward = e.parent == frame, backward = e.child == frame;
      if (!forward && !backward) continue;
      const std::string& next = forward ? e.child : e.parent;
      if (T_a.count(next) != 0) continue;
      T_a.emplace(next, T_a.at(frame) * (forward ? e.T_parent_child : e.T_parent_child.inverse()));
      queue.push_back(next);
    }
  }
  return false;
}

namespace {

/// @p p absolute and lexically normal, without a trailing separator, symbolic links resolved where it exists.
std::filesystem::path comparable(const std::filesystem::path& p) {
  std::error_code ec;
  std::filesystem::path a = std::filesystem::absolute(p, ec).lexically_normal();
  if (ec) a = p.lexically_normal();
  const std::filesystem::path resolved = std::filesystem::weakly_canonical(a, ec);
  if (!ec) a = resolved;
  if (!a.has_filename() && a.has_relative_path()) a = a.parent_path();
  return a;
}

/// True when @p inner is @p outer or lies inside it (component by component).
bool is_within(const std::filesystem::path& inner, const std::filesystem::path& outer) {
  const auto in_end = inner.end(), out_end = outer.end();
  return std::mismatch(outer.begin(), out_end, inner.begin(), in_end).first == out_end;
}

}  // namespace

void check_bag_and_folder_apart(const std::filesystem::path& bag, const std::filesystem::path& folder,
                                const std::string& folder_role) {
  if (bag.empty() || folder.empty()) return;
  const std::filesystem::path b = comparable(bag), f = comparable(folder);
  const std::string names = "--bag " + bag.string() + " and --out " + folder.string();
  if (b == f)
    throw OutputError(names + " are one path (" + b.string() + "): the " + folder_role +
                      " and the bag need names of their own");
  if (is_within(b, f))
    throw OutputError(names + ": the bag lies inside the " + folder_role + " (" + f.string() +
                      "), which is written whole and replaces what is there; give the bag a path outside it");
  if (is_within(f, b))
    throw OutputError(names + ": the " + folder_role + " lies inside the bag's path (" + b.string() +
                      "); give them paths of their own");
}

// ---------------------------------------------------------------------------------------------------------------
// shared by the two formats

namespace detail {
namespace fs = std::filesystem;

std::string seconds_text(TimeNs t) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%lld.%09lld s", static_cast<long long>(t / kNsPerSec),
                static_cast<long long>(t % kNsPerSec));
  return buf;
}

std::string message_where(const std::string& at_topic, std::size_t index) {
  return at_topic + ": message " + std::to_string(index) + " (0-based within the topic)";
}

std::string vector_text(const Vec3d& v) {
  char buf[96];
  std::snprintf(buf, sizeof(buf), "%.9g, %.9g, %.9g", v.x(), v.y(), v.z());
  return buf;
}

std::string topics_text(const std::vector<BagTopicInfo>& topics) {
  if (topics.empty()) return "the bag has no topics";
  std::string s = "the bag has";
  for (const BagTopicInfo& t : topics)
    s.append(" ").append(t.topic).append(" (").append(t.type).append(", ").append(std::to_string(t.messages))
        .append(")");
  return s;
}

bool check_topic(const fs::path& file, const std::vector<BagTopicInfo>& topics, const std::string& role,
                 const std::string& name, const std::vector<std::string>& types, bool optional) {
  const auto t = std::find_if(topics.begin(), topics.end(), [&](const BagTopicInfo& x) { return x.topic == name; });
  std::string expected;
  for (const std::string& type : types) expected.append(expected.empty() ? "" : " or ").append(type);
  if (t == topics.end() || t->messages == 0) {
    if (optional) return false;
    throw BagError(file.string() + ": topic " + name + " (" + role + ", " + expected + "): no messages; " +
                   topics_text(topics) + "; choose the topic with --topics " + role + "=TOPIC");
  }
  if (std::find(types.begin(), types.end(), t->type) == types.end())
    throw BagError(file.string() + ": topic " + name + " (" + role + "): type " + t->type + ", expected " + expected);
  return true;
}

void check_regular_bag_file(const fs::path& file) {
  std::error_code ec;
  const fs::file_status st = fs::status(file, ec);
  if (st.type() == fs::file_type::not_found) throw BagError(file.string() + ": no such bag file");
  if (ec) throw BagError(file.string() + ": cannot look at it: " + ec.message());
  if (fs::is_directory(st)) throw BagError(file.string() + ": is a folder, not a bag file");
  if (!fs::is_regular_file(st))
    throw BagError(file.string() + ": is not a regular file (a device, FIFO or socket), not a bag file");
}

namespace {

// sensor_msgs/PointField datatypes
constexpr std::uint8_t kInt8 = 1, kUint8 = 2, kInt16 = 3, kUint16 = 4, kInt32 = 5, kUint32 = 6, kFloat32 = 7,
                       kFloat64 = 8;
constexpr std::uint32_t kOffX = 0, kOffY = 4, kOffZ = 8, kOffIntensity = 16, kOffT = 20, kOffReflectivity = 24,
                        kOffRing = 26, kOffAmbient = 28, kOffRange = 32;

/// Reads one value of PointField datatype @p type at @p p as double.
double field_value(const std::uint8_t* p, std::uint8_t type) {
  switch (type) {
    case kInt8: return *reinterpret_cast<const std::int8_t*>(p);
    case kUint8: return *p;
    case kInt16: { std::int16_t v; std::memcpy(&v, p, 2); return v; }
    case kUint16: { std::uint16_t v; std::memcpy(&v, p, 2); return v; }
    case kInt32: { std::int32_t v; std::memcpy(&v, p, 4); return v; }
    case kUint32: { std::uint32_t v; std::memcpy(&v, p, 4); return v; }
    case kFloat32: { float v; std::memcpy(&v, p, 4); return v; }
    case kFloat64: { double v; std::memcpy(&v, p, 8); return v; }
  }
  return std::numeric_limits<double>::quiet_NaN();
}

std::size_t field_size(std::uint8_t type) {
  switch (type) {
    case kInt8: case kUint8: return 1;
    case kInt16: case kUint16: return 2;
    case kInt32: case kUint32: case kFloat32: return 4;
    case kFloat64: return 8;
  }
  return 0;
}

/// The returns of @p cloud, message @p index on its topic (see read_bag); @p at_topic ("FILE: topic T") and the
/// index name it in errors.
BagScan to_scan(const CloudView& cloud, const std::string& at_topic, std::size_t index) {
  const auto where = [&] { return message_where(at_topic, index); };
  // the fields: x y z and one per-point time
  const RawCloud::Field *fx = nullptr, *fy = nullptr, *fz = nullptr, *ft = nullptr;
  std::string names;
  for (const RawCloud::Field& f : cloud.fields) {
    names.append(names.empty() ? "" : " ").append(f.name);
    if (f.name == "x") fx = &f;
    if (f.name == "y") fy = &f;
    if (f.name == "z") fz = &f;
    if ((f.name == "t" && f.datatype == kUint32) ||
        (f.name == "time" && (f.datatype == kFloat32 || f.datatype == kFloat64)) ||
        (f.name == "timestamp" && f.datatype == kFloat64))
      ft = &f;
  }
  if (fx == nullptr || fy == nullptr || fz == nullptr)
    throw BagError(where() + ": cloud without x y z (fields: " + names + ")");
  if (ft == nullptr)
    throw BagError(where() + ": cloud without a per-point time field (fields: " + names +
                   "); expected t (uint32, ns since the stamp: Ouster), time (float32, s since the stamp: Velodyne) "
                   "or timestamp (float64, s since the epoch: Hesai)");
  if (cloud.is_bigendian) throw BagError(where() + ": big-endian clouds are not supported");
  for (const RawCloud::Field* f : {fx, fy, fz, ft})
    if (f->offset + field_size(f->datatype) > cloud.point_step)
      throw BagError(where() + ": field " + f->name + " lies outside point_step " + std::to_string(cloud.point_step));
  if (static_cast<std::size_t>(cloud.point_step) * cloud.width > cloud.row_step ||
      static_cast<std::size_t>(cloud.row_step) * cloud.height > cloud.size)
    throw BagError(where() + ": cloud data (" + std::to_string(cloud.size) + " bytes) shorter than height " +
                   std::to_string(cloud.height) + " x row_step " + std::to_string(cloud.row_step));

  // per point its time relative to the stamp [ns]
  const TimeNs stamp = cloud.stamp;
  const auto time_ns = [&](const std::uint8_t* p) -> TimeNs {
    const double v = field_value(p + ft->offset, ft->datatype);
    if (ft->name == "t") return static_cast<TimeNs>(v);
    if (ft->name == "time") return static_cast<TimeNs>(std::llround(v * 1e9));
    return static_cast<TimeNs>(std::llround((v - to_sec(stamp)) * 1e9));  // absolute seconds
  };

  // returns row by row; an organised cloud's rows in time order (stable, so a staggered row keeps its order)
  struct Return {
    TimeNs t;
    Vec3f p;
  };
  std::vector<Return> all, row;
  all.reserve(static_cast<std::size_t>(cloud.width) * cloud.height);
  for (std::uint32_t r = 0; r < cloud.height; ++r) {
    row.clear();
    for (std::uint32_t c = 0; c < cloud.width; ++c) {
      const std::uint8_t* p = cloud.data + static_cast<std::size_t>(r) * cloud.row_step +
                              static_cast<std::size_t>(c) * cloud.point_step;
      const Vec3f xyz(static_cast<float>(field_value(p + fx->offset, fx->datatype)),
                      static_cast<float>(field_value(p + fy->offset, fy->datatype)),
                      static_cast<float>(field_value(p + fz->offset, fz->datatype)));
      if (!xyz.allFinite() || (xyz.array() == 0.0f).all()) continue;  // no return
      row.push_back({time_ns(p), xyz});
    }
    if (cloud.height > 1)
      std::stable_sort(row.begin(), row.end(), [](const Return& a, const Return& b) { return a.t < b.t; });
    all.insert(all.end(), row.begin(), row.end());
  }

  // points before the stamp move the stamp back to the earliest one
  TimeNs first = 0;
  for (const Return& q : all) first = std::min(first, q.t);
  BagScan scan;
  scan.stamp = stamp + first;
  scan.frame_id = cloud.frame_id;
  scan.points.reserve(all.size());
  scan.t_offset_ns.reserve(all.size());
  for (const Return& q : all) {
    const TimeNs dt = q.t - first;
    if (dt > static_cast<TimeNs>(std::numeric_limits<std::uint32_t>::max()))
      throw BagError(where() + ": a point " + seconds_text(dt) + " after the stamp (at most 4.29 s)");
    scan.points.push_back(q.p);
    scan.t_offset_ns.push_back(static_cast<std::uint32_t>(dt));
  }
  return scan;
}

}  // namespace

std::vector<RawCloud::Field> ouster_fields() {
  return {{"x", kOffX, kFloat32},         {"y", kOffY, kFloat32},
          {"z", kOffZ, kFloat32},         {"intensity", kOffIntensity, kFloat32},
          {"t", kOffT, kUint32},          {"reflectivity", kOffReflectivity, kUint16},
          {"ring", kOffRing, kUint16},    {"ambient", kOffAmbient, kUint16},
          {"range", kOffRange, kUint32}};
}

void pack_ouster_points(const OusterCloud& in, std::vector<std::uint8_t>& data) {
  data.assign(in.points.size() * kPointStep, 0);
  std::uint8_t* base = data.data();
  for (const OusterPoint& p : in.points) {
    std::memcpy(base + kOffX, &p.x, 4), std::memcpy(base + kOffY, &p.y, 4), std::memcpy(base + kOffZ, &p.z, 4);
    std::memcpy(base + kOffIntensity, &p.intensity, 4), std::memcpy(base + kOffT, &p.t, 4);
    std::memcpy(base + kOffReflectivity, &p.reflectivity, 2), std::memcpy(base + kOffRing, &p.ring, 2);
    std::memcpy(base + kOffAmbient, &p.ambient, 2), std::memcpy(base + kOffRange, &p.range, 4);
    base += kPointStep;
  }
}

void StampOrder::check(TimeNs t) {
  if (count_ > 0 && (t < last_ || (strict_ && t == last_)))
    throw BagError(message_where(where_, count_) + " is stamped " + seconds_text(t) +
                   ", not after the previous one (" + seconds_text(last_) + "): stamps must increase");
  last_ = t;
  ++count_;
}

BagScan checked_scan(const CloudView& cloud, const std::string& at_topic, std::size_t index, StampOrder& order) {
  order.check(cloud.stamp);
  const std::uint64_t n = static_cast<std::uint64_t>(cloud.height) * cloud.width;
  if (n == 0)
    throw BagError(message_where(at_topic, index) + ": the cloud is empty (height " + std::to_string(cloud.height) +
                   " x width " + std::to_string(cloud.width) + " points)");
  BagScan scan = to_scan(cloud, at_topic, index);
  if (scan.points.empty())
    throw BagError(message_where(at_topic, index) + ": no return among its " + std::to_string(n) +
                   " points (every x y z is NaN, infinite or zero): an empty cloud");
  return scan;
}

const BagImu& checked_imu(const BagImu& s, const std::string& at_topic, std::size_t index, StampOrder& order) {
  order.check(s.stamp);
  if (!s.acc.allFinite())
    throw BagError(message_where(at_topic, index) + ": linear_acceleration is not finite (" + vector_text(s.acc) +
                   " m/s^2)");
  if (!s.gyro.allFinite())
    throw BagError(message_where(at_topic, index) + ": angular_velocity is not finite (" + vector_text(s.gyro) +
                   " rad/s)");
  return s;
}

}  // namespace detail
}  // namespace kf::io
