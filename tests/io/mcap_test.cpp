// ROS 2 bags (FILE.mcap) through kf_io alone: the container's bytes against hand-computed ones, what BagWriter
// writes read back exactly by our reader and, field by field, by an independent one (Foxglove's @mcap/core and
// @foxglove/rosmsg2-serialization under node: tests/io/mcap_read.mjs), and bad files named in every error.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "kf/io/bag.hpp"
#include "kf/io/mcap.hpp"
#include "kf/io/output.hpp"

namespace fs = std::filesystem;
using namespace kf;

namespace {

constexpr TimeNs kT0 = 1'700'000'000LL * kNsPerSec;

std::string read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_bytes(const fs::path& file, const std::string& bytes) {
  std::ofstream(file, std::ios::binary | std::ios::trunc) << bytes;
}

/// Little-endian uint64 at @p at.
std::uint64_t u64_at(const std::string& b, std::size_t at) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b[at + static_cast<std::size_t>(i)]);
  return v;
}
std::uint32_t u32_at(const std::string& b, std::size_t at) {
  return static_cast<std::uint32_t>(u64_at(b.substr(at, 4) + std::string(4, '\0'), 0));
}

/// The message of the exception of type E that @p f throws ("" if none).
template <class E, class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

/// A @p rows x @p columns Ouster cloud; point (r, c) at x = 1 + r + c / 1000, t = 1000 c ns, pixel (0, 1) no return.
io::OusterCloud cloud_of(TimeNs stamp, int rows, int columns) {
  io::OusterCloud cloud;
  cloud.stamp = stamp;
  cloud.rows = rows;
  cloud.columns = columns;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < columns; ++c) {
      io::OusterPoint p{1.0f + static_cast<float>(r) + 0.001f * static_cast<float>(c), -0.5f, 0.25f,
                        static_cast<float>(c), static_cast<std::uint32_t>(1000 * c), static_cast<std::uint16_t>(r + 7),
                        static_cast<std::uint16_t>(r), static_cast<std::uint16_t>(c), 1234};
      if (r == 0 && c == 1) p.x = p.y = p.z = std::numeric_limits<float>::quiet_NaN(), p.range = 0;
      cloud.points.push_back(p);
    }
  return cloud;
}

class McapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("kf_mcap_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// The bag of these tests: static transforms, metadata, IMU at 100 Hz, @p clouds clouds of @p rows x
  /// @p columns at 10 Hz (recorded 0.1 s after their stamp), ground truth at each cloud stamp.
  fs::path write_bag(const std::string& name, int clouds, int rows, int columns) {
    const fs::path file = dir_ / name;
    io::BagWriter bag(file);
    bag.write_string("/ouster/metadata", kT0, "{\"prod_line\": \"OS-0-32\"}", true);
    bag.write_static_tf(kT0, {{"os_sensor", "os_imu", pose_from_xyz_rpy_deg(Vec3d(-0.3, 0.0, -0.6), Vec3d(0, 0, 0))},
                              {"os_sensor", "os_lidar", pose_from_xyz_rpy_deg(Vec3d(0, 0, 0.036), Vec3d(0, 0, 180))}});
    for (int k = 0; k <= 10 * clouds; ++k) {
      const TimeNs t = kT0 + k * 10'000'000;
      io::BagImu imu;
      imu.stamp = t;
      imu.acc = Vec3d(0.1 * k, 0.2, 9.80665 + 1e-9 * k);
      imu.gyro = Vec3d(1e-3, -2e-3 * k, 3e-3);
      imu.acc_variance = 1e-4;
      imu.gyro_variance = 2e-6;
      bag.write_imu("/ouster/imu", imu);
      if (k % 10 == 0 && k / 10 < clouds) {
        bag.write_odometry("/ground_truth/sensor", t, "world", "os_sensor", truth_at(k / 10));
      }
      if (k % 10 == 0 && k > 0) bag.write_cloud("/ouster/points", cloud_of(t - 100'000'000, rows, columns), t);
    }
    bag.close();
    return file;
  }

  static Iso3d truth_at(int i) {
    return pose_from_xyz_rpy_deg(Vec3d(1.0 + i, 2.0, 3.0), Vec3d(1.0, -2.0, 30.0 + 5 * i));
  }

  fs::path dir_;
};

