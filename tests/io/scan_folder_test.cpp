// kf_io readers and writers: TUM files (exact stamps, errors naming file and line), PCD points (NaN and zero
// returns skipped; our own writer read back by PCL), scan folder listing, descriptors.bin round trip and errors.
#include "kf/io/scan_folder.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <fstream>
#include <limits>

#include "kf/io/descriptor_file.hpp"
#include "kf/io/output.hpp"

using namespace kf;
namespace fs = std::filesystem;

namespace {

class IoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("kf_io_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) +
                                        "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name, std::ios::binary) << text;
    return dir_ / name;
  }
  std::string error_of(const std::function<void()>& f) {
    try {
      f();
    } catch (const io::InputError& e) {
      return e.what();
    }
    return "no error";
  }
  fs::path dir_;
};

}  // namespace

TEST_F(IoTest, TumStampsAreExactAndBadLinesAreNamed) {
  const fs::path f = write("poses.txt", "# t x y z qx qy qz qw\n\n1700000000.123456789 1 2 3 0 0 0 2\n"
                                        "1700000000.2 4 5 6 0 0 0.7071068 0.7071068\n");
  const std::vector<StampedPose> p = io::read_tum(f);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p[0].t, 1700000000123456789LL);  // not rounded through a double
  EXPECT_EQ(p[1].t, 1700000000200000000LL);
  EXPECT_TRUE(p[0].T.linear().isApprox(Mat3d::Identity()));  // quaternion normalised
  EXPECT_NEAR((p[1].T.linear() * Vec3d::UnitX() - Vec3d::UnitY()).norm(), 0.0, 1e-6);
  EXPECT_EQ(p[1].T.translation(), Vec3d(4, 5, 6));
  EXPECT_NE(error_of([&] { io::read_tum(write("a.txt", "0 1 2 3 0 0 0\n")); }).find("a.txt:1"), std::string::npos);
  EXPECT_NE(error_of([&] { io::read_tum(write("b.txt", "0 1 2 3 0 0 0 1\n0 1 2 3 0 0 0 0\n")); }).find("b.txt:2"),
            std::string::npos);
  EXPECT_NE(error_of([&] { io::read_tum(write("c.txt", "2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n")); }).find("backwards"),
            std::string::npos);
  EXPECT_NE(error_of([&] { io::read_tum(dir_ / "missing.txt"); }).find("missing.txt"), std::string::npos);
}

TEST_F(IoTest, PcdWrittenIsReadBackAndNoReturnsAreSkipped) {
  const std::vector<Vec3d> points = {{1, 2, 3}, {-4.5, 0.25, 7}, {0, 0, 0}};
  io::write_file(dir_ / "a.pcd", io::pcd_xyz_bytes(points));
  const std::vector<Vec3d> back = io::read_pcd_points(dir_ / "a.pcd");
  ASSERT_EQ(back.size(), 2u);  // (0, 0, 0) is no return
  EXPECT_EQ(back[0], points[0]);
  EXPECT_EQ(back[1], points[1]);
  // an ascii PCD with a NaN point and double fields
  write("b.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n"
                 "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\nnan nan nan\n1.5 2.5 3.5\n");
  const std::vector<Vec3d> b = io::read_pcd_points(dir_ / "b.pcd");
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0], Vec3d(1.5, 2.5, 3.5));
  write("c.pcd", "VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2\n");
  EXPECT_NE(error_of([&] { io::read_pcd_points(dir_ / "c.pcd"); }).find("no field 'z'"), std::string::npos);
  EXPECT_NE(error_of([&] { io::read_pcd_points(dir_ / "missing.pcd"); }).find("missing.pcd"), std::string::npos);
  EXPECT_NE(error_of([&] { io::read_pcd_points(write("d.pcd", "garbage")); }).find("not a PCD"), std::string::npos);
}

