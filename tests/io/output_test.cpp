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
    write_file(folder / kOutputMarkerFile, output_marker_text("dataset"));
  }
  /// A staging folder as kfsim makes it, with a marker naming @p host and process @p pid (start time unknown).
  static void make_staging(const fs::path& folder, const std::string& host, long pid) {
    fs::create_directories(folder);
    write_file(folder / kOutputMarkerFile, output_marker_text("dataset") + "host " + host + "\nboot " + boot() +
                                               "\npid " + std::to_string(pid) + "\nstart 0\n");
  }
  static std::string host() {
    char name[256] = {};
    ::gethostname(name, sizeof(name) - 1);
    return name;
  }
  static std::string boot() {
    std::string id = read("/proc/sys/kernel/random/boot_id");
    while (!id.empty() && id.back() == '\n') id.pop_back();
    return id;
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
    StagedOutput staged((dir_ / "ds").string() + "/", true, OutputKind::Folder, "dataset");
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
    StagedOutput staged(dir_ / "ds", true, OutputKind::Folder, "dataset");
    make_output(staged.staging(), "new");
    staged.swap_into_place();
    ::_exit(0);  // no destructors: as if killed here
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_EQ(read(dir_ / "ds/data.txt"), "new");
  // the new output's marker has no owner (outputs stay bit-identical); the old one was marked as the child's
  EXPECT_EQ(read(dir_ / "ds" / kOutputMarkerFile), output_marker_text("dataset"));
  const fs::path leftover = staging_path(dir_ / "ds", child);
  EXPECT_EQ(read(leftover / "data.txt"), "old");
  const std::vector<fs::path> removed = remove_stale_staging(dir_ / "ds");
  ASSERT_EQ(removed.size(), 1u);
  EXPECT_EQ(removed[0], leftover);
  EXPECT_FALSE(fs::exists(leftover));
}

TEST_F(OutputTest, StagingOfARunningProcessIsKept) {
  make_staging(staging_path(dir_ / "ds", ::getppid()), host(), ::getppid());  // our parent runs
  fs::create_directories(dir_ / "ds.partial-12ab");                            // not a process id: not ours to judge
  EXPECT_TRUE(remove_stale_staging(dir_ / "ds").empty());
  EXPECT_TRUE(fs::exists(staging_path(dir_ / "ds", ::getppid())));
}

TEST_F(OutputTest, OnlyStagingThatKfsimMarkedIsSwept) {
  // a user's folder that merely looks like staging (no process 2023 runs here) is never touched
  make_output(dir_ / "res.partial-2023", "a user's results");
  fs::remove(dir_ / "res.partial-2023" / kOutputMarkerFile);
  write_file(dir_ / "res.partial-2024", "a user's file");
  // kfsim's staging on another host (an NFS share): its process cannot be checked from here, so it stays
  make_staging(dir_ / "res.partial-2025", "some-other-host", 2025);
  // kfsim's staging of a process of this host that no longer runs: removed
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) ::_exit(0);
  ASSERT_EQ(::waitpid(child, nullptr, 0), child);
  make_staging(staging_path(dir_ / "res", child), host(), child);
  // an empty, unmarked one of a gone process (stopped before it marked its staging): removed; of a running one:
  // kept
  const pid_t gone = ::fork();
  ASSERT_GE(gone, 0);
  if (gone == 0) ::_exit(0);
  ASSERT_EQ(::waitpid(gone, nullptr, 0), gone);
  fs::create_directories(staging_path(dir_ / "res", gone));
  fs::create_directories(staging_path(dir_ / "res", ::getppid()));
  {
    StagedOutput staged(dir_ / "res", false, OutputKind::Folder, "run");
    write_file(staged.staging() / "metrics.json", "{}");
    staged.commit();
  }
  EXPECT_EQ(read(dir_ / "res.partial-2023/data.txt"), "a user's results");
  EXPECT_EQ(read(dir_ / "res.partial-2024"), "a user's file");
  EXPECT_TRUE(fs::exists(dir_ / "res.partial-2025"));
  EXPECT_FALSE(fs::exists(staging_path(dir_ / "res", child)));
  EXPECT_FALSE(fs::exists(staging_path(dir_ / "res", gone)));
  EXPECT_TRUE(fs::exists(staging_path(dir_ / "res", ::getppid())));
  EXPECT_TRUE(fs::exists(dir_ / "res/metrics.json"));
}

