// bag.hpp's functions, dispatched by the file's extension to the ROS 1 (.bag) or ROS 2 MCAP (.mcap) format.
#include "bag_internal.hpp"

namespace kf::io {
namespace fs = std::filesystem;

detail::BagFormat detail::bag_format_of(const fs::path& file) {
  return file.extension() == ".mcap" ? BagFormat::Mcap : BagFormat::Ros1;
}

bool bag_support() { return detail::ros1_support(); }

void require_bag_support(const fs::path& file) {
  // an existing path must be a file; then the extension names the format
  std::error_code ec;
  if (fs::exists(fs::status(file, ec))) detail::check_regular_bag_file(file);
  const std::string ext = file.extension().string();
  if (ext == ".mcap") return;
  if (ext != ".bag")
    throw BagError(file.string() + ": unknown bag format " + (ext.empty() ? "(no extension)" : "'" + ext + "'") +
                   ": name it FILE.bag (ROS 1) or FILE.mcap (ROS 2, MCAP)");
  if (!detail::ros1_support()) (void)detail::ros1_writer(file);  // throws, saying what is missing
}

// ---------------------------------------------------------------------------------------------------------------
// writing

struct BagWriter::Impl {
  std::unique_ptr<detail::FormatWriter> format;
};

BagWriter::BagWriter(const fs::path& file) : impl_(std::make_unique<Impl>()), file_(file) {
  impl_->format = detail::bag_format_of(file) == detail::BagFormat::Mcap ? detail::mcap_writer(file)
                                                                         : detail::ros1_writer(file);
}

BagWriter::~BagWriter() = default;

void BagWriter::write_cloud(const std::string& topic, const OusterCloud& cloud, TimeNs record_time) {
  impl_->format->write_cloud(topic, cloud, record_time);
}
void BagWriter::write_raw_cloud(const std::string& topic, const RawCloud& cloud, TimeNs record_time) {
  impl_->format->write_raw_cloud(topic, cloud, record_time);
}
void BagWriter::write_imu(const std::string& topic, const BagImu& imu) { impl_->format->write_imu(topic, imu); }
void BagWriter::write_odometry(const std::string& topic, TimeNs stamp, const std::string& frame,
                               const std::string& child, const Iso3d& T_frame_child) {
  impl_->format->write_odometry(topic, stamp, frame, child, T_frame_child);
}
void BagWriter::write_static_tf(TimeNs stamp, const std::vector<BagTransform>& transforms) {
  impl_->format->write_static_tf(stamp, transforms);
}
void BagWriter::write_string(const std::string& topic, TimeNs record_time, const std::string& text, bool latched) {
  impl_->format->write_string(topic, record_time, text, latched);
}
void BagWriter::close() { impl_->format->close(); }
void BagWriter::discard() noexcept {
  if (impl_ && impl_->format) impl_->format->discard();
}

// ---------------------------------------------------------------------------------------------------------------
// reading

BagInfo inspect_bag(const fs::path& file, const BagTopics& topics) {
  return detail::bag_format_of(file) == detail::BagFormat::Mcap ? detail::mcap_inspect_bag(file, topics)
                                                                : detail::ros1_inspect_bag(file, topics);
}

void read_bag(const fs::path& file, const BagTopics& topics, const BagCallbacks& callbacks) {
  if (detail::bag_format_of(file) == detail::BagFormat::Mcap)
    detail::mcap_read_bag(file, topics, callbacks);
  else
    detail::ros1_read_bag(file, topics, callbacks);
}

std::vector<StampedPose> read_bag_poses(const fs::path& file, const std::string& topic) {
  return detail::bag_format_of(file) == detail::BagFormat::Mcap ? detail::mcap_read_bag_poses(file, topic)
                                                                : detail::ros1_read_bag_poses(file, topic);
}

bool is_kfsim_bag(const fs::path& file) {
  try {
    return detail::bag_format_of(file) == detail::BagFormat::Mcap ? detail::mcap_is_kfsim_bag(file)
                                                                  : detail::ros1_is_kfsim_bag(file);
  } catch (const BagError&) {
    return false;
  }
}

}  // namespace kf::io
