// report.md of a run folder (kfsim report, kf::reports::write_report): it names every strategy, shows failures at
// the top, every figure it links exists and is a PNG with content, the numbers in the text are the metrics', the
// same folder gives the same bytes, and a folder that is not a finished run is exit 2 naming the file, with
// nothing written.
#include <gtest/gtest.h>

#include "../kfsim_runner.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include "kf/reports/render.hpp"
#include "kf/reports/report.hpp"

namespace fs = std::filesystem;

namespace {

using kf::test::read_json;
using kf::test::read_text;
using Result = kf::test::KfsimResult;
Result kfsim(const std::string& args, const fs::path& log) { return kf::test::kfsim(args, {}, log); }

/// Every file under @p dir (relative paths), for "nothing written" checks.
std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) out.insert(fs::relative(e.path(), dir).string());
  return out;
}

/// The images report.md links: ![...](FILE).
std::vector<std::string> linked_images(const std::string& md) {
  std::vector<std::string> out;
  const std::regex link(R"(!\[[^\]]*\]\(([^)]+)\))");
  for (auto it = std::sregex_iterator(md.begin(), md.end(), link); it != std::sregex_iterator(); ++it)
    out.push_back((*it)[1].str());
  return out;
}

/// Share of pixels that are not the background white.
double coverage(const kf::reports::Image& image) {
  std::size_t drawn = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) drawn += image.at(x, y) != std::array<std::uint8_t, 3>{255, 255, 255};
  return static_cast<double>(drawn) / (static_cast<double>(image.width) * image.height);
}

/// One tiny run (4 s of campus, OS0-32 512x10, two strategies) shared by the tests; each test gets a copy.
class ReportTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    base_ = fs::temp_directory_path() / ("kfsim_report_" + std::to_string(::getpid()));
    fs::remove_all(base_);
    fs::create_directories(base_);
    std::ofstream(base_ / "tiny.yaml") << R"(name: tiny
duration: 4.0
scene: {type: campus}
lidar: {model: os0-32, columns: 512, rate_hz: 10}
strategies:
  - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {keyframe_policy: descriptor, submap_policy: submodular}}
)";
    run_ = kfsim("run " + (base_ / "tiny.yaml").string() + " --out " + (base_ / "run").string() + " --threads 2",
                 base_ / "run.log");
  }
  static void TearDownTestSuite() { fs::remove_all(base_); }

  void SetUp() override {
    ASSERT_EQ(run_.code, 0) << run_.output;
    dir_ = base_ / ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::copy(base_ / "run", dir_, fs::copy_options::recursive);
    // the runner may write a report itself: start from the run's own files only
    for (const std::string& f : listing(dir_))
      if (f.find("report") != std::string::npos || f.find("snapshot") != std::string::npos) fs::remove(dir_ / f);
  }
  void TearDown() override { fs::remove_all(dir_); }

  Result report(const fs::path& dir) { return kfsim("report " + dir.string(), base_ / "report.log"); }

  static inline fs::path base_;
  static inline Result run_;
  fs::path dir_;
};

}  // namespace

TEST_F(ReportTest, NamesEveryStrategyAndEveryFigureIsAPngWithContent) {
  const Result r = report(dir_);
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string md = read_text(dir_ / "report.md");
  ASSERT_FALSE(md.empty());
  for (const char* name : {"dlio", "alg1_alg2"}) {
    EXPECT_NE(md.find("| " + std::string(name) + " |"), std::string::npos) << name;  // the table row
    EXPECT_NE(md.find("**" + std::string(name) + "**"), std::string::npos) << name;   // the text
  }
  EXPECT_NE(md.find("No failures"), std::string::npos);

  // every linked image exists and is a PNG with something drawn; the figures and one snapshot per strategy
  const std::vector<std::string> images = linked_images(md);
  const std::set<std::string> expected = {"report_submap.png", "report_memory.png", "report_trajectory.png",
                                          "report_error.png", "dlio/snapshot.png", "alg1_alg2/snapshot.png"};
  EXPECT_EQ(std::set<std::string>(images.begin(), images.end()), expected) << md;
  for (const std::string& file : images) {
    SCOPED_TRACE(file);
    ASSERT_TRUE(fs::is_regular_file(dir_ / file));
    const kf::reports::Image image = kf::reports::read_png(dir_ / file);
    EXPECT_GE(image.width, 500);
    EXPECT_GE(image.height, 400);
    EXPECT_GT(coverage(image), 0.01);
    EXPECT_LT(fs::file_size(dir_ / file), 300u * 1024u);  // small enough to commit
  }
  // the snapshot shows the map (the rebuilt scene), not just two lines
  EXPECT_GT(coverage(kf::reports::read_png(dir_ / "dlio/snapshot.png")), 0.3);
  EXPECT_NE(md.find("campus scene rebuilt"), std::string::npos);
  EXPECT_EQ(listing(dir_).count(".report.partial-" + std::to_string(::getpid())), 0u);
}

