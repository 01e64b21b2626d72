/// @file lidar.cpp
/// Ouster OS0-32 / OS1-128 simulation: sensor intrinsics, the Embree scene, and the scan loop. The per-pixel
/// sensor model (shade_pixel) is written once; simulate() only varies how columns are handed to threads.

#include "kf/sim/lidar.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <string_view>
#include <thread>

#include "kf/core/random.hpp"

namespace kf::sim {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// beam tables from reference/ouster_beams.md [deg], first beam highest
constexpr std::array<double, 32> kOs0Altitude = {
    43.88,  40.9,   37.94,  34.98,  32.06,  29.16,  26.25,  23.37,  20.51,  17.66,  14.81,
    11.99,  9.17,   6.35,   3.55,   0.72,   -2.09,  -4.9,   -7.72,  -10.55, -13.38, -16.22,
    -19.06, -21.92, -24.79, -27.68, -30.58, -33.49, -36.43, -39.39, -42.38, -45.4};
constexpr std::array<double, 32> kOs0Azimuth = {
    -2.9,  -2.83, -2.78, -2.73, -2.7,  -2.67, -2.65, -2.64, -2.65, -2.65, -2.65,
    -2.67, -2.69, -2.71, -2.74, -2.78, -2.81, -2.85, -2.89, -2.95, -3.01, -3.08,
    -3.17, -3.25, -3.35, -3.46, -3.58, -3.72, -3.87, -4.05, -4.25, -4.48};
constexpr std::array<double, 128> kOs1Altitude = {
    20.47,  20.21,  19.89,  19.54,  19.23,  18.97,  18.66,  18.31,  18,     17.72,  17.4,   17.05,  16.74,
    16.45,  16.13,  15.77,  15.45,  15.15,  14.83,  14.47,  14.15,  13.85,  13.52,  13.17,  12.83,  12.52,
    12.19,  11.83,  11.5,   11.18,  10.85,  10.5,   10.14,  9.82,   9.49,   9.14,   8.79,   8.45,   8.13,
    7.76,   7.42,   7.08,   6.75,   6.39,   6.04,   5.7,    5.35,   5,      4.64,   4.32,   3.98,   3.61,
    3.25,   2.92,   2.57,   2.22,   1.85,   1.52,   1.17,   0.82,   0.45,   0.12,   -0.24,  -0.58,  -0.95,
    -1.28,  -1.64,  -1.97,  -2.35,  -2.69,  -3.03,  -3.37,  -3.74,  -4.1,   -4.43,  -4.77,  -5.14,  -5.49,
    -5.82,  -6.17,  -6.53,  -6.88,  -7.22,  -7.55,  -7.91,  -8.27,  -8.6,   -8.92,  -9.28,  -9.64,  -9.97,
    -10.29, -10.65, -11.01, -11.33, -11.64, -12.01, -12.35, -12.69, -12.98, -13.34, -13.69, -14.03, -14.32,
    -14.68, -15.02, -15.35, -15.63, -15.98, -16.34, -16.65, -16.93, -17.27, -17.63, -17.93, -18.21, -18.55,
    -18.9,  -19.2,  -19.48, -19.81, -20.16, -20.46, -20.72, -21.05, -21.39, -21.68, -21.95};
constexpr std::array<double, 4> kOs1AzimuthPattern = {4.2, 1.4, -1.4, -4.2};

// detection logistic: P(u) = 1 / (1 + exp(k (u - u50))) with P(1) = 0.9
constexpr double kU50 = 1.25;
const double kLogisticK = std::log(9.0) / (kU50 - 1.0);
// incidence cosines below this count as this (a ray exactly along a surface)
constexpr double kMinCos = 1e-3;
// near-IR ambient counts: a sunlit upward-facing 100% surface, and the sky straight up
constexpr double kAmbientSurface = 1000.0;
constexpr double kAmbientSky = 200.0;

// rng streams, one per kind of draw; each keyed further by (scan, column, row). Signal and ambient carry no
// shot noise: two more gaussians per pixel cost 40% of the full path's time (measured), for fields nothing
// downstream grades.
constexpr std::uint64_t kStreamRange = stream_id("range_noise");
constexpr std::uint64_t kStreamDropout = stream_id("dropout");

// 8-wide packets: the native width of the AVX2 kernels pinned below
constexpr int kPacket = 8;

// ---- the range model, shared by the public functions and the per-pixel loop ----

double range90_of(double range_10pct, double gamma, double reflectivity) {
  return range_10pct * std::pow(std::max(reflectivity, 1e-3) / 10.0, gamma);
}

double normalised_range(double range, double range90_headon, double cos_incidence) {
  // signal ~ cos(a) / R^2, so equal signal (the detection threshold) lies at R90(rho) * sqrt(cos a)
  const double c = std::max(cos_incidence, kMinCos);
  return range / (range90_headon * std::sqrt(c));
}

// standard normals by the ziggurat method (Marsaglia & Tsang 2000), 256 layers of equal area v under
// f(x) = exp(-x^2 / 2): exact, and ~99% of draws cost one 64-bit word and a compare (Box-Muller's log, sqrt and
// cos were most of the noise cost)
struct Ziggurat {
  static constexpr int kLayers = 256;
  static constexpr double kR = 3.6541528853610088;  // right edge of the base layer
  static constexpr double kV = 0.00492867323399;    // area of each layer
  double x[kLayers + 1];  // layer edges: x[0] = v / f(r) (the base layer with its tail), x[1] = r, ..., x[256] = 0
  double f[kLayers + 1];  // f(x[i])
  Ziggurat() {
    x[0] = kV / std::exp(-0.5 * kR * kR);
    x[1] = kR;
    for (int i = 1; i < kLayers - 1; ++i) x[i + 1] = std::sqrt(-2.0 * std::log(kV / x[i] + std::exp(-0.5 * x[i] * x[i])));
    x[kLayers] = 0.0;
    for (int i = 0; i <= kLayers; ++i) f[i] = std::exp(-0.5 * x[i] * x[i]);
  }
};

/// A standard normal from one 64-bit word (layer from bits 0-7, sign from bit 8, position from bits 11-63);
/// the rare rejections and tail draws take further words from @p more.
const Ziggurat kZiggurat;

double gaussian(std::uint64_t word, CounterRng& more) {
  const Ziggurat& z = kZiggurat;
  for (;;) {
    const int i = static_cast<int>(word & 0xff);
    const double sign = (word >> 8) & 1 ? -1.0 : 1.0;
    const double x = static_cast<double>(word >> 11) * 0x1.0p-53 * z.x[i];
    if (x < z.x[i + 1]) return sign * x;  // inside the layer's rectangle under the curve
    if (i == 0) {
      // beyond r: Marsaglia's exponential tail sampler
      for (;;) {
        const double a = -std::log(1.0 - more.uniform()) / Ziggurat::kR;
        const double b = -std::log(1.0 - more.uniform());
        if (2.0 * b > a * a) return sign * (Ziggurat::kR + a);
      }
    }
    // in the wedge between the rectangle and the curve
    if (z.f[i] + more.uniform() * (z.f[i + 1] - z.f[i]) < std::exp(-0.5 * x * x)) return sign * x;
    word = more.bits();
  }
}

// the 64-bit word of pixel (column, row) in a stream: word row % 4 of the Philox block keyed by
// (seed, stream, scan, column, row / 4), so four pixels of a column share one block
constexpr int kRowsPerBlock = 4;
// extra draws of a pixel (ziggurat rejections) come from its own key, above every block key
constexpr std::uint64_t kExtraKey = std::uint64_t{1} << 32;

// P(u) tabulated on [0, 4) and interpolated linearly (error < 2e-5; saves an exp per hit); exact beyond, where
// P < 1e-10
struct DetectionTable {
  static constexpr int kBins = 1024;
  static constexpr double kEnd = 4.0;
  double p[kBins + 1];
  DetectionTable() {
    for (int j = 0; j <= kBins; ++j) p[j] = 1.0 / (1.0 + std::exp(kLogisticK * (kEnd * j / kBins - kU50)));
  }
};

// built at static initialisation (after kLogisticK, above), so the hot path has no guard
const DetectionTable kDetectionTable;

inline double detection_of(double u) {
  const DetectionTable& table = kDetectionTable;
  const double g = std::max(u, 0.0) * (DetectionTable::kBins / DetectionTable::kEnd);
  if (!(g < DetectionTable::kBins)) return 1.0 / (1.0 + std::exp(kLogisticK * (u - kU50)));
  const int j = static_cast<int>(g);
  const double w = g - j;
  return (1.0 - w) * table.p[j] + w * table.p[j + 1];
}

double sigma_of(const SensorIntrinsics& in, double u) {
  return in.sigma_min + (in.sigma_max - in.sigma_min) * std::min(1.0, u * u);
}

double gamma_of(const SensorIntrinsics& in) {
  return std::log(in.range_80pct / in.range_10pct) / std::log(8.0);
}

// round half up to an integer (faster than std::lround and the same for our non-negative values)
std::int64_t round_int(double x) { return static_cast<std::int64_t>(std::floor(x + 0.5)); }

std::uint16_t to_u16(double x) { return static_cast<std::uint16_t>(std::clamp(x, 0.0, 65535.0) + 0.5); }

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// intrinsics

TimeNs SensorIntrinsics::column_period_ns() const {
  const TimeNs per_second = static_cast<TimeNs>(columns) * rate_hz;
  return (kNsPerSec + per_second / 2) / per_second;
}

TimeNs SensorIntrinsics::scan_period_ns() const { return (kNsPerSec + rate_hz / 2) / rate_hz; }

TimeNs column_time_ns(const SensorIntrinsics& intrinsics, int column) {
  const TimeNs per_second = static_cast<TimeNs>(intrinsics.columns) * intrinsics.rate_hz;
  return (static_cast<TimeNs>(column) * kNsPerSec + per_second / 2) / per_second;
}

SensorIntrinsics make_intrinsics(const LidarConfig& config) {
  SensorIntrinsics in;
  in.model = config.model;
  double lidar_to_sensor_z = 0.0;

  // beam tables and datasheet figures of the model (for 1024x10)
  if (config.model == "os0-32") {
    for (double a : kOs0Altitude) in.altitude_rad.push_back(a * kDeg);
    for (double a : kOs0Azimuth) in.azimuth_rad.push_back(a * kDeg);
    in.beam_origin_offset = 27.67e-3;
    lidar_to_sensor_z = 36.18e-3;
    in.max_range = 75.0;
    in.range_10pct = 15.0;
    in.range_80pct = 45.0;
    in.sigma_min = 0.01;
    in.sigma_max = 0.05;
  } else if (config.model == "os1-128") {
    for (double a : kOs1Altitude) in.altitude_rad.push_back(a * kDeg);
    for (int i = 0; i < 128; ++i) in.azimuth_rad.push_back(kOs1AzimuthPattern[static_cast<size_t>(i % 4)] * kDeg);
    in.beam_origin_offset = 16.721e-3;
    lidar_to_sensor_z = 38.195e-3;
    in.max_range = 200.0;
    in.range_10pct = 90.0;
    in.range_80pct = 170.0;
    in.sigma_min = 0.005;
    in.sigma_max = 0.03;
  } else {
    throw std::invalid_argument("lidar.model: unknown sensor '" + config.model + "' (expected os0-32 or os1-128)");
  }

  // the mode: both models offer 512x10, 512x20, 1024x10, 1024x20 and 2048x10
  const bool offered = (config.columns == 512 || config.columns == 1024 || config.columns == 2048) &&
                       (config.rate_hz == 10 || config.rate_hz == 20) &&
                       static_cast<long>(config.columns) * config.rate_hz <= 20480;
  if (!offered)
    throw std::invalid_argument("lidar.columns/rate_hz: mode " + std::to_string(config.columns) + "x" +
                                std::to_string(config.rate_hz) + " not offered by " + config.model +
                                " (expected 512x10, 512x20, 1024x10, 1024x20 or 2048x10)");
  in.columns = config.columns;
  in.rate_hz = config.rate_hz;

  // 20 Hz and 2048-column modes reach about 15% less far than 1024x10
  if (config.rate_hz == 20 || config.columns == 2048) {
    in.range_10pct *= 0.85;
    in.range_80pct *= 0.85;
  }

  // range limits
  if (!(config.min_range >= 0.0))
    throw std::invalid_argument("lidar.min_range: " + std::to_string(config.min_range) + " m (expected >= 0)");
  if (!(config.max_range >= 0.0))
    throw std::invalid_argument("lidar.max_range: " + std::to_string(config.max_range) +
                                " m (expected >= 0; 0 = the model's limit)");
  in.min_range = config.min_range;
  if (config.max_range > 0.0) in.max_range = config.max_range;
  if (in.max_range <= in.min_range)
    throw std::invalid_argument("lidar.max_range: " + std::to_string(in.max_range) +
                                " m (expected above lidar.min_range = " + std::to_string(in.min_range) + " m)");

  // lidar frame -> sensor frame: 180 deg about z, raised along z
  in.T_sensor_lidar = Iso3d::Identity();
  in.T_sensor_lidar.linear() = Eigen::AngleAxisd(std::numbers::pi, Vec3d::UnitZ()).toRotationMatrix();
  in.T_sensor_lidar.linear()(0, 1) = 0.0;  // exact -1/0 entries instead of cos(pi) round-off
  in.T_sensor_lidar.linear()(1, 0) = 0.0;
  in.T_sensor_lidar.translation() = Vec3d(0.0, 0.0, lidar_to_sensor_z);
  return in;
}

BeamRay beam_ray(const SensorIntrinsics& intrinsics, int column, int row) {
  const double theta_e = 2.0 * std::numbers::pi * (1.0 - static_cast<double>(column) / intrinsics.columns);
  const double theta_a = -intrinsics.azimuth_rad[static_cast<size_t>(row)];
  const double phi = intrinsics.altitude_rad[static_cast<size_t>(row)];
  const double n = intrinsics.beam_origin_offset;
  BeamRay ray;
  ray.origin = Vec3d(n * std::cos(theta_e), n * std::sin(theta_e), 0.0);
  ray.direction = Vec3d(std::cos(theta_e + theta_a) * std::cos(phi), std::sin(theta_e + theta_a) * std::cos(phi),
                        std::sin(phi));
  return ray;
}

double detection_range_90(const SensorIntrinsics& intrinsics, double reflectivity) {
  return range90_of(intrinsics.range_10pct, gamma_of(intrinsics), reflectivity);
}

double detection_probability(const SensorIntrinsics& intrinsics, double range, double reflectivity,
                             double cos_incidence) {
  const double gamma = gamma_of(intrinsics);
  return detection_of(normalised_range(range, range90_of(intrinsics.range_10pct, gamma, reflectivity), cos_incidence));
}

double range_sigma(const SensorIntrinsics& intrinsics, double range, double reflectivity, double cos_incidence) {
  const double gamma = gamma_of(intrinsics);
  return sigma_of(intrinsics,
                  normalised_range(range, range90_of(intrinsics.range_10pct, gamma, reflectivity), cos_incidence));
}

std::size_t Scan::valid_count() const {
  return static_cast<std::size_t>(
      std::count_if(points.begin(), points.end(), [](const LidarPoint& p) { return p.range != 0; }));
}

// ---------------------------------------------------------------------------------------------------------------
// ray caster

struct RayCaster::ErrorLog {
  std::mutex mutex;
  std::string text;
};

std::string RayCaster::errors() const {
  std::lock_guard<std::mutex> lock(errors_->mutex);
  return errors_->text;
}

RayCaster::RayCaster(const scenes::Scene& scene, const std::string& isa) : errors_(std::make_unique<ErrorLog>()) {
  // pin the ISA so that hits are bit-identical on every machine that runs the suite. avx2 (x86-64-v3) is on
  // every x86-64 server CPU since 2013 (Haswell) / 2017 (Zen 1); its native packet width is the 8 we trace.
  // Measured on the 2-core AMD EPYC (Zen 4) dev box, OS1-128 1024x20 in the hallway, one thread: avx2 is about
  // 1.3x faster than sse4.2 and within a few percent of avx512, which not every CI runner has (see report).
  // A CPU without avx2 falls back to sse4.2, recorded in device_config(); ranges may then differ in the
  // last float bit, which the 1 mm quantisation almost always hides.
  if (!isa.empty() && isa != "sse4.2" && isa != "avx2" && isa != "avx512")
    throw std::invalid_argument("RayCaster isa: '" + isa + "' (expected sse4.2, avx2 or avx512)");
  if (!isa.empty())
    device_config_ = "isa=" + isa;
  else
    device_config_ = __builtin_cpu_supports("avx2") ? std::string("isa=") + kIsa : "isa=sse4.2";
  device_ = rtcNewDevice(device_config_.c_str());
  if (!device_) {
    const RTCError code = rtcGetDeviceError(nullptr);
    throw std::runtime_error("embree: rtcNewDevice(\"" + device_config_ + "\") failed with error code " +
                             std::to_string(static_cast<int>(code)));
  }
  // the one Embree error handler: records, never throws (it may run inside Embree's worker threads)
  rtcSetDeviceErrorFunction(
      device_,
      [](void* user, RTCError code, const char* message) {
        static constexpr std::array<const char*, 7> kNames = {
            "RTC_ERROR_NONE",          "RTC_ERROR_UNKNOWN",         "RTC_ERROR_INVALID_ARGUMENT",
            "RTC_ERROR_INVALID_OPERATION", "RTC_ERROR_OUT_OF_MEMORY", "RTC_ERROR_UNSUPPORTED_CPU",
            "RTC_ERROR_CANCELLED"};
        auto* log = static_cast<ErrorLog*>(user);
        const auto c = static_cast<size_t>(code);
        std::lock_guard<std::mutex> lock(log->mutex);
        log->text += std::string(c < kNames.size() ? kNames[c] : "RTC_ERROR_?") + ": " + (message ? message : "") + "\n";
      },
      errors_.get());

  // failures below throw with the recorded messages, releasing what was made
  auto fail = [&](const std::string& what) {
    std::string message = "embree: " + what + ": " + errors();
    if (scene_) rtcReleaseScene(scene_);
    rtcReleaseDevice(device_);
    scene_ = nullptr;
    device_ = nullptr;
    throw std::runtime_error(message);
  };

  scene_ = rtcNewScene(device_);
  if (!scene_) fail("rtcNewScene failed");
  rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_NONE);  // static: built once, never updated
  rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);

  // one triangle geometry per object, geometry id = object index (object id - 1)
  reflectivity_.assign(scene.objects.size() + 1, 0.0f);
  normals_.assign(scene.objects.size() + 1, {});
  for (size_t i = 0; i < scene.objects.size(); ++i) {
    const scenes::SceneObject& object = scene.objects[i];
    reflectivity_[i + 1] = object.reflectivity;
    const TriangleMesh& mesh = object.mesh;
    auto& normals = normals_[i + 1];
    normals.resize(mesh.triangles.size());
    for (size_t t = 0; t < mesh.triangles.size(); ++t) normals[t] = triangle_normal(mesh, static_cast<int>(t));
    if (mesh.triangles.empty() || mesh.vertices.empty()) continue;

    RTCGeometry geometry = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (!geometry) fail("rtcNewGeometry failed for object '" + object.name + "'");
    auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), mesh.vertices.size()));
    auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), mesh.triangles.size()));
    if (!vertices || !indices) {
      rtcReleaseGeometry(geometry);
      fail("buffer allocation failed for object '" + object.name + "'");
    }
    for (size_t v = 0; v < mesh.vertices.size(); ++v)
      for (int k = 0; k < 3; ++k) vertices[3 * v + static_cast<size_t>(k)] = mesh.vertices[v][k];
    for (size_t t = 0; t < mesh.triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) indices[3 * t + static_cast<size_t>(k)] = static_cast<unsigned>(mesh.triangles[t][k]);
    rtcSetGeometryBuildQuality(geometry, RTC_BUILD_QUALITY_HIGH);
    rtcCommitGeometry(geometry);
    rtcAttachGeometryByID(scene_, geometry, static_cast<unsigned>(i));
    rtcReleaseGeometry(geometry);
  }

  // build the BVH once
  rtcCommitScene(scene_);
  if (rtcGetDeviceError(device_) != RTC_ERROR_NONE || !errors().empty()) fail("scene construction failed");
}