TEST_F(OutputTest, AUserFolderWithThisProcesssStagingNameIsNeverRemoved) {
  // the staging name this process would use is taken by a folder kfsim did not mark: refused, kept
  const fs::path taken = staging_path(dir_ / "res", ::getpid());
  fs::create_directories(taken);
  write_file(taken / "notes.txt", "precious");
  EXPECT_THROW(StagedOutput(dir_ / "res", false, OutputKind::Folder, "run"), OutputError);
  EXPECT_EQ(read(taken / "notes.txt"), "precious");
  EXPECT_FALSE(fs::exists(dir_ / "res"));
}

TEST_F(OutputTest, ForceReplacesOnlyFoldersKfsimMarked) {
  // a web app (manifest.json) and an ML experiment (metrics.json): common names prove nothing
  fs::create_directories(dir_ / "webapp");
  write_file(dir_ / "webapp/manifest.json", "{\"name\": \"my app\"}");
  fs::create_directories(dir_ / "experiment");
  write_file(dir_ / "experiment/metrics.json", "{\"accuracy\": 0.9}");
  for (const char* name : {"webapp", "experiment"})
    for (const char* kind : {"dataset", "run"}) {
      try {
        StagedOutput staged(dir_ / name, true, OutputKind::Folder, kind);
        FAIL() << name << " was accepted for replacement";
      } catch (const OutputError& e) {
        EXPECT_NE(std::string(e.what()).find("not a kfsim output"), std::string::npos) << e.what();
      }
    }
  // a marker of another kind (a dataset where a run is to go) is refused too; a fake marker file as well
  make_output(dir_ / "ds", "data");
  EXPECT_THROW(StagedOutput(dir_ / "ds", true, OutputKind::Folder, "run"), OutputError);
  write_file(dir_ / "experiment" / kOutputMarkerFile, "my own notes\n");
  EXPECT_THROW(StagedOutput(dir_ / "experiment", true, OutputKind::Folder, "run"), OutputError);
  EXPECT_EQ(read(dir_ / "webapp/manifest.json"), "{\"name\": \"my app\"}");
  EXPECT_EQ(read(dir_ / "experiment/metrics.json"), "{\"accuracy\": 0.9}");
}

TEST_F(OutputTest, AnUncommittedOutputLeavesNothing) {
  fs::create_directories(dir_ / "a");
  {
    StagedOutput staged(dir_ / "a/b/c/ds", false, OutputKind::Folder, "dataset");
    EXPECT_TRUE(fs::is_directory(dir_ / "a/b/c"));  // parents are made like mkdir -p
    make_output(staged.staging(), "half");
  }
  // and taken away again: only what existed before stays
  EXPECT_TRUE(fs::exists(dir_ / "a"));
  EXPECT_FALSE(fs::exists(dir_ / "a/b"));
}

TEST_F(OutputTest, StartingFromTheTargetNeverWritesThroughALink) {
  make_output(dir_ / "run", "old");
  write_file(dir_ / "run/report.md", "old report");
  fs::create_directories(dir_ / "run/s");
  write_file(dir_ / "run/s/scans.csv", "kept");
  {
    StagedOutput staged(dir_ / "run", true, OutputKind::Folder, "dataset");
    staged.start_from_target();
    EXPECT_EQ(read(staged.staging() / "s/scans.csv"), "kept");
    write_file(staged.staging() / "report.md", "new report");  // OutFile replaces a linked file
    // not committed: the old output is untouched
  }
  EXPECT_EQ(read(dir_ / "run/report.md"), "old report");
  {
    StagedOutput staged(dir_ / "run", true, OutputKind::Folder, "dataset");
    staged.start_from_target();
    write_file(fresh_output_file(staged.staging() / "report.md"), "new report");
    staged.commit();
  }
  EXPECT_EQ(read(dir_ / "run/report.md"), "new report");
  EXPECT_EQ(read(dir_ / "run/s/scans.csv"), "kept");
  EXPECT_EQ(read(dir_ / "run/data.txt"), "old");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 1);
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