TEST_F(ReportTest, NumbersInTheTextAreTheMetricsAndTheManifestIsComplete) {
  ASSERT_EQ(report(dir_).code, 0);
  const std::string md = read_text(dir_ / "report.md");
  std::ifstream in(dir_ / "metrics.json");
  const nlohmann::json m = nlohmann::json::parse(in);
  for (const auto& s : m["strategies"]) {
    char ate[64];
    std::snprintf(ate, sizeof(ate), "ATE 4-DoF %.3f m rms",
                  s["metrics"]["ate"]["position_yaw_aligned"]["rmse_m"].get<double>());
    EXPECT_NE(md.find(ate), std::string::npos) << ate;
  }
  // the memory section: each strategy's map after the last scan, from scans.csv's map_bytes; the process's RSS
  for (const auto& s : m["strategies"]) {
    std::ifstream csv(dir_ / s["name"].get<std::string>() / "scans.csv");
    std::string header, line, last;
    std::getline(csv, header);
    while (std::getline(csv, line)) last = line.empty() ? last : line;
    std::vector<std::string> names, cells;
    for (std::stringstream h(header); std::getline(h, line, ',');) names.push_back(line);
    for (std::stringstream c(last); std::getline(c, line, ',');) cells.push_back(line);
    const auto col = std::find(names.begin(), names.end(), "map_bytes") - names.begin();
    ASSERT_LT(static_cast<std::size_t>(col), cells.size());
    const double mb = std::stod(cells[col]) * 1e-6;
    EXPECT_GT(mb, 0.0);
    char text[128];
    std::snprintf(text, sizeof(text), "**%s**: map %.1f MB after the last scan", s["name"].get<std::string>().c_str(), mb);
    EXPECT_NE(md.find(text), std::string::npos) << text << "\n" << md;
  }
  EXPECT_NE(md.find("Resident memory of the process (all strategies in one process): "), std::string::npos) << md;
  for (const char* row : {"| scenario | tiny: campus, os0-32 512x10", "| seed | 1 |", "| git commit | ", "| build | ",
                          "| CPU | ", "| LiDAR threads | ", "Embree 3.", "MuJoCo ", "PCL 1.", "Eigen 3.",
                          "| content hash of the simulated scans | not computed |"})
    EXPECT_NE(md.find(row), std::string::npos) << row;
}

TEST_F(ReportTest, FailuresAreShownAtTheTop) {
  // a run with failures (written as the runner writes them)
  std::ifstream in(dir_ / "metrics.json");
  nlohmann::json m = nlohmann::json::parse(in);
  in.close();
  m["failures"] = {"alg1_alg2: 3 scans not ok", "dlio: estimate frozen: it moved less than half the true path"};
  std::ofstream(dir_ / "metrics.json") << m.dump(2);
  ASSERT_EQ(report(dir_).code, 0);
  const std::string md = read_text(dir_ / "report.md");
  const std::size_t banner = md.find("FAILURES (2)"), table = md.find("## End-to-end comparison");
  ASSERT_NE(banner, std::string::npos) << md;
  EXPECT_LT(banner, table);
  EXPECT_LT(md.find("alg1_alg2: 3 scans not ok"), table);
  EXPECT_LT(md.find("dlio: estimate frozen"), table);
  EXPECT_EQ(md.find("No failures"), std::string::npos);
}

TEST_F(ReportTest, SameRunSameBytes) {
  ASSERT_EQ(report(dir_).code, 0);
  const std::set<std::string> files = listing(dir_);
  std::map<std::string, std::string> first;
  for (const std::string& f : files)
    if (fs::is_regular_file(dir_ / f)) first[f] = read_text(dir_ / f);
  ASSERT_EQ(report(dir_).code, 0);  // rewrites in place
  EXPECT_EQ(listing(dir_), files);
  for (const auto& [f, bytes] : first) EXPECT_EQ(read_text(dir_ / f), bytes) << f;
}

