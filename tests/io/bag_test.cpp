// ROS 1 bags through kf_io alone: what BagWriter writes, read_bag reads back exactly (clouds in measurement
// order, IMU values, poses through their quaternion), and bad input fails with a message naming file and topic.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>

#include "kf/io/bag.hpp"
#include "kf/io/output.hpp"

namespace fs = std::filesystem;
using namespace kf;

namespace {

constexpr TimeNs kT0 = 1'700'000'000LL * kNsPerSec;  // a Unix time, as recorded bags carry

/// The descriptors of this process open on @p file (same device and inode).
std::vector<int> fds_on(const fs::path& file) {
  std::vector<int> fds;
  struct stat want {};
  if (::stat(file.c_str(), &want) != 0) return fds;
  for (const auto& e : fs::directory_iterator("/proc/self/fd")) {
    const int fd = std::atoi(e.path().filename().c_str());
    struct stat st {};
    if (::fstat(fd, &st) == 0 && st.st_dev == want.st_dev && st.st_ino == want.st_ino) fds.push_back(fd);
  }
  return fds;
}

/// Points the one descriptor open on @p file at /dev/full: from now on every write to it fails (ENOSPC), as on a
/// full disk, while the file name stays where it is. False if there is not exactly one such descriptor.
bool make_writes_fail(const fs::path& file) {
  const std::vector<int> fds = fds_on(file);
  if (fds.size() != 1) return false;
  const int full = ::open("/dev/full", O_WRONLY | O_CLOEXEC);
  const bool ok = full >= 0 && ::dup2(full, fds[0]) == fds[0];
  if (full >= 0) ::close(full);
  return ok;
}

/// The message of the OutputError @p f throws ("" if it throws none; other exceptions fail the test).
template <class F>
std::string output_error_of(F&& f) {
  try {
    f();
  } catch (const io::OutputError& e) {
    return e.what();
  }
  return "";
}

/// A cloud of @p rows x @p columns returns 1 m ahead, each @p t ns after the stamp.
io::OusterCloud flat_cloud(TimeNs stamp, int rows, int columns) {
  io::OusterCloud cloud;
  cloud.stamp = stamp;
  cloud.rows = rows;
  cloud.columns = columns;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < columns; ++c)
      cloud.points.push_back(io::OusterPoint{1.0f, 0.01f * static_cast<float>(c), 0.01f * static_cast<float>(r), 1.0f,
                                             static_cast<std::uint32_t>(1000 * c), 0, static_cast<std::uint16_t>(r), 0,
                                             1000});
  return cloud;
}

class BagTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!io::bag_support()) GTEST_SKIP() << "built without ROS bag support (librosbag-dev not found)";
    dir_ = fs::temp_directory_path() /
           ("kf_bag_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// The message of the BagError @p f throws ("" if it throws none).
  template <class F>
  static std::string error_of(F&& f) {
    try {
      f();
    } catch (const io::BagError& e) {
      return e.what();
    }
    return "";
  }

  /// A 2 x 4 destaggered Ouster cloud: row 0 shifted by 1 column, row 1 by 0; pixel (row, c) holds measurement
  /// column m = c - shift (mod 4), t = 1000 m ns, x = 10 row + m; pixel (1, 2) has no return (NaN).
  static io::OusterCloud destaggered_cloud(TimeNs stamp) {
    io::OusterCloud cloud;
    cloud.stamp = stamp;
    cloud.rows = 2;
    cloud.columns = 4;
    const int shift[2] = {1, 0};
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 4; ++c) {
        const int m = ((c - shift[r]) % 4 + 4) % 4;
        io::OusterPoint p;
        p.x = static_cast<float>(10 * r + m) + 0.25f;
        p.y = -1.5f;
        p.z = 0.125f;
        p.t = static_cast<std::uint32_t>(1000 * m);
        p.ring = static_cast<std::uint16_t>(r);
        p.range = 1000;
        if (r == 1 && c == 2) p.x = p.y = p.z = std::numeric_limits<float>::quiet_NaN(), p.range = 0;
        cloud.points.push_back(p);
      }
    return cloud;
  }

  /// A minimal valid bag: two clouds, three IMU samples, truth and static transforms; @p second_stamp is the
  /// second cloud's stamp (before the first one makes the bag unsorted).
  fs::path write_bag(const std::string& name, TimeNs second_stamp = kT0 + 100'000'000) {
    const fs::path file = dir_ / name;
    io::BagWriter bag(file);
    bag.write_static_tf(kT0, {{"os_sensor", "os_imu", pose_from_xyz_rpy_deg(Vec3d(-0.3, 0.0, -0.6), Vec3d(0, 0, 0))},
                              {"os_sensor", "os_lidar", Iso3d::Identity()}});
    for (int i = 0; i < 3; ++i) {
      io::BagImu imu;
      imu.stamp = kT0 + i * 50'000'000;
      imu.acc = Vec3d(0.1 * i, 0.2, 9.80665 + 1e-9 * i);
      imu.gyro = Vec3d(1e-3, -2e-3 * i, 3e-3);
      bag.write_imu("/ouster/imu", imu);
    }
    bag.write_cloud("/ouster/points", destaggered_cloud(kT0), kT0 + 100'000'000);
    bag.write_cloud("/ouster/points", destaggered_cloud(second_stamp), kT0 + 200'000'000);
    bag.write_odometry("/ground_truth/sensor", kT0, "world", "os_sensor",
                       pose_from_xyz_rpy_deg(Vec3d(1.0, 2.0, 3.0), Vec3d(1.0, -2.0, 30.0)));
    bag.close();
    return file;
  }

  fs::path dir_;
};

}  // namespace

TEST_F(BagTest, WhatIsWrittenReadsBackExactly) {
  const fs::path file = write_bag("ok.bag");
  const io::BagInfo info = io::inspect_bag(file, {});
  EXPECT_EQ(info.points_frame, "os_sensor");
  EXPECT_EQ(info.imu_frame, "os_imu");
  EXPECT_EQ(info.first_points_stamp, kT0);
  EXPECT_TRUE(info.has_truth);
  ASSERT_EQ(info.static_transforms.size(), 2u);
  EXPECT_TRUE(io::is_kfsim_bag(file));

  // the extrinsic through the tf tree: T_imu_sensor is the inverse of os_sensor -> os_imu
  Iso3d T_imu_sensor;
  ASSERT_TRUE(io::find_transform(info.static_transforms, "os_imu", "os_sensor", T_imu_sensor));
  EXPECT_TRUE(T_imu_sensor.translation().isApprox(Vec3d(0.3, 0.0, 0.6)));
  Iso3d T_lidar_imu;
  EXPECT_TRUE(io::find_transform(info.static_transforms, "os_lidar", "os_imu", T_lidar_imu));  // via os_sensor
  EXPECT_FALSE(io::find_transform(info.static_transforms, "os_imu", "base_link", T_lidar_imu));

  std::vector<io::BagScan> scans;
  std::vector<io::BagImu> imu;
  std::vector<StampedPose> truth;
  io::read_bag(file, {}, {[&](const io::BagScan& s) { scans.push_back(s); },
                          [&](const io::BagImu& m) { imu.push_back(m); },
                          [&](const StampedPose& p) { truth.push_back(p); }});
  ASSERT_EQ(scans.size(), 2u);
  ASSERT_EQ(imu.size(), 3u);
  ASSERT_EQ(truth.size(), 1u);

  // the returns in measurement order, row by row, without the no-return pixel
  const io::BagScan& s = scans[0];
  EXPECT_EQ(s.stamp, kT0);
  EXPECT_EQ(s.frame_id, "os_sensor");
  ASSERT_EQ(s.points.size(), 7u);
  const float expected_x[7] = {0.25f, 1.25f, 2.25f, 3.25f, 10.25f, 11.25f, 13.25f};
  const std::uint32_t expected_t[7] = {0, 1000, 2000, 3000, 0, 1000, 3000};
  for (int i = 0; i < 7; ++i) {
    EXPECT_EQ(s.points[static_cast<std::size_t>(i)].x(), expected_x[i]) << i;
    EXPECT_EQ(s.t_offset_ns[static_cast<std::size_t>(i)], expected_t[i]) << i;
  }

  // imu values and stamps bit for bit; the pose as its quaternion carries it
  EXPECT_EQ(imu[2].stamp, kT0 + 100'000'000);
  EXPECT_EQ(imu[2].acc, Vec3d(0.1 * 2, 0.2, 9.80665 + 1e-9 * 2));
  EXPECT_EQ(imu[2].gyro, Vec3d(1e-3, -2e-3 * 2, 3e-3));
  EXPECT_EQ(imu[0].frame_id, "os_imu");
  const Iso3d T = pose_from_xyz_rpy_deg(Vec3d(1.0, 2.0, 3.0), Vec3d(1.0, -2.0, 30.0));
  EXPECT_EQ(truth[0].t, kT0);
  EXPECT_TRUE(truth[0].T.matrix() == io::as_written_to_bag(T).matrix());
  EXPECT_TRUE(truth[0].T.isApprox(T, 1e-12));
}

