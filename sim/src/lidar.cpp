/// @file lidar.cpp
/// Ouster OS0-32 / OS1-128 simulation: sensor intrinsics, the Embree scene, and the scan loop. The per-pixel
/// sensor model (shade_pixel) is written once; simulate() only varies how columns are handed to threads.

#include "kf/sim/lidar.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <span>
#include <string_view>
#include <thread>

#include <immintrin.h>

#include "kf/core/random.hpp"
#include "kf/sim/footprint.hpp"
#include "kf/sim/porous_crowns.hpp"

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
// 32 bits decide the dropout, its high 32 bits the range noise. Signal and ambient carry no shot noise: that would
// take two more gaussians per pixel, for fields nothing downstream grades.
constexpr std::uint64_t kStreamPixel = stream_id("lidar_pixel");
// rng stream of the second returns' words (LidarConfig::footprint with dual returns), keyed further by (scan, column,
// row): one 64-bit word per second return, used as the first return's pixel word is
constexpr std::uint64_t kStreamSecondReturn = stream_id("lidar_return2");

// 8-wide packets: the native width of the AVX2 kernels pinned below
constexpr int kPacket = 8;
// columns per unit of work handed to a thread (a multiple of kPacket)
constexpr int kChunkColumns = LidarSimulator::kChunkColumns;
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
// extra draws of a pixel (ziggurat rejections) come from its own key, above every block key; a second return's
// from the key above those
constexpr std::uint64_t kExtraKey = std::uint64_t{1} << 32;
constexpr std::uint64_t kExtraKeySecondReturn = std::uint64_t{2} << 32;

/// The pixel words of rows 4 block .. 4 block + 3 for columns begin .. end - 1: the Philox4x64-10 block
/// CounterRng(seed, kStreamPixel, scan, column, block) draws first, written to words[(column - begin) * 4 + w].
/// Four columns at a time with their rounds interleaved, as one block alone is a chain of dependent multiplies;
/// the words are those of one CounterRng per column.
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

// ---- the datasheet range model (lidar.hpp), shared by the public functions and the per-pixel loop ----

// SNR of a 50%-detected return; the datasheets' lowest repeatability figure (10 cm at SNR 12) lies just above it
constexpr double kSnrDetect50 = 8.0;
// sunlight's share of the noise floor's variance at 100 klx, the datasheets' condition: B(E) = B0 (1 + kSun E / 100)
constexpr double kSunNoise = 3.0;
constexpr double kDatasheetKlx = 100.0;
// repeatability, 1 sigma [m] at SNR (DESIGN.md 10; Ouster's OS1 datasheet, "Range Repeatability": SNR > 250
// +-1.5 cm, SNR 100 +-3 cm, SNR 12 +-10 cm)
constexpr std::array<double, 3> kRepeatSnr = {12.0, 100.0, 250.0};
constexpr std::array<double, 3> kRepeatSigma = {0.10, 0.03, 0.015};

/// The detection logistic's slope q in ln SNR: P = 0.9 at range_10pct and 0.5 at range_10pct_50, SNR ~ 1 / R^2.
double snr_slope_of(const SensorIntrinsics& in) {
  return std::log(9.0) / (2.0 * std::log(in.range_10pct_50 / in.range_10pct));
}

/// P(SNR) = 1 / (1 + (SNR50 / SNR)^q); 0 for no signal.
inline double detection_of_snr(double q, double snr) {
  if (!(snr > 0.0)) return 0.0;
  return 1.0 / (1.0 + std::exp(q * (std::log(kSnrDetect50) - std::log(snr))));
}

/// The datasheet's repeatability at SNR: ln sigma linear in ln SNR between the anchors, clamped beyond.
inline double sigma_of_snr(double snr) {
  if (!(snr > kRepeatSnr[0])) return kRepeatSigma[0];
  if (snr >= kRepeatSnr[2]) return kRepeatSigma[2];
  const size_t j = snr < kRepeatSnr[1] ? 0 : 1;
  const double w = std::log(snr / kRepeatSnr[j]) / std::log(kRepeatSnr[j + 1] / kRepeatSnr[j]);
  return kRepeatSigma[j] * std::exp(w * std::log(kRepeatSigma[j + 1] / kRepeatSigma[j]));
}

/// SNR at 1 m of a head-on target of reflectivity rho [%] under E [klx]:
/// SNR90 (rho / 10) range_10pct^2 sqrt(B(100) / B(E)), SNR90 = SNR50 (range_10pct_50 / range_10pct)^2.
double snr_one_metre_of(const SensorIntrinsics& in, double reflectivity, double ambient_klx) {
  const double ratio = in.range_10pct_50 / in.range_10pct;
  const double snr90 = kSnrDetect50 * ratio * ratio;
  const double floor = std::sqrt((1.0 + kSunNoise * kDatasheetKlx / 100.0) / (1.0 + kSunNoise * ambient_klx / 100.0));
  return snr90 * (std::max(reflectivity, 0.0) / 10.0) * in.range_10pct * in.range_10pct * floor;
}

