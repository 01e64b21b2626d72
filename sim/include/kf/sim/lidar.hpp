#pragma once
/// @file lidar.hpp
/// Ouster OS0-32 / OS1-128 simulation with Embree 3. Frames: "lidar" is Ouster's lidar frame (beams fire from
/// here, x toward column 0... see DESIGN.md 4); "sensor" is the housing frame, T_sensor_lidar = rotation of
/// 180 deg about z plus a z offset. Scan points are written in the sensor frame, as Ouster's driver does.

#include <embree3/rtcore.h>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "kf/core/geometry.hpp"
#include "kf/core/registry.hpp"
#include "kf/scenes/scene.hpp"

namespace kf::sim {

class PorousCrowns;

/// The LiDAR models' names, in table order: lidar_models().names().
const std::vector<std::string>& lidar_model_names();

/// The `lidar.range_model` block: which detection and noise model, and the sensor settings it reads.
struct RangeModelConfig {
  /// "simple": detection and noise from u = R / R90(rho cos a) (below); "datasheet": an SNR per return calibrated
  /// to Ouster's datasheet range and repeatability figures (return_snr below)
  std::string model = "simple";
  /// Ouster firmware's minimum range threshold [cm], 0, 30 or 50 (Rev7's default 50; metadata.json's
  /// config_params.min_range_threshold_cm); it replaces lidar.min_range for either model
  int min_range_threshold_cm = 50;
  double ambient_klx = 100.0;  ///< [klx] sunlight on the scene (datasheet model; its figures hold at 100 klx)

  template <class V> void fields(V& v) {
    v.choice("model", model, {"simple", "datasheet"});
    v.num("min_range_threshold_cm", min_range_threshold_cm, 0, 50, "cm");
    v.num("ambient_klx", ambient_klx, 0.0, 200.0, "klx");
  }
  bool datasheet() const { return model == "datasheet"; }
};

/// The `lidar.footprint` block: each pixel cast as a fixed pattern of sub-rays over the beam's Gaussian footprint
/// (footprint.hpp), its returns formed from the sub-ray hits, with up to two returns per pixel as Ouster's
/// dual-return profile RNG19_RFL8_SIG16_NIR16_DUAL reports them (strongest first, Ouster's default return_order).
struct FootprintConfig {
  int sub_rays = 7;  ///< sub-rays per pixel: 7 (centre + hexagon) or 19 (three hexagonal rings); footprint.hpp
  /// full width at half maximum of the beam's divergence [deg]; 0 = the model's (OS1-128 0.18, OS0-32 0.35)
  double beam_divergence_fwhm_deg = 0.0;
  double aperture_mm = 10.0;       ///< [mm] the beam's FWHM width at the exit aperture
  bool dual_returns = true;        ///< report the second-strongest return too (Scan::points2; dual-return profile)
  /// [m] two peaks closer than this merge into one mixed return at their signal-weighted range
  double min_separation_m = 1.0;

  template <class V> void fields(V& v) {
    v.num("sub_rays", sub_rays, 7, 19, "");
    v.num("beam_divergence_fwhm_deg", beam_divergence_fwhm_deg, 0.0, 5.0, "deg");
    v.num("aperture_mm", aperture_mm, 0.0, 100.0, "mm");
    v.flag("dual_returns", dual_returns);
    v.num("min_separation_m", min_separation_m, 0.0, 100.0, "m");
  }
};

/// Options of the simulated LiDAR (the scenario's `lidar:` block).
struct LidarConfig {
  std::string model = "os1-128";  ///< one of lidar_model_names()
  int columns = 1024;             ///< columns per revolution: 512, 1024 or 2048
  int rate_hz = 20;               ///< revolutions per second: 10 or 20 (columns x rate <= 20480)
  bool motion_distortion = true;  ///< cast each column from the pose at its own time; false: instantaneous scan
  bool noise = true;              ///< range noise (range, reflectivity and incidence dependent)
  bool dropouts = true;           ///< detection probability falling with range and reflectivity
  double min_range = 0.3;         ///< [m]; closer returns are dropped (range_model given: its threshold instead)
  double max_range = 0.0;         ///< [m]; 0 = the model's own limit (OS0: 75 m, OS1: 200 m)
  /// The detection and range-noise model and Ouster's firmware range settings (RangeModelConfig); left out: the
  /// simple model with lidar.min_range, every output as before the option existed.
  std::optional<RangeModelConfig> range_model;
  /// The beam footprint and dual returns (FootprintConfig); left out: one centre ray per pixel and one return,
  /// every output as before the option existed.
  std::optional<FootprintConfig> footprint;
  /// How dataset scans are laid out (kfsim simulate only; scans in memory are always staggered):
  /// "destaggered_nan": columns aligned in azimuth, NaN x y z for no return, as Ouster's ROS driver since 0.13;
  /// "staggered_zero": measurement order, zeros for no return, as Ouster's ROS driver up to 0.9.
  std::string cloud_layout = "destaggered_nan";

