#pragma once
/// @file output.hpp
/// Output that is never lost or left looking complete: files written with checked calls and closed exactly once,
/// and one helper for "write under TARGET.partial-PID, swap into place when complete". Needs only the C++ and
/// POSIX libraries (no Embree, MuJoCo or PCL). Part of kf_io.
///
/// Rules every kfsim output follows:
///   - the target path is normalised (absolute, no trailing slash); "." and ".." are refused;
///   - an existing target is replaced only with force, and only if kfsim wrote it: a folder holds the marker file
///     .kfsim-output whose content names kfsim and the output kind (a file named manifest.json or metrics.json
///     proves nothing); a file holds a marker text in its first bytes;
///   - everything is written under the staging folder TARGET.partial-PID beside it, which carries the same
///     marker with its owner (host, boot, process id and start time); commit() fsyncs every file and folder of
///     the staging, swaps it in atomically (renameat2 RENAME_EXCHANGE) and fsyncs the parent, so TARGET is at
///     every instant, power cuts included, either the old complete output or the new one;
///   - SIGINT and SIGTERM while output is staged end the run through Interrupted, removing the staging and the
///     parent folders it created;
///   - staging left by a kfsim process of this host that no longer runs is removed when the next output of that
///     name starts; anything else named TARGET.partial-N (no marker, or a marker of another host) is left alone.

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

/// The marker file that makes a folder a kfsim output (and a staging folder kfsim's own).
inline constexpr const char* kOutputMarkerFile = ".kfsim-output";

/// Who wrote a marker: the process that staged the output.
struct MarkerOwner {
  std::string kind;          ///< the output kind (dataset, run, summary, ...)
  std::string host;          ///< gethostname(2); empty in markers without an owner
  std::string boot_id;       ///< /proc/sys/kernel/random/boot_id of that host
  long pid = 0;              ///< the writer's process id
  unsigned long long start_ticks = 0;  ///< the writer's start time (/proc/PID/stat field 22, clock ticks)
};

/// The marker text of a finished output of @p kind ("kfsim-output 1", "kind KIND"): the same for every run, so
/// outputs stay bit-identical.
std::string output_marker_text(const std::string& kind);
/// The marker text of a staging folder of this process: the output's marker plus host, boot, pid and start.
std::string staging_marker_text(const std::string& kind);
/// Reads @p folder's marker; false when there is none or it is not kfsim's (first line "kfsim-output 1").
bool read_output_marker(const std::filesystem::path& folder, MarkerOwner* owner);

/// Checks that @p target can be (re)placed: a missing target needs its nearest existing parent to be a writable
/// folder (missing parents are created, like mkdir -p, and removed again if the output is not committed); an
/// existing one must be of @p kind, is replaced only with @p force, and only if kfsim wrote it (Folder: a
/// kfsim marker file of kind @p marker inside; File: the text @p marker within its first 512 bytes). An empty
/// folder counts as missing. Throws OutputError naming the path.
void check_output(const std::filesystem::path& target, bool force, OutputKind kind, const std::string& marker);

/// Output built in the staging folder TARGET.partial-PID and swapped into place by commit().
class StagedOutput {
 public:
  /// Normalises and checks @p target (check_output), removes stale staging of the same target (saying so on
  /// stderr), creates missing parents and the staging folder with its marker. @p marker is the output kind for a
  /// Folder, the header text for a File. SIGINT/SIGTERM are caught from here on (install_interrupt_handlers
  /// must have run). Throws OutputError.
  StagedOutput(const std::filesystem::path& target, bool force, OutputKind kind, std::string marker);
  /// Removes the staging folder (the unfinished output, or after commit the replaced old one) and, when nothing
  /// was committed, the parent folders this output created.
  ~StagedOutput();
  StagedOutput(const StagedOutput&) = delete;
  StagedOutput& operator=(const StagedOutput&) = delete;

  const std::filesystem::path& target() const { return target_; }
  /// Where to write: the staging folder, or for a File the file inside it.
  const std::filesystem::path& staging() const { return staging_; }

  /// For updating an output in place (kfsim report): hard-links (or, where links fail, copies) every file of
  /// the existing target into the staging folder, folders recreated, the marker aside. Write each new file with
  /// fresh_output_file() so no write goes through a link into the old output. Throws OutputError.
  void start_from_target();

  /// Fails with Interrupted if a signal arrived, checks the target again, then swap_into_place() and
  /// remove_replaced(). Throws OutputError or Interrupted.
  void commit();
  /// The atomic step: every staged file and folder fsync'd, then the staging becomes TARGET (an old TARGET now
  /// lies in the staging folder) and the parent folder is fsync'd. Throws OutputError.
  void swap_into_place();
  /// Removes the old output after swap_into_place() (a failure is reported on stderr, not thrown: the new
  /// output is in place, and the next run removes the leftover as stale).
  void remove_replaced();

 private:
  std::filesystem::path target_, folder_, staging_;
  std::vector<std::filesystem::path> created_parents_;  // made by this output, deepest first
  bool force_ = false;
  bool committed_ = false;  // swapped into place: the parents stay
  bool counted_ = false;    // counted in the staged outputs the signal handler sees
  void clean_up();
  OutputKind kind_ = OutputKind::Folder;
  std::string marker_;
};

/// The staging folder of @p target for process @p pid: TARGET.partial-PID.
std::filesystem::path staging_path(const std::filesystem::path& target, long pid);
/// Removes the staging folders TARGET.partial-PID beside @p target that a kfsim process of this host made (or
/// left after a swap) and that no longer runs (another boot, no such process, or a process started at another
/// time), and an empty unmarked one whose process no longer runs (stopped between creating and marking it); a
/// marker of another host is left, with a note on stderr. Returns what it removed.
std::vector<std::filesystem::path> remove_stale_staging(const std::filesystem::path& target);

/// Makes @p file's folder and removes a file already there (a link into an older output), so the writer that
/// follows creates a new file. Returns @p file. Throws OutputError.
const std::filesystem::path& fresh_output_file(const std::filesystem::path& file);

/// Installs SIGINT and SIGTERM handlers: while a StagedOutput exists they only record the signal (the writer
/// checks it); otherwise, or on a second signal, the default action runs.
void install_interrupt_handlers();
/// The signal recorded since start (0 = none).
int interrupt_signal();
/// Throws Interrupted if a signal was recorded.
void throw_if_interrupted();

}  // namespace kf::io