/// A return's SNR from its target's SNR at 1 m: snr1 cos(a) / R^2 (R at least 0.1 m, as the signal field).
inline double snr_of(double snr1, double range, double cos_incidence) {
  const double r = std::max(range, 0.1);
  return snr1 * std::max(cos_incidence, kMinCos) / (r * r);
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

namespace {

/// @p in with the beams of its model [deg]: an altitude per beam (first beam highest) and an azimuth per beam or
/// a pattern repeated over the beams; the lidar frame @p lidar_to_sensor_z [m] above the sensor frame's origin.
SensorIntrinsics with_beams(SensorIntrinsics in, std::span<const double> altitude, std::span<const double> azimuth,
                            double lidar_to_sensor_z) {
  for (double a : altitude) in.altitude_rad.push_back(a * kDeg);
  for (std::size_t i = 0; i < altitude.size(); ++i) in.azimuth_rad.push_back(azimuth[i % azimuth.size()] * kDeg);
  in.T_sensor_lidar.translation() = Vec3d(0.0, 0.0, lidar_to_sensor_z);
  return in;
}

}  // namespace

LidarModelRegistry& lidar_models() {
  // the datasheets' figures for 1024x10
  static LidarModelRegistry table(
      "lidar.model",
      {{"os0-32", "Ouster OS0-32: 32 beams from +43.88 to -45.4 deg, 75 m", "",
        [] {
          return with_beams({.prod_line = "OS-0-32", .beam_origin_offset = 27.67e-3, .max_range = 75.0,
                             .range_10pct = 15.0, .range_80pct = 45.0, .sigma_min = 0.01, .sigma_max = 0.05,
                             .range_10pct_50 = 20.0, .beam_divergence = 0.35 * kDeg},
                            kOs0Altitude, kOs0Azimuth, 36.18e-3);
        }},
       {"os1-128", "Ouster OS1-128: 128 beams from +20.47 to -21.95 deg, 200 m", "", [] {
          return with_beams({.prod_line = "OS-1-128", .beam_origin_offset = 16.721e-3, .max_range = 200.0,
                             .range_10pct = 90.0, .range_80pct = 170.0, .sigma_min = 0.005, .sigma_max = 0.03,
                             .range_10pct_50 = 120.0, .beam_divergence = 0.18 * kDeg},
                            kOs1Altitude, kOs1AzimuthPattern, 38.195e-3);
        }}});
  return table;
}

const std::vector<std::string>& lidar_model_names() { return lidar_models().names(); }

SensorIntrinsics make_intrinsics(const LidarConfig& config) {
  // beam tables and datasheet figures of the model (for 1024x10)
  SensorIntrinsics in = lidar_models().at(config.model).make();
  in.model = config.model;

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
    in.range_10pct_50 *= 0.85;
  }

  // the range model block: the model, Ouster's minimum range threshold (0, 30 or 50 cm; the key ouster-sdk reads
  // as $.config_params.min_range_threshold_cm, ouster_client/src/metadata.cpp at 019a931,
  // parse_and_validate_config_params), the ambient light
  if (const auto& block = config.range_model) {
    if (block->model != "simple" && block->model != "datasheet")
      throw std::invalid_argument("lidar.range_model.model: '" + block->model + "' (expected simple or datasheet)");
    in.datasheet = block->datasheet();
    const int threshold = block->min_range_threshold_cm;
    if (threshold != 0 && threshold != 30 && threshold != 50)
      throw std::invalid_argument("lidar.range_model.min_range_threshold_cm: " + std::to_string(threshold) +
                                  " (expected 0, 30 or 50, the values Ouster's firmware accepts)");
    if (!(block->ambient_klx >= 0.0 && block->ambient_klx <= 200.0))
      throw std::invalid_argument("lidar.range_model.ambient_klx: " + std::to_string(block->ambient_klx) +
                                  " klx (expected 0 to 200; full sunlight is about 100)");
    if (!in.datasheet && block->ambient_klx != RangeModelConfig{}.ambient_klx)
      throw std::invalid_argument("lidar.range_model.ambient_klx: " + std::to_string(block->ambient_klx) +
                                  " klx has no effect with model simple (expected model datasheet)");
    if (config.min_range != LidarConfig{}.min_range)
      throw std::invalid_argument("lidar.min_range: " + std::to_string(config.min_range) +
                                  " m has no effect with lidar.range_model given (its min_range_threshold_cm sets "
                                  "the minimum range)");
    in.ambient_klx = block->ambient_klx;
    in.min_range_threshold_cm = threshold;
  }

  // the beam footprint: its pattern, the beam's widths (the model's divergence unless given: the datasheets' 0.18 deg
  // FWHM for the OS1, 0.35 deg for the OS0, issue 23), dual returns and their separation
  if (const auto& block = config.footprint) {
    if (block->sub_rays != 7 && block->sub_rays != 19)
      throw std::invalid_argument("lidar.footprint.sub_rays: " + std::to_string(block->sub_rays) +
                                  " (expected 7 or 19)");
    if (!(block->beam_divergence_fwhm_deg >= 0.0 && block->beam_divergence_fwhm_deg <= 5.0))
      throw std::invalid_argument("lidar.footprint.beam_divergence_fwhm_deg: " +
                                  std::to_string(block->beam_divergence_fwhm_deg) +
                                  " deg (expected 0 to 5; 0 = the model's)");
    if (!(block->aperture_mm >= 0.0 && block->aperture_mm <= 100.0))
      throw std::invalid_argument("lidar.footprint.aperture_mm: " + std::to_string(block->aperture_mm) +
                                  " mm (expected 0 to 100)");
    if (!(block->min_separation_m >= 0.0 && block->min_separation_m <= 100.0))
      throw std::invalid_argument("lidar.footprint.min_separation_m: " + std::to_string(block->min_separation_m) +
                                  " m (expected 0 to 100)");
    in.footprint_sub_rays = block->sub_rays;
    if (block->beam_divergence_fwhm_deg > 0.0) in.beam_divergence = block->beam_divergence_fwhm_deg * kDeg;
    in.aperture = 1e-3 * block->aperture_mm;
    in.dual_returns = block->dual_returns;
    in.min_separation = block->min_separation_m;
  }

  // range limits
  if (!(config.min_range >= 0.0))
    throw std::invalid_argument("lidar.min_range: " + std::to_string(config.min_range) + " m (expected >= 0)");
  if (!(config.max_range >= 0.0))
    throw std::invalid_argument("lidar.max_range: " + std::to_string(config.max_range) +
                                " m (expected >= 0; 0 = the model's limit)");
  in.min_range = in.min_range_threshold_cm >= 0 ? 0.01 * in.min_range_threshold_cm : config.min_range;
  if (config.max_range > 0.0) in.max_range = config.max_range;
  if (in.max_range <= in.min_range)
    throw std::invalid_argument("lidar.max_range: " + std::to_string(in.max_range) +
                                " m (expected above lidar.min_range = " + std::to_string(in.min_range) + " m)");

  // lidar frame -> sensor frame: 180 deg about z, raised along z by the model's offset
  in.T_sensor_lidar.linear() = Eigen::AngleAxisd(std::numbers::pi, Vec3d::UnitZ()).toRotationMatrix();
  in.T_sensor_lidar.linear()(0, 1) = 0.0;  // exact -1/0 entries instead of cos(pi) round-off
  in.T_sensor_lidar.linear()(1, 0) = 0.0;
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

double snr_at_one_metre(const SensorIntrinsics& intrinsics, double reflectivity, double ambient_klx) {
  return snr_one_metre_of(intrinsics, reflectivity, ambient_klx);
}

double return_snr(const SensorIntrinsics& intrinsics, double range, double reflectivity, double cos_incidence) {
  return snr_of(snr_one_metre_of(intrinsics, reflectivity, intrinsics.ambient_klx), range, cos_incidence);
}

double detection_probability_snr(const SensorIntrinsics& intrinsics, double snr) {
  return detection_of_snr(snr_slope_of(intrinsics), snr);
}

double range_sigma_snr(double snr) { return sigma_of_snr(snr); }

std::size_t Scan::valid_count() const {
  return static_cast<std::size_t>(
      std::count_if(points.begin(), points.end(), [](const LidarPoint& p) { return p.range != 0; }));
}

std::vector<Vec3d> Scan::world_points() const {
  std::vector<Vec3d> out;
  out.reserve(valid_count());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const LidarPoint& p = points[i];
    if (p.range != 0) out.push_back(T_world_sensor[i % static_cast<std::size_t>(columns)] * Vec3d(p.x, p.y, p.z));
  }
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// glass panes (scenes::GlassMaterial)

/// One pane's material as the filter and the model read it.
struct GlassPane {
  double cos_specular = 1.0;     // cos of the largest incidence angle with a specular return
  double specular_return = 0.0;  // probability of a return within it
  double transmission = 0.0;     // probability that a beam not returned passes through
  std::uint32_t object_id = 0;   // the key of its draws
};
struct GlassPanes {
  std::vector<GlassPane> panes;          // reserved once: Embree holds pointers into it
  std::vector<const GlassPane*> by_id;   // by object id; null for every object that is not glass
};

namespace {

// rng stream of the glass panes' draws, keyed further by (scan, pixel + sub-ray * 2^32, object id)
constexpr std::uint64_t kStreamGlass = stream_id("lidar_glass");

enum class GlassOutcome { kReturn, kPass, kLost };

/// What @p pane does with the beam of key @p key (pixel = row * W + column, plus sub-ray * 2^32) of scan @p scan that
/// hits it along @p d, Embree's geometric normal there @p ng (neither need be unit): a specular return within the
/// material's angle of normal incidence with its probability (the first draw), else through the pane with its
/// transmission (the second), else lost. One function, out of line, for the filter and the model: both get the same
/// outcome from the same floats.
[[gnu::noinline]] GlassOutcome glass_outcome(const GlassPane& pane, float ngx, float ngy, float ngz, float dx, float dy,
                                             float dz, std::uint64_t seed, std::uint64_t scan, std::uint64_t key) {
  const double n2 = static_cast<double>(ngx) * ngx + static_cast<double>(ngy) * ngy + static_cast<double>(ngz) * ngz;
  const double d2 = static_cast<double>(dx) * dx + static_cast<double>(dy) * dy + static_cast<double>(dz) * dz;
  const double nd = static_cast<double>(ngx) * dx + static_cast<double>(ngy) * dy + static_cast<double>(ngz) * dz;
  const double cos_incidence = n2 > 0.0 && d2 > 0.0 ? std::abs(nd) / std::sqrt(n2 * d2) : 0.0;
  CounterRng rng(seed, kStreamGlass, scan, key, pane.object_id);
  const double u_return = rng.uniform(), u_pass = rng.uniform();
  if (cos_incidence >= pane.cos_specular && u_return < pane.specular_return) return GlassOutcome::kReturn;
  return u_pass < pane.transmission ? GlassOutcome::kPass : GlassOutcome::kLost;
}

/// Embree's intersection filter on a pane: a beam that passes through has its hit rejected, so Embree traces on to
/// whatever lies behind; returned and lost beams keep it (the model drops the lost ones' returns). The key comes from
/// the CrownRayContext every rtcIntersect passes, the lane from the ray's id, as the porous crowns read them.
void glass_filter(const RTCFilterFunctionNArguments* args) {
  const auto* pane = static_cast<const GlassPane*>(args->geometryUserPtr);
  const auto* context = reinterpret_cast<const CrownRayContext*>(args->context);
  const unsigned N = args->N;
  for (unsigned k = 0; k < N; ++k) {
    if (args->valid[k] != -1) continue;
    const std::uint64_t pixel = std::uint64_t{context->row} * context->columns + context->column0 +
                                RTCRayN_id(args->ray, N, k);
    const std::uint64_t key = pixel + (std::uint64_t{context->sub_ray} << 32);
    const GlassOutcome outcome =
        glass_outcome(*pane, RTCHitN_Ng_x(args->hit, N, k), RTCHitN_Ng_y(args->hit, N, k), RTCHitN_Ng_z(args->hit, N, k),
                      RTCRayN_dir_x(args->ray, N, k), RTCRayN_dir_y(args->ray, N, k), RTCRayN_dir_z(args->ray, N, k),
                      context->seed, context->scan, key);
    if (outcome == GlassOutcome::kPass) args->valid[k] = 0;
  }
}

}  // namespace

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

namespace {

/// The Embree device configuration for @p isa: "isa=" the ISA asked for, or for none kIsa (sse4.2 on a CPU
/// without avx2).
std::string device_config_for(const std::string& isa) {
  // the ISA is pinned so that hits are bit-identical on every machine that runs the suite: avx2 (x86-64-v3) is on
  // every x86-64 server CPU since 2013 (Haswell) / 2017 (Zen 1), and its native packet width is the 8 we trace;
  // avx512 is not on every CI runner. A CPU without avx2 falls back to sse4.2, recorded in device_config();
  // ranges may then differ in the last float bit, which the 1 mm quantisation almost always hides.
  if (!isa.empty() && isa != "sse4.2" && isa != "avx2" && isa != "avx512")
    throw std::invalid_argument("RayCaster isa: '" + isa + "' (expected sse4.2, avx2 or avx512)");
  if (!isa.empty()) return "isa=" + isa;
  return __builtin_cpu_supports("avx2") ? std::string("isa=") + RayCaster::kIsa : "isa=sse4.2";
}

/// Copies @p mesh into @p geometry's new vertex and index buffers; false when Embree could not allocate them.
bool fill_triangle_buffers(RTCGeometry geometry, const TriangleMesh& mesh) {
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
      geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), mesh.vertices.size()));
  auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
      geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), mesh.triangles.size()));
  if (!vertices || !indices) return false;
  for (size_t v = 0; v < mesh.vertices.size(); ++v)
    for (int k = 0; k < 3; ++k) vertices[3 * v + static_cast<size_t>(k)] = mesh.vertices[v][k];
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) indices[3 * t + static_cast<size_t>(k)] = static_cast<unsigned>(mesh.triangles[t][k]);
  return true;
}

}  // namespace

