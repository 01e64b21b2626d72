#include "kf/core/descriptor.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace kf {

namespace {

// squared L2 shares of the blocks A (side view), B (azimuthal harmonics), C (elevation profile)
constexpr double kShareA = 0.45;
constexpr double kShareB = 0.45;
constexpr double kShareC = 0.10;

// linear ("soft") binning of a coordinate u given in bin units with centres at 0.5, 1.5, ..: the lower bin, and
// the weight of the upper one; coordinates beyond the first or last centre go wholly to that bin
struct SoftBin {
  int lo = 0;
  double f = 0.0;  // weight of bin lo + 1
};
inline SoftBin soft_bin(double u, int bins) {
  const double c = u - 0.5;
  if (!(c > 0.0)) return {0, 0.0};
  if (c >= bins - 1) return {bins - 2, 1.0};
  const int lo = static_cast<int>(c);
  return {lo, c - lo};
}

}  // namespace

float descriptor_distance(std::span<const float> a, std::span<const float> b) {
  if (a.size() != b.size())
    throw std::invalid_argument("descriptor_distance: lengths differ (" + std::to_string(a.size()) + " vs " +
                                std::to_string(b.size()) + ")");
  double sum = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = static_cast<double>(a[i]) - static_cast<double>(b[i]);
    sum += d * d;
  }
  return static_cast<float>(std::sqrt(sum));
}

PolarHistogramDescriptor::PolarHistogramDescriptor(const DescriptorConfig& config) : config_(config) {
  if (!(config_.min_range_m > 0.0 && config_.min_range_m < config_.max_range_m))
    throw std::invalid_argument("descriptor.min_range / max_range: need 0 < min_range < max_range, got " +
                                std::to_string(config_.min_range_m) + " / " + std::to_string(config_.max_range_m));
  if (!(config_.z_min_m < config_.z_max_m))
    throw std::invalid_argument("descriptor.z_min / z_max: need z_min < z_max, got " + std::to_string(config_.z_min_m) +
                                " / " + std::to_string(config_.z_max_m));
}

std::vector<float> PolarHistogramDescriptor::compute(std::span<const Vec3d> points_sensor) const {
  constexpr int R = kRings, H = kHeightBands, K = kHarmonics, E = kElevationBands;
  std::array<double, R * H> side{};          // A: weight per (ring, height band)
  std::array<double, R * K> re{}, im{};      // B: sum of w e^{i k theta} per (ring, harmonic)
  std::array<double, E> elevation{};         // C: count per elevation band
  double total_w = 0.0;
  double count = 0.0;

  const double r_min = config_.min_range_m, r_max = config_.max_range_m;
  const double ring_scale = R / std::log(r_max / r_min);
  const double height_scale = H / (config_.z_max_m - config_.z_min_m);
  const double inv_r_max = 1.0 / r_max;

  for (const Vec3d& p : points_sensor) {
    const double x = p.x(), y = p.y(), z = p.z();
    // skip no-returns and invalid points
    if (!(std::isfinite(x) && std::isfinite(y) && std::isfinite(z))) continue;
    if (x == 0.0 && y == 0.0 && z == 0.0) continue;
    const double r = std::sqrt(x * x + y * y);

    // A: soft 2-D histogram over (log ring, height band), weighted by the clamped horizontal range
    const double rc = std::clamp(r, r_min, r_max);
    const double w = rc * inv_r_max;
    const SoftBin ring = soft_bin(std::log(rc / r_min) * ring_scale, R);
    const SoftBin band = soft_bin((z - config_.z_min_m) * height_scale, H);
    const double w0 = w * (1.0 - ring.f), w1 = w * ring.f;
    double* row0 = side.data() + ring.lo * H + band.lo;
    double* row1 = row0 + H;
    row0[0] += w0 * (1.0 - band.f);
    row0[1] += w0 * band.f;
    row1[0] += w1 * (1.0 - band.f);
    row1[1] += w1 * band.f;
    total_w += w;

    // B: azimuthal harmonics e^{i k theta} by repeated complex multiplication (points on the z axis have none)
    if (r > 1e-9) {
      const double c1 = x / r, s1 = y / r;
      double c = c1, s = s1;
      double* re0 = re.data() + ring.lo * K;
      double* im0 = im.data() + ring.lo * K;
      for (int k = 0; k < K; ++k) {
        re0[k] += w0 * c;
        im0[k] += w0 * s;
        re0[k + K] += w1 * c;
        im0[k + K] += w1 * s;
        const double cn = c * c1 - s * s1;
        s = s * c1 + c * s1;
        c = cn;
      }
    }

    // C: soft histogram over tan(elevation) = z / r in [-1, 1] (vertical points clamp into the end bands)
    const double t = r > 1e-9 ? std::clamp(z / r, -1.0, 1.0) : (z > 0 ? 1.0 : -1.0);
    const SoftBin e = soft_bin((t + 1.0) * (0.5 * E), E);
    elevation[e.lo] += 1.0 - e.f;
    elevation[e.lo + 1] += e.f;
    count += 1.0;
  }

  std::vector<float> out(kDimension, 0.0f);
  // an empty scan is the fixed unit vector e_255
  if (count == 0.0) {
    out[kOffsetEmpty] = 1.0f;
    return out;
  }

  // normalise by total weight, square-root (Hellinger), scale each block to its share of the unit norm
  std::array<double, kDimension> d{};
  const double inv_w = 1.0 / total_w;
  for (int i = 0; i < R * H; ++i) d[kOffsetA + i] = std::sqrt(side[i] * inv_w);
  double norm_b = 0.0;
  for (int i = 0; i < R * K; ++i) {
    d[kOffsetB + i] = std::sqrt(std::hypot(re[i], im[i]) * inv_w);
    norm_b += d[kOffsetB + i] * d[kOffsetB + i];
  }
  for (int i = 0; i < E; ++i) d[kOffsetC + i] = std::sqrt(elevation[i] / count);
  // block A and C have unit norm after the square root (their squares sum to 1); B is scaled to unit norm
  const double scale_b = norm_b > 0.0 ? 1.0 / std::sqrt(norm_b) : 0.0;
  double norm = 0.0;
  for (int i = 0; i < kDimension; ++i) {
    const double share = i < kOffsetB ? kShareA : i < kOffsetC ? kShareB * scale_b * scale_b : kShareC;
    d[i] *= std::sqrt(share);
    norm += d[i] * d[i];
  }
  // exact unit norm (B may be all zero when every point lies on the z axis)
  const double inv_norm = 1.0 / std::sqrt(norm);
  for (int i = 0; i < kDimension; ++i) out[i] = static_cast<float>(d[i] * inv_norm);
  return out;
}

const std::vector<std::string>& descriptor_names() {
  static const std::vector<std::string> names = {"polar_histogram"};
  return names;
}

std::unique_ptr<ScanDescriptor> make_descriptor(const DescriptorConfig& config) {
  if (config.type == "polar_histogram") return std::make_unique<PolarHistogramDescriptor>(config);
  std::string allowed;
  for (const std::string& n : descriptor_names()) allowed += (allowed.empty() ? "\"" : ", \"") + n + "\"";
  throw std::invalid_argument("descriptor.type: '" + config.type + "' is not one of " + allowed);
}

}  // namespace kf