/// The directory holding node_modules for mcap_read.mjs: $KF_MCAP_NPM_PREFIX, else the build's npm/ (.ci/run).
fs::path npm_prefix() {
  if (const char* e = std::getenv("KF_MCAP_NPM_PREFIX")) return e;
  return KF_MCAP_NPM_PREFIX;
}

/// Why the node reader cannot run here ("" when it can).
std::string node_missing() {
  if (std::system("node --version > /dev/null 2>&1") != 0)
    return "node not found: install Debian's nodejs (apt-get install nodejs npm) to run the independent reader";
  for (const char* m : {"@mcap/core", "@foxglove/rosmsg", "@foxglove/rosmsg2-serialization", "@foxglove/cdr",
                        "@foxglove/crc", "fzstd"})
    if (!fs::exists(npm_prefix() / "node_modules" / m))
      return std::string("npm package ") + m + " not in " + (npm_prefix() / "node_modules").string() +
             ": run .ci/run's npm install step (npm install --prefix " + npm_prefix().string() +
             " @mcap/core@2.2.2 @foxglove/cdr@3.5.0 @foxglove/rosmsg@5.0.5 @foxglove/rosmsg2-serialization@3.1.0 "
             "@foxglove/crc@0.0.3 fzstd@0.1.1) or set KF_MCAP_NPM_PREFIX";
  return "";
}