RayCaster::RayCaster(const scenes::Scene& scene, const std::string& isa)
    : errors_(std::make_unique<ErrorLog>()), device_config_(device_config_for(isa)) {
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

  // the glass panes' materials, reserved once (Embree keeps pointers to them)
  const auto panes = static_cast<std::size_t>(std::count_if(scene.objects.begin(), scene.objects.end(),
                                                            [](const scenes::SceneObject& o) { return o.glass.has_value(); }));
  if (panes > 0) {
    glass_ = std::make_unique<GlassPanes>();
    glass_->panes.reserve(panes);
    glass_->by_id.assign(scene.objects.size() + 1, nullptr);
  }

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
    // a porous crown: its leaf volume instead of its mesh (porous_crowns.hpp)
    if (object.volume) {
      if (!crowns_) crowns_ = std::make_unique<PorousCrowns>();
      if (!crowns_->attach(device_, scene_, static_cast<unsigned>(i), *object.volume))
        fail("rtcNewGeometry failed for porous crown '" + object.name + "'");
      continue;
    }
    if (mesh.triangles.empty() || mesh.vertices.empty()) continue;

    RTCGeometry geometry = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (!geometry) fail("rtcNewGeometry failed for object '" + object.name + "'");
    if (!fill_triangle_buffers(geometry, mesh)) {
      rtcReleaseGeometry(geometry);
      fail("buffer allocation failed for object '" + object.name + "'");
    }
    rtcSetGeometryBuildQuality(geometry, RTC_BUILD_QUALITY_HIGH);
    // a glass pane: its material, and the filter that lets beams through (glass_outcome)
    if (object.glass) {
      const scenes::GlassMaterial& m = *object.glass;
      glass_->panes.push_back({std::cos(m.specular_angle_deg * std::numbers::pi / 180.0), m.specular_return,
                               m.transmission, static_cast<std::uint32_t>(i + 1)});
      glass_->by_id[i + 1] = &glass_->panes.back();
      rtcSetGeometryUserData(geometry, &glass_->panes.back());
      rtcSetGeometryIntersectFilterFunction(geometry, glass_filter);
    }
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

std::size_t RayCaster::porous_crown_count() const { return crowns_ ? crowns_->size() : 0; }
std::size_t RayCaster::glass_count() const { return glass_ ? glass_->panes.size() : 0; }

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
                               const LidarConfig& config, std::uint64_t seed, Kernel kernel)
    : caster_(caster),
      intrinsics_(intrinsics),
      config_(config),
      seed_(seed),
      wide_kernel_(kernel == Kernel::kWidest && __builtin_cpu_supports("avx2")) {
  // glass panes' lost beams are dropped by the centre-ray model only
  if (caster_.glass_count() > 0 && config_.footprint)
    throw std::invalid_argument("lidar.footprint: the beam footprint with glass panes (scene.hallway.glass) is not "
                                "supported; leave out one of them");
  // per column: R_sensor_lidar Rz(theta_e), the beam origin n [cos theta_e, sin theta_e, 0] in the sensor frame,
  // and the column time
  const int W = intrinsics_.columns;
  const auto w = static_cast<size_t>(W);
  for (auto& v : column_rotation_) v.resize(w);
  for (auto& v : column_origin_) v.resize(w);
  column_t_ns_.assign(w + kPacket, 0);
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
    object_shade_.push_back(static_cast<float>(range90_of(intrinsics_.range_10pct, gamma, rho)));
    object_shade_.push_back(static_cast<float>(photons * rho));
    object_shade_.push_back(static_cast<float>(kAmbientSurface * std::min(rho, 100.0) / 100.0));
    object_shade_.push_back(static_cast<float>(std::clamp(std::round(rho), 0.0, 255.0)));  // an integer, exact
    object_snr_.push_back(snr_one_metre_of(intrinsics_, rho, intrinsics_.ambient_klx));
  }

  // the beam footprint: each beam's sub-rays (footprint.hpp), turned from the beam by sigma_d p and displaced by
  // sigma_a p along its horizontal axis e_h = [-sin theta_a, cos theta_a, 0] and vertical axis
  // e_v = [-cos theta_a sin phi, -sin theta_a sin phi, cos phi]; sub-ray 0, the centre, is the beam's own ray
  if (const int S = intrinsics_.footprint_sub_rays; S > 0) {
    const std::vector<SubRay>& pattern = footprint_pattern(S);
    const double sigma_a = intrinsics_.aperture * kSigmaPerFwhm, sigma_d = intrinsics_.beam_divergence * kSigmaPerFwhm;
    for (int i = 0; i < intrinsics_.rows(); ++i) {
      const auto ii = static_cast<size_t>(i);
      const double theta_a = -intrinsics_.azimuth_rad[ii], phi = intrinsics_.altitude_rad[ii];
      const Vec3d d(beam_direction_[0][ii], beam_direction_[1][ii], beam_direction_[2][ii]);
      const Vec3d e_h(-std::sin(theta_a), std::cos(theta_a), 0.0);
      const Vec3d e_v(-std::cos(theta_a) * std::sin(phi), -std::sin(theta_a) * std::sin(phi), std::cos(phi));
      for (int s = 0; s < S; ++s) {
        const SubRay& p = pattern[static_cast<size_t>(s)];
        const Vec3d across = p.x * e_h + p.y * e_v;
        const Vec3d direction = s == 0 ? d : Vec3d((d + sigma_d * across).normalized());
        const Vec3d offset = s == 0 ? Vec3d::Zero() : Vec3d(sigma_a * across);
        for (int a = 0; a < 3; ++a) {
          sub_ray_direction_.push_back(direction[a]);
          sub_ray_offset_.push_back(offset[a]);
        }
      }
    }
    for (const SubRay& p : pattern) sub_ray_weight_.push_back(static_cast<float>(p.weight));
    for (size_t id = 0; id < caster_.object_count(); ++id)
      object_reflectivity_.push_back(caster_.reflectivity(static_cast<std::uint32_t>(id)));
  }
}

