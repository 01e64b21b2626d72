// kfsim summarize end to end: a simulated dataset gives a summary map, chosen list and summary.json that agree
// with each other; a run folder with descriptors.bin and no scans gives the same choice without a map; bad
// budgets and inputs exit 2 with a message naming the input and leave nothing behind.
#include <gtest/gtest.h>

#include "../kfsim_runner.hpp"
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "kf/core/descriptor.hpp"
#include "kf/io/descriptor_file.hpp"
#include "kf/io/scan_folder.hpp"
#include "kf/reports/summarize.hpp"

namespace fs = std::filesystem;
using namespace kf;

namespace {

using kf::test::read_json;
using kf::test::read_text;
using Result = kf::test::KfsimResult;
using kf::test::kfsim;

std::vector<std::string> lines(const fs::path& file) {
  std::ifstream in(file);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

/// One small simulated dataset (forest loop, OS0-32 512 columns, 4 s, 40 scans) for the whole suite.
class SummarizeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("summarize_test_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    std::ofstream(root_ / "small.yaml") << "name: small\nseed: 5\nduration: 4\n"
                                           "scene: {type: forest, forest: {loop_radius: 8}}\nvehicle: {speed: 3.0}\n"
                                           "lidar: {model: os0-32, columns: 512, rate_hz: 10}\n";
    const Result r = kfsim("simulate " + (root_ / "small.yaml").string() + " --out " + (root_ / "ds").string());
    ASSERT_EQ(r.code, 0) << r.output;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  void SetUp() override {
    dir_ = root_ / ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::create_directories(dir_);
  }
  static std::string ds() { return (root_ / "ds").string(); }
  std::string at(const std::string& name) const { return (dir_ / name).string(); }
  /// Exit 2, a message containing @p text, and neither OUT nor its staging left behind.
  void expect_refused(const std::string& args, const std::string& text) {
    SCOPED_TRACE(args);
    const Result r = kfsim("summarize " + args + " --out " + at("out"));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find(text), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir_ / "out"));
    for (const auto& e : fs::directory_iterator(dir_))
      EXPECT_EQ(e.path().filename().string().find(".partial-"), std::string::npos) << e.path();
  }
  static fs::path root_;
  fs::path dir_;
};
fs::path SummarizeTest::root_;

}  // namespace

TEST_F(SummarizeTest, DatasetGivesMapListAndJsonThatAgree) {
  const Result r = kfsim("summarize --in " + ds() + " --keyframes 6 --out " + at("out") + " --compare-greedy");
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json j = read_json(dir_ / "out" / "summary.json");
  const std::vector<std::string> rows = lines(dir_ / "out" / "keyframes.csv");
  const int k = j["result"]["keyframes"].get<int>();
  EXPECT_GE(k, 1);
  EXPECT_LE(k, 6);
  EXPECT_EQ(static_cast<int>(rows.size()), k + 1);  // header + one row per chosen scan
  EXPECT_EQ(j["input"]["scans"].get<int>(), 40);
  EXPECT_EQ(j["loss"]["mode"], "exact");
  EXPECT_NEAR(j["result"]["objective"].get<double>() + j["result"]["loss"].get<double>(),
              j["result"]["loss_e0"].get<double>(), 1e-6);
  EXPECT_GE(j["greedy"]["objective"].get<double>(), 0.5 * j["result"]["objective"].get<double>());
  // bytes: the sum over the chosen rows, 12 B per valid point of each chosen scan
  std::uint64_t bytes = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    std::stringstream row(rows[i]);
    std::string field[5];
    for (auto& f : field) std::getline(row, f, ',');
    const auto points = io::read_pcd_points(fs::path(ds()) / "scans" / field[2]);
    EXPECT_EQ(std::stoull(field[4]), io::scan_bytes(points.size()));
    bytes += std::stoull(field[4]);
  }
  EXPECT_EQ(j["result"]["bytes"].get<std::uint64_t>(), bytes);
  // the map: readable, as many points as stated, at most one per 0.2 m voxel
  const std::vector<Vec3d> map = io::read_pcd_points(dir_ / "out" / "summary_map.pcd");
  EXPECT_EQ(map.size(), j["summary_map"]["points"].get<std::size_t>());
  EXPECT_GT(map.size(), 1000u);
  EXPECT_LT(map.size(), j["summary_map"]["points_merged"].get<std::size_t>());
  // replaced only with --force
  EXPECT_EQ(kfsim("summarize --in " + ds() + " --keyframes 3 --out " + at("out")).code, 2);
  const Result again = kfsim("summarize --in " + ds() + " --keyframes 3 --out " + at("out") + " --force");
  EXPECT_EQ(again.code, 0) << again.output;
  EXPECT_EQ(read_json(dir_ / "out" / "summary.json")["result"]["keyframes"].get<int>() <= 3, true);
}