RayCaster::~RayCaster() {
  if (scene_) rtcReleaseScene(scene_);
  if (device_) rtcReleaseDevice(device_);
}

Vec3f RayCaster::normal(std::uint32_t object_id, std::uint32_t primitive_id) const {
  return normals_[object_id][primitive_id];
}

// ---------------------------------------------------------------------------------------------------------------
// simulator

/// Where one column's rays start in the world: T_world_lidar's rotation and the beam origin of the column.
struct LidarSimulator::ColumnFrame {
  double R_world_lidar[9];  // row-major
  double origin_world[3];   // T_world_lidar * beam origin [m]
};

LidarSimulator::LidarSimulator(const RayCaster& caster, const SensorIntrinsics& intrinsics,
                               const LidarConfig& config, std::uint64_t seed)
    : caster_(caster), intrinsics_(intrinsics), config_(config), seed_(seed) {
  // angle tables: theta_e per column, theta_a and phi per beam
  const int W = intrinsics_.columns;
  for (int m = 0; m < W; ++m) {
    const double theta_e = 2.0 * std::numbers::pi * (1.0 - static_cast<double>(m) / W);
    cos_encoder_.push_back(std::cos(theta_e));
    sin_encoder_.push_back(std::sin(theta_e));
  }
  for (int i = 0; i < intrinsics_.rows(); ++i) {
    const double theta_a = -intrinsics_.azimuth_rad[static_cast<size_t>(i)];
    const double phi = intrinsics_.altitude_rad[static_cast<size_t>(i)];
    cos_azimuth_.push_back(std::cos(theta_a));
    sin_azimuth_.push_back(std::sin(theta_a));
    cos_altitude_.push_back(std::cos(phi));
    sin_altitude_.push_back(std::sin(phi));
  }
  // head-on 90%-detection range per object
  const double gamma = gamma_of(intrinsics_);
  range90_.resize(caster_.object_count());
  for (size_t id = 0; id < range90_.size(); ++id)
    range90_[id] = range90_of(intrinsics_.range_10pct, gamma, caster_.reflectivity(static_cast<std::uint32_t>(id)));
}