namespace {

/// What the per-pixel model needs of the simulator and the scan: pointers into LidarSimulator's tables.
struct ShadeContext {
  bool noise, dropouts;
  // the datasheet range model: its detection slope q, the objects' SNR at 1 m, the min range in mm
  bool datasheet;
  double snr_slope;
  const double* object_snr;
  std::int32_t min_range_mm;
  std::uint64_t seed, scan;
  // the key above which a pixel's extra draws (ziggurat rejections) lie: kExtraKey, or kExtraKeySecondReturn for
  // second returns
  std::uint64_t extra_key;
  // the intrinsics the model reads, in float as it uses them: beam origin offset n [m], min range [m], sigma_min
  // and sigma_max - sigma_min [m]
  float n, min_range, sigma_min, sigma_span;
  const float* object;               // by object id, 4 floats: range90, signal, ambient, reflectivity
  const float* column_rotation[9];   // by column, padded by kPacket
  const float* column_origin[3];     // by column, padded by kPacket
  const std::uint32_t* column_t_ns;  // by column, padded by kPacket
  float beam_direction[3];           // this row's
  const GlassPane* const* glass;     // by object id (GlassPanes::by_id); null: no glass in the scene
  std::uint32_t columns;             // W, for the glass draws' pixel keys
};

// ---- the per-pixel model over lanes of GCC vectors: lidar_shade.inc is written once and compiled twice, for 4
// lanes (one SSE register, the baseline x86-64 target) and for 8 lanes (one AVX register, AVX2 without FMA);
// simulate() picks the 8-lane kernel where the CPU has AVX2. Both do the same IEEE operations in the same order
// (no contraction: -std=c++20 is ISO mode, and the avx2 target has no FMA), so they write the same bits.

// the output structs as the 32-bit words the kernels write whole (x86-64 is little endian)
static_assert(sizeof(LidarPoint) == 32 && offsetof(LidarPoint, t) == 16 && offsetof(LidarPoint, reflectivity) == 20 &&
              offsetof(LidarPoint, ring) == 22 && offsetof(LidarPoint, ambient) == 24 &&
              offsetof(LidarPoint, range) == 28);
static_assert(sizeof(PointTruth) == 24 && sizeof(Vec3f) == 12, "PointTruth: range, normal xyz, object, primitive");

/// The kernels' entry: the sensor model for the pixels of one traced packet (row i, columns m0 .. m0 + count - 1).
using ShadePacket = void (*)(const ShadeContext& ctx, const RTCRayHit8& packet, int i, int m0, int count,
                             const std::uint64_t* words, LidarPoint* points, PointTruth* truth);

/// Where one scan's rays start, by column m (pointers into LidarSimulator::ColumnFrames): B_m row-major in double,
/// the beam origin in the world frame in float, and the far end of every ray [m].
struct RayTables {
  const double* rotation[9];
  const float* origin[3];
  float t_far;
};

/// The kernels' entry for ray generation: packet p's rays for one beam (its direction at theta_e = 0 in @p beam)
/// over the kPacket columns m .. m + kPacket - 1, with the hit fields a miss leaves reset.
using FillPacket = void (*)(const RayTables& tables, std::size_t m, const double* beam, RTCRayHit8& p);

/// Calls store(k) for the first @p count of kLanes lanes: a whole packet (all but a partial last one) unrolled,
/// so every lane's registers and selects are known at compile time.
template <int kLanes, class Store>
[[gnu::always_inline]] inline void for_lanes(int count, Store&& store) {
  if (count == kLanes) {
#pragma GCC unroll 8
    for (int k = 0; k < kLanes; ++k) store(k);
  } else {
    for (int k = 0; k < count; ++k) store(k);
  }
}

namespace sse {

constexpr int kLanes = 4;
using vf = float __attribute__((vector_size(16)));
using vi = std::int32_t __attribute__((vector_size(16)));
using vu = std::uint32_t __attribute__((vector_size(16)));

[[gnu::always_inline]] inline __m128 bits(vf x) { return reinterpret_cast<__m128>(x); }
[[gnu::always_inline]] inline __m128 bits(vi x) { return reinterpret_cast<__m128>(x); }
// correctly rounded, so identical whatever the instruction set
[[gnu::always_inline]] inline vf vsqrt(vf x) { return reinterpret_cast<vf>(_mm_sqrt_ps(bits(x))); }
[[gnu::always_inline]] inline bool any(vi mask) { return _mm_movemask_ps(bits(mask)) != 0; }

/// table[index[k]] and table[index[k] + 1] of the lanes: one 8-byte load per lane, unpacked into two vectors
[[gnu::always_inline]] inline void gather_pairs(const float* table, const std::int32_t* index, vf& lo, vf& hi) {
  __m128 a[kLanes];
  for (int k = 0; k < kLanes; ++k)
    a[k] = _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(table + index[k])));
  const __m128 t01 = _mm_unpacklo_ps(a[0], a[1]), t23 = _mm_unpacklo_ps(a[2], a[3]);  // lo0 lo1 hi0 hi1, ...
  lo = reinterpret_cast<vf>(_mm_movelh_ps(t01, t23));
  hi = reinterpret_cast<vf>(_mm_movehl_ps(t23, t01));
}

/// The 4-float rows table[4 id[k] ...] of the lanes, transposed: field f of every lane in out[f]
[[gnu::always_inline]] inline void gather_rows(const float* table, const std::uint32_t* id, vf out[4]) {
  __m128 r0 = _mm_loadu_ps(table + 4 * size_t{id[0]}), r1 = _mm_loadu_ps(table + 4 * size_t{id[1]}),
         r2 = _mm_loadu_ps(table + 4 * size_t{id[2]}), r3 = _mm_loadu_ps(table + 4 * size_t{id[3]});
  _MM_TRANSPOSE4_PS(r0, r1, r2, r3);
  out[0] = reinterpret_cast<vf>(r0), out[1] = reinterpret_cast<vf>(r1);
  out[2] = reinterpret_cast<vf>(r2), out[3] = reinterpret_cast<vf>(r3);
}