  template <class V> void fields(V& v) {
    v.choice("model", model, lidar_model_names());
    v.num("columns", columns, 512, 2048, "");
    v.num("rate_hz", rate_hz, 10, 20, "Hz");
    v.flag("motion_distortion", motion_distortion);
    v.flag("noise", noise);
    v.flag("dropouts", dropouts);
    v.num("min_range", min_range, 0.0, 5.0, "m");
    v.num("max_range", max_range, 0.0, 500.0, "m");
    v.opt_block("range_model", range_model);
    v.opt_block("footprint", footprint);
    v.choice("cloud_layout", cloud_layout, {"destaggered_nan", "staggered_zero"});
  }
};

/// Fixed sensor facts (beam tables, geometry, timing) of one model in one mode. Immutable once made.
struct SensorIntrinsics {
  std::string model;                 ///< its name in lidar_models(), e.g. "os0-32"
  std::string prod_line;             ///< Ouster's product line, e.g. "OS-0-32" (metadata.json)
  int columns = 1024;                ///< W
  int rate_hz = 10;                  ///< f
  std::vector<double> altitude_rad;  ///< per beam, first beam highest [rad]
  std::vector<double> azimuth_rad;   ///< per-beam azimuth offset [rad]
  double beam_origin_offset = 0.0;   ///< n, lidar origin to beam origin [m]
  Iso3d T_sensor_lidar = Iso3d::Identity();
  double min_range = 0.3;            ///< [m]
  double max_range = 120.0;          ///< [m]
  double range_10pct = 15.0;         ///< 90% detection range on 10% targets [m]
  double range_80pct = 45.0;         ///< 90% detection range on 80% targets [m]
  double sigma_min = 0.01;           ///< 1-sigma range precision near, bright, head-on [m]
  double sigma_max = 0.05;           ///< 1-sigma precision far, dark, grazing [m]
  double range_10pct_50 = 20.0;      ///< 50% detection range on 10% targets [m] (the datasheet model's slope)
  double beam_divergence = 0.0;      ///< the beam's divergence, full width at half maximum [rad]
  bool datasheet = false;            ///< the datasheet range model (LidarConfig::range_model); else the simple one
  int min_range_threshold_cm = -1;   ///< the firmware setting min_range came from (0, 30, 50); -1 = none
  double ambient_klx = 100.0;        ///< [klx] sunlight (datasheet model)
  int footprint_sub_rays = 0;        ///< sub-rays per pixel (LidarConfig::footprint: 7 or 19); 0 = one centre ray
  double aperture = 0.0;             ///< the beam's FWHM width at the exit aperture [m] (footprint only)
  bool dual_returns = false;         ///< second returns reported (footprint only; Scan::points2)
  double min_separation = 0.0;       ///< [m] peaks closer than this merge (footprint only)

