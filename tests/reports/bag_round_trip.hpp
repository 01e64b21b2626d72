#pragma once
// What bag_run_test (ROS 1) and mcap_run_test (ROS 2) share: the round-trip scenario, scans.csv without its
// timing columns, a small disk for the full-disk tests, and the check that `kfsim run --bag` of a simulated bag
// equals the in-memory run.
#include <gtest/gtest.h>

#include <sys/mount.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "../kfsim_runner.hpp"

namespace kf::test {

/// The scenario of the round trip: forest, two strategies (one per keyframe and submap family), 3.5 s.
inline constexpr const char* kRoundTripScenario = R"(name: bag_round_trip
seed: 3
duration: 3.5
scene: {type: forest}
lidar: {model: os0-32, columns: 512, rate_hz: 10}
strategies:
  - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: paper, odometry: {keyframe_policy: descriptor, submap_policy: submodular}}
)";

/// A short simulation: 0.3 s in the hallway, three clouds of 32 x 512 points (0.8 MB each in a ROS 1 bag).
inline constexpr const char* kShortScenario =
    "duration: 0.3\nscene: {type: hallway}\nlidar: {model: os0-32, columns: 512}\n";

/// scans.csv without its timing columns (the *_ms ones).
inline std::string csv_without_timing(const std::string& csv) {
  std::stringstream in(csv);
  std::string line, out;
  std::vector<bool> keep;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream cs(line);
    std::string cell;
    while (std::getline(cs, cell, ',')) cells.push_back(cell);
    if (keep.empty())
      for (const std::string& c : cells) keep.push_back(c.size() < 3 || c.substr(c.size() - 3) != "_ms");
    for (std::size_t i = 0; i < cells.size(); ++i)
      if (i >= keep.size() || keep[i]) out += cells[i] + ",";
    out += "\n";
  }
  return out;
}

/// A tmpfs of @p size mounted at @p dir while it lives (mounted() is false where mounting is not permitted).
class SmallDisk {
 public:
  SmallDisk(std::filesystem::path dir, const std::string& size) : dir_(std::move(dir)) {
    std::filesystem::create_directories(dir_);
    mounted_ = ::mount("tmpfs", dir_.c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0;
    if (!mounted_) why_ = std::strerror(errno);
  }
  ~SmallDisk() {
    if (mounted_) ::umount(dir_.c_str());
  }
  SmallDisk(const SmallDisk&) = delete;
  SmallDisk& operator=(const SmallDisk&) = delete;
  bool mounted() const { return mounted_; }
  const std::string& why() const { return why_; }

 private:
  std::filesystem::path dir_;
  bool mounted_ = false;
  std::string why_;
};

/// The run folders @p memory (in-memory run) and @p bag (`kfsim run --bag` of kRoundTripScenario's bag) agree:
/// trajectories, descriptors and per-scan records bit for bit, metrics apart from timing and the descriptor-overlap
/// check (the bag has no true scans: null there), and the bag's input
/// record (35 scans at 10 Hz, the IMU at 200 Hz over 0 .. 3.5 s, the simulation's time origin).
inline void expect_bag_run_equals_memory_run(const std::filesystem::path& memory, const std::filesystem::path& bag) {
  namespace fs = std::filesystem;
  for (const char* f : {"groundtruth_tum.txt", "dlio/groundtruth_kitti.txt", "dlio/estimate_tum.txt",
                        "dlio/estimate_kitti.txt", "paper/estimate_tum.txt", "paper/estimate_kitti.txt",
                        "dlio/descriptors.bin", "paper/descriptors.bin"}) {
    const std::string a = read_text(memory / f);
    EXPECT_FALSE(a.empty()) << f;
    EXPECT_EQ(a, read_text(bag / f)) << f;
  }
  for (const char* name : {"dlio", "paper"}) {
    const fs::path m = fs::path(name) / "metrics.json";
    nlohmann::json a = without_timing(read_json(memory / m));
    const nlohmann::json b = without_timing(read_json(bag / m));
    // the descriptor-overlap check needs the true scans, which only the simulation has
    EXPECT_TRUE(a["descriptor_overlap"]["spearman"].is_number()) << a["descriptor_overlap"];
    EXPECT_TRUE(b["descriptor_overlap"].is_null()) << b["descriptor_overlap"];
    a["descriptor_overlap"] = nullptr;
    EXPECT_EQ(a, b) << name << "\n" << nlohmann::json::diff(a, b).dump(1);
    EXPECT_FALSE(a["ate"].is_null());
    const fs::path csv = fs::path(name) / "scans.csv";
    EXPECT_EQ(csv_without_timing(read_text(memory / csv)), csv_without_timing(read_text(bag / csv)));
  }
  const nlohmann::json top_memory = read_json(memory / "metrics.json");
  const nlohmann::json top_bag = read_json(bag / "metrics.json");
  EXPECT_EQ(top_memory["path_length_m"], top_bag["path_length_m"]);
  EXPECT_EQ(top_memory["failures"], top_bag["failures"]);
  nlohmann::json strategies_memory = without_timing(top_memory["strategies"]);
  for (nlohmann::json& s : strategies_memory) s["metrics"]["descriptor_overlap"] = nullptr;
  EXPECT_EQ(strategies_memory, without_timing(top_bag["strategies"]));
  const nlohmann::json& in = top_bag["input"];
  EXPECT_EQ(in["scans"], 35);
  EXPECT_EQ(in["imu_samples"], 701);
  EXPECT_EQ(in["ground_truth_poses"], 35);
  EXPECT_EQ(in["time_origin_ns"], 1'700'000'000LL * 1'000'000'000LL);
}

}  // namespace kf::test