/// The low and high 32-bit halves of the 64-bit words words[k stride] of the lanes
[[gnu::always_inline]] inline void split_words(const std::uint64_t* words, int stride, vu& low, vu& high) {
  const __m128i w01 = _mm_unpacklo_epi64(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(words)),
                                         _mm_loadl_epi64(reinterpret_cast<const __m128i*>(words + stride)));
  const __m128i w23 = _mm_unpacklo_epi64(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(words + 2 * stride)),
                                         _mm_loadl_epi64(reinterpret_cast<const __m128i*>(words + 3 * stride)));
  low = reinterpret_cast<vu>(_mm_shuffle_ps(_mm_castsi128_ps(w01), _mm_castsi128_ps(w23), 0x88));
  high = reinterpret_cast<vu>(_mm_shuffle_ps(_mm_castsi128_ps(w01), _mm_castsi128_ps(w23), 0xdd));
}

/// Writes the first count lanes' points (8 words each) and truths (6 words each), whole structs by 4 x 4 transposes
[[gnu::always_inline]] inline void store_pixels(const vf (&point)[8], const vf (&truth_front)[4], vi object_id,
                                                vi primitive_id, int count, LidarPoint* points, PointTruth* truth) {
  __m128 p0 = bits(point[0]), p1 = bits(point[1]), p2 = bits(point[2]), p3 = bits(point[3]);
  __m128 p4 = bits(point[4]), p5 = bits(point[5]), p6 = bits(point[6]), p7 = bits(point[7]);
  __m128 q0 = bits(truth_front[0]), q1 = bits(truth_front[1]), q2 = bits(truth_front[2]), q3 = bits(truth_front[3]);
  _MM_TRANSPOSE4_PS(p0, p1, p2, p3);
  _MM_TRANSPOSE4_PS(p4, p5, p6, p7);
  _MM_TRANSPOSE4_PS(q0, q1, q2, q3);
  const __m128 front[kLanes] = {p0, p1, p2, p3}, back[kLanes] = {p4, p5, p6, p7}, head[kLanes] = {q0, q1, q2, q3};
  alignas(16) std::uint32_t ids[2 * kLanes];  // object id, primitive id of each lane
  const auto o = reinterpret_cast<__m128i>(object_id), q = reinterpret_cast<__m128i>(primitive_id);
  _mm_store_si128(reinterpret_cast<__m128i*>(ids), _mm_unpacklo_epi32(o, q));
  _mm_store_si128(reinterpret_cast<__m128i*>(ids + 4), _mm_unpackhi_epi32(o, q));
  auto store = [&](int k) {
    auto* p = reinterpret_cast<float*>(points + k);
    _mm_storeu_ps(p, front[k]);
    _mm_storeu_ps(p + 4, back[k]);
    auto* t = reinterpret_cast<float*>(truth + k);
    _mm_storeu_ps(t, head[k]);
    std::memcpy(t + 4, ids + 2 * k, 8);
  };
  for_lanes<kLanes>(count, store);
}

/// One packet's ray directions: float(r0 b0 + r1 b1 + r2 b2) over kPacket lanes, in double as the tables are (two
/// lanes per SSE2 operation, the same products and sums in the same order as one lane at a time)
[[gnu::always_inline]] inline void turn_packet(const double* r0, const double* r1, const double* r2,
                                               const double* beam, float* out) {
  const __m128d b0 = _mm_set1_pd(beam[0]), b1 = _mm_set1_pd(beam[1]), b2 = _mm_set1_pd(beam[2]);
  for (int k = 0; k < kPacket; k += 2) {
    const __m128d sum = _mm_add_pd(_mm_add_pd(_mm_mul_pd(_mm_loadu_pd(r0 + k), b0), _mm_mul_pd(_mm_loadu_pd(r1 + k), b1)),
                                   _mm_mul_pd(_mm_loadu_pd(r2 + k), b2));
    _mm_storel_pi(reinterpret_cast<__m64*>(out + k), _mm_cvtpd_ps(sum));
  }
}

#include "lidar_rays.inc"

#include "lidar_shade.inc"

}  // namespace sse

#pragma GCC push_options
#pragma GCC target("avx2")
namespace avx2 {

constexpr int kLanes = 8;
using vf = float __attribute__((vector_size(32)));
using vi = std::int32_t __attribute__((vector_size(32)));
using vu = std::uint32_t __attribute__((vector_size(32)));

[[gnu::always_inline]] inline __m256 bits(vf x) { return reinterpret_cast<__m256>(x); }
[[gnu::always_inline]] inline __m256 bits(vi x) { return reinterpret_cast<__m256>(x); }
[[gnu::always_inline]] inline vf vsqrt(vf x) { return reinterpret_cast<vf>(_mm256_sqrt_ps(bits(x))); }
[[gnu::always_inline]] inline bool any(vi mask) { return _mm256_movemask_ps(bits(mask)) != 0; }

// the 4 x 4 transpose within each 128-bit half: rows a[k] = [row k | row k + 4] -> a[f] = [field f of rows 0-3 |
// of rows 4-7]
[[gnu::always_inline]] inline void transpose_halves(__m256& a0, __m256& a1, __m256& a2, __m256& a3) {
  const __m256 t0 = _mm256_unpacklo_ps(a0, a1), t1 = _mm256_unpackhi_ps(a0, a1);
  const __m256 t2 = _mm256_unpacklo_ps(a2, a3), t3 = _mm256_unpackhi_ps(a2, a3);
  a0 = _mm256_shuffle_ps(t0, t2, 0x44);
  a1 = _mm256_shuffle_ps(t0, t2, 0xee);
  a2 = _mm256_shuffle_ps(t1, t3, 0x44);
  a3 = _mm256_shuffle_ps(t1, t3, 0xee);
}

[[gnu::always_inline]] inline void gather_pairs(const float* table, const std::int32_t* index, vf& lo, vf& hi) {
  __m256 a[4];
  for (int k = 0; k < 4; ++k)
    a[k] = _mm256_set_m128(_mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(table + index[k + 4]))),
                           _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(table + index[k]))));
  const __m256 t01 = _mm256_unpacklo_ps(a[0], a[1]), t23 = _mm256_unpacklo_ps(a[2], a[3]);
  lo = reinterpret_cast<vf>(_mm256_shuffle_ps(t01, t23, 0x44));
  hi = reinterpret_cast<vf>(_mm256_shuffle_ps(t01, t23, 0xee));
}

[[gnu::always_inline]] inline void gather_rows(const float* table, const std::uint32_t* id, vf out[4]) {
  __m256 a[4];
  for (int k = 0; k < 4; ++k)
    a[k] = _mm256_set_m128(_mm_loadu_ps(table + 4 * size_t{id[k + 4]}), _mm_loadu_ps(table + 4 * size_t{id[k]}));
  transpose_halves(a[0], a[1], a[2], a[3]);
  for (int f = 0; f < 4; ++f) out[f] = reinterpret_cast<vf>(a[f]);
}

[[gnu::always_inline]] inline void split_words(const std::uint64_t* words, int stride, vu& low, vu& high) {
  sse::vu low0, high0, low1, high1;
  sse::split_words(words, stride, low0, high0);
  sse::split_words(words + 4 * stride, stride, low1, high1);
  low = reinterpret_cast<vu>(_mm256_set_m128(reinterpret_cast<__m128>(low1), reinterpret_cast<__m128>(low0)));
  high = reinterpret_cast<vu>(_mm256_set_m128(reinterpret_cast<__m128>(high1), reinterpret_cast<__m128>(high0)));
}