TEST_F(SummarizeTest, BudgetIsKept) {
  for (const char* budget : {"1MB", "2.5MB", "1MiB"}) {
    const Result r = kfsim(std::string("summarize --in ") + ds() + " --budget " + budget + " --out " + at("out") +
                           " --force --method lazy_greedy");
    ASSERT_EQ(r.code, 0) << r.output;
    const nlohmann::json j = read_json(dir_ / "out" / "summary.json");
    EXPECT_LE(j["result"]["bytes"].get<std::uint64_t>(), reports::parse_bytes(budget)) << budget;
    EXPECT_GE(j["result"]["keyframes"].get<int>(), 2) << budget;
  }
  EXPECT_EQ(reports::parse_bytes("100MB"), 100'000'000u);
  EXPECT_EQ(reports::parse_bytes("1.5 GiB"), 1610612736u);
  EXPECT_EQ(reports::parse_bytes("250000"), 250000u);
  EXPECT_EQ(reports::parse_bytes("3kb"), 3000u);
}

TEST_F(SummarizeTest, RunFolderWithoutScansIsSummarizedWithoutMap) {
  // a run-style folder: estimate_tum.txt (here the true poses) and descriptors.bin, no scans
  const fs::path run = dir_ / "run";
  fs::create_directories(run);
  fs::copy_file(fs::path(ds()) / "poses_tum.txt", run / "estimate_tum.txt");
  const std::vector<StampedPose> poses = io::read_tum(run / "estimate_tum.txt");
  const auto descriptor = make_descriptor();
  io::DescriptorFile table;
  const std::vector<fs::path> scans = io::list_scans(ds());
  for (std::size_t i = 0; i < scans.size(); ++i) {
    const auto points = io::read_pcd_points(scans[i]);
    table.append(poses[i].t, io::scan_bytes(points.size()), descriptor->compute(points));
  }
  io::write_descriptors(run / io::kDescriptorFileName, table);
  const Result r = kfsim("summarize --in " + run.string() + " --keyframes 6 --out " + at("out"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("no summary map"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "out" / "summary_map.pcd"));
  const nlohmann::json j = read_json(dir_ / "out" / "summary.json");
  EXPECT_TRUE(j["summary_map"]["file"].is_null());
  EXPECT_EQ(j["input"]["descriptors"], "descriptors.bin");
  // the same choice as from the scans
  ASSERT_EQ(kfsim("summarize --in " + ds() + " --keyframes 6 --out " + at("from_scans")).code, 0);
  std::vector<std::string> a = lines(dir_ / "out" / "keyframes.csv"), b = lines(dir_ / "from_scans" / "keyframes.csv");
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 1; i < a.size(); ++i) EXPECT_EQ(a[i].substr(0, a[i].find(',', 2)), b[i].substr(0, b[i].find(',', 2)));

  // descriptors.bin that does not match the poses
  table.stamps.pop_back(), table.bytes.pop_back(), table.values.resize(table.values.size() - 256);
  io::write_descriptors(run / io::kDescriptorFileName, table);
  fs::remove_all(dir_ / "out");
  expect_refused("--in " + run.string() + " --keyframes 3", "descriptors.bin: 39 scans, but");
}

TEST_F(SummarizeTest, BadBudgetsAndInputsExit2NamingTheInput) {
  expect_refused("--in " + ds() + " --keyframes 0", "--keyframes: need K >= 1");
  expect_refused("--in " + ds() + " --keyframes 41", "more than the 40 scans");
  expect_refused("--in " + ds() + " --budget 0", "--budget: '0'");
  expect_refused("--in " + ds() + " --budget 10XB", "unknown unit 'XB'");
  expect_refused("--in " + ds() + " --budget lots", "not a number");
  expect_refused("--in " + ds() + " --budget 1TB", "more than all scans");
  expect_refused("--in " + ds() + " --budget 100B", "less than the smallest scan");
  expect_refused("--in " + ds() + " --keyframes 3 --budget 1MB", "excludes");
  expect_refused("--in " + ds(), "exactly one of --keyframes");
  expect_refused("--in " + at("missing") + " --keyframes 3", "missing: --in: not a folder");
  // a folder without scans or descriptors; scans without poses; counts that differ
  fs::create_directories(dir_ / "empty");
  expect_refused("--in " + at("empty") + " --keyframes 3", "empty: no scans");
  fs::create_directories(dir_ / "noposes");
  fs::copy(fs::path(ds()) / "scans", dir_ / "noposes");
  expect_refused("--in " + at("noposes") + " --keyframes 3", "noposes: no poses");
  std::vector<std::string> tum = lines(fs::path(ds()) / "poses_tum.txt");
  tum.pop_back();
  std::ofstream short_poses(dir_ / "short.txt");
  for (const auto& l : tum) short_poses << l << "\n";
  short_poses.close();
  expect_refused("--in " + ds() + " --keyframes 3 --poses " + at("short.txt"), "40 scans, but");
  expect_refused("--in " + ds() + " --keyframes 3 --poses " + at("none.txt"), "none.txt: --poses: no such file");
  expect_refused("--in " + ds() + " --keyframes 3 --method astar", "--method: 'astar' is not one of \"sieve_streaming\"");
}
