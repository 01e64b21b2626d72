#include "kf/io/output.hpp"

#include <fcntl.h>
#include <signal.h>
#include <stdio.h>  // renameat2, RENAME_EXCHANGE (glibc >= 2.28)
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <utility>

namespace kf::io {
namespace fs = std::filesystem;
namespace {

constexpr std::size_t kBufferBytes = 1 << 18;

std::string reason(int error) { return std::strerror(error); }

/// write(2) until every byte is out; EINTR is retried.
void write_all(int fd, const char* p, std::size_t n, const fs::path& path) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw OutputError(path.string() + ": write error: " + reason(errno));
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
}

// the signal recorded by the handlers, and how many StagedOutputs exist (the handlers read both)
volatile std::sig_atomic_t g_signal = 0;
std::atomic<int> g_staged{0};
static_assert(std::atomic<int>::is_always_lock_free);

extern "C" void on_interrupt(int sig) {
  // nothing staged, or a second signal: the default action (usually: end the process now)
  if (g_staged.load() == 0 || g_signal != 0) {
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_signal = sig;
}

/// True if a process with this id runs (EPERM: it runs under another user).
bool process_runs(long pid) { return pid > 0 && (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM); }

/// The first @p n bytes of a file ("" if unreadable).
std::string head(const fs::path& file, std::size_t n) {
  std::ifstream in(file, std::ios::binary);
  std::string text(n, '\0');
  in.read(text.data(), static_cast<std::streamsize>(n));
  text.resize(static_cast<std::size_t>(std::max<std::streamsize>(in.gcount(), 0)));
  return text;
}


/// The whole of a small text file ("" if unreadable).
std::string slurp(const fs::path& file) { return head(file, 1 << 16); }

std::string this_host() {
  char name[256] = {};
  if (::gethostname(name, sizeof(name) - 1) != 0) return "unknown";
  return name;
}

std::string boot_id() {
  std::string id = slurp("/proc/sys/kernel/random/boot_id");
  while (!id.empty() && (id.back() == '\n' || id.back() == ' ')) id.pop_back();
  return id;
}

/// A process's start time in clock ticks since boot (/proc/PID/stat field 22); 0 if unknown.
unsigned long long start_ticks(long pid) {
  const std::string stat = slurp("/proc/" + std::to_string(pid) + "/stat");
  const std::size_t close = stat.rfind(')');  // the command name may hold spaces and parentheses
  if (close == std::string::npos) return 0;
  std::istringstream fields(stat.substr(close + 2));
  std::string field;
  for (int i = 3; i <= 22 && fields >> field; ++i)
    if (i == 22) return std::strtoull(field.c_str(), nullptr, 10);
  return 0;
}

/// fsync(2) of one file or folder; throws OutputError.
void sync_path(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) {
    if (errno == ELOOP) return;  // a symbolic link: its target is not ours to sync
    throw OutputError(path.string() + ": cannot open to sync: " + reason(errno));
  }
  const int rc = ::fsync(fd);
  const int error = errno;
  ::close(fd);
  if (rc != 0 && error != EINVAL && error != EROFS)  // EINVAL: a special file that cannot be synced
    throw OutputError(path.string() + ": fsync failed: " + reason(error));
}

/// fsync of every file and folder under @p root, folders after what they hold, @p root last.
void sync_tree(const fs::path& root) {
  std::error_code ec;
  if (fs::is_directory(fs::symlink_status(root, ec))) {
    std::vector<fs::path> folders;
    for (fs::recursive_directory_iterator it(root, ec), end; !ec && it != end; it.increment(ec)) {
      const fs::file_status st = it->symlink_status(ec);
      if (fs::is_directory(st)) folders.push_back(it->path());
      else if (fs::is_regular_file(st)) sync_path(it->path());
    }
    if (ec) throw OutputError(root.string() + ": cannot list to sync: " + ec.message());
    for (auto f = folders.rbegin(); f != folders.rend(); ++f) sync_path(*f);
  }
  sync_path(root);
}

/// Writes @p file under a temporary name in its folder and renames it over @p file; with @p ec, errors are
/// stored there instead of thrown.
void replace_file(const fs::path& file, const std::string& text, std::error_code* ec = nullptr);

}  // namespace

Interrupted::Interrupted(int signal)
    : std::runtime_error(std::string("interrupted by ") + (signal == SIGINT ? "SIGINT" : signal == SIGTERM ? "SIGTERM"
                                                                                                          : "a signal")),
      signal_(signal) {}

// ---- OutFile ----

OutFile::OutFile(const fs::path& file) : path_(file) {
  // a regular file with other links (an older output linked into staging) is replaced, never written through
  struct stat st {};
  if (::lstat(file.c_str(), &st) == 0 && S_ISREG(st.st_mode) && st.st_nlink > 1) ::unlink(file.c_str());
  fd_ = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) throw OutputError(file.string() + ": cannot open for writing: " + reason(errno));
  buffer_.reserve(kBufferBytes);
}