[[gnu::always_inline]] inline void store_pixels(const vf (&point)[8], const vf (&truth_front)[4], vi object_id,
                                                vi primitive_id, int count, LidarPoint* points, PointTruth* truth) {
  __m256 p[8], q[4];
  for (int w = 0; w < 8; ++w) p[w] = bits(point[w]);
  for (int w = 0; w < 4; ++w) q[w] = bits(truth_front[w]);
  transpose_halves(p[0], p[1], p[2], p[3]);  // p[k]: words 0-3 of lanes k | k + 4
  transpose_halves(p[4], p[5], p[6], p[7]);  // p[4 + k]: words 4-7 of lanes k | k + 4
  transpose_halves(q[0], q[1], q[2], q[3]);
  alignas(32) std::uint64_t ids[kLanes];  // object id | primitive id << 32 of each lane
  const auto o = reinterpret_cast<__m256i>(object_id), r = reinterpret_cast<__m256i>(primitive_id);
  const __m256i lo = _mm256_unpacklo_epi32(o, r), hi = _mm256_unpackhi_epi32(o, r);  // lanes 0 1 4 5, 2 3 6 7
  _mm256_store_si256(reinterpret_cast<__m256i*>(ids), _mm256_permute2x128_si256(lo, hi, 0x20));
  _mm256_store_si256(reinterpret_cast<__m256i*>(ids + 4), _mm256_permute2x128_si256(lo, hi, 0x31));
  auto store = [&](int k) {
    const int h = k & 3;
    const __m256 whole = k < 4 ? _mm256_permute2f128_ps(p[h], p[4 + h], 0x20) : _mm256_permute2f128_ps(p[h], p[4 + h], 0x31);
    _mm256_storeu_ps(reinterpret_cast<float*>(points + k), whole);
    auto* t = reinterpret_cast<float*>(truth + k);
    _mm_storeu_ps(t, k < 4 ? _mm256_castps256_ps128(q[h]) : _mm256_extractf128_ps(q[h], 1));
    std::memcpy(t + 4, ids + k, 8);
  };
  for_lanes<kLanes>(count, store);
}

/// turn_packet of the sse kernel four lanes per AVX operation: the same IEEE products and sums in the same order
[[gnu::always_inline]] inline void turn_packet(const double* r0, const double* r1, const double* r2,
                                               const double* beam, float* out) {
  const __m256d b0 = _mm256_set1_pd(beam[0]), b1 = _mm256_set1_pd(beam[1]), b2 = _mm256_set1_pd(beam[2]);
  for (int k = 0; k < kPacket; k += 4) {
    const __m256d sum = _mm256_add_pd(
        _mm256_add_pd(_mm256_mul_pd(_mm256_loadu_pd(r0 + k), b0), _mm256_mul_pd(_mm256_loadu_pd(r1 + k), b1)),
        _mm256_mul_pd(_mm256_loadu_pd(r2 + k), b2));
    _mm_storeu_ps(out + k, _mm256_cvtpd_ps(sum));
  }
}

#include "lidar_rays.inc"

#include "lidar_shade.inc"

}  // namespace avx2
#pragma GCC pop_options

constexpr int kPackets = kChunkColumns / kPacket;

/// What the footprint path reads (LidarConfig::footprint; LidarSimulator's tables): per (row, sub-ray) the sub-ray's
/// direction and origin offset at theta_e = 0 (3 doubles each, lidar frame), per sub-ray its weight, per object id
/// its reflectivity [%], and what the per-lane object rows are made from.
struct FootprintTables {
  int sub_rays;
  const double* direction;
  const double* offset;
  const float* weight;
  const float* reflectivity;
  double min_separation;  // [m]
  bool dual;
  const SensorIntrinsics* intrinsics;
  double gamma;           // the simple model's R90 exponent
  double photons;         // signal photons per (rho cos(a) / m^2)
};

/// One chunk of columns traced row by row: packets of one beam across kPacket consecutive columns, so each beam's
/// output row is written sequentially. A row is traced packet by packet first and shaded after, so the model
/// runs back to back over Embree's long-written results, its latency overlapped across packets.
struct ChunkTracer {
  const RayTables& tables;
  FillPacket fill;
  ShadePacket shade;
  RTCScene scene;
  CrownRayContext* context;  // Embree's, with the key porous crowns draw from
  const ShadeContext& ctx;  // its beam direction: the row's
  bool draws_needed;        // noise or dropouts: the model reads the pixel words
  int begin, end, W;        // the chunk's columns, the scan's width
  Scan& out;
  std::array<RTCRayHit8, kPackets> packets;
  // the pixel words of the current block of rows (a full packet's worth beyond the last column, so the kernels
  // may read all its lanes)
  std::array<std::uint64_t, static_cast<size_t>(kChunkColumns + kPacket) * kRowsPerBlock> words;
  // per packet: whether its columns' words of the current block are drawn yet
  std::array<bool, kPackets> drawn;
  // the beam footprint (null: one centre ray per pixel) and its sub-rays' hits in the current row, at
  // s * kChunkColumns + column - begin: ray parameter, geometry and primitive ids, Embree's normal
  const FootprintTables* footprint;
  std::vector<float> sub_t, sub_ng;  // sub_ng: 3 floats per hit
  std::vector<unsigned> sub_geom, sub_prim;

  /// Draws the pixel words of packet @p p (columns m0 ..) for row @p i's block of rows, once per block, where the
  /// packet @p hits anything and the model reads words at all.
  void draw_words_if_hit(const RTCRayHit8& hits, int i, int m0, size_t p) {
    if (!draws_needed || drawn[p]) return;
    bool any_hit = false;
    for (int k = 0; k < kPacket; ++k) any_hit |= hits.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
    if (!any_hit) return;
    pixel_words(ctx.seed, ctx.scan, static_cast<std::uint64_t>(i / kRowsPerBlock), m0, std::min(end, m0 + kPacket),
                words.data() + static_cast<size_t>(m0 - begin) * kRowsPerBlock);
    drawn[p] = true;
  }

  /// Sets the ray fields Embree never writes, once.
  void reset_packets() {
    for (RTCRayHit8& packet : packets)
      for (int k = 0; k < kPacket; ++k) {
        packet.ray.tnear[k] = 0.0f;
        packet.ray.time[k] = 0.0f;
        packet.ray.mask[k] = 0xffffffffu;
        packet.ray.id[k] = static_cast<unsigned>(k);
        packet.ray.flags[k] = 0;
      }
  }

  /// Traces row @p i (its beam's direction at theta_e = 0 in @p beam) into the packets.
  void trace_row(int i, const double* beam) {
    alignas(32) int valid[kPacket];
    for (int m0 = begin; m0 < end; m0 += kPacket) {
      const int count = std::min(kPacket, end - m0);
      RTCRayHit8& packet = packets[static_cast<size_t>((m0 - begin) / kPacket)];
      // ray generation: the beam's direction turned by the column's encoder angle and pose (the frames are
      // padded by a packet, so lanes past the last column read well-formed rays that are not traced)
      fill(tables, static_cast<size_t>(m0), beam, packet);
      for (int k = 0; k < kPacket; ++k) valid[k] = k < count ? -1 : 0;
      // the packet's output lines (8 points, 8 truths) fetched while Embree traces: the model writes 56 bytes a
      // pixel, 7 MB a scan, in row runs too short for the hardware prefetchers
      const size_t first = static_cast<size_t>(i) * static_cast<size_t>(W) + static_cast<size_t>(m0);
      const auto* point_bytes = reinterpret_cast<const char*>(out.points.data() + first);
      const auto* truth_bytes = reinterpret_cast<const char*>(out.truth.data() + first);
      for (size_t b = 0; b < kPacket * sizeof(LidarPoint); b += 64) __builtin_prefetch(point_bytes + b, 1, 3);
      for (size_t b = 0; b < kPacket * sizeof(PointTruth); b += 64) __builtin_prefetch(truth_bytes + b, 1, 3);
      context->row = static_cast<std::uint32_t>(i);
      context->column0 = static_cast<std::uint32_t>(m0);
      rtcIntersect8(valid, scene, &context->context, &packet);
    }
  }