namespace {

/// Everything shade_pixel needs about one traced ray.
struct PixelRay {
  int column = 0, row = 0;
  double dir_lidar[3];  // unit direction, lidar frame
  float dir_world[3];   // unit direction, world frame (as traced)
  float t_hit = 0;      // distance from the beam origin [m]
  float normal[3];      // geometric normal from Embree, world frame, not normalised
  unsigned geom_id = RTC_INVALID_GEOMETRY_ID;
  unsigned prim_id = 0;
};

/// Constants of one scan, shared by all pixels.
struct ScanContext {
  const SensorIntrinsics* in;
  const LidarConfig* config;
  const RayCaster* caster;
  const double* range90;
  double signal_scale;  // photons per (% / m^2)
  std::uint64_t seed;
  std::uint64_t scan;
  double R_sensor_lidar[9];
  double t_sensor_lidar[3];
  const double* cos_encoder;
  const double* sin_encoder;
};

/// A pixel's random words, one per stream.
struct PixelDraws {
  std::uint64_t dropout = 0;
  std::uint64_t range = 0;
};

/// The sensor model for one pixel: turns a traced ray into the point Ouster's driver would report and its truth.
void shade_pixel(const ScanContext& ctx, const PixelRay& ray, const PixelDraws& draws, std::uint32_t t_ns,
                 LidarPoint& p, PointTruth& gt) {
  const SensorIntrinsics& in = *ctx.in;
  const LidarConfig& config = *ctx.config;
  p = LidarPoint{};
  gt = PointTruth{};
  p.t = t_ns;
  p.ring = static_cast<std::uint16_t>(ray.row);
  const auto col = static_cast<std::uint64_t>(ray.column);
  const auto row = static_cast<std::uint64_t>(ray.row);

  // miss: only the sky's ambient light
  if (ray.geom_id == RTC_INVALID_GEOMETRY_ID) {
    p.ambient = to_u16(kAmbientSky * std::max(0.0f, ray.dir_world[2]));
    return;
  }

  // ground truth: noiseless range from the lidar origin, normal facing the ray
  const std::uint32_t object_id = ray.geom_id + 1;
  const double true_range = static_cast<double>(ray.t_hit) + in.beam_origin_offset;
  // Embree's geometric normal, normalised (no lookup: a per-triangle table would miss the cache in big scenes)
  Vec3f normal = Vec3f(ray.normal[0], ray.normal[1], ray.normal[2]).normalized();
  float dot = normal.x() * ray.dir_world[0] + normal.y() * ray.dir_world[1] + normal.z() * ray.dir_world[2];
  if (dot > 0.0f) {
    normal = -normal;
    dot = -dot;
  }
  gt.range = static_cast<float>(true_range);
  gt.normal_world = normal;
  gt.object_id = object_id;
  gt.primitive_id = ray.prim_id;

  // sunlight from above on the surface, seen whether or not the laser return is detected
  const double rho = ctx.caster->reflectivity(object_id);
  const double cos_incidence = std::max(static_cast<double>(-dot), kMinCos);
  p.ambient = to_u16(kAmbientSurface * std::min(rho, 100.0) / 100.0 * (0.2 + 0.8 * std::max(0.0f, normal.z())));

  // closer than the minimum range: no return
  if (true_range < in.min_range) return;

  // detection: logistic in the normalised range u = R / (R90(rho) sqrt(cos a))
  const double u = (config.dropouts || config.noise) ? normalised_range(true_range, ctx.range90[object_id], cos_incidence) : 0.0;
  if (config.dropouts && static_cast<double>(draws.dropout >> 11) * 0x1.0p-53 >= detection_of(u)) return;

  // measured range: gaussian noise, then 1 mm quantisation of round(1000 t + n) [mm]
  double t_measured = ray.t_hit;
  if (config.noise) {
    CounterRng more(ctx.seed, kStreamRange, ctx.scan, col, kExtraKey + row);
    t_measured += sigma_of(in, u) * gaussian(draws.range, more);
  }
  const std::int64_t range_mm = std::max<std::int64_t>(1, round_int(1000.0 * t_measured + 1000.0 * in.beam_origin_offset));
  p.range = static_cast<std::uint32_t>(range_mm);

  // xyz as Ouster computes it from the range: (r - n) d + n [cos theta_e, sin theta_e, 0], then T_sensor_lidar
  const double r = 1e-3 * static_cast<double>(range_mm) - in.beam_origin_offset;
  const double n = in.beam_origin_offset;
  const double lx = r * ray.dir_lidar[0] + n * ctx.cos_encoder[ray.column];
  const double ly = r * ray.dir_lidar[1] + n * ctx.sin_encoder[ray.column];
  const double lz = r * ray.dir_lidar[2];
  const double* R = ctx.R_sensor_lidar;
  p.x = static_cast<float>(R[0] * lx + R[1] * ly + R[2] * lz + ctx.t_sensor_lidar[0]);
  p.y = static_cast<float>(R[3] * lx + R[4] * ly + R[5] * lz + ctx.t_sensor_lidar[1]);
  p.z = static_cast<float>(R[6] * lx + R[7] * ly + R[8] * lz + ctx.t_sensor_lidar[2]);

  // calibrated reflectivity (0-100 Lambertian, retro above) and signal photons ~ rho cos a / R^2
  p.reflectivity = static_cast<std::uint16_t>(std::clamp(std::round(rho), 0.0, 255.0));
  const double range_m = std::max(true_range, 0.1);
  p.intensity = static_cast<float>(ctx.signal_scale * rho * cos_incidence / (range_m * range_m));
}

}  // namespace