TEST_F(IoTest, ScansAreListedInNameOrder) {
  EXPECT_TRUE(io::list_scans(dir_).empty());
  write("000002.pcd", ""), write("000001.pcd", ""), write("notes.txt", "");
  std::vector<fs::path> s = io::list_scans(dir_);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].filename(), "000001.pcd");
  fs::create_directories(dir_ / "scans");  // a dataset: scans/ wins
  write("scans/000000.pcd", "");
  s = io::list_scans(dir_);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].filename(), "000000.pcd");
  EXPECT_NE(error_of([&] { io::list_scans(dir_ / "none"); }).find("not a folder"), std::string::npos);
}

TEST_F(IoTest, DescriptorFileRoundTripsAndRejectsBadFiles) {
  io::DescriptorFile f;
  f.append(1'000'000'007, 12345, std::vector<float>{0.6f, 0.8f, 0.0f});
  f.append(2'000'000'011, 999, std::vector<float>{0.0f, 0.0f, 1.0f});
  EXPECT_THROW(f.append(3, 1, std::vector<float>{1.0f}), std::invalid_argument);
  io::write_descriptors(dir_ / "descriptors.bin", f);
  EXPECT_EQ(fs::file_size(dir_ / "descriptors.bin"), 16u + 2u * (16u + 12u));
  const io::DescriptorFile g = io::read_descriptors(dir_ / "descriptors.bin");
  EXPECT_EQ(g.dimension, 3);
  EXPECT_EQ(g.stamps, f.stamps);
  EXPECT_EQ(g.bytes, f.bytes);
  EXPECT_EQ(g.values, f.values);
  EXPECT_EQ(g.matrix().col(1), Eigen::Vector3f(0, 0, 1));
  // truncated, wrong magic, NaN
  std::string bytes = io::encode_descriptors(f);
  write("short.bin", bytes.substr(0, bytes.size() - 1));
  EXPECT_NE(error_of([&] { io::read_descriptors(dir_ / "short.bin"); }).find("header says 2 scans"), std::string::npos);
  write("magic.bin", "KFDESC99" + bytes.substr(8));
  EXPECT_NE(error_of([&] { io::read_descriptors(dir_ / "magic.bin"); }).find("magic"), std::string::npos);
  f.values[4] = std::numeric_limits<float>::quiet_NaN();
  write("nan.bin", io::encode_descriptors(f));
  EXPECT_NE(error_of([&] { io::read_descriptors(dir_ / "nan.bin"); }).find("scan 1"), std::string::npos);
  // a crafted header whose count x record size passes 2^64 (and wraps to the file's size) is refused
  std::string crafted = bytes.substr(0, 16);
  const std::uint32_t count = 0xFFFFFFFFu, dimension = 0x40000000u;  // record 2^32 + 16 bytes
  std::memcpy(crafted.data() + 8, &count, 4);
  std::memcpy(crafted.data() + 12, &dimension, 4);
  write("crafted.bin", crafted + std::string(32, '\0'));
  EXPECT_NE(error_of([&] { io::read_descriptors(dir_ / "crafted.bin"); }).find("header says"), std::string::npos);
}

TEST_F(IoTest, AHugeDeclaredPcdIsAnErrorNamingTheFileNotBadAlloc) {
  for (const char* header : {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1000000000 1 1\nWIDTH 1\nHEIGHT 1\n",
                             "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4000000000\nHEIGHT 1\n"}) {
    const fs::path file =
        write("huge.pcd", std::string("# .PCD v0.7\nVERSION 0.7\n") + header + "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS " +
                              (std::string(header).find("4000000000") != std::string::npos ? "4000000000" : "1") +
                              "\nDATA binary\n" + std::string(64, '\0'));
    const std::string e = error_of([&] { io::read_pcd_points(file); });
    EXPECT_NE(e.find(file.string()), std::string::npos) << e;
    EXPECT_EQ(e.find("no error"), std::string::npos) << e;
  }
}