  /// Traces every sub-ray of row @p i (LidarConfig::footprint; @p beam: the centre's direction) and keeps its hits:
  /// sub-ray s of pixel (i, m) starts at the beam origin plus B_m offset_s and runs along B_m direction_s, its
  /// crown draws keyed by (pixel, s) (sub-ray 0 is the centre: the ray of the path without a footprint).
  void trace_footprint_row(int i) {
    const int S = footprint->sub_rays;
    alignas(32) int valid[kPacket];
    for (int s = 0; s < S; ++s) {
      const double* direction = footprint->direction + 3 * static_cast<size_t>(i * S + s);
      const double* offset = footprint->offset + 3 * static_cast<size_t>(i * S + s);
      context->sub_ray = static_cast<std::uint32_t>(s);
      for (int m0 = begin; m0 < end; m0 += kPacket) {
        const int count = std::min(kPacket, end - m0);
        RTCRayHit8& packet = packets[static_cast<size_t>((m0 - begin) / kPacket)];
        fill(tables, static_cast<size_t>(m0), direction, packet);
        // the origin's offset turned into the world (the frames are padded by a packet, as fill reads them)
        if (s > 0)
          for (int k = 0; k < kPacket; ++k) {
            const auto m = static_cast<size_t>(m0 + k);
            float* origin[3] = {packet.ray.org_x, packet.ray.org_y, packet.ray.org_z};
            for (int a = 0; a < 3; ++a)
              origin[a][k] += static_cast<float>(tables.rotation[3 * a][m] * offset[0] +
                                                 tables.rotation[3 * a + 1][m] * offset[1] +
                                                 tables.rotation[3 * a + 2][m] * offset[2]);
          }
        for (int k = 0; k < kPacket; ++k) valid[k] = k < count ? -1 : 0;
        context->row = static_cast<std::uint32_t>(i);
        context->column0 = static_cast<std::uint32_t>(m0);
        rtcIntersect8(valid, scene, &context->context, &packet);
        for (int k = 0; k < count; ++k) {
          const auto h = static_cast<size_t>(s * kChunkColumns + m0 - begin + k);
          sub_t[h] = packet.ray.tfar[k];
          sub_geom[h] = packet.hit.geomID[k];
          sub_prim[h] = packet.hit.primID[k];
          sub_ng[3 * h] = packet.hit.Ng_x[k];
          sub_ng[3 * h + 1] = packet.hit.Ng_y[k];
          sub_ng[3 * h + 2] = packet.hit.Ng_z[k];
        }
      }
    }
    context->sub_ray = 0;
  }

  /// Lane @p k of @p packet (a copy of the centre rays) made the return @p r of its pixel (column m0 + k), formed from
  /// @p hits: the return's range, its dominant sub-ray's geometry and normal, and geometry id k, so that the model
  /// reads the lane's own object row k + 1 of @p object / @p snr (its effective reflectivity sum(w rho) in place of
  /// the object's); the true object id goes to @p object_id.
  void set_return_lane(RTCRayHit8& packet, int k, int m0, const FootprintReturn& r, const SubRayHit* hits,
                       float* object, double* snr, std::uint32_t* object_id) const {
    const auto h = static_cast<size_t>(hits[r.dominant].sub_ray * kChunkColumns + m0 - begin + k);
    const std::uint32_t id = sub_geom[h] + 1;
    const double rho = r.reflectivity;
    const auto row = static_cast<size_t>(4 * (k + 1));
    object[row] = static_cast<float>(range90_of(footprint->intrinsics->range_10pct, footprint->gamma, rho));
    object[row + 1] = static_cast<float>(footprint->photons * rho);
    object[row + 2] = ctx.object[4 * size_t{id} + 2];  // the dominant surface's ambient
    object[row + 3] = static_cast<float>(std::clamp(std::round(rho), 0.0, 255.0));
    snr[k + 1] = snr_one_metre_of(*footprint->intrinsics, rho, footprint->intrinsics->ambient_klx);
    object_id[k] = id;
    packet.ray.tfar[k] = static_cast<float>(r.range - static_cast<double>(ctx.n));
    packet.hit.geomID[k] = static_cast<unsigned>(k);
    packet.hit.primID[k] = sub_prim[h];
    packet.hit.Ng_x[k] = sub_ng[3 * h];
    packet.hit.Ng_y[k] = sub_ng[3 * h + 1];
    packet.hit.Ng_z[k] = sub_ng[3 * h + 2];
  }

  /// The sensor model over row @p i's footprint (trace_footprint_row first): per pixel, the returns formed from its
  /// sub-ray hits (form_returns), the first through the model with the pixel's own words (the words it has without a
  /// footprint), the second, with dual returns, with a word keyed by (seed, "lidar_return2", scan, column, row).
  void shade_footprint_row(int i, const double* beam) {
    const int S = footprint->sub_rays;
    for (int m0 = begin; m0 < end; m0 += kPacket) {
      const auto p = static_cast<size_t>((m0 - begin) / kPacket);
      const int count = std::min(kPacket, end - m0);
      // the returns, as packets of the centre rays with each lane's return in place of its hit
      RTCRayHit8 first{}, second;
      fill(tables, static_cast<size_t>(m0), beam, first);
      second = first;
      // per lane its object row (row 0: the miss entry, as in the simulator's table), SNR at 1 m and object id
      alignas(16) float object1[4 * (kPacket + 1)], object2[4 * (kPacket + 1)];
      double snr1[kPacket + 1], snr2[kPacket + 1];
      std::uint32_t id1[kPacket] = {}, id2[kPacket] = {};
      for (int a = 0; a < 4; ++a) object1[a] = object2[a] = ctx.object[a];
      snr1[0] = snr2[0] = ctx.object_snr[0];
      bool any_second = false;
      for (int k = 0; k < count; ++k) {
        // the pixel's sub-ray hits: range from the lidar origin, weight, reflectivity, incidence along the centre ray
        SubRayHit hits[19];
        std::size_t n_hits = 0;
        const float dx = first.ray.dir_x[k], dy = first.ray.dir_y[k], dz = first.ray.dir_z[k];
        for (int s = 0; s < S; ++s) {
          const auto h = static_cast<size_t>(s * kChunkColumns + m0 - begin + k);
          if (sub_geom[h] == RTC_INVALID_GEOMETRY_ID) continue;
          const float gx = sub_ng[3 * h], gy = sub_ng[3 * h + 1], gz = sub_ng[3 * h + 2];
          const float cos_a = std::abs(gx * dx + gy * dy + gz * dz) / std::sqrt(gx * gx + gy * gy + gz * gz);
          hits[n_hits++] = {sub_t[h] + ctx.n, footprint->weight[s], footprint->reflectivity[sub_geom[h] + 1],
                            std::max(cos_a, static_cast<float>(kMinCos)), s};
        }
        FootprintReturn r[2];
        const int n_returns = form_returns(std::span<SubRayHit>(hits, n_hits), footprint->min_separation, r);
        if (n_returns >= 1) set_return_lane(first, k, m0, r[0], hits, object1, snr1, id1);
        if (n_returns == 2 && footprint->dual) {
          set_return_lane(second, k, m0, r[1], hits, object2, snr2, id2);
          any_second = true;
        }
      }

      // the first returns: the pixel words drawn as shade_row draws them (where any lane returns)
      draw_words_if_hit(first, i, m0, p);
      const size_t first_pixel = static_cast<size_t>(i) * static_cast<size_t>(W) + static_cast<size_t>(m0);
      const size_t slot = static_cast<size_t>((m0 - begin) * kRowsPerBlock + i % kRowsPerBlock);
      ShadeContext lane_ctx = ctx;
      lane_ctx.object = object1;
      lane_ctx.object_snr = snr1;
      shade(lane_ctx, first, i, m0, count, words.data() + slot, out.points.data() + first_pixel,
            out.truth.data() + first_pixel);
      for (int k = 0; k < count; ++k)
        if (first.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID) out.truth[first_pixel + static_cast<size_t>(k)].object_id = id1[k];
      if (!footprint->dual) continue;

      // the second returns, with their own words (a column's kRowsPerBlock apart, as the kernels read them)
      std::array<std::uint64_t, static_cast<size_t>(kPacket) * kRowsPerBlock> words2{};
      if (draws_needed && any_second)
        for (int k = 0; k < count; ++k)
          if (second.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID)
            words2[static_cast<size_t>(k * kRowsPerBlock)] =
                CounterRng(ctx.seed, kStreamSecondReturn, ctx.scan, static_cast<std::uint64_t>(m0 + k),
                           static_cast<std::uint64_t>(i))
                    .bits();
      lane_ctx.object = object2;
      lane_ctx.object_snr = snr2;
      lane_ctx.extra_key = kExtraKeySecondReturn;
      shade(lane_ctx, second, i, m0, count, words2.data(), out.points2.data() + first_pixel,
            out.truth2.data() + first_pixel);
      // one near-IR value per pixel (Ouster's NEAR_IR has no second return): the first's
      for (int k = 0; k < count; ++k) {
        const size_t px = first_pixel + static_cast<size_t>(k);
        if (second.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID) out.truth2[px].object_id = id2[k];
        out.points2[px].ambient = out.points[px].ambient;
      }
    }
  }

