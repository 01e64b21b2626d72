#pragma once
/// @file odometry.hpp
/// LiDAR-inertial odometry as the paper's loop (KISS-ICP-style pipeline; register_scan reads as these steps):
///
///   register_scan(scan, imu):
///     1. predict + deskew: propagate the IMU (or a constant-velocity model) to the scan's end and move every
///        point to the sensor frame at the scan stamp, using the pose at the point's own time
///     2. preprocess: drop invalid points and the vehicle footprint, voxel downsample, kd-tree, covariances
///     3. descriptor phi(E) of the deskewed scan (descriptor.hpp)
///     4. submap: the submap policy (submap_policies.hpp: DLIO's, or Alg. 2) picks keyframes for this scan;
///        SubmapBuilder merges them (cached while the set is unchanged). A keyframe-free policy (moving_cube)
///        instead moves its map's cube with the predicted pose, and the scan is aligned against that map
///     5. align: GICP scan-to-submap from the prediction; returns H, H_tt, lambda_min and its eigenvector (the
///        first usable scan becomes the first keyframe at the IMU-initialised pose: gravity aligned, zero yaw)
///     6. update: pose, velocity and biases from the alignment (and a keyframe-free map takes the aligned scan)
///     7. keyframe: degeneracy d (degeneracy.hpp), then the keyframe policy (keyframe_policies.hpp: the DLIO
///        baselines, or Alg. 1) decides; KeyframeStore keeps the scan, its pose and its descriptor
///
/// Each step returns what it computed; the per-scan record (scan_record.hpp) is filled once from those values.
///
/// It sees only what a robot would: scans with their stamps and per-point times, the IMU, and the extrinsic
/// calibration; never ground truth.
///
/// Frames (geometry.hpp): "sensor" is the LiDAR frame the scan's points are given in; "imu" is the IMU frame;
/// T_imu_sensor (configured) maps sensor points into the IMU frame. "world" is gravity aligned (z up), with its
/// origin at the IMU at the first scan and zero yaw there. Estimates are T_world_sensor at each scan's stamp.
/// Units: m, s, rad inside (degrees only in config fields named *_deg); time stamps int64 ns; times in ms.
///
/// Errors: bad input never throws and never crashes. A scan that cannot be used (empty, only invalid points, too
/// few points, bad per-point times, GICP failure, a GICP correction larger than the configured bound) gets a
/// non-ok ScanStatus with a message; its pose is the prediction (IMU or constant velocity), no keyframe is added
/// from it, and the next scan goes on from there. Only a stamp that does not increase is dropped entirely (no
/// trajectory entry). The constructor throws std::invalid_argument on a bad configuration (boundary error).