void LidarSimulator::trace_columns(int begin, int end, int index, const ColumnFrame* frames, Scan& out) const {
  // constants of the scan
  ScanContext ctx{};
  ctx.in = &intrinsics_;
  ctx.config = &config_;
  ctx.caster = &caster_;
  ctx.range90 = range90_.data();
  // 100 photons from a head-on 10% target at its 90%-detection range
  ctx.signal_scale = 100.0 * intrinsics_.range_10pct * intrinsics_.range_10pct / 10.0;
  ctx.seed = seed_;
  ctx.scan = static_cast<std::uint64_t>(index);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) ctx.R_sensor_lidar[3 * r + c] = intrinsics_.T_sensor_lidar.linear()(r, c);
    ctx.t_sensor_lidar[r] = intrinsics_.T_sensor_lidar.translation()[r];
  }
  ctx.cos_encoder = cos_encoder_.data();
  ctx.sin_encoder = sin_encoder_.data();

  const int W = intrinsics_.columns;
  const int rows = intrinsics_.rows();
  const float t_far = static_cast<float>(intrinsics_.max_range - intrinsics_.beam_origin_offset);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  const RTCScene scene = caster_.scene();

  // packets: one beam across kPacket consecutive columns; beams outside, so each beam's output row is written
  // sequentially (column chunks outside measured the same)
  RTCRayHit8 packet;
  alignas(32) int valid[kPacket];
  PixelRay rays[kPacket];
  const int n_columns = end - begin;
  std::vector<std::uint64_t> dropout_words(static_cast<size_t>(n_columns) * kRowsPerBlock);
  std::vector<std::uint64_t> range_words(dropout_words.size());
  std::vector<std::uint32_t> column_t(static_cast<size_t>(n_columns));
  for (int m = begin; m < end; ++m) column_t[static_cast<size_t>(m - begin)] = static_cast<std::uint32_t>(column_time_ns(intrinsics_, m));
  const bool draws_needed = config_.noise || config_.dropouts;
  for (int i = 0; i < rows; ++i) {
    // random words for the next four rows of every column, one Philox block per stream and column
    if (draws_needed && i % kRowsPerBlock == 0) {
      const auto block = static_cast<std::uint64_t>(i / kRowsPerBlock);
      for (int m = begin; m < end; ++m) {
        CounterRng dropout(seed_, kStreamDropout, ctx.scan, static_cast<std::uint64_t>(m), block);
        CounterRng range(seed_, kStreamRange, ctx.scan, static_cast<std::uint64_t>(m), block);
        for (int w = 0; w < kRowsPerBlock; ++w) {
          dropout_words[static_cast<size_t>((m - begin) * kRowsPerBlock + w)] = dropout.bits();
          range_words[static_cast<size_t>((m - begin) * kRowsPerBlock + w)] = range.bits();
        }
      }
    }
    for (int m0 = begin; m0 < end; m0 += kPacket) {
      const int count = std::min(kPacket, end - m0);
      // ray generation: lidar-frame beam direction rotated by the column's pose
      const double ca = cos_azimuth_[static_cast<size_t>(i)], sa = sin_azimuth_[static_cast<size_t>(i)];
      const double cp = cos_altitude_[static_cast<size_t>(i)], sp = sin_altitude_[static_cast<size_t>(i)];
      for (int k = 0; k < kPacket; ++k) {
        if (k >= count) {
          valid[k] = 0;
          continue;
        }
        const int m = m0 + k;
        const ColumnFrame& f = frames[m];
        PixelRay& ray = rays[k];
        ray.column = m;
        ray.row = i;
        // cos/sin(theta_e + theta_a) by the angle-sum identities
        const double ce = cos_encoder_[static_cast<size_t>(m)], se = sin_encoder_[static_cast<size_t>(m)];
        ray.dir_lidar[0] = (ce * ca - se * sa) * cp;
        ray.dir_lidar[1] = (se * ca + ce * sa) * cp;
        ray.dir_lidar[2] = sp;
        const double* R = f.R_world_lidar;
        for (int r = 0; r < 3; ++r)
          ray.dir_world[r] = static_cast<float>(R[3 * r] * ray.dir_lidar[0] + R[3 * r + 1] * ray.dir_lidar[1] +
                                                R[3 * r + 2] * ray.dir_lidar[2]);
        valid[k] = -1;
        packet.ray.org_x[k] = static_cast<float>(f.origin_world[0]);
        packet.ray.org_y[k] = static_cast<float>(f.origin_world[1]);
        packet.ray.org_z[k] = static_cast<float>(f.origin_world[2]);
        packet.ray.dir_x[k] = ray.dir_world[0];
        packet.ray.dir_y[k] = ray.dir_world[1];
        packet.ray.dir_z[k] = ray.dir_world[2];
        packet.ray.tnear[k] = 0.0f;
        packet.ray.tfar[k] = t_far;
        packet.ray.time[k] = 0.0f;
        packet.ray.mask[k] = 0xffffffffu;
        packet.ray.id[k] = static_cast<unsigned>(k);
        packet.ray.flags[k] = 0;
        packet.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        packet.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
      }

      // trace
      rtcIntersect8(valid, scene, &context, &packet);

      // per-pixel sensor model, written by pixel index (no shared accumulation)
      for (int k = 0; k < count; ++k) {
        PixelRay& ray = rays[k];
        ray.geom_id = packet.hit.geomID[k];
        ray.prim_id = packet.hit.primID[k];
        ray.t_hit = packet.ray.tfar[k];
        ray.normal[0] = packet.hit.Ng_x[k];
        ray.normal[1] = packet.hit.Ng_y[k];
        ray.normal[2] = packet.hit.Ng_z[k];
        const size_t pixel = static_cast<size_t>(i) * static_cast<size_t>(W) + static_cast<size_t>(ray.column);
        const size_t slot = static_cast<size_t>((ray.column - begin) * kRowsPerBlock + i % kRowsPerBlock);
        const PixelDraws draws{dropout_words[slot], range_words[slot]};
        shade_pixel(ctx, ray, draws, column_t[static_cast<size_t>(ray.column - begin)], out.points[pixel],
                    out.truth[pixel]);
      }
    }
  }
}