TEST_F(BagTest, VelodyneStyleTimeFieldIsRead) {
  // an unorganised cloud with float32 "time" in seconds since the stamp, one point before it
  io::RawCloud cloud;
  cloud.stamp = kT0 + kNsPerSec;
  cloud.frame_id = "velodyne";
  cloud.width = 3;
  cloud.point_step = 16;
  cloud.fields = {{"x", 0, 7}, {"y", 4, 7}, {"z", 8, 7}, {"time", 12, 7}};
  const float values[3][4] = {{1, 2, 3, 0.05f}, {4, 5, 6, -0.01f}, {7, 8, 9, 0.0f}};
  cloud.data.resize(48);
  std::memcpy(cloud.data.data(), values, 48);
  const fs::path file = dir_ / "velodyne.bag";
  {
    io::BagWriter bag(file);
    bag.write_raw_cloud("/points_raw", cloud, cloud.stamp);
    bag.write_imu("/imu", io::BagImu{kT0, "imu", Vec3d::Zero(), Vec3d::Zero(), 0, 0});
    bag.close();
  }
  io::BagTopics topics;
  topics.points = "/points_raw";
  topics.imu = "/imu";
  std::vector<io::BagScan> scans;
  io::read_bag(file, topics, {[&](const io::BagScan& s) { scans.push_back(s); }, {}, {}});
  ASSERT_EQ(scans.size(), 1u);
  // the earliest point becomes the stamp; unorganised clouds keep their order
  EXPECT_EQ(scans[0].stamp, kT0 + kNsPerSec - 10'000'000);  // -0.01 s
  ASSERT_EQ(scans[0].t_offset_ns.size(), 3u);
  EXPECT_EQ(scans[0].t_offset_ns[0], 60'000'001u);  // 0.05f s is 50000000.745 ns
  EXPECT_EQ(scans[0].t_offset_ns[1], 0u);
  EXPECT_EQ(scans[0].t_offset_ns[2], 10'000'000u);
  EXPECT_EQ(scans[0].points[0], Vec3f(1, 2, 3));
}