  int rows() const { return static_cast<int>(altitude_rad.size()); }
  TimeNs column_period_ns() const;   ///< 1e9 / (W * f), rounded to ns
  TimeNs scan_period_ns() const;     ///< 1e9 / f
};

/// The LiDAR model table (registry.hpp): name, description and the model's facts, i.e. its SensorIntrinsics as in
/// the datasheet's 1024x10 mode (beam tables, beam origin offset, T_sensor_lidar's z offset, range figures,
/// precision, product line); make_intrinsics applies the mode and the range limits. The table, in order "os0-32",
/// "os1-128"; add() registers another model (tests, extensions).
using LidarModelRegistry = Registry<SensorIntrinsics()>;
LidarModelRegistry& lidar_models();

/// Builds the intrinsics for config.model in mode columns x rate_hz; throws std::invalid_argument naming the
/// bad field and value (unknown model, mode not offered by the sensor, bad min/max range).
SensorIntrinsics make_intrinsics(const LidarConfig& config);

/// Time of column @p column since scan start: round(column * 1e9 / (W f)) [ns] (not column * rounded period,
/// which drifts by up to a quarter microsecond over a revolution).
TimeNs column_time_ns(const SensorIntrinsics& intrinsics, int column);

/// One beam's ray in the lidar frame (DESIGN.md 4): theta_e = 2 pi (1 - m/W), theta_a = -az_i, phi = alt_i,
/// origin = n [cos theta_e, sin theta_e, 0], direction = [cos(theta_e + theta_a) cos phi, sin(..) cos phi, sin phi].
struct BeamRay {
  Vec3d origin = Vec3d::Zero();     ///< beam origin, lidar frame [m]
  Vec3d direction = Vec3d::UnitX(); ///< unit direction, lidar frame
};
BeamRay beam_ray(const SensorIntrinsics& intrinsics, int column, int row);

// ---- the range model (the same functions the simulator uses per pixel) ----
//
// Everything is driven by one number, the normalised range u = R / R90(rho cos(alpha)), where R90(rho) is the
// 90%-detection range of a head-on target of reflectivity rho [%], interpolated log-log through the datasheet
// points (10%, range_10pct) and (80%, range_80pct): R90(rho) = range_10pct * (rho / 10)^gamma with
// gamma = ln(range_80pct / range_10pct) / ln 8. The returned signal is proportional to rho cos(alpha) / R^2, so
// at incidence alpha the same signal (the detection threshold) lies at R90(rho) sqrt(cos alpha):
// u = R / (R90(rho) sqrt(cos alpha)).
//   detection:  P(u) = 1 / (1 + exp(k (u - u50))), u50 = 1.25, k = ln 9 / (u50 - 1)  ->  P(1) = 0.9
//               (tabulated for u < 4 and interpolated, 0 from u = 4 on where P < 3e-11; within 2e-5 of the formula)
//   precision:  sigma(u) = sigma_min + (sigma_max - sigma_min) * min(1, u^2)

/// 90%-detection range [m] of a head-on target of reflectivity @p reflectivity [%].
double detection_range_90(const SensorIntrinsics& intrinsics, double reflectivity);
/// Probability that a return from range @p range [m] on a target of reflectivity [%] seen at incidence angle
/// alpha (@p cos_incidence = cos alpha) is detected.
double detection_probability(const SensorIntrinsics& intrinsics, double range, double reflectivity,
                             double cos_incidence);
/// 1-sigma range noise [m] for the same arguments; between sigma_min and sigma_max.
double range_sigma(const SensorIntrinsics& intrinsics, double range, double reflectivity, double cos_incidence);

// ---- the datasheet range model (LidarConfig::range_model = "datasheet") ----
//
// Each return gets a signal-to-noise ratio from range, reflectivity, incidence and ambient light: the signal is
// proportional to rho cos(alpha) / R^2 (a Lambertian target filling the beam), the noise floor's variance grows
// linearly with sunlight, B(E) = B0 (1 + 3 E / 100 klx) (an assumption: sunlight at 100 klx, the datasheets'
// condition, is three quarters of the noise variance), so
//   SNR = SNR90 (rho cos a / 10) (range_10pct / R)^2 sqrt(B(100 klx) / B(E)),
// calibrated so that a head-on 10% target at the datasheet's range_10pct under 100 klx has SNR90, where
//   detection:  P(SNR) = 1 / (1 + (SNR50 / SNR)^q) with SNR50 = 8 and q = ln 9 / (2 ln(range_10pct_50 / range_10pct)),
//               so P = 0.9 at range_10pct and 0.5 at range_10pct_50 (SNR90 = SNR50 (range_10pct_50 / range_10pct)^2);
//   precision:  the datasheet's repeatability, 1 sigma 1.5 cm at SNR >= 250, 3 cm at 100, 10 cm at SNR <= 12,
//               log-log interpolated between the anchors (ln sigma linear in ln SNR) and clamped beyond them;
//   min range:  no return measured closer than min_range (from min_range_threshold_cm, Rev7 default 50 cm).

/// SNR at 1 m of a head-on target of reflectivity @p reflectivity [%] under @p ambient_klx; a return's SNR is this
/// times cos(alpha) / R^2.
double snr_at_one_metre(const SensorIntrinsics& intrinsics, double reflectivity, double ambient_klx);
/// SNR of a return from range @p range [m] on a target of reflectivity [%] at incidence alpha (@p cos_incidence)
/// under the intrinsics' ambient_klx.
double return_snr(const SensorIntrinsics& intrinsics, double range, double reflectivity, double cos_incidence);
/// Probability that a return of SNR @p snr is detected (the intrinsics' model's slope q).
double detection_probability_snr(const SensorIntrinsics& intrinsics, double snr);
/// 1-sigma range noise [m] of a return of SNR @p snr: the datasheet's repeatability.
double range_sigma_snr(double snr);

/// One return, laid out as Ouster's ROS driver lays out its point fields (sensor frame).
struct LidarPoint {
  float x = 0, y = 0, z = 0;     ///< [m], sensor frame; all zero for no return
  float intensity = 0;           ///< signal photons (∝ reflectivity * cos(incidence) / range^2)
  std::uint32_t t = 0;           ///< [ns] since scan start (column time)
  std::uint16_t reflectivity = 0;///< calibrated reflectivity, 0-255 (0-100 Lambertian %, above retro)
  std::uint16_t ring = 0;        ///< beam index, 0 = highest
  std::uint16_t ambient = 0;     ///< near-IR ambient
  std::uint32_t range = 0;       ///< [mm]; 0 = no return
};

/// Ground truth for one pixel. Filled for every geometric hit within max_range, also where the sensor reports
/// no return (closer than min_range, or a dropout): compare LidarPoint::range == 0 to tell them apart.
struct PointTruth {
  float range = 0;               ///< noiseless range [m] (same definition as LidarPoint::range); 0 = miss
  Vec3f normal_world = Vec3f::Zero(); ///< surface normal at the hit, world frame, facing the ray (a leaf's, drawn)
  std::uint32_t object_id = 0;   ///< Scene::objects index + 1; 0 = miss (a porous crown's id for a leaf return)
  std::uint32_t primitive_id = 0;///< triangle index within the object mesh; 0 for a porous crown's leaf
};

/// One organised scan: rows x columns pixels, index = row * columns + column (Ouster's staggered layout).
struct Scan {
  int index = 0;                       ///< scan number in the sequence
  TimeNs stamp = 0;                    ///< time of column 0 [ns]
  int rows = 0, columns = 0;
  std::vector<LidarPoint> points;      ///< rows * columns
  std::vector<PointTruth> truth;       ///< rows * columns; with a footprint: the first return's
  /// The second returns (LidarConfig::footprint with dual_returns; empty otherwise), rows * columns: range 0 where a
  /// pixel has one return or none; t, ring and ambient as in points (Ouster has one near-IR value per pixel)
  std::vector<LidarPoint> points2;
  std::vector<PointTruth> truth2;      ///< the second returns' truth (range 0 = no second return)
  std::vector<Iso3d> T_world_sensor;   ///< pose each column was cast from (columns): T_world_sensor(stamp + t_m),
                                       ///< or T_world_sensor(stamp) for every column without motion distortion
  std::size_t valid_count() const;     ///< pixels with a return
  /// The first returns in the world frame, each at its column's true pose (deskewed with ground truth), in
  /// pixel order [m]
  std::vector<Vec3d> world_points() const;
};

/// Sensor pose at a time: T_world_sensor(t).
using PoseAt = std::function<Iso3d(TimeNs)>;

/// Glass panes' materials by object id, as the ray caster's intersection filter and the simulator read them (lidar.cpp).
struct GlassPanes;

/// The scene as Embree geometry, built once; shared read-only by all threads. Embree errors go through one
/// handler installed right after rtcNewDevice that records them; construction failures throw
/// std::runtime_error with Embree's message.
class RayCaster {
 public:
  /// The Embree ISA every RayCaster pins (see lidar.cpp for why): "avx2".
  static constexpr const char* kIsa = "avx2";

