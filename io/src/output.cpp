#include "kf/io/output.hpp"

#include <fcntl.h>
#include <signal.h>
#include <stdio.h>  // renameat2, RENAME_EXCHANGE (glibc >= 2.28)
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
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

}  // namespace

Interrupted::Interrupted(int signal)
    : std::runtime_error(std::string("interrupted by ") + (signal == SIGINT ? "SIGINT" : signal == SIGTERM ? "SIGTERM"
                                                                                                          : "a signal")),
      signal_(signal) {}

// ---- OutFile ----

OutFile::OutFile(const fs::path& file) : path_(file) {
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
    if (!fs::exists(target / marker, ec))
      throw OutputError(target.string() + ": exists and is not a kfsim output (no " + marker +
                        "); refusing to replace it");
    return;
  }
  if (fs::is_directory(st)) throw OutputError(target.string() + ": exists and is a folder");
  if (!fs::is_regular_file(st)) throw OutputError(target.string() + ": exists and is not a regular file");
  if (!force) throw OutputError(target.string() + ": exists (use --force to replace it)");
  if (head(target, 512).find(marker) == std::string::npos)
    throw OutputError(target.string() + ": exists and was not written by kfsim (no '" + marker +
                      "' in its header); refusing to replace it");
}

fs::path staging_path(const fs::path& target, long pid) {
  fs::path p = target;
  p += ".partial-" + std::to_string(pid);
  return p;
}

std::vector<fs::path> remove_stale_staging(const fs::path& target) {
  std::vector<fs::path> removed;
  const std::string prefix = target.filename().string() + ".partial-";
  std::error_code ec;
  for (fs::directory_iterator it(target.parent_path(), ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string digits = name.substr(prefix.size());
    if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    const long pid = std::stol(digits);
    if (pid == static_cast<long>(::getpid()) || process_runs(pid)) continue;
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
  std::error_code ec;
  fs::create_directories(target_.parent_path(), ec);
  if (ec) throw OutputError(target_.string() + ": cannot create parent folder: " + ec.message());
  for (const fs::path& p : remove_stale_staging(target_))
    std::fprintf(stderr, "kfsim: removed %s, left by a kfsim run that no longer runs\n", p.c_str());

  staging_ = staging_path(target_, static_cast<long>(::getpid()));
  fs::remove_all(staging_, ec);
  ++g_staged;
  if (kind_ == OutputKind::Folder && !fs::create_directory(staging_, ec)) {
    --g_staged;
    throw OutputError(staging_.string() + ": cannot create folder: " + ec.message());
  }
}

StagedOutput::~StagedOutput() {
  std::error_code ec;
  fs::remove_all(staging_, ec);
  --g_staged;
}

void StagedOutput::commit() {
  throw_if_interrupted();
  if (fs::exists(fs::symlink_status(target_))) check_output(target_, force_, kind_, marker_);
  swap_into_place();
  remove_replaced();
}

void StagedOutput::swap_into_place() {
  // nothing there (or an empty folder): a plain rename, which must not replace anything that appeared since
  std::error_code ec;
  const bool exists = fs::exists(fs::symlink_status(target_, ec));
  if (exists && kind_ == OutputKind::Folder && fs::is_empty(target_, ec)) fs::remove(target_, ec);
  if (!fs::exists(fs::symlink_status(target_, ec))) {
    if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_NOREPLACE) == 0) return;
    if (errno != EINVAL)
      throw OutputError(target_.string() + ": cannot rename " + staging_.string() + " into place: " + reason(errno));
    if (::rename(staging_.c_str(), target_.c_str()) != 0)  // a file system without renameat2 flags
      throw OutputError(target_.string() + ": cannot rename " + staging_.string() + " into place: " + reason(errno));
    return;
  }
  // an old output: exchange the two in one step, so TARGET is always one complete output
  if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_EXCHANGE) != 0)
    throw OutputError(target_.string() + ": cannot exchange it with " + staging_.string() + ": " + reason(errno));
}

void StagedOutput::remove_replaced() {
  std::error_code ec;
  fs::remove_all(staging_, ec);
  if (ec)
    std::fprintf(stderr, "kfsim: warning: %s: cannot remove the replaced output: %s\n", staging_.c_str(),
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