OutFile::~OutFile() {
  if (fd_ >= 0) ::close(fd_);  // an output being discarded: errors do not matter
}

OutFile::OutFile(OutFile&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), path_(std::move(other.path_)), buffer_(std::move(other.buffer_)) {}

OutFile& OutFile::operator=(OutFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    path_ = std::move(other.path_);
    buffer_ = std::move(other.buffer_);
  }
  return *this;
}

void OutFile::write(std::string_view bytes) {
  if (fd_ < 0) throw OutputError(path_.string() + ": write after close");
  if (buffer_.size() + bytes.size() > kBufferBytes) flush();
  if (bytes.size() >= kBufferBytes) write_all(fd_, bytes.data(), bytes.size(), path_);
  else buffer_.append(bytes);
}

void OutFile::flush() {
  write_all(fd_, buffer_.data(), buffer_.size(), path_);
  buffer_.clear();
}

void OutFile::close() {
  if (fd_ < 0) return;
  // flush, then give the descriptor up before close(2): it is never closed twice
  try {
    flush();
  } catch (...) {
    ::close(std::exchange(fd_, -1));
    throw;
  }
  if (::close(std::exchange(fd_, -1)) != 0) throw OutputError(path_.string() + ": close failed: " + reason(errno));
}

void write_file(const fs::path& file, std::string_view bytes) {
  OutFile out(file);
  out.write(bytes);
  out.close();
}

// ---- paths and checks ----

fs::path normalise_output_path(const fs::path& written) {
  const std::string text = written.string();
  if (text.empty()) throw OutputError("output path is empty");
  // the last component as written, trailing slashes ignored
  fs::path last = written;
  while (!last.empty() && last.filename().empty() && last.has_relative_path()) last = last.parent_path();
  const std::string name = last.filename().string();
  if (name == "." || name == "..")
    throw OutputError(text + ": '.' and '..' are not accepted as output paths; name the output itself");
  fs::path normal = fs::absolute(written).lexically_normal();
  if (normal.filename().empty()) normal = normal.parent_path();
  if (normal == normal.root_path()) throw OutputError(text + ": the root cannot be an output path");
  return normal;
}

// ---- markers ----

std::string output_marker_text(const std::string& kind) { return "kfsim-output 1\nkind " + kind + "\n"; }

std::string staging_marker_text(const std::string& kind) {
  const long pid = static_cast<long>(::getpid());
  return output_marker_text(kind) + "host " + this_host() + "\nboot " + boot_id() + "\npid " + std::to_string(pid) +
         "\nstart " + std::to_string(start_ticks(pid)) + "\n";
}

bool read_output_marker(const fs::path& folder, MarkerOwner* owner) {
  std::istringstream in(slurp(folder / kOutputMarkerFile));
  std::string line;
  if (!std::getline(in, line) || line != "kfsim-output 1") return false;
  MarkerOwner o;
  while (std::getline(in, line)) {
    const std::size_t space = line.find(' ');
    if (space == std::string::npos) continue;
    const std::string key = line.substr(0, space), value = line.substr(space + 1);
    if (key == "kind") o.kind = value;
    else if (key == "host") o.host = value;
    else if (key == "boot") o.boot_id = value;
    else if (key == "pid") o.pid = std::strtol(value.c_str(), nullptr, 10);
    else if (key == "start") o.start_ticks = std::strtoull(value.c_str(), nullptr, 10);
  }
  if (o.kind.empty()) return false;
  if (owner != nullptr) *owner = o;
  return true;
}

// ---- paths and checks ----

void check_output(const fs::path& target, bool force, OutputKind kind, const std::string& marker) {
  std::error_code ec;
  const fs::file_status st = fs::symlink_status(target, ec);
  if (!fs::exists(st)) {
    // missing parents are created later (like mkdir -p); the nearest existing one must be a writable folder
    fs::path parent = target.parent_path();
    while (!fs::exists(parent, ec) && parent.has_relative_path()) parent = parent.parent_path();
    if (!fs::is_directory(parent, ec))
      throw OutputError(target.string() + ": parent " + parent.string() + " is not a folder");
    if (::access(parent.c_str(), W_OK) != 0)
      throw OutputError(target.string() + ": parent folder " + parent.string() + " is not writable");
    return;
  }
  if (kind == OutputKind::Folder) {
    if (!fs::is_directory(st)) throw OutputError(target.string() + ": exists and is not a folder");
    if (fs::is_empty(target, ec)) return;
    if (!force) throw OutputError(target.string() + ": exists and is not empty (use --force to replace it)");
    MarkerOwner owner;
    if (!read_output_marker(target, &owner))
      throw OutputError(target.string() + ": exists and is not a kfsim output (no kfsim marker " +
                        std::string(kOutputMarkerFile) + " in it); refusing to replace it, even with --force");
    if (owner.kind != marker)
      throw OutputError(target.string() + ": is a kfsim " + owner.kind + " output, not a " + marker +
                        " output; refusing to replace it");
    return;
  }
  if (fs::is_directory(st)) throw OutputError(target.string() + ": exists and is a folder");
  if (!fs::is_regular_file(st)) throw OutputError(target.string() + ": exists and is not a regular file");
  if (!force) throw OutputError(target.string() + ": exists (use --force to replace it)");
  if (head(target, 512).find(marker) == std::string::npos)
    throw OutputError(target.string() + ": exists and was not written by kfsim (no '" + marker +
                      "' in its header); refusing to replace it");
}