/// mcap_read.mjs's summary of @p file (its stderr into the failure message when it fails).
nlohmann::json node_read(const fs::path& file, const fs::path& dir, bool messages) {
  const fs::path out = dir / "node.json", err = dir / "node.err";
  const std::string cmd = "node '" KF_SOURCE_DIR "/tests/io/mcap_read.mjs' '" + npm_prefix().string() + "' '" +
                          file.string() + "'" + (messages ? " --messages" : "") + " > '" + out.string() + "' 2> '" +
                          err.string() + "'";
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(rc, 0) << read_bytes(err);
  if (rc != 0) return {};
  return nlohmann::json::parse(read_bytes(out));
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// the container

TEST(McapContainer, Crc32IsZlibsOfAKnownBuffer) {
  EXPECT_EQ(io::mcap::crc32("123456789"), 0xCBF43926u);  // the CRC-32/ISO-HDLC check value
  EXPECT_EQ(io::mcap::crc32(""), 0u);
  EXPECT_EQ(io::mcap::crc32("6789", io::mcap::crc32("12345")), 0xCBF43926u);  // continued
}

TEST(McapContainer, RecordsAreOpcodeLengthContent) {
  io::mcap::RecordBuilder b;
  b.u16(0x0102).str("ab").u64(3);
  EXPECT_EQ(b.record(io::mcap::Op::Channel),
            std::string("\x04" "\x10\0\0\0\0\0\0\0" "\x02\x01" "\x02\0\0\0" "ab" "\x03\0\0\0\0\0\0\0", 25));
}

TEST_F(McapTest, AnEmptyFileIsMagicHeaderDataEndSummaryFooterMagic) {
  const fs::path file = dir_ / "empty.mcap";
  {
    io::mcap::Writer w(file);
    w.close();
  }
  const std::string b = read_bytes(file);
  // magic; Header: opcode 1, length 17, profile "ros2", library "kfsim"
  const std::string head("\x89MCAP0\r\n"
                         "\x01" "\x11\0\0\0\0\0\0\0" "\x04\0\0\0" "ros2" "\x05\0\0\0" "kfsim", 8 + 9 + 17);
  ASSERT_GE(b.size(), head.size() + 13);
  EXPECT_EQ(b.substr(0, head.size()), head);
  // Data End: opcode 0x0F, length 4, the CRC of every byte before it
  const std::size_t data_end = head.size();
  EXPECT_EQ(b.substr(data_end, 9), std::string("\x0F" "\x04\0\0\0\0\0\0\0", 9));
  EXPECT_EQ(u32_at(b, data_end + 9), io::mcap::crc32(head));
  // the trailing magic; the Footer before it: summary start right after Data End, its CRC over the summary and
  // the footer's first two fields
  EXPECT_EQ(b.substr(b.size() - 8), std::string(io::mcap::kMagic));
  const std::size_t footer = b.size() - 8 - 29;
  EXPECT_EQ(b.substr(footer, 9), std::string("\x02" "\x14\0\0\0\0\0\0\0", 9));
  const std::uint64_t summary_start = u64_at(b, footer + 9);
  EXPECT_EQ(summary_start, data_end + 13);
  const std::uint64_t offsets_start = u64_at(b, footer + 17);
  EXPECT_GT(offsets_start, summary_start);
  EXPECT_EQ(u32_at(b, footer + 25), io::mcap::crc32(b.substr(summary_start, footer + 25 - summary_start)));
  // the summary: one Statistics record, all zero; one Summary Offset pointing at it
  EXPECT_EQ(static_cast<unsigned char>(b[summary_start]), 0x0Bu);
  EXPECT_EQ(static_cast<unsigned char>(b[offsets_start]), 0x0Eu);
  EXPECT_EQ(static_cast<unsigned char>(b[offsets_start + 9]), 0x0Bu);
  EXPECT_EQ(u64_at(b, offsets_start + 10), summary_start);

  const io::mcap::Reader r(file);
  EXPECT_EQ(r.profile(), "ros2");
  EXPECT_EQ(r.library(), "kfsim");
  EXPECT_EQ(r.statistics().message_count, 0u);
}

TEST_F(McapTest, MessagesComeBackInLogTimeOrderAcrossChunks) {
  // small chunks, messages written out of order across them: the reader merges by log time, ties in file order
  const fs::path file = dir_ / "order.mcap";
  {
    io::mcap::WriterOptions o;
    o.chunk_size = 64;
    io::mcap::Writer w(file, o);
    const std::uint16_t s = w.add_schema("std_msgs/msg/String", "ros2msg", "string data\n");
    const std::uint16_t a = w.add_channel(s, "/a", "cdr", {}), c = w.add_channel(s, "/c", "cdr", {{"k", "v"}});
    const std::uint64_t times[] = {50, 10, 30, 10, 70, 20, 60, 40};
    for (int i = 0; i < 8; ++i) w.write_message(i % 2 == 0 ? a : c, times[i], times[i], std::string(40, char('0' + i)));
    w.close();
  }
  io::mcap::Reader r(file);
  EXPECT_GE(r.chunk_indexes().size(), 4u);
  EXPECT_EQ(r.statistics().message_count, 8u);
  EXPECT_EQ(r.statistics().channel_message_counts.at(1), 4u);
  EXPECT_EQ(r.channels().at(1).metadata.at("k"), "v");
  std::string order;
  r.read_messages({}, [&](const io::mcap::Message& m) { return order.push_back(m.data[0]), true; });
  EXPECT_EQ(order, "13527064");  // 10 (1), 10 (3), 20, 30, 40, 50, 60, 70
  order.clear();
  r.read_messages({0}, [&](const io::mcap::Message& m) { return order.push_back(m.data[0]), true; });
  EXPECT_EQ(order, "2064");
}

TEST_F(McapTest, BadFilesAreErrorsNamingTheFile) {
  const fs::path good = write_bag("good.mcap", 2, 2, 8);
  const std::string b = read_bytes(good);
  const auto error_for = [&](const std::string& name, const std::string& bytes) {
    const fs::path f = dir_ / name;
    write_bytes(f, bytes);
    return error_of<io::BagError>([&] { io::read_bag(f, {}, {}); });
  };
  // truncated, bad magic, a corrupt summary, a corrupt chunk
  std::string e = error_for("cut.mcap", b.substr(0, b.size() - 100));
  EXPECT_NE(e.find(dir_.string() + "/cut.mcap: no MCAP magic at its end: truncated"), std::string::npos) << e;
  std::string bad = b;
  bad[1] = 'X';
  e = error_for("magic.mcap", bad);
  EXPECT_NE(e.find(dir_.string() + "/magic.mcap: is not an MCAP file"), std::string::npos) << e;
  bad = b;
  bad[b.size() - 8 - 29 - 40] ^= 0x01;  // inside the summary offsets
  e = error_for("summary.mcap", bad);
  EXPECT_NE(e.find(dir_.string() + "/summary.mcap: bad summary CRC"), std::string::npos) << e;
  const io::mcap::Reader r(good);
  bad = b;
  bad[r.chunk_indexes()[0].chunk_start_offset + r.chunk_indexes()[0].chunk_length - 3] ^= 0x01;  // its zstd data
  e = error_for("chunk.mcap", bad);
  EXPECT_NE(e.find(dir_.string() + "/chunk.mcap: chunk at byte "), std::string::npos) << e;
  e = error_for("text.mcap", "plain text\n");
  EXPECT_NE(e.find(dir_.string() + "/text.mcap: is not an MCAP file"), std::string::npos) << e;
  EXPECT_FALSE(io::is_kfsim_bag(dir_ / "text.mcap"));
  e = error_of<io::BagError>([&] { io::inspect_bag(dir_ / "missing.mcap", {}); });
  EXPECT_NE(e.find("missing.mcap: no such bag file"), std::string::npos) << e;
  // an unknown extension is refused before anything is read or written
  e = error_of<io::BagError>([&] { io::require_bag_support(dir_ / "x.db3"); });
  EXPECT_NE(e.find(dir_.string() + "/x.db3: unknown bag format '.db3'"), std::string::npos) << e;
}

// ---------------------------------------------------------------------------------------------------------------
// ROS 2 messages

TEST_F(McapTest, WhatIsWrittenReadsBackExactly) {
  const fs::path file = write_bag("ok.mcap", 3, 2, 8);
  EXPECT_TRUE(io::is_kfsim_bag(file));
  const io::BagInfo info = io::inspect_bag(file, {});
  EXPECT_EQ(info.points_frame, "os_sensor");
  EXPECT_EQ(info.imu_frame, "os_imu");
  EXPECT_EQ(info.first_points_stamp, kT0);
  EXPECT_EQ(info.metadata, "{\"prod_line\": \"OS-0-32\"}");
  EXPECT_TRUE(info.has_truth);
  ASSERT_EQ(info.static_transforms.size(), 2u);
  Iso3d T_imu_sensor;
  ASSERT_TRUE(io::find_transform(info.static_transforms, "os_imu", "os_sensor", T_imu_sensor));
  EXPECT_TRUE(T_imu_sensor.translation().isApprox(Vec3d(0.3, 0.0, 0.6)));
  ASSERT_EQ(info.topics.size(), 5u);
  EXPECT_EQ(info.topics[3].topic, "/ouster/points");
  EXPECT_EQ(info.topics[3].type, "sensor_msgs/msg/PointCloud2");
  EXPECT_EQ(info.topics[3].messages, 3u);

  std::vector<io::BagScan> scans;
  std::vector<io::BagImu> imu;
  std::vector<StampedPose> truth;
  io::read_bag(file, {}, {[&](const io::BagScan& s) { scans.push_back(s); },
                          [&](const io::BagImu& m) { imu.push_back(m); },
                          [&](const StampedPose& p) { truth.push_back(p); }});
  ASSERT_EQ(scans.size(), 3u);
  ASSERT_EQ(imu.size(), 31u);
  ASSERT_EQ(truth.size(), 3u);
  // the returns row by row in time order, without the no-return pixel
  EXPECT_EQ(scans[1].stamp, kT0 + 100'000'000);
  EXPECT_EQ(scans[1].frame_id, "os_sensor");
  ASSERT_EQ(scans[1].points.size(), 15u);
  EXPECT_EQ(scans[1].points[0], Vec3f(1.0f, -0.5f, 0.25f));
  EXPECT_EQ(scans[1].points[1], Vec3f(1.0f + 0.002f, -0.5f, 0.25f));
  EXPECT_EQ(scans[1].t_offset_ns[1], 2000u);
  EXPECT_EQ(scans[1].points[7], Vec3f(2.0f, -0.5f, 0.25f));
  // imu and poses bit for bit
  EXPECT_EQ(imu[17].stamp, kT0 + 170'000'000);
  EXPECT_EQ(imu[17].acc, Vec3d(0.1 * 17, 0.2, 9.80665 + 1e-9 * 17));
  EXPECT_EQ(imu[17].gyro, Vec3d(1e-3, -2e-3 * 17, 3e-3));
  EXPECT_EQ(imu[17].acc_variance, 1e-4);
  EXPECT_EQ(imu[17].gyro_variance, 2e-6);
  EXPECT_EQ(imu[0].frame_id, "os_imu");
  EXPECT_EQ(truth[2].t, kT0 + 200'000'000);
  EXPECT_TRUE(truth[2].T.matrix() == io::as_written_to_bag(truth_at(2)).matrix());
  const std::vector<StampedPose> poses = io::read_bag_poses(file, "/ground_truth/sensor");
  ASSERT_EQ(poses.size(), 3u);
  EXPECT_TRUE(poses[1].T.matrix() == io::as_written_to_bag(truth_at(1)).matrix());
}

TEST_F(McapTest, TheIndependentReaderReadsEveryMessageAndField) {
  const std::string missing = node_missing();
  if (!missing.empty()) GTEST_SKIP() << missing;
  // three 32 x 1024 clouds (1.5 MB each): several 1 MiB chunks
  const int rows = 32, columns = 1024;
  const fs::path file = write_bag("indep.mcap", 3, rows, columns);
  const nlohmann::json j = node_read(file, dir_, true);
  ASSERT_TRUE(j.is_object());

  // the container: rosbag2's profile, zstd chunks with their message indexes, every record read by the stream
  EXPECT_EQ(j["header"]["profile"], "ros2");
  EXPECT_EQ(j["header"]["library"], "kfsim");
  EXPECT_EQ(j["statistics"]["messageCount"], std::to_string(2 + 31 + 3 + 3));
  EXPECT_EQ(j["statistics"]["channelCount"], 5);
  EXPECT_EQ(j["statistics"]["schemaCount"], 5);
  EXPECT_GE(j["statistics"]["chunkCount"].get<int>(), 3);
  for (const auto& c : j["chunks"]) EXPECT_EQ(c["compression"], "zstd");
  EXPECT_EQ(j["stream"]["Message"], 2 + 31 + 3 + 3);
  EXPECT_EQ(j["stream"]["Chunk"], j["statistics"]["chunkCount"]);
  EXPECT_EQ(j["stream"]["Footer"], 1);
  EXPECT_EQ(j["stream"]["DataEnd"], 1);
  EXPECT_EQ(j["dataSectionCrc"]["recorded"], j["dataSectionCrc"]["computed"]);
  EXPECT_NE(j["dataSectionCrc"]["recorded"], 0);

  // channels: types, encodings, QoS as rosbag2 records it (/tf_static and the metadata latched)
  const auto& ch = j["channels"];
  EXPECT_EQ(ch["/ouster/points"]["schema"], "sensor_msgs/msg/PointCloud2");
  EXPECT_EQ(ch["/ouster/imu"]["schema"], "sensor_msgs/msg/Imu");
  EXPECT_EQ(ch["/tf_static"]["schema"], "tf2_msgs/msg/TFMessage");
  EXPECT_EQ(ch["/ground_truth/sensor"]["schema"], "nav_msgs/msg/Odometry");
  EXPECT_EQ(ch["/ouster/metadata"]["schema"], "std_msgs/msg/String");
  for (const auto& [topic, c] : ch.items()) {
    EXPECT_EQ(c["schemaEncoding"], "ros2msg") << topic;
    EXPECT_EQ(c["messageEncoding"], "cdr") << topic;
    const std::string qos = c["metadata"]["offered_qos_profiles"];
    const bool latched = topic == "/tf_static" || topic == "/ouster/metadata";
    EXPECT_NE(qos.find(latched ? "durability: 1\n" : "durability: 2\n"), std::string::npos) << topic << qos;
  }

  // the messages, field by field
  const auto& t = j["topics"];
  ASSERT_EQ(t["/ouster/points"]["count"], 3);
  ASSERT_EQ(t["/ouster/imu"]["count"], 31);
  ASSERT_EQ(t["/ground_truth/sensor"]["count"], 3);
  EXPECT_EQ(t["/ouster/imu"]["firstStamp"], std::to_string(kT0));
  EXPECT_EQ(t["/ouster/imu"]["lastStamp"], std::to_string(kT0 + 300'000'000));
  EXPECT_EQ(t["/ouster/points"]["firstLogTime"], std::to_string(kT0 + 100'000'000));
  EXPECT_EQ(t["/ouster/points"]["lastStamp"], std::to_string(kT0 + 200'000'000));
  for (int i = 0; i < 3; ++i) {
    const auto& m = t["/ouster/points"]["messages"][static_cast<std::size_t>(i)];
    const TimeNs stamp = kT0 + i * 100'000'000;
    EXPECT_EQ(m["logTime"], std::to_string(stamp + 100'000'000));
    EXPECT_EQ(m["header"]["stamp"]["sec"], stamp / kNsPerSec);
    EXPECT_EQ(m["header"]["stamp"]["nanosec"], stamp % kNsPerSec);
    EXPECT_EQ(m["header"]["frame_id"], "os_sensor");
    EXPECT_EQ(m["height"], rows);
    EXPECT_EQ(m["width"], columns);
    EXPECT_EQ(m["is_bigendian"], false);
    EXPECT_EQ(m["is_dense"], false);
    EXPECT_EQ(m["point_step"], 48);
    EXPECT_EQ(m["row_step"], 48 * columns);
    const char* names[] = {"x", "y", "z", "intensity", "t", "reflectivity", "ring", "ambient", "range"};
    const int offsets[] = {0, 4, 8, 16, 20, 24, 26, 28, 32}, types[] = {7, 7, 7, 7, 6, 4, 4, 4, 6};
    ASSERT_EQ(m["fields"].size(), 9u);
    for (std::size_t f = 0; f < 9; ++f) {
      EXPECT_EQ(m["fields"][f]["name"], names[f]);
      EXPECT_EQ(m["fields"][f]["offset"], offsets[f]);
      EXPECT_EQ(m["fields"][f]["datatype"], types[f]);
      EXPECT_EQ(m["fields"][f]["count"], 1);
    }
    // the point data: its length and CRC against the bytes of ouster_ros::Point written here
    std::string data(static_cast<std::size_t>(48 * rows * columns), '\0');
    const io::OusterCloud cloud = cloud_of(stamp, rows, columns);
    for (std::size_t p = 0; p < cloud.points.size(); ++p) {
      const io::OusterPoint& q = cloud.points[p];
      char* at = data.data() + 48 * p;
      std::memcpy(at, &q.x, 4), std::memcpy(at + 4, &q.y, 4), std::memcpy(at + 8, &q.z, 4);
      std::memcpy(at + 16, &q.intensity, 4), std::memcpy(at + 20, &q.t, 4), std::memcpy(at + 24, &q.reflectivity, 2);
      std::memcpy(at + 26, &q.ring, 2), std::memcpy(at + 28, &q.ambient, 2), std::memcpy(at + 32, &q.range, 4);
    }
    EXPECT_EQ(m["data"]["length"], data.size());
    EXPECT_EQ(m["data"]["crc32"], io::mcap::crc32(data));
  }
  for (int k = 0; k <= 30; ++k) {
    const auto& m = t["/ouster/imu"]["messages"][static_cast<std::size_t>(k)];
    const TimeNs stamp = kT0 + k * 10'000'000;
    EXPECT_EQ(m["header"]["stamp"]["sec"], stamp / kNsPerSec);
    EXPECT_EQ(m["header"]["stamp"]["nanosec"], stamp % kNsPerSec);
    EXPECT_EQ(m["header"]["frame_id"], "os_imu");
    EXPECT_EQ(m["orientation"], nlohmann::json({{"x", 0.0}, {"y", 0.0}, {"z", 0.0}, {"w", 1.0}}));
    EXPECT_EQ(m["orientation_covariance"], nlohmann::json(std::vector<double>(9, -1.0)));
    EXPECT_EQ(m["linear_acceleration"]["x"].get<double>(), 0.1 * k);
    EXPECT_EQ(m["linear_acceleration"]["y"].get<double>(), 0.2);
    EXPECT_EQ(m["linear_acceleration"]["z"].get<double>(), 9.80665 + 1e-9 * k);
    EXPECT_EQ(m["angular_velocity"]["x"].get<double>(), 1e-3);
    EXPECT_EQ(m["angular_velocity"]["y"].get<double>(), -2e-3 * k);
    EXPECT_EQ(m["angular_velocity"]["z"].get<double>(), 3e-3);
    EXPECT_EQ(m["linear_acceleration_covariance"],
              nlohmann::json(std::vector<double>{1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4}));
    EXPECT_EQ(m["angular_velocity_covariance"],
              nlohmann::json(std::vector<double>{2e-6, 0, 0, 0, 2e-6, 0, 0, 0, 2e-6}));
  }
  for (int i = 0; i < 3; ++i) {
    const auto& m = t["/ground_truth/sensor"]["messages"][static_cast<std::size_t>(i)];
    const Iso3d T = truth_at(i);
    const Eigen::Vector4d q = io::quaternion_of(T);
    EXPECT_EQ(m["header"]["frame_id"], "world");
    EXPECT_EQ(m["child_frame_id"], "os_sensor");
    EXPECT_EQ(m["header"]["stamp"]["nanosec"], (kT0 + i * 100'000'000) % kNsPerSec);
    const auto& pose = m["pose"]["pose"];
    EXPECT_EQ(pose["position"]["x"].get<double>(), T.translation().x());
    EXPECT_EQ(pose["position"]["y"].get<double>(), T.translation().y());
    EXPECT_EQ(pose["position"]["z"].get<double>(), T.translation().z());
    EXPECT_EQ(pose["orientation"]["x"].get<double>(), q[0]);
    EXPECT_EQ(pose["orientation"]["y"].get<double>(), q[1]);
    EXPECT_EQ(pose["orientation"]["z"].get<double>(), q[2]);
    EXPECT_EQ(pose["orientation"]["w"].get<double>(), q[3]);
    EXPECT_EQ(m["pose"]["covariance"], nlohmann::json(std::vector<double>(36, 0.0)));
    EXPECT_EQ(m["twist"]["twist"]["linear"], nlohmann::json({{"x", 0.0}, {"y", 0.0}, {"z", 0.0}}));
  }
  const auto& tf = t["/tf_static"]["messages"][0]["transforms"];
  ASSERT_EQ(tf.size(), 2u);
  EXPECT_EQ(tf[0]["header"]["frame_id"], "os_sensor");
  EXPECT_EQ(tf[0]["child_frame_id"], "os_imu");
  EXPECT_EQ(tf[0]["transform"]["translation"]["x"].get<double>(), -0.3);
  EXPECT_EQ(tf[0]["transform"]["translation"]["z"].get<double>(), -0.6);
  EXPECT_EQ(tf[1]["child_frame_id"], "os_lidar");
  EXPECT_EQ(tf[1]["transform"]["translation"]["z"].get<double>(), 0.036);
  EXPECT_EQ(tf[1]["transform"]["rotation"]["z"].get<double>(),
            io::quaternion_of(pose_from_xyz_rpy_deg(Vec3d(0, 0, 0.036), Vec3d(0, 0, 180)))[2]);
  EXPECT_EQ(t["/ouster/metadata"]["messages"][0]["data"], "{\"prod_line\": \"OS-0-32\"}");
}

TEST_F(McapTest, AWriteErrorIsAnOutputErrorNamingTheFile) {
  // every write fails from the first chunk on (/dev/full behind the file's descriptor), as on a full disk
  const fs::path file = dir_ / "full.mcap";
  std::string e;
  {
    io::BagWriter bag(file);
    bag.write_string("/ouster/metadata", kT0, "{}", true);
    std::vector<int> fds;
    struct stat want {};
    ASSERT_EQ(::stat(file.c_str(), &want), 0);
    for (const auto& d : fs::directory_iterator("/proc/self/fd")) {
      const int fd = std::atoi(d.path().filename().c_str());
      struct stat st {};
      if (::fstat(fd, &st) == 0 && st.st_dev == want.st_dev && st.st_ino == want.st_ino) fds.push_back(fd);
    }
    ASSERT_EQ(fds.size(), 1u);
    const int full = ::open("/dev/full", O_WRONLY | O_CLOEXEC);
    ASSERT_EQ(::dup2(full, fds[0]), fds[0]);
    ::close(full);
    // the first write that reaches the disk fails: a chunk's, or the summary's at close
    for (int i = 0; i < 8 && e.empty(); ++i)
      e = error_of<io::OutputError>([&] {
        bag.write_cloud("/ouster/points", cloud_of(kT0 + i * 100'000'000, 32, 1024), kT0 + i * 100'000'000);
      });
    if (e.empty()) e = error_of<io::OutputError>([&] { bag.close(); });
    EXPECT_NE(e.find(file.string() + ": "), std::string::npos) << e;
    EXPECT_NE(e.find("No space left on device"), std::string::npos) << e;
    // the writer gave the file up: later calls say why
    e = error_of<io::OutputError>([&] { bag.write_imu("/ouster/imu", io::BagImu{kT0, "os_imu", {}, {}, 0, 0}); });
    EXPECT_NE(e.find("earlier error"), std::string::npos) << e;
    e = error_of<io::OutputError>([&] { bag.close(); });
    EXPECT_NE(e.find("earlier error"), std::string::npos) << e;
  }  // and its destructor neither throws nor aborts
}

TEST_F(McapTest, BadMessagesNameTheFileTopicAndMessage) {
  // the checks bag_test makes on ROS 1 bags, through the ROS 2 reader: a topic that is not there, a topic of the
  // wrong type, unsorted stamps, a cloud without a time field, a non-finite IMU sample
  const fs::path ok = write_bag("ok.mcap", 2, 2, 8);
  io::BagTopics topics;
  topics.points = "/os_cloud_node/points";
  std::string e = error_of<io::BagError>([&] { io::inspect_bag(ok, topics); });
  EXPECT_NE(e.find(ok.string() + ": topic /os_cloud_node/points"), std::string::npos) << e;
  EXPECT_NE(e.find("/ouster/points (sensor_msgs/msg/PointCloud2, 2)"), std::string::npos) << e;
  EXPECT_NE(e.find("--topics points="), std::string::npos) << e;
  topics = {};
  topics.imu = "/ground_truth/sensor";
  e = error_of<io::BagError>([&] { io::inspect_bag(ok, topics); });
  EXPECT_NE(e.find("topic /ground_truth/sensor (imu): type nav_msgs/msg/Odometry, expected sensor_msgs/msg/Imu"),
            std::string::npos)
      << e;
  e = error_of<io::BagError>([&] { io::read_bag_poses(ok, "/ouster/imu"); });
  EXPECT_NE(e.find("topic /ouster/imu (poses): type sensor_msgs/msg/Imu"), std::string::npos) << e;

  const fs::path bad = dir_ / "bad.mcap";
  {
    io::BagWriter bag(bad);
    io::RawCloud cloud;  // no per-point time
    cloud.stamp = kT0;
    cloud.frame_id = "os_sensor";
    cloud.width = 1;
    cloud.point_step = 16;
    cloud.fields = {{"x", 0, 7}, {"y", 4, 7}, {"z", 8, 7}, {"intensity", 12, 7}};
    cloud.data.assign(16, 0);
    bag.write_raw_cloud("/no_time", cloud, kT0);
    bag.write_cloud("/ouster/points", cloud_of(kT0, 2, 4), kT0 + 100'000'000);
    bag.write_cloud("/ouster/points", cloud_of(kT0 - 1, 2, 4), kT0 + 200'000'000);  // before the first
    bag.write_imu("/ouster/imu", io::BagImu{kT0, "os_imu", Vec3d::Zero(), Vec3d::Zero(), 0, 0});
    bag.write_imu("/ouster/imu", io::BagImu{kT0 + 1, "os_imu", Vec3d(0, std::nan(""), 0), Vec3d::Zero(), 0, 0});
    bag.close();
  }
  // in log-time order: the IMU sample (at kT0 + 1 ns) fails first, then the second cloud, then /no_time
  e = error_of<io::BagError>([&] { io::read_bag(bad, {}, {}); });
  EXPECT_NE(e.find(bad.string() + ": topic /ouster/imu: message 1 (0-based within the topic): linear_acceleration "
                                  "is not finite (0, nan, 0"),
            std::string::npos)
      << e;
  e = error_of<io::BagError>([&] {
    io::BagTopics t;
    t.imu = "/none";
    io::read_bag(bad, t, {});
  });
  EXPECT_NE(e.find(bad.string() + ": topic /ouster/points: message 1 (0-based within the topic) is stamped"),
            std::string::npos)
      << e;
  e = error_of<io::BagError>([&] {
    io::BagTopics t;
    t.points = "/no_time";
    t.imu = "/none";
    io::read_bag(bad, t, {});
  });
  EXPECT_NE(e.find(bad.string() + ": topic /no_time: message 0 (0-based within the topic): cloud without a "
                                  "per-point time field (fields: x y z intensity)"),
            std::string::npos)
      << e;
}