TEST_F(BagTest, BadInputNamesTheFileAndTopic) {
  // not a bag, and no file at all
  const fs::path text = dir_ / "notes.bag";
  std::ofstream(text) << "these are not the bytes of a bag\n";
  std::string e = error_of([&] { io::inspect_bag(text, {}); });
  EXPECT_NE(e.find(text.string()), std::string::npos) << e;
  EXPECT_NE(e.find("is not a ROS bag"), std::string::npos) << e;
  EXPECT_FALSE(io::is_kfsim_bag(text));
  e = error_of([&] { io::inspect_bag(dir_ / "missing.bag", {}); });
  EXPECT_NE(e.find("missing.bag: no such bag file"), std::string::npos) << e;

  // a topic that is not there: named, with what the bag has and how to choose
  const fs::path ok = write_bag("ok.bag");
  io::BagTopics topics;
  topics.points = "/os_cloud_node/points";
  e = error_of([&] { io::inspect_bag(ok, topics); });
  EXPECT_NE(e.find(ok.string() + ": topic /os_cloud_node/points"), std::string::npos) << e;
  EXPECT_NE(e.find("/ouster/points (sensor_msgs/PointCloud2, 2)"), std::string::npos) << e;
  EXPECT_NE(e.find("--topics points="), std::string::npos) << e;

  // a topic of the wrong type
  topics = {};
  topics.imu = "/ground_truth/sensor";
  e = error_of([&] { io::inspect_bag(ok, topics); });
  EXPECT_NE(e.find("topic /ground_truth/sensor (imu): type nav_msgs/Odometry, expected sensor_msgs/Imu"),
            std::string::npos)
      << e;

  // unsorted cloud stamps: the second cloud is stamped before the first
  const fs::path unsorted = write_bag("unsorted.bag", kT0 - 1);
  e = error_of([&] { io::read_bag(unsorted, {}, {}); });
  EXPECT_NE(e.find(unsorted.string() + ": topic /ouster/points: message 1 (0-based within the topic) is stamped"),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("stamps must increase"), std::string::npos) << e;

  // a cloud without a per-point time field
  io::RawCloud cloud;
  cloud.stamp = kT0;
  cloud.frame_id = "os_sensor";
  cloud.width = 1;
  cloud.point_step = 16;
  cloud.fields = {{"x", 0, 7}, {"y", 4, 7}, {"z", 8, 7}, {"intensity", 12, 7}};
  cloud.data.assign(16, 0);
  const fs::path no_time = dir_ / "no_time.bag";
  {
    io::BagWriter bag(no_time);
    bag.write_raw_cloud("/ouster/points", cloud, kT0);
    bag.write_imu("/ouster/imu", io::BagImu{kT0, "os_imu", Vec3d::Zero(), Vec3d::Zero(), 0, 0});
    bag.close();
  }
  e = error_of([&] { io::read_bag(no_time, {}, {}); });
  EXPECT_NE(e.find(no_time.string() + ": topic /ouster/points: message 0 (0-based within the topic): cloud without "
                                      "a per-point time field (fields: x y z intensity)"),
            std::string::npos)
      << e;
}

TEST_F(BagTest, WhatIsNotABagIsSaidSo) {
  // a folder, a FIFO (never opened: that would block), a device, a text file, a missing file
  const fs::path folder = dir_ / "folder.bag";
  fs::create_directories(folder);
  std::string e = error_of([&] { io::inspect_bag(folder, {}); });
  EXPECT_NE(e.find(folder.string() + ": is a folder, not a bag file"), std::string::npos) << e;
  const fs::path fifo = dir_ / "fifo.bag";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  e = error_of([&] { io::read_bag(fifo, {}, {}); });
  EXPECT_NE(e.find(fifo.string() + ": is not a regular file"), std::string::npos) << e;
  e = error_of([&] { io::inspect_bag("/dev/zero", {}); });
  EXPECT_NE(e.find("/dev/zero: is not a regular file"), std::string::npos) << e;
  const fs::path text = dir_ / "notes.bag";
  std::ofstream(text) << "these are not the bytes of a bag\n";
  e = error_of([&] { io::inspect_bag(text, {}); });
  EXPECT_NE(e.find(text.string() + ": is not a ROS bag: no '#ROSBAG V2.0' header"), std::string::npos) << e;
  const fs::path empty = dir_ / "empty.bag";
  std::ofstream{empty};
  e = error_of([&] { io::read_bag(empty, {}, {}); });
  EXPECT_NE(e.find(empty.string() + ": is not a ROS bag: no '#ROSBAG V2.0' header"), std::string::npos) << e;
  e = error_of([&] { io::inspect_bag(dir_ / "missing.bag", {}); });
  EXPECT_NE(e.find("missing.bag: no such bag file"), std::string::npos) << e;
}

