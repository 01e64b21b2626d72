/// @file lidar.cpp
/// Ouster OS0-32 / OS1-128 simulation: sensor intrinsics, the Embree scene, and the scan loop. The per-pixel
/// sensor model (shade_pixel) is written once; simulate() only varies how columns are handed to threads.

#include "kf/sim/lidar.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <string_view>
#include <thread>

#include <immintrin.h>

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

// rng stream of the per-pixel draws, keyed further by (scan, column, row / 4). One 64-bit word per pixel: its low
// 32 bits decide the dropout, its high 32 bits the range noise. Signal and ambient carry no shot noise: two more
// gaussians per pixel cost 40% of the full path's time (measured), for fields nothing downstream grades.
constexpr std::uint64_t kStreamPixel = stream_id("lidar_pixel");

// 8-wide packets: the native width of the AVX2 kernels pinned below
constexpr int kPacket = 8;
// columns per unit of work handed to a thread (a multiple of kPacket)
constexpr int kChunkColumns = 64;
static_assert(kChunkColumns % kPacket == 0);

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
// f(x) = exp(-x^2 / 2): exact, and ~99% of draws cost one 32-bit word and a compare (Box-Muller's log, sqrt and
// cos were most of the noise cost)
struct Ziggurat {
  static constexpr int kLayers = 256;
  static constexpr double kR = 3.6541528853610088;  // right edge of the base layer
  static constexpr double kV = 0.00492867323399;    // area of each layer
  double x[kLayers + 1];  // layer edges: x[0] = v / f(r) (the base layer with its tail), x[1] = r, ..., x[256] = 0
  double f[kLayers + 1];  // f(x[i])
  float xf[kLayers + 1];  // x in float, for the per-pixel fast path
  Ziggurat() {
    x[0] = kV / std::exp(-0.5 * kR * kR);
    x[1] = kR;
    for (int i = 1; i < kLayers - 1; ++i) x[i + 1] = std::sqrt(-2.0 * std::log(kV / x[i] + std::exp(-0.5 * x[i] * x[i])));
    x[kLayers] = 0.0;
    for (int i = 0; i <= kLayers; ++i) f[i] = std::exp(-0.5 * x[i] * x[i]);
    for (int i = 0; i <= kLayers; ++i) xf[i] = static_cast<float>(x[i]);
  }
};

const Ziggurat kZiggurat;

/// The ziggurat's fast path on one 32-bit word (layer from bits 0-7, sign from bit 8, position from bits 9-31):
/// true with @p z set where the point lies inside the layer's rectangle under the curve (~99% of words).
inline bool ziggurat_rectangle(std::uint32_t word, double& z) {
  const Ziggurat& t = kZiggurat;
  const std::uint32_t i = word & 0xff;
  const double x = static_cast<double>(word >> 9) * 0x1.0p-23 * t.x[i];
  z = (word >> 8) & 1 ? -x : x;
  return x < t.x[i + 1];
}

/// A standard normal from one 32-bit word; the rare rejections and tail draws take further words from @p more.
double gaussian(std::uint32_t word, CounterRng& more) {
  const Ziggurat& z = kZiggurat;
  for (;;) {
    double result = 0.0;
    if (ziggurat_rectangle(word, result)) return result;
    const int i = static_cast<int>(word & 0xff);
    const double sign = (word >> 8) & 1 ? -1.0 : 1.0;
    const double x = sign * result;
    if (i == 0) {
      // beyond r: Marsaglia's exponential tail sampler
      for (;;) {
        const double a = -std::log(1.0 - more.uniform()) / Ziggurat::kR;
        const double b = -std::log(1.0 - more.uniform());
        if (2.0 * b > a * a) return sign * (Ziggurat::kR + a);
      }
    }
    // in the wedge between the rectangle and the curve
    if (z.f[i] + more.uniform() * (z.f[i + 1] - z.f[i]) < std::exp(-0.5 * x * x)) return result;
    word = static_cast<std::uint32_t>(more.bits());
  }
}

// the 64-bit word of pixel (column, row): word row % 4 of the Philox block keyed by (seed, kStreamPixel, scan,
// column, row / 4), so four pixels of a column share one block
constexpr int kRowsPerBlock = 4;
// extra draws of a pixel (ziggurat rejections) come from its own key, above every block key
constexpr std::uint64_t kExtraKey = std::uint64_t{1} << 32;