TEST_F(ReportTest, AFolderThatIsNotAFinishedRunIsExitTwoNamingTheFileAndNothingIsWritten) {
  // no metrics.json
  fs::remove(dir_ / "metrics.json");
  std::set<std::string> before = listing(dir_);
  Result r = report(dir_);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find((dir_ / "metrics.json").string()), std::string::npos) << r.output;
  EXPECT_EQ(listing(dir_), before);

  // a strategy's scans.csv missing, or broken
  fs::copy_file(base_ / "run/metrics.json", dir_ / "metrics.json");
  fs::remove(dir_ / "alg1_alg2/scans.csv");
  before = listing(dir_);
  r = report(dir_);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find((dir_ / "alg1_alg2/scans.csv").string()), std::string::npos) << r.output;
  EXPECT_EQ(listing(dir_), before);
  std::ofstream(dir_ / "alg1_alg2/scans.csv") << "index,stamp_ns\n0,0\n";
  r = report(dir_);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("scans.csv: no column 'status'"), std::string::npos) << r.output;

  // metrics.json that is not JSON
  std::ofstream(dir_ / "metrics.json") << "{ not json";
  r = report(dir_);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("metrics.json: not valid JSON"), std::string::npos) << r.output;

  // no folder at all
  r = report(dir_ / "nope");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "nope"));
}

// the library call the runner makes on its staging folder: any folder name, errors as std::runtime_error
TEST_F(ReportTest, WriteReportWorksOnAFolderOfAnyNameAndThrowsNamingTheFile) {
  const fs::path staged = base_ / "out.partial-12345";
  fs::remove_all(staged);
  fs::rename(dir_, staged);
  kf::reports::ReportOptions options;
  options.git_commit = "0123abcd (test)";
  options.snapshots = false;
  kf::reports::write_report(staged, options);
  const std::string md = read_text(staged / "report.md");
  EXPECT_NE(md.find("| git commit | 0123abcd (test) |"), std::string::npos);
  EXPECT_EQ(md.find("snapshot.png"), std::string::npos);
  EXPECT_FALSE(fs::exists(staged / "dlio/snapshot.png"));
  fs::remove(staged / "groundtruth_tum.txt");
  try {
    kf::reports::write_report(staged, options);
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("groundtruth_tum.txt"), std::string::npos) << e.what();
  }
  fs::rename(staged, dir_);
}

TEST_F(ReportTest, AKilledReportLeavesTheOldOrTheNewReportNeverAMix) {
  // an old report whose every file says so
  const std::vector<std::string> files = {"report.md", "report_submap.png", "report_memory.png",
                                          "report_trajectory.png", "report_error.png", "dlio/snapshot.png"};
  for (const std::string& f : files) std::ofstream(dir_ / f) << "OLD";
  const std::set<std::string> before = listing(dir_);
  int saw_old = 0, saw_new = 0;
  for (const int ms : {30, 120, 300, 600, 900, 1300, 2000}) {
    // kfsim report killed (SIGKILL: no handler runs) after ms milliseconds
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const std::string log = (base_ / "killed.log").string();
      ::freopen(log.c_str(), "w", stdout);
      ::freopen(log.c_str(), "a", stderr);
      ::execl(KF_KFSIM, KF_KFSIM, "report", dir_.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    ::usleep(static_cast<useconds_t>(ms) * 1000);
    ::kill(pid, SIGKILL);
    ASSERT_EQ(::waitpid(pid, nullptr, 0), pid);
    // all old or all new; nothing of the report's staging inside the run folder
    int old_files = 0;
    for (const std::string& f : files) old_files += read_text(dir_ / f) == "OLD";
    EXPECT_TRUE(old_files == 0 || old_files == static_cast<int>(files.size())) << ms << " ms: " << old_files;
    (old_files == 0 ? saw_new : saw_old) += 1;
    for (const std::string& f : listing(dir_))
      EXPECT_EQ(f.find("partial"), std::string::npos) << ms << " ms: " << f;
    if (old_files == 0) break;
  }
  EXPECT_GT(saw_old, 0) << "no kill landed inside the report";
  // the next report completes and sweeps what the killed ones left beside the folder
  const Result r = report(dir_);
  ASSERT_EQ(r.code, 0) << r.output;
  for (const std::string& f : files) EXPECT_NE(read_text(dir_ / f), "OLD") << f;
  for (const auto& e : fs::directory_iterator(dir_.parent_path()))
    EXPECT_EQ(e.path().filename().string().find(dir_.filename().string() + ".partial-"), std::string::npos)
        << e.path();
  for (const std::string& f : listing(dir_)) EXPECT_EQ(f.find("kfsim-plot"), std::string::npos) << f;
  (void)before;
  (void)saw_new;
}

TEST_F(ReportTest, AFolderKfsimDidNotMarkIsNotRewritten) {
  // a copy of a run without kfsim's marker (made by hand, or by an older kfsim): refused, nothing written
  fs::remove(dir_ / ".kfsim-output");
  const std::set<std::string> before = listing(dir_);
  const Result r = report(dir_);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("not a kfsim output"), std::string::npos) << r.output;
  EXPECT_EQ(listing(dir_), before);
}
