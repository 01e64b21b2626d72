#pragma once
/// @file output.hpp
/// Output that is never lost or left looking complete: files written with checked calls and closed exactly once,
/// and one helper for "write under TARGET.partial-PID, swap into place when complete". Needs only the C++ and
/// POSIX libraries (no Embree, MuJoCo or PCL). Part of kf_io.
///
/// Rules every kfsim output follows:
///   - the target path is normalised (absolute, no trailing slash); "." and ".." are refused;
///   - an existing target is replaced only with force, and only if kfsim wrote it (a marker file in a folder,
///     a marker text in the first bytes of a file);
///   - everything is written under TARGET.partial-PID beside it; commit() swaps it in atomically
///     (renameat2 RENAME_EXCHANGE), so TARGET is at every instant either the old output or the new one;
///   - SIGINT and SIGTERM while output is staged end the run through Interrupted, removing the staging;
///   - staging left by a process that no longer runs is removed when the next output of that name starts.

#include <csignal>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace kf::io {

/// An output problem (cannot create, write, close, rename, or replace); the message names the path.
class OutputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// SIGINT or SIGTERM arrived while output was staged; the staging has been (or is being) removed.
class Interrupted : public std::runtime_error {
 public:
  explicit Interrupted(int signal);
  int signal() const { return signal_; }
  /// 128 + signal: 130 for SIGINT, 143 for SIGTERM.
  int exit_code() const { return 128 + signal_; }

 private:
  int signal_;
};

/// A file opened for writing (created or truncated), buffered, written with checked write(2) calls and closed
/// exactly once: close() reports errors, the destructor closes silently what close() did not.
class OutFile {
 public:
  OutFile() = default;
  /// Opens @p file; throws OutputError naming it.
  explicit OutFile(const std::filesystem::path& file);
  ~OutFile();
  OutFile(OutFile&& other) noexcept;
  OutFile& operator=(OutFile&& other) noexcept;
  OutFile(const OutFile&) = delete;
  OutFile& operator=(const OutFile&) = delete;

  /// Appends bytes; throws OutputError (with the file and the system's reason, e.g. a full disk).
  void write(std::string_view bytes);
  /// Flushes and closes; throws OutputError. The descriptor is given up before close(2) runs, so it is never
  /// closed twice, whatever close(2) returns.
  void close();
  bool is_open() const { return fd_ >= 0; }
  const std::filesystem::path& path() const { return path_; }

 private:
  void flush();
  int fd_ = -1;
  std::filesystem::path path_;
  std::string buffer_;
};

/// Writes @p bytes as the whole of @p file (checked writes and close). Throws OutputError.
void write_file(const std::filesystem::path& file, std::string_view bytes);

/// What a StagedOutput builds.
enum class OutputKind { Folder, File };

/// The output path as the user wrote it, made absolute and normalised ("ds/", "./ds" and "ds" are one path).
/// Throws OutputError for an empty path, ".", "..", a path ending in "." or "..", or the root.
std::filesystem::path normalise_output_path(const std::filesystem::path& written);

/// Checks that @p target can be (re)placed: a missing target needs its nearest existing parent to be a writable
/// folder (missing parents are created, like mkdir -p); an existing one must be of @p kind, is replaced only with
/// @p force, and only if it holds @p marker (Folder: a file of that name inside; File: that text within its
/// first 512 bytes). An empty folder counts as missing. Throws OutputError naming the path.
void check_output(const std::filesystem::path& target, bool force, OutputKind kind, const std::string& marker);

/// Output built under TARGET.partial-PID and swapped into place by commit().
class StagedOutput {
 public:
  /// Normalises and checks @p target (check_output), removes stale staging of the same target left by processes
  /// that no longer run (saying so on stderr), creates missing parents and, for a Folder, the staging folder.
  /// SIGINT/SIGTERM are caught from here on (install_interrupt_handlers must have run). Throws OutputError.
  StagedOutput(const std::filesystem::path& target, bool force, OutputKind kind, std::string marker);
  /// Removes the staging path (the unfinished output, or after commit the replaced old one).
  ~StagedOutput();
  StagedOutput(const StagedOutput&) = delete;
  StagedOutput& operator=(const StagedOutput&) = delete;

  const std::filesystem::path& target() const { return target_; }
  /// Where to write: the staging folder, or for a File the staging file itself.
  const std::filesystem::path& staging() const { return staging_; }

  /// Fails with Interrupted if a signal arrived, checks the target again, then swap_into_place() and
  /// remove_replaced(). Throws OutputError or Interrupted.
  void commit();
  /// The atomic step: the staging becomes TARGET; an old TARGET now lies at staging(). Throws OutputError.
  void swap_into_place();
  /// Removes the old output after swap_into_place() (a failure is reported on stderr, not thrown: the new
  /// output is in place, and the next run removes the leftover as stale).
  void remove_replaced();

 private:
  std::filesystem::path target_, staging_;
  bool force_ = false;
  OutputKind kind_ = OutputKind::Folder;
  std::string marker_;
};

/// The staging path of @p target for process @p pid: TARGET.partial-PID.
std::filesystem::path staging_path(const std::filesystem::path& target, long pid);
/// Removes TARGET.partial-PID entries beside @p target whose process no longer runs; returns what it removed.
std::vector<std::filesystem::path> remove_stale_staging(const std::filesystem::path& target);

/// Installs SIGINT and SIGTERM handlers: while a StagedOutput exists they only record the signal (the writer
/// checks it); otherwise, or on a second signal, the default action runs.
void install_interrupt_handlers();
/// The signal recorded since start (0 = none).
int interrupt_signal();
/// Throws Interrupted if a signal was recorded.
void throw_if_interrupted();

}  // namespace kf::io
