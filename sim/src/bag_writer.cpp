#include "kf/sim/bag_writer.hpp"

#include <limits>

#include "kf/sim/dataset.hpp"

namespace kf::sim {
namespace fs = std::filesystem;
namespace {

// what a bag file starts with (the marker check_output looks for): ROS 1's version line, the printable part of
// MCAP's magic bytes (0x89 MCAP0 \r \n)
std::string bag_magic(const fs::path& file) { return file.extension() == ".mcap" ? "MCAP0" : "#ROSBAG V2.0"; }

}  // namespace

void check_output_bag(const fs::path& file, bool force, const fs::path& dataset) {
  io::check_bag_and_folder_apart(file, dataset, "dataset folder");
  io::require_bag_support(file);
  const fs::path target = io::normalise_output_path(file);
  std::error_code ec;
  if (force && fs::is_regular_file(target, ec) && fs::file_size(target, ec) > 0 && !io::is_kfsim_bag(target))
    throw io::OutputError(target.string() + ": exists and was not written by kfsim; not replaced, even with --force");
  io::check_output(target, force, io::OutputKind::File, bag_magic(target));
}

BagDatasetWriter::BagDatasetWriter(const fs::path& file, bool force, const Scenario& scenario,
                                   const SensorIntrinsics& intrinsics)
    // check_output_bag first (the comma operator): StagedOutput's own check sees only the bag magic
    : staged_((check_output_bag(file, force), file), force, io::OutputKind::File, bag_magic(file)),
      intrinsics_(intrinsics),
      shift_(pixel_shift_by_row(intrinsics)),
      destaggered_nan_(scenario.lidar.cloud_layout == "destaggered_nan") {
  try {
    bag_ = std::make_unique<io::BagWriter>(staged_.staging());
    write_header(scenario, intrinsics);
  } catch (const io::OutputError& e) {
    throw named(e);
  }
}

io::OutputError BagDatasetWriter::named(const io::OutputError& e) const {
  return io::OutputError(staged_.target().string() + ": the bag could not be written (nothing of it is kept): " +
                     e.what());
}

void BagDatasetWriter::write_header(const Scenario& scenario, const SensorIntrinsics& intrinsics) {
  // per-sample white-noise variance of a Kalibr noise density: sigma_d^2 = sigma_c^2 * rate (biases and their
  // random walk are not in a message's covariance)
  if (scenario.imu.noise) {
    acc_variance_ = scenario.imu.accel_noise_density * scenario.imu.accel_noise_density * scenario.imu.rate_hz;
    gyro_variance_ = scenario.imu.gyro_noise_density * scenario.imu.gyro_noise_density * scenario.imu.rate_hz;
  }

  // the metadata as the driver publishes it (latched), with the time offset a reader subtracts
  const Iso3d T_base_sensor = scenario.vehicle.T_base_sensor();
  nlohmann::json metadata = ouster_metadata(intrinsics, T_base_sensor, scenario.lidar.cloud_layout);
  metadata["kfsim"]["bag_time_offset_ns"] = kBagTimeOffsetNs;
  bag_->write_string(kBagMetadataTopic, kBagTimeOffsetNs, metadata.dump(2), true);

  // static transforms: os_sensor -> os_lidar (lidar_to_sensor_transform), os_sensor -> os_imu (the IMU is the
  // base frame: T_sensor_base)
  bag_->write_static_tf(kBagTimeOffsetNs, {{"os_sensor", "os_lidar", intrinsics.T_sensor_lidar},
                                           {"os_sensor", "os_imu", T_base_sensor.inverse()}});

  cloud_.frame_id = "os_sensor";
  cloud_.rows = intrinsics.rows();
  cloud_.columns = intrinsics.columns;
}

BagDatasetWriter::~BagDatasetWriter() {
  // not committed: the bag is given up unfinished (no index written), then the staging is removed
  if (!committed_ && bag_) bag_->discard();
}

void BagDatasetWriter::write(const SimulationStep& step) {
  io::throw_if_interrupted();
  try {
    write_step(step);
  } catch (const io::OutputError& e) {
    throw named(e);
  }
}

void BagDatasetWriter::write_step(const SimulationStep& step) {
  const Scan& scan = step.scan;
  const TimeNs offset = kBagTimeOffsetNs;

  // imu samples and physics-rate base poses since the previous step, each recorded at its stamp
  for (const ImuSample& s : step.imu) {
    io::BagImu m;
    m.stamp = s.t + offset;
    m.acc = s.acc;
    m.gyro = s.gyro;
    m.acc_variance = acc_variance_;
    m.gyro_variance = gyro_variance_;
    bag_->write_imu(kBagImuTopic, m);
  }
  for (const StampedPose& b : step.base_poses)
    bag_->write_odometry(kBagTruthBaseTopic, b.t + offset, "world", "base_link", b.T);
  bag_->write_odometry(kBagTruthSensorTopic, scan.stamp + offset, "world", "os_sensor", step.T_world_sensor);

  // the cloud, laid out as the dataset's PCDs: pixel (row i, column c) shows measurement column c - shift_i
  // (mod W) when destaggered (the driver's point_cloud_compose.h does the same), column c otherwise; no return is
  // NaN x y z (destaggered_nan) or zeros (staggered_zero)
  const int W = scan.columns;
  const float none = destaggered_nan_ ? std::numeric_limits<float>::quiet_NaN() : 0.0f;
  cloud_.stamp = scan.stamp + offset;
  cloud_.points.resize(static_cast<std::size_t>(scan.rows) * static_cast<std::size_t>(W));
  auto compose = [&](const std::vector<LidarPoint>& points) {
    std::size_t k = 0;
    for (int i = 0; i < scan.rows; ++i)
      for (int c = 0; c < W; ++c, ++k) {
        const int m = destaggered_nan_ ? ((c - shift_[static_cast<std::size_t>(i)]) % W + W) % W : c;
        const LidarPoint& q =
            points[static_cast<std::size_t>(i) * static_cast<std::size_t>(W) + static_cast<std::size_t>(m)];
        const bool ok = q.range != 0;
        cloud_.points[k] = io::OusterPoint{ok ? q.x : none, ok ? q.y : none, ok ? q.z : none, q.intensity, q.t,
                                           q.reflectivity, q.ring, q.ambient, q.range};
      }
  };
  // recorded when the sweep ends, as a driver publishes it; the second returns (dual returns) on their own topic
  compose(scan.points);
  bag_->write_cloud(kBagPointsTopic, cloud_, cloud_.stamp + intrinsics_.scan_period_ns());
  if (!scan.points2.empty()) {
    compose(scan.points2);
    bag_->write_cloud(kBagPoints2Topic, cloud_, cloud_.stamp + intrinsics_.scan_period_ns());
  }
}

void BagDatasetWriter::commit() {
  io::throw_if_interrupted();
  try {
    bag_->close();
  } catch (const io::OutputError& e) {
    throw named(e);
  }
  staged_.commit();
  committed_ = true;
}

}  // namespace kf::sim