TEST_F(BagTest, StaticTransformsAreReadWhileTheirMessageLives) {
  // many transforms with frame names too long for the small-string buffer: read from a message that was freed
  // (the loop once ran over a member of a temporary), they come out as garbage or crash; under ASan it is a
  // heap-use-after-free in inspect_bag
  std::vector<io::BagTransform> transforms;
  for (int i = 0; i < 40; ++i)
    transforms.push_back({"a_parent_frame_with_a_long_name_" + std::to_string(i),
                          "a_child_frame_with_an_even_longer_name_" + std::to_string(i),
                          pose_from_xyz_rpy_deg(Vec3d(0.1 * i, -0.2, 0.3), Vec3d(1.0 * i, 2.0, -3.0))});
  const fs::path file = dir_ / "tf.bag";
  {
    io::BagWriter bag(file);
    bag.write_static_tf(kT0, transforms);
    bag.write_static_tf(kT0 + 1, {{"os_sensor", "os_imu", Iso3d::Identity()}});
    bag.write_cloud("/ouster/points", destaggered_cloud(kT0), kT0 + 100'000'000);
    bag.write_imu("/ouster/imu", io::BagImu{kT0, "os_imu", Vec3d::Zero(), Vec3d::Zero(), 0, 0});
    bag.close();
  }
  const io::BagInfo info = io::inspect_bag(file, {});
  ASSERT_EQ(info.static_transforms.size(), transforms.size() + 1);
  for (std::size_t i = 0; i < transforms.size(); ++i) {
    EXPECT_EQ(info.static_transforms[i].parent, transforms[i].parent) << i;
    EXPECT_EQ(info.static_transforms[i].child, transforms[i].child) << i;
    EXPECT_TRUE(info.static_transforms[i].T_parent_child.matrix() ==
                io::as_written_to_bag(transforms[i].T_parent_child).matrix())
        << i;
  }
  EXPECT_EQ(info.static_transforms.back().child, "os_imu");
}

