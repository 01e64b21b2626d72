#pragma once
// Runs the kfsim program as a user would (a child process, stdout and stderr captured) and reads what it wrote.
// Shared by the tests that drive kfsim end to end; KF_KFSIM is the program's path (tests/CMakeLists.txt).
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace kf::test {

/// What one kfsim invocation returned.
struct KfsimResult {
  int code = 0;         ///< exit status (WEXITSTATUS)
  std::string output;   ///< stdout and stderr together
};

/// Whole text of @p file ("" when it cannot be opened).
inline std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

/// Parses @p file as JSON (throws nlohmann::json::exception when it is not).
inline nlohmann::json read_json(const std::filesystem::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

/// A run's metrics.json without the fields that vary run to run (wall clock, time split, peak memory).
inline nlohmann::json without_timing(nlohmann::json j) {
  if (j.is_object()) {
    for (const char* key : {"time_ms", "wall_seconds", "peak_rss_bytes"}) j.erase(key);
    for (auto& [key, value] : j.items()) value = without_timing(value);
  } else if (j.is_array()) {
    for (auto& value : j) value = without_timing(value);
  }
  return j;
}

/// Runs `kfsim ARGS` through the shell, in @p cwd when given. The output goes to @p log when given (kept, for a
/// failing test to show), else to a temporary file that is removed.
inline KfsimResult kfsim(const std::string& args, const std::filesystem::path& cwd = {},
                         const std::filesystem::path& log = {}) {
  static std::atomic<int> counter{0};
  const std::filesystem::path out =
      log.empty() ? std::filesystem::temp_directory_path() /
                        ("kfsim_run_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) + ".log")
                  : log;
  const std::string cmd = (cwd.empty() ? "" : "cd '" + cwd.string() + "' && ") + std::string(KF_KFSIM) + " " +
                          args + " > '" + out.string() + "' 2>&1";
  const int status = std::system(cmd.c_str());
  KfsimResult r{WEXITSTATUS(status), read_text(out)};
  if (log.empty()) std::filesystem::remove(out);
  return r;
}

}  // namespace kf::test