void LidarSimulator::simulate(int index, TimeNs stamp, const PoseAt& T_world_sensor_at, int threads,
                              Scan& out) const {
  const int W = intrinsics_.columns;
  const int rows = intrinsics_.rows();
  out.index = index;
  out.stamp = stamp;
  out.rows = rows;
  out.columns = W;
  out.points.resize(static_cast<size_t>(rows) * static_cast<size_t>(W));
  out.truth.resize(out.points.size());
  out.T_world_sensor.resize(static_cast<size_t>(W));

  // column poses, on this thread (pose_fn need not be thread-safe): each column's own time, or the scan stamp
  std::vector<ColumnFrame> frames(static_cast<size_t>(W));
  const Iso3d T_world_sensor_stamp = config_.motion_distortion ? Iso3d::Identity() : T_world_sensor_at(stamp);
  for (int m = 0; m < W; ++m) {
    const Iso3d T_world_sensor =
        config_.motion_distortion ? T_world_sensor_at(stamp + column_time_ns(intrinsics_, m)) : T_world_sensor_stamp;
    out.T_world_sensor[static_cast<size_t>(m)] = T_world_sensor;
    const Iso3d T_world_lidar = T_world_sensor * intrinsics_.T_sensor_lidar;
    const Vec3d origin = T_world_lidar * Vec3d(intrinsics_.beam_origin_offset * cos_encoder_[static_cast<size_t>(m)],
                                               intrinsics_.beam_origin_offset * sin_encoder_[static_cast<size_t>(m)], 0.0);
    ColumnFrame& f = frames[static_cast<size_t>(m)];
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) f.R_world_lidar[3 * r + c] = T_world_lidar.linear()(r, c);
      f.origin_world[r] = origin[r];
    }
  }

  // fixed contiguous column blocks, multiples of the packet width; the last thread is the caller
  const int chunks = (W + kPacket - 1) / kPacket;
  const int n_threads = std::clamp(threads, 1, chunks);
  const int chunks_per_thread = (chunks + n_threads - 1) / n_threads;
  std::vector<std::thread> workers;
  workers.reserve(static_cast<size_t>(n_threads - 1));
  for (int t = 0; t < n_threads; ++t) {
    const int begin = std::min(W, t * chunks_per_thread * kPacket);
    const int end = std::min(W, (t + 1) * chunks_per_thread * kPacket);
    if (begin >= end) break;
    if (t + 1 == n_threads || end == W)
      trace_columns(begin, end, index, frames.data(), out);
    else
      workers.emplace_back([this, begin, end, index, &frames, &out] { trace_columns(begin, end, index, frames.data(), out); });
  }
  for (std::thread& w : workers) w.join();
}

}  // namespace kf::sim