  /// Builds the scene's BVH once (static scene, RTC_BUILD_QUALITY_HIGH).
  /// @param isa  Embree ISA to pin ("sse4.2", "avx2", "avx512"); empty = kIsa, or sse4.2 where the CPU lacks
  ///             AVX2. Other values are for benchmarks: they change results in the last float bits.
  explicit RayCaster(const scenes::Scene& scene, const std::string& isa = {});
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  RTCScene scene() const { return scene_; }
  RTCDevice device() const { return device_; }
  /// Reflectivity [%] of object id (Scene::objects index + 1).
  float reflectivity(std::uint32_t object_id) const { return reflectivity_[object_id]; }
  /// Unit normal of a triangle in the world frame.
  Vec3f normal(std::uint32_t object_id, std::uint32_t primitive_id) const;
  /// Number of object ids including 0 (= Scene::objects.size() + 1).
  std::size_t object_count() const { return reflectivity_.size(); }
  /// The Embree device configuration string used ("isa=avx2"); differs only on CPUs without AVX2.
  const std::string& device_config() const { return device_config_; }
  /// Embree errors recorded by the handler since construction ("" if none), one per line.
  std::string errors() const;
  /// Number of porous crowns (objects with a scenes::CrownVolume, traced as leaf volumes; porous_crowns.hpp). Where
  /// there are any, every rtcIntersect on scene() must pass a CrownRayContext.
  std::size_t porous_crown_count() const;
  /// Number of glass panes (objects with a scenes::GlassMaterial). Each hit on a pane draws its outcome from the
  /// generator keyed by (seed, "lidar_glass", scan, pixel + sub-ray * 2^32, object id): a specular return (within
  /// the material's angle of normal incidence, with its probability), else through the pane with the material's
  /// transmission (Embree's intersection filter rejects the hit and traces on), else lost (the hit stands, with no
  /// return). Where there are any, every rtcIntersect on scene() must pass a CrownRayContext too.
  std::size_t glass_count() const;
  /// The panes' outcome table (null without glass): the simulator reads it for the lost beams.
  const GlassPanes* glass_panes() const { return glass_.get(); }