TEST_F(BagTest, NonFiniteImuSamplesAndEmptyCloudsAreRejected) {
  // a bag with one bad message on one topic, the rest good; the error names file, topic and 0-based index
  const auto bag_with = [&](const std::string& name, const auto& bad) {
    const fs::path file = dir_ / name;
    io::BagWriter bag(file);
    for (int i = 0; i < 4; ++i) {
      io::BagImu imu{kT0 + i * 10'000'000, "os_imu", Vec3d(0, 0, 9.8), Vec3d::Zero(), 0, 0};
      bad(bag, i, &imu, nullptr);
      bag.write_imu("/ouster/imu", imu);
    }
    for (int i = 0; i < 3; ++i) {
      io::OusterCloud cloud = flat_cloud(kT0 + i * 100'000'000, 2, 4);
      bad(bag, i, nullptr, &cloud);
      bag.write_cloud("/ouster/points", cloud, cloud.stamp + 100'000'000);
    }
    bag.close();
    return file;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();

  // the clean bag reads
  const fs::path good = bag_with("good.bag", [](io::BagWriter&, int, io::BagImu*, io::OusterCloud*) {});
  EXPECT_EQ(error_of([&] { io::read_bag(good, {}, {}); }), "");

  const fs::path acc = bag_with("acc.bag", [&](io::BagWriter&, int i, io::BagImu* imu, io::OusterCloud*) {
    if (imu != nullptr && i == 2) imu->acc.y() = nan;
  });
  std::string e = error_of([&] { io::read_bag(acc, {}, {}); });
  EXPECT_NE(e.find(acc.string() + ": topic /ouster/imu: message 2 (0-based within the topic): linear_acceleration"),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("nan"), std::string::npos) << e;

  const fs::path gyro = bag_with("gyro.bag", [&](io::BagWriter&, int i, io::BagImu* imu, io::OusterCloud*) {
    if (imu != nullptr && i == 0) imu->gyro.z() = -inf;
  });
  e = error_of([&] { io::read_bag(gyro, {}, {}); });
  EXPECT_NE(e.find(gyro.string() + ": topic /ouster/imu: message 0 (0-based within the topic): angular_velocity"),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("inf"), std::string::npos) << e;

  // a cloud with no points at all, and one with points but no return among them
  const fs::path empty = bag_with("empty.bag", [&](io::BagWriter&, int i, io::BagImu*, io::OusterCloud* cloud) {
    if (cloud != nullptr && i == 1) cloud->rows = 0, cloud->points.clear();
  });
  e = error_of([&] { io::read_bag(empty, {}, {}); });
  EXPECT_NE(e.find(empty.string() + ": topic /ouster/points: message 1 (0-based within the topic): the cloud is "
                                    "empty"),
            std::string::npos)
      << e;
  const fs::path blank = bag_with("blank.bag", [&](io::BagWriter&, int i, io::BagImu*, io::OusterCloud* cloud) {
    if (cloud != nullptr && i == 2)
      for (io::OusterPoint& p : cloud->points) p.x = p.y = p.z = std::numeric_limits<float>::quiet_NaN();
  });
  e = error_of([&] { io::read_bag(blank, {}, {}); });
  EXPECT_NE(e.find(blank.string() + ": topic /ouster/points: message 2 (0-based within the topic): no return"),
            std::string::npos)
      << e;
}

TEST_F(BagTest, AFileThatCannotBeWrittenIsAnOutputErrorNotAnAbort) {
  // /dev/full: the first flush fails while the bag's header is written
  std::string e = output_error_of([&] { io::BagWriter bag("/dev/full"); });
  EXPECT_NE(e.find("/dev/full"), std::string::npos) << e;
  EXPECT_NE(e.find("No space left on device"), std::string::npos) << e;
}

TEST_F(BagTest, AWriteErrorIsAnOutputErrorAndTheFileIsLetGo) {
  // a file-size limit a few kB past the header: a large cloud cannot be written (EFBIG, as a full disk fails);
  // the limit is this process's, lifted again at once
  const fs::path file = dir_ / "limited.bag";
  std::string e;
  {
    io::BagWriter bag(file);
    bag.write_string("/ouster/metadata", kT0, "{}", true);
    ::signal(SIGXFSZ, SIG_IGN);
    rlimit old{};
    ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
    rlimit small = old;
    small.rlim_cur = 64 * 1024;
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
    e = output_error_of([&] { bag.write_cloud("/ouster/points", flat_cloud(kT0, 32, 128), kT0); });
    ::setrlimit(RLIMIT_FSIZE, &old);
    ::signal(SIGXFSZ, SIG_DFL);
    EXPECT_NE(e.find(file.string() + ": topic /ouster/points: cannot write"), std::string::npos) << e;
    EXPECT_NE(e.find("File too large"), std::string::npos) << e;

    // the writer gave the file up: no descriptor holds it (removing it frees its space), later calls say why
    EXPECT_TRUE(fds_on(file).empty());
    e = output_error_of([&] { bag.write_imu("/ouster/imu", io::BagImu{kT0, "os_imu", {}, {}, 0, 0}); });
    EXPECT_NE(e.find(file.string() + ": "), std::string::npos) << e;
    EXPECT_NE(e.find("earlier error"), std::string::npos) << e;
    e = output_error_of([&] { bag.close(); });
    EXPECT_NE(e.find("earlier error"), std::string::npos) << e;
  }  // and its destructor neither throws nor aborts
}

TEST_F(BagTest, ACloseErrorIsAnOutputErrorNotAnAbort) {
  // small messages stay in the stream's buffer; every write fails from the moment close() flushes them
  const fs::path file = dir_ / "close.bag";
  std::string e;
  {
    io::BagWriter bag(file);
    bag.write_string("/ouster/metadata", kT0, "{}", true);
    bag.write_imu("/ouster/imu", io::BagImu{kT0, "os_imu", {}, {}, 0, 0});
    ASSERT_TRUE(make_writes_fail(file));
    e = output_error_of([&] { bag.close(); });
  }  // the destructor must not close it again
  EXPECT_NE(e.find(file.string() + ": cannot finish the bag"), std::string::npos) << e;
  EXPECT_TRUE(fds_on(file).empty());

  // a writer destroyed without close() after a failed write: nothing thrown, no abort
  const fs::path dropped = dir_ / "dropped.bag";
  {
    io::BagWriter bag(dropped);
    bag.write_imu("/ouster/imu", io::BagImu{kT0, "os_imu", {}, {}, 0, 0});
    ASSERT_TRUE(make_writes_fail(dropped));
    e = output_error_of([&] { bag.write_cloud("/ouster/points", flat_cloud(kT0, 32, 128), kT0); });
    EXPECT_NE(e.find(dropped.string() + ": topic /ouster/points: cannot write"), std::string::npos) << e;
  }
}

TEST_F(BagTest, TheBagAndAFolderMustNotCollide) {
  // apart: siblings, one name the prefix of the other, either missing
  const auto error = [](const fs::path& bag, const fs::path& folder) {
    return output_error_of([&] { io::check_bag_and_folder_apart(bag, folder, "dataset folder"); });
  };
  EXPECT_EQ(error(dir_ / "ds.bag", dir_ / "ds"), "");
  EXPECT_EQ(error(dir_ / "ds", dir_ / "ds2"), "");
  EXPECT_EQ(error(dir_ / "x.bag", ""), "");
  EXPECT_EQ(error("", dir_ / "ds"), "");

  // one path however written: a trailing slash, "./" and "..", a relative path, a symbolic link
  std::string e = error(dir_ / "ds", dir_ / "ds/");
  EXPECT_NE(e.find("--bag " + (dir_ / "ds").string() + " and --out " + (dir_ / "ds/").string() + " are one path (" +
                   (dir_ / "ds").string() + "): the dataset folder and the bag need names of their own"),
            std::string::npos)
      << e;
  EXPECT_NE(error(dir_ / "." / "ds", dir_ / "sub" / ".." / "ds").find("are one path"), std::string::npos);
  const fs::path cwd = fs::current_path();
  fs::current_path(dir_);
  e = error("ds", dir_ / "ds");
  fs::current_path(cwd);
  EXPECT_NE(e.find("are one path"), std::string::npos) << e;
  fs::create_directories(dir_ / "real");
  fs::create_directory_symlink(dir_ / "real", dir_ / "link");
  EXPECT_NE(error(dir_ / "link", dir_ / "real").find("are one path"), std::string::npos);

  // one inside the other
  e = error(dir_ / "ds/x.bag", dir_ / "ds");
  EXPECT_NE(e.find("the bag lies inside the dataset folder (" + (dir_ / "ds").string() + ")"), std::string::npos)
      << e;
  EXPECT_NE(error(dir_ / "link/x.bag", dir_ / "real").find("lies inside"), std::string::npos);
  e = error(dir_ / "x.bag", dir_ / "x.bag/ds");
  EXPECT_NE(e.find("the dataset folder lies inside the bag's path"), std::string::npos) << e;
}
