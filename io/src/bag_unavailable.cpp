// The ROS 1 half of bag_internal.hpp when kfsim is built without ROS 1 bag support (librosbag-dev not found at
// configure time): every call says so. io/CMakeLists.txt compiles this file instead of bag.cpp. ROS 2 bags
// (.mcap, bag_mcap.cpp) need no ROS library and work either way.
#include "bag_internal.hpp"

namespace kf::io::detail {
namespace {

[[noreturn]] void unavailable(const std::filesystem::path& file) {
  throw BagError(file.string() +
                 ": this kfsim was built without ROS 1 bag support (librosbag-dev and the message headers were not "
                 "found when CMake configured it; install them, e.g. with .ci/install-deps, and configure again; "
                 "ROS 2 bags, FILE.mcap, need neither)");
}

}  // namespace

bool ros1_support() { return false; }
std::unique_ptr<FormatWriter> ros1_writer(const std::filesystem::path& file) { unavailable(file); }
BagInfo ros1_inspect_bag(const std::filesystem::path& file, const BagTopics&) { unavailable(file); }
void ros1_read_bag(const std::filesystem::path& file, const BagTopics&, const BagCallbacks&) { unavailable(file); }
std::vector<StampedPose> ros1_read_bag_poses(const std::filesystem::path& file, const std::string&) {
  unavailable(file);
}
bool ros1_is_kfsim_bag(const std::filesystem::path&) { return false; }

}  // namespace kf::io::detail