namespace {
void replace_file(const fs::path& file, const std::string& text, std::error_code* ec) {
  const fs::path tmp = file.string() + ".new";
  try {
    write_file(tmp, text);
    if (::rename(tmp.c_str(), file.c_str()) != 0)
      throw OutputError(file.string() + ": cannot rename " + tmp.string() + " over it: " + reason(errno));
  } catch (const OutputError&) {
    if (ec == nullptr) throw;
    *ec = std::make_error_code(std::errc::io_error);
  }
}
}  // namespace

fs::path staging_path(const fs::path& target, long pid) {
  fs::path p = target;
  p += ".partial-" + std::to_string(pid);
  return p;
}

const fs::path& fresh_output_file(const fs::path& file) {
  std::error_code ec;
  fs::create_directories(file.parent_path(), ec);
  if (ec) throw OutputError(file.parent_path().string() + ": cannot create folder: " + ec.message());
  if (fs::is_regular_file(fs::symlink_status(file, ec)) && !fs::remove(file, ec))
    throw OutputError(file.string() + ": cannot replace: " + ec.message());
  return file;
}

std::vector<fs::path> remove_stale_staging(const fs::path& target) {
  std::vector<fs::path> removed;
  const std::string prefix = target.filename().string() + ".partial-";
  const std::string host = this_host(), boot = boot_id();
  std::error_code ec;
  for (fs::directory_iterator it(target.parent_path(), ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string digits = name.substr(prefix.size());
    if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    const long pid = std::stol(digits);
    // only a folder that kfsim marked: its own staging (marker pid = PID), or an old output it swapped out
    MarkerOwner owner;
    std::error_code st;
    if (!fs::is_directory(fs::symlink_status(it->path(), st))) continue;
    if (!read_output_marker(it->path(), &owner)) {
      // an empty one is the staging of a kfsim stopped between creating it and marking it: nothing to lose
      std::error_code rm;
      if (fs::is_empty(it->path(), st) && !st && !process_runs(pid) && fs::remove(it->path(), rm))
        removed.push_back(it->path());
      continue;
    }
    if (owner.host != host) {
      std::fprintf(stderr,
                   "kfsim: left %s: staging of kfsim on host '%s' (pid %ld), which cannot be checked from here; "
                   "remove it by hand once no kfsim run there writes %s\n",
                   it->path().c_str(), owner.host.c_str(), pid, target.c_str());
      continue;
    }
    // this host: the process is gone if the host rebooted, no process has the id, or another one has it now
    const bool same_boot = owner.boot_id == boot;
    bool runs = same_boot && (pid == static_cast<long>(::getpid()) || process_runs(pid));
    if (runs && owner.pid == pid && owner.start_ticks != 0 && start_ticks(pid) != owner.start_ticks) runs = false;
    if (runs) continue;
    std::error_code rm;
    fs::remove_all(it->path(), rm);
    if (!rm) removed.push_back(it->path());
  }
  return removed;
}

// ---- StagedOutput ----

StagedOutput::StagedOutput(const fs::path& target, bool force, OutputKind kind, std::string marker)
    : target_(normalise_output_path(target)), force_(force), kind_(kind), marker_(std::move(marker)) {
  check_output(target_, force_, kind_, marker_);
  // missing parents, remembered so an output that is not committed takes them away again
  std::error_code ec;
  for (fs::path p = target_.parent_path(); !fs::exists(p, ec) && p.has_relative_path(); p = p.parent_path())
    created_parents_.push_back(p);
  fs::create_directories(target_.parent_path(), ec);
  if (ec) throw OutputError(target_.string() + ": cannot create parent folder: " + ec.message());
  for (const fs::path& p : remove_stale_staging(target_))
    std::fprintf(stderr, "kfsim: removed %s, left by a kfsim run that no longer runs\n", p.c_str());

  // the staging folder, marked as this process's before anything else goes in
  folder_ = staging_path(target_, static_cast<long>(::getpid()));
  // a folder of that name left by an earlier kfsim process with our id is ours to remove; anything else is not
  if (fs::exists(fs::symlink_status(folder_, ec))) {
    if (!fs::is_directory(fs::symlink_status(folder_, ec)) || !read_output_marker(folder_, nullptr)) {
      const fs::path mine = folder_;
      folder_.clear();
      throw OutputError(mine.string() + ": exists and is not kfsim's staging; move it away (kfsim stages " +
                        target_.string() + " there)");
    }
    fs::remove_all(folder_, ec);
  }
  ++g_staged;
  counted_ = true;
  try {
    if (!fs::create_directory(folder_, ec)) throw OutputError(folder_.string() + ": cannot create folder: " + ec.message());
    write_file(folder_ / kOutputMarkerFile, staging_marker_text(kind_ == OutputKind::Folder ? marker_ : "staging"));
  } catch (...) {
    clean_up();
    throw;
  }
  staging_ = kind_ == OutputKind::Folder ? folder_ : folder_ / target_.filename();
}

StagedOutput::~StagedOutput() { clean_up(); }

void StagedOutput::clean_up() {
  std::error_code ec;
  fs::remove_all(folder_, ec);
  // parents this output made, if nothing else was put there since (fs::remove takes only empty folders)
  if (!committed_)
    for (const fs::path& p : created_parents_) fs::remove(p, ec);
  created_parents_.clear();
  if (counted_) --g_staged;
  counted_ = false;
}

void StagedOutput::start_from_target() {
  std::error_code ec;
  if (!fs::is_directory(fs::symlink_status(target_, ec))) return;
  for (fs::recursive_directory_iterator it(target_, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path rel = fs::relative(it->path(), target_);
    if (rel == kOutputMarkerFile) continue;
    const fs::path to = folder_ / rel;
    const fs::file_status st = it->symlink_status(ec);
    std::error_code op;
    if (fs::is_directory(st)) fs::create_directories(to, op);
    else if (fs::is_symlink(st)) fs::copy_symlink(it->path(), to, op);
    else {
      fs::create_hard_link(it->path(), to, op);
      if (op) {
        op.clear();
        fs::copy_file(it->path(), to, op);
      }
    }
    if (op) throw OutputError(to.string() + ": cannot take over " + it->path().string() + ": " + op.message());
  }
  if (ec) throw OutputError(target_.string() + ": cannot list: " + ec.message());
}

void StagedOutput::commit() {
  throw_if_interrupted();
  if (fs::exists(fs::symlink_status(target_))) check_output(target_, force_, kind_, marker_);
  swap_into_place();
  remove_replaced();
}

void StagedOutput::swap_into_place() {
  // the output's own marker without the owner, then every staged byte on disk before the name points at it
  if (kind_ == OutputKind::Folder) replace_file(folder_ / kOutputMarkerFile, output_marker_text(marker_));
  sync_tree(folder_);
  // nothing there (or an empty folder): a plain rename, which must not replace anything that appeared since
  std::error_code ec;
  const bool exists = fs::exists(fs::symlink_status(target_, ec));
  if (exists && kind_ == OutputKind::Folder && fs::is_empty(target_, ec)) fs::remove(target_, ec);
  if (!fs::exists(fs::symlink_status(target_, ec))) {
    if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_NOREPLACE) != 0) {
      if (errno != EINVAL)
        throw OutputError(target_.string() + ": cannot rename " + staging_.string() + " into place: " + reason(errno));
      if (::rename(staging_.c_str(), target_.c_str()) != 0)  // a file system without renameat2 flags
        throw OutputError(target_.string() + ": cannot rename " + staging_.string() + " into place: " + reason(errno));
    }
  } else if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_EXCHANGE) != 0) {
    // an old output: exchange the two in one step, so TARGET is always one complete output
    throw OutputError(target_.string() + ": cannot exchange it with " + staging_.string() + ": " + reason(errno));
  } else if (kind_ == OutputKind::Folder) {
    // the old folder now lies at the staging name: marked as this process's, so a crash leaves it sweepable
    std::error_code mark;
    replace_file(folder_ / kOutputMarkerFile, staging_marker_text(marker_), &mark);
  }
  committed_ = true;
  // the rename itself on disk
  sync_path(target_.parent_path());
}

void StagedOutput::remove_replaced() {
  std::error_code ec;
  fs::remove_all(folder_, ec);
  if (ec)
    std::fprintf(stderr, "kfsim: warning: %s: cannot remove the replaced output: %s\n", folder_.c_str(),
                 ec.message().c_str());
}

// ---- signals ----

void install_interrupt_handlers() {
  struct sigaction action {};
  action.sa_handler = on_interrupt;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

int interrupt_signal() { return g_signal; }

void throw_if_interrupted() {
  if (const int sig = g_signal; sig != 0) throw Interrupted(sig);
}

}  // namespace kf::io