/// The pixel words of rows 4 block .. 4 block + 3 for columns begin .. end - 1: the Philox4x64-10 block
/// CounterRng(seed, kStreamPixel, scan, column, block) draws first, written to words[(column - begin) * 4 + w].
/// Four columns at a time with their rounds interleaved: one block alone is a chain of dependent multiplies
/// (measured 1.5x faster than one CounterRng per column; identical words).
void pixel_words(std::uint64_t seed, std::uint64_t scan, std::uint64_t block, int begin, int end,
                 std::uint64_t* words) {
  constexpr int kWays = 4;
  for (int m0 = begin; m0 < end; m0 += kWays) {
    r123array4x64 ctr[kWays];
    for (int l = 0; l < kWays; ++l) ctr[l] = {{scan, static_cast<std::uint64_t>(m0 + l), block, 0}};
    r123array2x64 key = {{seed, kStreamPixel}};
    for (int l = 0; l < kWays; ++l) ctr[l] = _philox4x64round(ctr[l], key);
    for (int round = 1; round < 10; ++round) {
      key = _philox4x64bumpkey(key);
      for (int l = 0; l < kWays; ++l) ctr[l] = _philox4x64round(ctr[l], key);
    }
    const int count = std::min(kWays, end - m0);
    for (int l = 0; l < count; ++l)
      for (int w = 0; w < kRowsPerBlock; ++w)
        words[static_cast<size_t>((m0 - begin + l) * kRowsPerBlock + w)] = ctr[l].v[w];
  }
}
static_assert(r123::Philox4x64::rounds == 10, "pixel_words interleaves CounterRng's Philox4x64-10");

// P(u) tabulated on [0, 4) and interpolated linearly (error < 2e-5; saves an exp per hit); 0 from u = 4 on, where
// P < 3e-11 (branch-free, so the per-pixel model has no rare slow path here)
struct DetectionTable {
  static constexpr int kBins = 1024;
  static constexpr double kEnd = 4.0;
  double p[kBins + 1];
  float pf[kBins + 1];  // p in float, for the per-pixel model
  DetectionTable() {
    for (int j = 0; j <= kBins; ++j) p[j] = 1.0 / (1.0 + std::exp(kLogisticK * (kEnd * j / kBins - kU50)));
    for (int j = 0; j <= kBins; ++j) pf[j] = static_cast<float>(p[j]);
  }
};

// built at static initialisation (after kLogisticK, above), so the hot path has no guard
const DetectionTable kDetectionTable;

inline double detection_of(double u) {
  const DetectionTable& table = kDetectionTable;
  const double g = std::clamp(u, 0.0, DetectionTable::kEnd) * (DetectionTable::kBins / DetectionTable::kEnd);
  const int j = std::min(static_cast<int>(g), DetectionTable::kBins - 1);
  const double w = g - j;
  const double p = (1.0 - w) * table.p[j] + w * table.p[j + 1];
  return u < DetectionTable::kEnd ? p : 0.0;
}

double sigma_of(const SensorIntrinsics& in, double u) {
  return in.sigma_min + (in.sigma_max - in.sigma_min) * std::min(1.0, u * u);
}

double gamma_of(const SensorIntrinsics& in) {
  return std::log(in.range_80pct / in.range_10pct) / std::log(8.0);
}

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

/// Where a scan's rays start, structure of arrays over all columns m: B_m = R_world_sensor(t_m) column_rotation_m
/// (row-major; turns a beam's direction at theta_e = 0 into the world frame) and the beam origin in the world [m].
struct LidarSimulator::ColumnFrames {
  std::array<std::vector<double>, 9> rotation;
  std::array<std::vector<float>, 3> origin;
};

