// Staged output: checked writes closed once, normalised target paths, an atomic swap that never leaves the target
// missing, stale staging removed, kfsim-written files only replaced.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "kf/io/output.hpp"

namespace fs = std::filesystem;
using namespace kf::io;

namespace {

std::string read(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class OutputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("output_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  /// A complete kfsim-style output folder holding @p text in data.txt and the marker.
  void make_output(const fs::path& folder, const std::string& text) {
    fs::create_directories(folder);
    write_file(folder / "data.txt", text);
    write_file(folder / "manifest.json", "{}");
  }
  fs::path dir_;
};

}  // namespace

TEST_F(OutputTest, AFailedCloseReportsTheFileAndNeverClosesTwice) {
  // /dev/full takes the open but fails every write with ENOSPC, so the buffered bytes fail at close()
  OutFile f("/dev/full");
  f.write("x");
  try {
    f.close();
    FAIL() << "close() of a write to /dev/full succeeded";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/full"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("No space left"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(f.is_open());
  f.close();  // a second close is a no-op; the destructor closes nothing either
}

TEST_F(OutputTest, OutputPathsAreNormalisedAndDotsRefused) {
  const fs::path cwd = fs::current_path();
  fs::current_path(dir_);
  EXPECT_EQ(normalise_output_path("ds/"), dir_ / "ds");
  EXPECT_EQ(normalise_output_path("./ds"), dir_ / "ds");
  EXPECT_EQ(normalise_output_path("a/../ds//"), dir_ / "ds");
  for (const char* bad : {".", "..", "./", "../", "ds/..", "ds/.", "", "/"})
    EXPECT_THROW(normalise_output_path(bad), OutputError) << bad;
  fs::current_path(cwd);
}

TEST_F(OutputTest, TrailingSlashTargetIsReplacedNotLost) {
  // the staging used to be "ds/" + ".partial-PID", inside the old dataset, and went with it
  make_output(dir_ / "ds", "old");
  {
    StagedOutput staged((dir_ / "ds").string() + "/", true, OutputKind::Folder, "manifest.json");
    EXPECT_EQ(staged.staging().parent_path(), dir_);
    make_output(staged.staging(), "new");
    staged.commit();
  }
  EXPECT_EQ(read(dir_ / "ds/data.txt"), "new");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 1);
}

TEST_F(OutputTest, TheTargetIsAlwaysTheOldOrTheNewOutput) {
  make_output(dir_ / "ds", "old");
  // a process killed right after the swap: the target is already the new output, the old one lies at its
  // staging name, and the next run removes it as stale
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    StagedOutput staged(dir_ / "ds", true, OutputKind::Folder, "manifest.json");
    make_output(staged.staging(), "new");
    staged.swap_into_place();
    ::_exit(0);  // no destructors: as if killed here
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_EQ(read(dir_ / "ds/data.txt"), "new");
  const fs::path leftover = staging_path(dir_ / "ds", child);
  EXPECT_EQ(read(leftover / "data.txt"), "old");
  const std::vector<fs::path> removed = remove_stale_staging(dir_ / "ds");
  ASSERT_EQ(removed.size(), 1u);
  EXPECT_EQ(removed[0], leftover);
  EXPECT_FALSE(fs::exists(leftover));
}

TEST_F(OutputTest, StagingOfARunningProcessIsKept) {
  fs::create_directories(staging_path(dir_ / "ds", ::getppid()));  // our parent runs
  fs::create_directories(dir_ / "ds.partial-12ab");                 // not a process id: not ours to judge
  EXPECT_TRUE(remove_stale_staging(dir_ / "ds").empty());
  EXPECT_TRUE(fs::exists(staging_path(dir_ / "ds", ::getppid())));
}

TEST_F(OutputTest, AnUncommittedOutputLeavesNothing) {
  {
    StagedOutput staged(dir_ / "a/b/ds", false, OutputKind::Folder, "manifest.json");
    make_output(staged.staging(), "half");
  }
  EXPECT_TRUE(fs::exists(dir_ / "a/b"));  // parents are made like mkdir -p
  EXPECT_TRUE(fs::is_empty(dir_ / "a/b"));
}

TEST_F(OutputTest, FilesAreReplacedOnlyIfKfsimWroteThem) {
  const std::string marker = "comment kfsim scene export";
  write_file(dir_ / "mine.ply", "ply\nformat ascii 1.0\ncomment made by hand\nend_header\n");
  EXPECT_THROW(StagedOutput(dir_ / "mine.ply", true, OutputKind::File, marker), OutputError);
  EXPECT_THROW(StagedOutput(dir_ / "mine.ply", false, OutputKind::File, marker), OutputError);
  fs::create_directories(dir_ / "folder.ply");
  EXPECT_THROW(StagedOutput(dir_ / "folder.ply", true, OutputKind::File, marker), OutputError);

  write_file(dir_ / "ours.ply", "ply\n" + marker + "\nold\n");
  {
    StagedOutput staged(dir_ / "ours.ply", true, OutputKind::File, marker);
    write_file(staged.staging(), "ply\n" + marker + "\nnew\n");
    staged.commit();
  }
  EXPECT_EQ(read(dir_ / "ours.ply"), "ply\n" + marker + "\nnew\n");
  EXPECT_EQ(read(dir_ / "mine.ply").find("made by hand") != std::string::npos, true);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 3);  // no staging left
}