 private:
  struct ErrorLog;
  std::unique_ptr<ErrorLog> errors_;
  std::string device_config_;
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  std::vector<float> reflectivity_;       // by object id
  std::vector<std::vector<Vec3f>> normals_;  // by object id, per triangle
  std::unique_ptr<PorousCrowns> crowns_;    // the porous crowns' user geometries (null when there are none)
  std::unique_ptr<GlassPanes> glass_;       // the glass panes' materials by object id (null when there are none)
};

/// Produces scans; immutable after construction, so one instance serves every thread.
class LidarSimulator {
 public:
  /// The per-pixel kernel simulate() runs; both write the same bits (the same float operations in the same order).
  enum class Kernel {
    kWidest,    ///< 8 lanes on AVX2 where the CPU has it, else kBaseline
    kBaseline,  ///< 4 lanes on SSE2, any x86-64
  };

  LidarSimulator(const RayCaster& caster, const SensorIntrinsics& intrinsics, const LidarConfig& config,
                 std::uint64_t seed, Kernel kernel = Kernel::kWidest);

  /// Columns per work chunk: a chunk is traced row by row, one beam over 8 consecutive columns per Embree packet.
  static constexpr int kChunkColumns = 64;

  /// Simulates scan @p index starting at @p stamp; fixed chunks of kChunkColumns columns are handed to @p threads
  /// as each becomes free, and every random draw is keyed by (seed, stream, scan, column, row), so the output is
  /// identical for any thread count.
  void simulate(int index, TimeNs stamp, const PoseAt& T_world_sensor_at, int threads, Scan& out) const;

  const SensorIntrinsics& intrinsics() const { return intrinsics_; }
  const LidarConfig& config() const { return config_; }
  /// True where simulate() runs the 8-lane AVX2 kernel.
  bool wide_kernel() const { return wide_kernel_; }

 private:
  struct ColumnFrames;
  void trace_columns(int begin, int end, int index, const ColumnFrames& frames, Scan& out) const;

  const RayCaster& caster_;
  SensorIntrinsics intrinsics_;
  LidarConfig config_;
  std::uint64_t seed_;
  bool wide_kernel_;
  // per column m, structure of arrays: R_sensor_lidar Rz(theta_e) row-major (turns a beam's direction at
  // theta_e = 0 into the sensor frame), the beam origin in the sensor frame [m], the column time [ns]
  std::array<std::vector<double>, 9> column_rotation_;
  std::array<std::vector<double>, 3> column_origin_;
  std::vector<std::uint32_t> column_t_ns_;  // padded by a packet's width
  // the same rotation and origin in float, padded by a packet's width so the per-pixel model loads whole packets
  std::array<std::vector<float>, 9> column_rotation_f_;
  std::array<std::vector<float>, 3> column_origin_f_;
  // per beam i: its lidar-frame direction at theta_e = 0, [cos(theta_a) cos(phi), sin(theta_a) cos(phi), sin(phi)]
  std::array<std::vector<double>, 3> beam_direction_;
  // per object id, 4 floats (one 16-byte row, loaded whole per pixel): 90%-detection range of the head-on object
  // [m], signal photons per (cos(alpha) / m^2), near-IR ambient of an upward-facing surface, calibrated
  // reflectivity (an integer 0-255)
  std::vector<float> object_shade_;
  // per object id: SNR at 1 m head-on under the intrinsics' ambient (the datasheet model; snr_at_one_metre)
  std::vector<double> object_snr_;
  // the beam footprint (intrinsics_.footprint_sub_rays = S > 0; empty otherwise): per beam i and sub-ray s, at
  // index 3 (i S + s), the sub-ray's unit direction at theta_e = 0 and its origin's offset from the beam origin, lidar
  // frame [m]; per sub-ray its weight; per object id its reflectivity [%]
  std::vector<double> sub_ray_direction_, sub_ray_offset_;
  std::vector<float> sub_ray_weight_;
  std::vector<float> object_reflectivity_;
};

}  // namespace kf::sim