LidarSimulator::LidarSimulator(const RayCaster& caster, const SensorIntrinsics& intrinsics,
                               const LidarConfig& config, std::uint64_t seed)
    : caster_(caster), intrinsics_(intrinsics), config_(config), seed_(seed) {
  // per column: R_sensor_lidar Rz(theta_e), the beam origin n [cos theta_e, sin theta_e, 0] in the sensor frame,
  // and the column time
  const int W = intrinsics_.columns;
  const auto w = static_cast<size_t>(W);
  for (auto& v : column_rotation_) v.resize(w);
  for (auto& v : column_origin_) v.resize(w);
  column_t_ns_.resize(w);
  for (auto& v : column_rotation_f_) v.assign(w + kPacket, 0.0f);
  for (auto& v : column_origin_f_) v.assign(w + kPacket, 0.0f);
  const Eigen::Matrix3d R_sensor_lidar = intrinsics_.T_sensor_lidar.linear();
  const double n = intrinsics_.beam_origin_offset;
  for (int m = 0; m < W; ++m) {
    const auto mi = static_cast<size_t>(m);
    const double theta_e = 2.0 * std::numbers::pi * (1.0 - static_cast<double>(m) / W);
    const double ce = std::cos(theta_e), se = std::sin(theta_e);
    Eigen::Matrix3d Rz;
    Rz << ce, -se, 0.0, se, ce, 0.0, 0.0, 0.0, 1.0;
    const Eigen::Matrix3d A = R_sensor_lidar * Rz;
    const Vec3d origin = intrinsics_.T_sensor_lidar * Vec3d(n * ce, n * se, 0.0);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        column_rotation_[static_cast<size_t>(3 * r + c)][mi] = A(r, c);
        column_rotation_f_[static_cast<size_t>(3 * r + c)][mi] = static_cast<float>(A(r, c));
      }
      column_origin_[static_cast<size_t>(r)][mi] = origin[r];
      column_origin_f_[static_cast<size_t>(r)][mi] = static_cast<float>(origin[r]);
    }
    column_t_ns_[mi] = static_cast<std::uint32_t>(column_time_ns(intrinsics_, m));
  }
  // per beam: direction at theta_e = 0, with theta_a = -az_i and phi = alt_i
  for (int i = 0; i < intrinsics_.rows(); ++i) {
    const double theta_a = -intrinsics_.azimuth_rad[static_cast<size_t>(i)];
    const double phi = intrinsics_.altitude_rad[static_cast<size_t>(i)];
    beam_direction_[0].push_back(std::cos(theta_a) * std::cos(phi));
    beam_direction_[1].push_back(std::sin(theta_a) * std::cos(phi));
    beam_direction_[2].push_back(std::sin(phi));
  }
  // per object: head-on 90%-detection range, and the factors of reflectivity, ambient and signal
  const double gamma = gamma_of(intrinsics_);
  // 100 photons from a head-on 10% target at its 90%-detection range
  const double photons = 100.0 * intrinsics_.range_10pct * intrinsics_.range_10pct / 10.0;
  for (size_t id = 0; id < caster_.object_count(); ++id) {
    const double rho = caster_.reflectivity(static_cast<std::uint32_t>(id));
    range90_.push_back(static_cast<float>(range90_of(intrinsics_.range_10pct, gamma, rho)));
    reflectivity_u16_.push_back(static_cast<std::uint16_t>(std::clamp(std::round(rho), 0.0, 255.0)));
    ambient_scale_.push_back(static_cast<float>(kAmbientSurface * std::min(rho, 100.0) / 100.0));
    signal_scale_.push_back(static_cast<float>(photons * rho));
  }
}