#include "kf/core/degeneracy.hpp"
#include "kf/core/descriptor.hpp"
#include "kf/core/geometry.hpp"
#include "kf/core/gicp.hpp"
#include "kf/core/imu.hpp"
#include "kf/core/keyframe_policies.hpp"
#include "kf/core/keyframe_store.hpp"
#include "kf/core/point_cloud.hpp"
#include "kf/core/registry.hpp"
#include "kf/core/scan_record.hpp"
#include "kf/core/submap_policies.hpp"

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace kf {

// ---------------------------------------------------------------------------------------------------------------
// input

/// One LiDAR scan as the odometry receives it.
struct OdometryScan {
  TimeNs stamp = 0;                        ///< scan start time [ns]; the estimate refers to this instant
  std::vector<Vec3d> points_sensor;        ///< [m], sensor frame; non-finite or all-zero points count as no return
  std::vector<std::uint32_t> t_offset_ns;  ///< per point, time since stamp [ns]; empty = all at the stamp
};

// ---------------------------------------------------------------------------------------------------------------
// configuration

struct OdometryConfig;

/// Front-end presets: named sets of the preprocessing, registration and IMU-calibration fields that every
/// strategy of a comparison shares (the keyframe and submap policies are chosen separately). An entry's factory
/// writes its values into a config; `front_end: NAME` in YAML applies them where the key stands, so keys after it
/// (and a strategy's own keys) override single values. Table in odometry.cpp: "tuned" (kfsim's defaults) and
/// "dlio" (DLIO's front end, for the paper comparisons).
using FrontEndRegistry = Registry<void(OdometryConfig&)>;
FrontEndRegistry& front_ends();
/// The front-end names, in table order.
const std::vector<std::string>& front_end_names();

/// Everything the odometry needs, one struct (YAML maps onto it through fields()).
struct OdometryConfig {
  static PreprocessConfig default_preprocess() {
    PreprocessConfig c;
    c.voxel_size_m = 0.4;
    c.max_range_m = 60.0;
    c.crop_footprint = true;
    c.footprint_min_m = Vec3d(-1.3, -0.9, -1.2);
    c.footprint_max_m = Vec3d(0.6, 0.9, 0.3);
    return c;
  }

  /// The front-end preset last applied (front_ends()); reading `front_end` from YAML applies its values to the
  /// fields below. The defaults are those of "tuned".
  std::string front_end = "tuned";
  /// crop, voxel, covariances of every scan. Defaults are those checked by the simulator tests: 0.4 m voxels, a
  /// 60 m range limit, and the body of the default simulated vehicle (Warthog-sized, 1.52 x 1.38 x 0.83 m, as
  /// seen from its sensor mount) cropped.
  PreprocessConfig preprocess = default_preprocess();
  GicpConfig gicp;                             ///< scan-to-submap registration
  DescriptorConfig descriptor;                 ///< phi(E) of every scan (Alg. 1, summaries)
  std::string keyframe_policy = "dlio_adaptive";  ///< one of keyframe_policy_names()
  KeyframePolicyConfigs keyframes;                ///< options of each keyframe policy
  std::string submap_policy = "dlio";             ///< one of submap_policy_names()
  DlioSubmapConfig dlio_submap;                   ///< options of "dlio" (knn + convex + concave hull keyframes)
  SubmodularSubmapConfig submodular_submap;       ///< options of "submodular" (Alg. 2) and "submodular_steady"
  MovingCubeMapConfig moving_cube_map;            ///< options of "moving_cube" (keyframe-free, local_map.hpp)
  DegeneracyConfig degeneracy;       ///< smoothing of spaciousness and density, the degenerate flag

  bool deskew = true;                ///< deskew points to the scan stamp with the predicted motion
  bool use_imu = true;               ///< use IMU samples for prediction; false (or no samples): constant velocity
  ImuIntegrationConfig imu;          ///< gravity and integration step
  /// Static initialisation (as DLIO's callbackImu, src/dlio/odom.cc: average the first imu_calibration_s of IMU
  /// samples while the robot stands still): gravity direction from the mean specific force and, if enabled, the
  /// gyro bias from the mean rate. Scans before the window is complete are not processed (kImuCalibrating).
  /// 0 = no window: "up" from the first sweep's mean specific force (assumes a start at rest) [s].
  double imu_calibration_s = 1.0;
  bool calibrate_gyro_bias = true;   ///< static init: gyro bias = mean rate over the window
  /// static init: accelerometer bias along gravity = |mean force| - gravity (DLIO's calibrate_accel). Off by
  /// default: at rest only the bias component along gravity is observable, and it is then confounded with it.
  bool calibrate_acc_bias = false;
  /// T_imu_sensor, the extrinsic calibration (maps sensor points into the IMU frame). Not a scenario key: it is
  /// the platform's calibration, set once by whoever builds the odometry (kfsim takes it from the vehicle).
  Iso3d T_imu_sensor = Iso3d::Identity();

  int min_points = 100;              ///< fewer points after preprocessing: the scan is not aligned [-]
  double max_correction_m = 1.0;     ///< GICP results moving the prediction farther than this are rejected [m]
  double max_correction_deg = 10.0;  ///< ... or rotating it more than this [deg]
  /// Velocity correction: v += gain * (p_aligned - p_predicted) / dt (and, without IMU, the same for the rate:
  /// w += gain * Log(R_predicted^T R_aligned) / dt) [-]. Not 1: a velocity error also skews the next scan's
  /// deskewing, which biases its alignment by about -dv * dt / 2; with gain 1 that feedback leaves an undamped
  /// alternating mode (roots 0.5 and -1), with 0.5 both roots stay below 0.71 for any bias between 0 and dv * dt.
  double velocity_gain = 0.5;
  double acc_bias_gain = 0.0;        ///< IMU mode: b_acc -= gain * R^T (p_aligned - p_predicted) / dt^2 [-]
  double gyro_bias_gain = 0.0;       ///< IMU mode: b_gyro -= gain * Log(R_predicted^T R_aligned) / dt [-]
  double max_acc_bias = 0.5;         ///< bias estimates are clamped to this norm [m/s^2]
  double max_gyro_bias = 0.05;       ///< [rad/s]
  ImuBias initial_bias;              ///< biases at start (e.g. from a calibration)
  TimeNs max_imu_gap_ns = 200'000'000;  ///< a scan interval whose IMU coverage misses more than this (at either
                                        ///< end) is predicted with constant velocity instead [ns]

  template <class V> void fields(V& v) {
    // first, so that the keys below override the preset's values
    v.preset("front_end", front_end, front_end_names(),
             [this](const std::string& name) { front_ends().at(name, "odometry.front_end").make(*this); });
    v.sub("preprocess", preprocess);
    v.sub("gicp", gicp);
    v.sub("descriptor", descriptor);
    v.choice("keyframe_policy", keyframe_policy, keyframe_policy_names());
    keyframes.fields(v);  // fixed_keyframes, dlio_keyframes, descriptor_keyframes
    v.choice("submap_policy", submap_policy, submap_policy_names());
    v.sub("dlio_submap", dlio_submap);
    v.sub("submodular_submap", submodular_submap);
    v.sub("moving_cube_map", moving_cube_map);
    v.sub("degeneracy", degeneracy);
    v.flag("deskew", deskew);
    v.flag("use_imu", use_imu);
    v.sub("imu", imu);
    v.num("imu_calibration", imu_calibration_s, 0.0, 60.0, "s");
    v.flag("calibrate_gyro_bias", calibrate_gyro_bias);
    v.flag("calibrate_acc_bias", calibrate_acc_bias);
    v.num("min_points", min_points, 1, 100000000, "");
    v.num("max_correction", max_correction_m, 0.0, 1e4, "m");
    v.num("max_correction_rotation", max_correction_deg, 0.0, 180.0, "deg");
    v.num("velocity_gain", velocity_gain, 0.0, 1.0, "");
    v.num("acc_bias_gain", acc_bias_gain, 0.0, 1.0, "");
    v.num("gyro_bias_gain", gyro_bias_gain, 0.0, 1.0, "");
    v.num("max_acc_bias", max_acc_bias, 0.0, 10.0, "m/s^2");
    v.num("max_gyro_bias", max_gyro_bias, 0.0, 1.0, "rad/s");
    v.vec3("initial_acc_bias", initial_bias.acc, "m/s^2");
    v.vec3("initial_gyro_bias", initial_bias.gyro, "rad/s");
    v.num("max_imu_gap", max_imu_gap_ns, 0.0, 1e10, "ns");
  }
};

// ---------------------------------------------------------------------------------------------------------------
// deskewing

/// Relative pose T_sensor(stamp)_sensor(stamp + dt) of the sensor at dt [ns] after the stamp.
using RelativePoseAt = std::function<Iso3d(TimeNs dt_ns)>;

/// Moves every point, measured at stamp + @p t_offset_ns[i] in the sensor frame of that instant, into the sensor
/// frame at the stamp: p_stamp = T_stamp_t * p_t. @p T_stamp_sensor_at is evaluated once per distinct offset.
/// @p t_offset_ns must be one per point (empty: no motion, points copied). Output is index-aligned.
std::vector<Vec3d> deskew_points(std::span<const Vec3d> points_sensor, std::span<const std::uint32_t> t_offset_ns,
                                 const RelativePoseAt& T_stamp_sensor_at);

/// Constant-velocity motion of a body: pose T(t0 + dt) = [R0 Exp(w_body dt) | p0 + v_world dt].
struct ConstantVelocity {
  Vec3d v_world = Vec3d::Zero();  ///< [m/s]
  Vec3d w_body = Vec3d::Zero();   ///< angular rate, body frame [rad/s]

  /// Pose at @p dt_s [s] after @p T0.
  Iso3d extrapolate(const Iso3d& T0, double dt_s) const;
  /// The motion that takes T0 to T1 in @p dt_s [s] (> 0; otherwise zero motion).
  static ConstantVelocity between(const Iso3d& T0, const Iso3d& T1, double dt_s);
};

// ---------------------------------------------------------------------------------------------------------------
// the odometry

/// LiDAR-inertial odometry (see the file comment for the pipeline). Not thread-safe; one instance per sequence.
class Odometry {
 public:
  /// Throws std::invalid_argument naming the field for a bad configuration (unknown policy or descriptor).
  explicit Odometry(const OdometryConfig& config = {});
  ~Odometry();
  Odometry(const Odometry&) = delete;
  Odometry& operator=(const Odometry&) = delete;

  /// Runs the pipeline on one scan. @p imu are the IMU samples received since the previous call (time-sorted;
  /// samples out of order, older than the buffer or non-finite are skipped). Returns this scan's record.
  const ScanRecord& register_scan(const OdometryScan& scan, std::span<const ImuSample> imu = {});

  /// Estimated T_world_sensor at every scan stamp that was not dropped (kNonIncreasingStamp), in order.
  const std::vector<StampedPose>& trajectory() const { return trajectory_; }
  /// One record per register_scan call since the last take_records() (all of them when it was never called).
  const std::vector<ScanRecord>& records() const { return records_; }
  /// Hands over the records kept so far and forgets them; scan indices keep counting. A long run writes them out
  /// as it goes (reports::StrategyRun), so that what it keeps does not grow by a record (~2.5 kB) per scan.
  std::vector<ScanRecord> take_records() { return std::exchange(records_, {}); }
  /// The keyframes.
  const KeyframeStore& keyframes() const { return store_; }
  /// Exact bytes held by keyframes (KeyframeStore::total_bytes) [B].
  std::size_t keyframe_bytes() const { return store_.total_bytes(); }
  /// Bytes the odometry holds for its map: keyframe_bytes() plus the merged submap's buffers, plus a keyframe-free
  /// policy's own map (MovingCubeMap::bytes) [B] (the IMU buffer, the records and the trajectory are not counted).
  std::size_t map_bytes() const;
  /// Current IMU state (at the last scan's stamp).
  const ImuState& imu_state() const { return state_; }
  const OdometryConfig& config() const { return config_; }
  /// The keyframe policy in use (name(), and Alg. 1's objective through keyframe_objective()).
  const KeyframePolicy& keyframe_policy() const { return *keyframe_policy_; }
  /// The submap policy in use.
  const SubmapPolicy& submap_policy() const { return *submap_policy_; }
  /// Whether the static IMU calibration is complete (always true without a window or without IMU).
  bool imu_calibrated() const { return calibration_.done; }

 private:
  // the pipeline's steps (odometry.cpp), one call each in register_scan; each returns what it computed
  struct Outcome;         // a step's status and message: ok (perhaps with a note) or why it failed
  struct Input;           // step 1: the valid points with their time offsets
  struct Predicted;       // step 1: the predicted motion over the scan interval
  struct Preprocessed;    // step 2: the prepared cloud and the scan's spaciousness
  struct Submap;          // step 4: the policy's selection and the merged cloud
  struct Alignment;       // step 5: the pose with H, H_tt, lambda_min and its direction
  struct Degeneracy;      // step 7: smoothed spaciousness and density, d, the degenerate flag
  struct KeyframeChoice;  // step 7: the policy's decision and the id of the keyframe added
  class Stopwatch;        // wall and thread-CPU clocks of one call

  Outcome admit(TimeNs stamp) const;
  void buffer_imu(std::span<const ImuSample> imu);
  void calibrate_imu(const ImuSample& sample);
  Input check_input(const OdometryScan& scan) const;
  Predicted predict(TimeNs stamp, TimeNs t_end);
  std::vector<Vec3d> deskew(const Input& input, const Predicted& predicted) const;
  Preprocessed preprocess_scan(const std::vector<Vec3d>& points_sensor) const;
  Submap select_submap(const PreparedCloud& scan, const Predicted& predicted, int index);
  Alignment align(const PreparedCloud& scan, const Submap& submap, const Predicted& predicted) const;
  void update_state(const Predicted& predicted, const Iso3d& T_world_sensor, TimeNs stamp);
  Degeneracy assess_degeneracy(const Preprocessed& scan, const Alignment& alignment, bool usable, bool aligned);
  KeyframeChoice decide_keyframe(TimeNs stamp, const Alignment& alignment, const Degeneracy& degeneracy,
                                 PreparedCloud&& scan, const std::vector<float>& descriptor);
  ScanRecord dropped_record(const OdometryScan& scan, int index, Outcome&& outcome, const Stopwatch& clock) const;
  ScanRecord make_record(const OdometryScan& scan, int index, const Outcome& outcome, const Input& input,
                         const Predicted& predicted, const Preprocessed& cloud, const Submap& submap,
                         const Alignment& alignment, const Degeneracy& degeneracy, const KeyframeChoice& keyframe,
                         std::vector<float>&& descriptor, const Stopwatch& clock) const;

  OdometryConfig config_;
  Iso3d T_imu_sensor_ = Iso3d::Identity();
  std::unique_ptr<ScanDescriptor> descriptor_;
  std::unique_ptr<KeyframePolicy> keyframe_policy_;
  std::unique_ptr<SubmapPolicy> submap_policy_;
  KeyframeStore store_;
  SubmapBuilder submap_builder_;
  DegeneracyTracker degeneracy_;

  // static imu calibration: sums over the window
  struct Calibration {
    bool done = false;
    TimeNs t_first = 0;
    int count = 0;
    Vec3d acc_sum = Vec3d::Zero(), gyro_sum = Vec3d::Zero();
    Mat3d R_world_imu = Mat3d::Identity();  // gravity-aligned start orientation
  } calibration_;
  bool initialized_ = false;       // the state has a pose (first usable IMU data or scan seen)
  bool remapping_ = false;         // the last aligned scan held a direction (plane_filter_while_remapped)
  ImuState state_;                 // IMU state at the last scan stamp
  ConstantVelocity motion_;        // body motion of the IMU frame, for the constant-velocity model
  std::vector<ImuSample> imu_buffer_;  // samples from just before state_.t onwards
  std::vector<StampedPose> trajectory_;
  std::vector<ScanRecord> records_;
  int scans_registered_ = 0;  // register_scan calls so far: the next scan's index
};

}  // namespace kf