  /// The per-pixel sensor model over row @p i's traced packets, written by pixel index (no shared accumulation).
  void shade_row(int i) {
    for (int m0 = begin; m0 < end; m0 += kPacket) {
      const auto p = static_cast<size_t>((m0 - begin) / kPacket);
      const RTCRayHit8& packet = packets[p];
      // the random words of the packet's columns for the four rows of this row's block, one Philox block per
      // column, drawn at the block's first row where the packet hits anything: the model reads no word of a miss,
      // and a word depends only on (seed, scan, column, block), so skipping blocks of sky leaves every other word
      // as it was
      draw_words_if_hit(packet, i, m0, p);
      const size_t first = static_cast<size_t>(i) * static_cast<size_t>(W) + static_cast<size_t>(m0);
      const size_t slot = static_cast<size_t>((m0 - begin) * kRowsPerBlock + i % kRowsPerBlock);
      shade(ctx, packet, i, m0, std::min(kPacket, end - m0), words.data() + slot, out.points.data() + first,
            out.truth.data() + first);
    }
  }
};

}  // namespace

void LidarSimulator::trace_columns(int begin, int end, int index, const ColumnFrames& frames, Scan& out) const {
  // constants of the scan
  ShadeContext ctx{};
  ctx.noise = config_.noise;
  ctx.dropouts = config_.dropouts;
  ctx.datasheet = intrinsics_.datasheet;
  ctx.snr_slope = snr_slope_of(intrinsics_);
  ctx.object_snr = object_snr_.data();
  ctx.min_range_mm = static_cast<std::int32_t>(std::lround(1000.0 * intrinsics_.min_range));
  ctx.seed = seed_;
  ctx.scan = static_cast<std::uint64_t>(index);
  ctx.extra_key = kExtraKey;
  ctx.n = static_cast<float>(intrinsics_.beam_origin_offset);
  ctx.min_range = static_cast<float>(intrinsics_.min_range);
  ctx.sigma_min = static_cast<float>(intrinsics_.sigma_min);
  ctx.sigma_span = static_cast<float>(intrinsics_.sigma_max - intrinsics_.sigma_min);
  ctx.object = object_shade_.data();
  for (size_t k = 0; k < 9; ++k) ctx.column_rotation[k] = column_rotation_f_[k].data();
  for (size_t k = 0; k < 3; ++k) ctx.column_origin[k] = column_origin_f_[k].data();
  ctx.column_t_ns = column_t_ns_.data();
  ctx.glass = caster_.glass_panes() ? caster_.glass_panes()->by_id.data() : nullptr;
  ctx.columns = static_cast<std::uint32_t>(intrinsics_.columns);

  // where the rays start and end, Embree's context (inside the key porous crowns draw from, porous_crowns.hpp;
  // row and column0 set per packet), the kernels
  RayTables tables{};
  for (size_t k = 0; k < 9; ++k) tables.rotation[k] = frames.rotation[k].data();
  for (size_t k = 0; k < 3; ++k) tables.origin[k] = frames.origin[k].data();
  tables.t_far = static_cast<float>(intrinsics_.max_range - intrinsics_.beam_origin_offset);
  CrownRayContext context;
  rtcInitIntersectContext(&context.context);
  context.context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  context.seed = seed_;
  context.scan = ctx.scan;
  context.columns = static_cast<std::uint32_t>(intrinsics_.columns);
  ChunkTracer tracer{tables,
                     wide_kernel_ ? avx2::fill_packet : sse::fill_packet,
                     wide_kernel_ ? avx2::shade_packet : sse::shade_packet,
                     caster_.scene(),
                     &context,
                     ctx,
                     config_.noise || config_.dropouts,
                     begin,
                     end,
                     intrinsics_.columns,
                     out,
                     {},
                     {},
                     {},
                     nullptr,
                     {},
                     {},
                     {},
                     {}};
  tracer.reset_packets();

  // the beam footprint's tables and the room for one row's sub-ray hits
  FootprintTables footprint{};
  if (const int S = intrinsics_.footprint_sub_rays; S > 0) {
    footprint = {S,
                 sub_ray_direction_.data(),
                 sub_ray_offset_.data(),
                 sub_ray_weight_.data(),
                 object_reflectivity_.data(),
                 intrinsics_.min_separation,
                 intrinsics_.dual_returns,
                 &intrinsics_,
                 gamma_of(intrinsics_),
                 100.0 * intrinsics_.range_10pct * intrinsics_.range_10pct / 10.0};
    tracer.footprint = &footprint;
    const auto hits = static_cast<size_t>(S * kChunkColumns);
    tracer.sub_t.resize(hits);
    tracer.sub_ng.resize(3 * hits);
    tracer.sub_geom.resize(hits);
    tracer.sub_prim.resize(hits);
  }

  // row by row: traced, then shaded; the pixel words drawn anew at each block of kRowsPerBlock rows
  for (int i = 0; i < intrinsics_.rows(); ++i) {
    if (i % kRowsPerBlock == 0) tracer.drawn.fill(false);
    const double beam[3] = {beam_direction_[0][static_cast<size_t>(i)], beam_direction_[1][static_cast<size_t>(i)],
                            beam_direction_[2][static_cast<size_t>(i)]};
    for (size_t k = 0; k < 3; ++k) ctx.beam_direction[k] = static_cast<float>(beam[k]);
    if (tracer.footprint) {
      tracer.trace_footprint_row(i);
      tracer.shade_footprint_row(i, beam);
      continue;
    }
    tracer.trace_row(i, beam);
    tracer.shade_row(i);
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
  // second returns only with a footprint's dual returns; every pixel written below
  out.points2.resize(intrinsics_.dual_returns && intrinsics_.footprint_sub_rays > 0 ? out.points.size() : 0);
  out.truth2.resize(out.points2.size());
  out.T_world_sensor.resize(static_cast<size_t>(W));

  // column poses, on this thread (pose_fn need not be thread-safe): each column's own time, or the scan stamp
  ColumnFrames frames;
  for (auto& v : frames.rotation) v.resize(static_cast<size_t>(W + kPacket));
  for (auto& v : frames.origin) v.resize(static_cast<size_t>(W + kPacket));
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
  // the padding repeats the last column
  for (auto& v : frames.rotation) std::fill(v.begin() + W, v.end(), v[static_cast<size_t>(W - 1)]);
  for (auto& v : frames.origin) std::fill(v.begin() + W, v.end(), v[static_cast<size_t>(W - 1)]);

  // columns in fixed chunks of kChunkColumns (a multiple of the packet width, so every packet holds the same
  // columns for any thread count), handed out one at a time to whichever thread is free: the cost of a column
  // varies several-fold around the scene (sky against a stand of trees), so fixed shares would leave threads
  // idle. Each pixel depends only on its own column and row, so the order does not matter.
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