namespace {

/// What the per-pixel model needs of the simulator and the scan: pointers into LidarSimulator's tables.
struct ShadeContext {
  const SensorIntrinsics* in;
  bool noise, dropouts;
  std::uint64_t seed, scan;
  const float* range90;                       // by object id
  const std::uint16_t* reflectivity;          // by object id
  const float* ambient_scale;                 // by object id
  const float* signal_scale;                  // by object id
  const std::vector<float>* column_rotation;  // [9], by column, padded by kPacket
  const std::vector<float>* column_origin;    // [3], by column, padded by kPacket
  const std::uint32_t* column_t_ns;
  const double* beam_direction;               // this row's [3]
};

// four lanes as GCC vectors, one SSE register each at the baseline x86-64 target (8-lane vectors would be split
// element by element there); comparisons give all-ones (true) or zero lanes
constexpr int kLanes = 4;
using v4f = float __attribute__((vector_size(16)));
using v4i = std::int32_t __attribute__((vector_size(16)));
using v4u = std::uint32_t __attribute__((vector_size(16)));

template <class V, class T>
[[gnu::always_inline]] inline V load4(const T* p) {
  static_assert(sizeof(V) == kLanes * sizeof(T));
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

template <class F>
[[gnu::always_inline]] inline v4f gather4(F at) {
  return v4f{at(0), at(1), at(2), at(3)};
}
[[gnu::always_inline]] inline v4f splat(float x) { return v4f{} + x; }
[[gnu::always_inline]] inline v4f to_float(v4i x) { return __builtin_convertvector(x, v4f); }
[[gnu::always_inline]] inline v4i to_int(v4f x) { return __builtin_convertvector(x, v4i); }  // truncates
[[gnu::always_inline]] inline v4f vmax(v4f a, v4f b) { return a > b ? a : b; }
[[gnu::always_inline]] inline v4f vmin(v4f a, v4f b) { return a < b ? a : b; }

// correctly rounded, so identical whatever the instruction set
[[gnu::always_inline]] inline v4f vsqrt(v4f x) {
  __m128 r;
  std::memcpy(&r, &x, sizeof x);
  r = _mm_sqrt_ps(r);
  std::memcpy(&x, &r, sizeof x);
  return x;
}

/// The sensor model for four lanes of one traced packet (row i, lanes l0 .. l0 + 3 = columns m0 + l0 ...; the
/// first count of them are pixels): the points Ouster's driver would report and their truth. Written once over
/// the lanes as vectors, in float (the output is float and 1 mm quantised); only the table lookups (gathers) and
/// the rare ziggurat rejection run lane by lane.
void shade_lanes(const ShadeContext& ctx, const RTCRayHit8& packet, int i, int m0, int l0, int count,
                 const std::uint64_t* words, LidarPoint* points, PointTruth* truth) {
  const SensorIntrinsics& in = *ctx.in;
  const float n = static_cast<float>(in.beam_origin_offset);
  const v4f zero = splat(0.0f), one = splat(1.0f);

  // hits
  const v4i geom = load4<v4i>(packet.hit.geomID + l0);
  const v4i hit = geom != static_cast<std::int32_t>(RTC_INVALID_GEOMETRY_ID);

  // per-object lookups and the pixel's random word (low 32 bits: dropout, high 32 bits: range noise); lanes are
  // read from memory and packed in registers (filling a vector lane by lane through memory stalls the loads after)
  std::uint32_t id[kLanes], low_half[kLanes], high_half[kLanes];
  for (int k = 0; k < kLanes; ++k) {
    id[k] = packet.hit.geomID[l0 + k] + 1;  // the invalid id + 1 wraps to 0, the miss entry
    low_half[k] = static_cast<std::uint32_t>(words[k * kRowsPerBlock]);
    high_half[k] = static_cast<std::uint32_t>(words[k * kRowsPerBlock] >> 32);
  }
  const v4f range90 = gather4([&](int k) { return ctx.range90[id[k]]; });
  const v4f signal_scale = gather4([&](int k) { return ctx.signal_scale[id[k]]; });
  const v4f ambient_scale = gather4([&](int k) { return ctx.ambient_scale[id[k]]; });
  const v4u low = load4<v4u>(low_half), high = load4<v4u>(high_half);

  // Embree's geometric normal, normalised and facing the ray (a miss keeps the stand-in set before tracing)
  const v4f gx = load4<v4f>(packet.hit.Ng_x + l0), gy = load4<v4f>(packet.hit.Ng_y + l0), gz = load4<v4f>(packet.hit.Ng_z + l0);
  const v4f dx = load4<v4f>(packet.ray.dir_x + l0), dy = load4<v4f>(packet.ray.dir_y + l0), dz = load4<v4f>(packet.ray.dir_z + l0);
  const v4f inv_norm = one / vsqrt(gx * gx + gy * gy + gz * gz);
  const v4f dot = (gx * dx + gy * dy + gz * dz) * inv_norm;
  const v4f facing = dot > 0.0f ? -inv_norm : inv_norm;
  const v4f nx = gx * facing, ny = gy * facing, nz = gz * facing;
  const v4f cos_incidence = vmax(dot < 0.0f ? -dot : dot, splat(static_cast<float>(kMinCos)));

  // noiseless range from the lidar origin (a miss keeps tfar = max range, harmless: misses report nothing)
  const v4f t_hit = load4<v4f>(packet.ray.tfar + l0);
  const v4f true_range = t_hit + n;

  // detection: logistic in the normalised range u = R / (R90(rho) sqrt(cos a)), tabulated on [0, 4) and
  // interpolated, 0 beyond; against a uniform from the top 24 bits of the word's low half
  const v4f u = true_range / (range90 * vsqrt(cos_incidence));
  constexpr float kBinsPerUnit = DetectionTable::kBins / DetectionTable::kEnd;
  const v4f g = vmin(vmax(u, zero), splat(static_cast<float>(DetectionTable::kEnd))) * kBinsPerUnit;
  const v4i bin = to_int(g);
  const v4i j = bin < DetectionTable::kBins - 1 ? bin : v4i{} + (DetectionTable::kBins - 1);
  alignas(16) std::int32_t bins[kLanes];
  std::memcpy(bins, &j, sizeof bins);
  const v4f p_lo = gather4([&](int k) { return kDetectionTable.pf[bins[k]]; });
  const v4f p_hi = gather4([&](int k) { return kDetectionTable.pf[bins[k] + 1]; });
  const v4f w = g - to_float(j);
  const v4f p = u < static_cast<float>(DetectionTable::kEnd) ? (one - w) * p_lo + w * p_hi : zero;
  const v4f uniform = to_float(reinterpret_cast<v4i>(low >> 8)) * 0x1.0p-24f;
  const v4i detected = (uniform < p) | (ctx.dropouts ? v4i{} : v4i{} - 1);
  const v4i returned = hit & (true_range >= static_cast<float>(in.min_range)) & detected;

  // range noise: the ziggurat's fast path on the word's high half (layer bits 0-7, sign bit 8, position 9-31)
  const v4f edge = gather4([&](int k) { return kZiggurat.xf[high_half[k] & 0xff]; });
  const v4f next_edge = gather4([&](int k) { return kZiggurat.xf[(high_half[k] & 0xff) + 1]; });
  const v4f x = to_float(reinterpret_cast<v4i>(high >> 9)) * 0x1.0p-23f * edge;
  v4f noise = (high & 0x100) != 0 ? -x : x;
  const v4i accepted = x < next_edge;

  // the ziggurat's slow path, for the ~1% of draws outside their layer's rectangle
  if (ctx.noise)
    for (int k = 0; k < count; ++k)
      if (returned[k] && !accepted[k]) {
        CounterRng more(ctx.seed, kStreamPixel, ctx.scan, static_cast<std::uint64_t>(m0 + l0 + k),
                        kExtraKey + static_cast<std::uint64_t>(i));
        noise[k] = static_cast<float>(gaussian(high_half[k], more));
      }

  // measured range, 1 mm quantisation of round(1000 t + n) [mm] (truncating x + 0.5 rounds half up; negative
  // values end up at the 1 mm floor either way); sigma grows with u^2 up to sigma_max
  const float sigma_min = static_cast<float>(in.sigma_min), sigma_span = static_cast<float>(in.sigma_max - in.sigma_min);
  const v4f sigma = sigma_min + sigma_span * vmin(u * u, one);
  const v4f t_measured = ctx.noise ? t_hit + sigma * noise : t_hit;
  const v4i mm = to_int(1000.0f * t_measured + (1000.0f * n + 0.5f));
  const v4i range_mm = mm > 1 ? mm : v4i{} + 1;

  // xyz as Ouster computes it from the range: (r - n) d + n [cos theta_e, sin theta_e, 0], in the sensor frame
  const v4f r = 1e-3f * to_float(range_mm) - n;
  const float b0 = static_cast<float>(ctx.beam_direction[0]), b1 = static_cast<float>(ctx.beam_direction[1]),
              b2 = static_cast<float>(ctx.beam_direction[2]);
  v4f xyz[3];
  for (int a = 0; a < 3; ++a) {
    const auto row = static_cast<size_t>(3 * a);
    const v4f d = load4<v4f>(ctx.column_rotation[row].data() + m0 + l0) * b0 +
                  load4<v4f>(ctx.column_rotation[row + 1].data() + m0 + l0) * b1 +
                  load4<v4f>(ctx.column_rotation[row + 2].data() + m0 + l0) * b2;
    xyz[a] = returned ? r * d + load4<v4f>(ctx.column_origin[a].data() + m0 + l0) : zero;
  }

  // signal photons ~ rho cos a / R^2; near-IR ambient: sunlight on the surface, or the sky's
  const v4f range_m = vmax(true_range, splat(0.1f));
  const v4f intensity = returned ? signal_scale * cos_incidence / (range_m * range_m) : zero;
  const v4f ambient = hit ? ambient_scale * (0.2f + 0.8f * vmax(zero, nz))
                          : static_cast<float>(kAmbientSky) * vmax(zero, dz);
  const v4i ambient_u16 = to_int(vmin(vmax(ambient, zero), splat(65535.0f)) + 0.5f);

  // the outputs, one whole struct per pixel
  const auto ring = static_cast<std::uint16_t>(i);
  for (int k = 0; k < count; ++k) {
    const bool ok = returned[k] != 0, is_hit = hit[k] != 0;
    points[k] = LidarPoint{xyz[0][k],
                           xyz[1][k],
                           xyz[2][k],
                           intensity[k],
                           ctx.column_t_ns[m0 + l0 + k],
                           ok ? ctx.reflectivity[id[k]] : std::uint16_t{0},
                           ring,
                           static_cast<std::uint16_t>(ambient_u16[k]),
                           ok ? static_cast<std::uint32_t>(range_mm[k]) : 0u};
    truth[k] = PointTruth{is_hit ? true_range[k] : 0.0f, is_hit ? Vec3f(nx[k], ny[k], nz[k]) : Vec3f::Zero(), id[k],
                          is_hit ? packet.hit.primID[l0 + k] : 0u};
  }
}

/// The sensor model for the pixels of one traced packet (row i, columns m0 .. m0 + count - 1), four lanes at a time.
void shade_packet(const ShadeContext& ctx, const RTCRayHit8& packet, int i, int m0, int count,
                  const std::uint64_t* words, LidarPoint* points, PointTruth* truth) {
  for (int l0 = 0; l0 < count; l0 += kLanes)
    shade_lanes(ctx, packet, i, m0, l0, std::min(kLanes, count - l0), words + l0 * kRowsPerBlock, points + l0,
                truth + l0);
}

}  // namespace

void LidarSimulator::trace_columns(int begin, int end, int index, const ColumnFrames& frames, Scan& out) const {
  // constants of the scan
  ShadeContext ctx{};
  ctx.in = &intrinsics_;
  ctx.noise = config_.noise;
  ctx.dropouts = config_.dropouts;
  ctx.seed = seed_;
  ctx.scan = static_cast<std::uint64_t>(index);
  ctx.range90 = range90_.data();
  ctx.reflectivity = reflectivity_u16_.data();
  ctx.ambient_scale = ambient_scale_.data();
  ctx.signal_scale = signal_scale_.data();
  ctx.column_rotation = column_rotation_f_.data();
  ctx.column_origin = column_origin_f_.data();
  ctx.column_t_ns = column_t_ns_.data();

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
  // the ray fields Embree never writes, set once
  for (int k = 0; k < kPacket; ++k) {
    packet.ray.tnear[k] = 0.0f;
    packet.ray.time[k] = 0.0f;
    packet.ray.mask[k] = 0xffffffffu;
    packet.ray.id[k] = static_cast<unsigned>(k);
    packet.ray.flags[k] = 0;
  }
  const int n_columns = end - begin;
  // (a full packet's worth beyond the last column, so shade_packet may read all its lanes)
  std::vector<std::uint64_t> words(static_cast<size_t>(n_columns + kPacket) * kRowsPerBlock);
  const bool draws_needed = config_.noise || config_.dropouts;
  for (int i = 0; i < rows; ++i) {
    // random words for the next four rows of every column, one Philox block per column
    if (draws_needed && i % kRowsPerBlock == 0) {
      const auto block = static_cast<std::uint64_t>(i / kRowsPerBlock);
      pixel_words(seed_, ctx.scan, block, begin, end, words.data());
    }
    const double beam[3] = {beam_direction_[0][static_cast<size_t>(i)], beam_direction_[1][static_cast<size_t>(i)],
                            beam_direction_[2][static_cast<size_t>(i)]};
    ctx.beam_direction = beam;
    for (int m0 = begin; m0 < end; m0 += kPacket) {
      const int count = std::min(kPacket, end - m0);
      // ray generation: the beam's direction turned by the column's encoder angle and pose
      for (int k = 0; k < kPacket; ++k) {
        const auto m = static_cast<size_t>(std::min(m0 + k, end - 1));
        valid[k] = k < count ? -1 : 0;
        packet.ray.org_x[k] = frames.origin[0][m];
        packet.ray.org_y[k] = frames.origin[1][m];
        packet.ray.org_z[k] = frames.origin[2][m];
        packet.ray.dir_x[k] = static_cast<float>(frames.rotation[0][m] * beam[0] + frames.rotation[1][m] * beam[1] +
                                                 frames.rotation[2][m] * beam[2]);
        packet.ray.dir_y[k] = static_cast<float>(frames.rotation[3][m] * beam[0] + frames.rotation[4][m] * beam[1] +
                                                 frames.rotation[5][m] * beam[2]);
        packet.ray.dir_z[k] = static_cast<float>(frames.rotation[6][m] * beam[0] + frames.rotation[7][m] * beam[1] +
                                                 frames.rotation[8][m] * beam[2]);
        packet.ray.tfar[k] = t_far;
        packet.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        packet.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
        // what a miss leaves in the hit fields: a stand-in normal, so shade_packet needs no selects
        packet.hit.Ng_x[k] = 0.0f;
        packet.hit.Ng_y[k] = 0.0f;
        packet.hit.Ng_z[k] = 1.0f;
      }

      // trace
      rtcIntersect8(valid, scene, &context, &packet);

      // per-pixel sensor model, written by pixel index (no shared accumulation)
      const size_t first = static_cast<size_t>(i) * static_cast<size_t>(W) + static_cast<size_t>(m0);
      const size_t slot = static_cast<size_t>((m0 - begin) * kRowsPerBlock + i % kRowsPerBlock);
      shade_packet(ctx, packet, i, m0, count, words.data() + slot, out.points.data() + first, out.truth.data() + first);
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
  ColumnFrames frames;
  for (auto& v : frames.rotation) v.resize(static_cast<size_t>(W));
  for (auto& v : frames.origin) v.resize(static_cast<size_t>(W));
  const Iso3d T_world_sensor_stamp = config_.motion_distortion ? Iso3d::Identity() : T_world_sensor_at(stamp);
  for (int m = 0; m < W; ++m) {
    const auto mi = static_cast<size_t>(m);
    const Iso3d T_world_sensor =
        config_.motion_distortion ? T_world_sensor_at(stamp + column_time_ns(intrinsics_, m)) : T_world_sensor_stamp;
    out.T_world_sensor[mi] = T_world_sensor;
    const Eigen::Matrix3d& R = T_world_sensor.linear();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c)
        frames.rotation[static_cast<size_t>(3 * r + c)][mi] =
            R(r, 0) * column_rotation_[static_cast<size_t>(c)][mi] + R(r, 1) * column_rotation_[static_cast<size_t>(3 + c)][mi] +
            R(r, 2) * column_rotation_[static_cast<size_t>(6 + c)][mi];
      frames.origin[static_cast<size_t>(r)][mi] = static_cast<float>(
          R(r, 0) * column_origin_[0][mi] + R(r, 1) * column_origin_[1][mi] + R(r, 2) * column_origin_[2][mi] +
          T_world_sensor.translation()[r]);
    }
  }

  // columns in fixed chunks of kChunkColumns (a multiple of the packet width, so every packet holds the same
  // columns for any thread count), handed out one at a time to whichever thread is free: the cost of a column
  // varies several-fold around the scene (sky against a stand of trees), so fixed halves left one thread idle
  // for a third of the scan. Each pixel depends only on its own column and row, so the order does not matter.
  const int chunks = (W + kChunkColumns - 1) / kChunkColumns;
  const int n_threads = std::clamp(threads, 1, chunks);
  std::atomic<int> next_chunk{0};
  auto work = [this, &next_chunk, chunks, W, index, &frames, &out] {
    for (int c = next_chunk.fetch_add(1, std::memory_order_relaxed); c < chunks;
         c = next_chunk.fetch_add(1, std::memory_order_relaxed))
      trace_columns(c * kChunkColumns, std::min(W, (c + 1) * kChunkColumns), index, frames, out);
  };
  // the caller is the last thread
  std::vector<std::thread> workers;
  workers.reserve(static_cast<size_t>(n_threads - 1));
  for (int t = 0; t + 1 < n_threads; ++t) workers.emplace_back(work);
  work();
  for (std::thread& w : workers) w.join();
}

}  // namespace kf::sim
