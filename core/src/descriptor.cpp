#include "kf/core/descriptor.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <cmath>
#include <limits>
#include <stdexcept>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace kf {

namespace {

// squared L2 shares of the blocks A (side view), B (azimuthal harmonics), C (elevation profile)
constexpr double kShareA = 0.60;
constexpr double kShareB = 0.30;
constexpr double kShareC = 0.10;

// linear ("soft") binning of a coordinate u given in bin units with centres at 0.5, 1.5, ..: the lower bin, and
// the weight of the upper one; coordinates beyond the first or last centre go wholly to that bin (branch-free)
inline void soft_bin(double u, int bins, int& lo, double& f) {
  const double c = std::clamp(u - 0.5, 0.0, static_cast<double>(bins - 1));
  lo = std::min(static_cast<int>(c), bins - 2);
  f = c - lo;
}

// log2(x) for a finite x > 0 (normal), within 2.2e-5: the exponent plus a polynomial in the mantissa m = 1 + t,
// t in [0, 1), exact at powers of two (so it is continuous and monotone); no libm call, the same bits everywhere
inline double fast_log2(double x) {
  const auto bits = std::bit_cast<std::uint64_t>(x);
  const int exponent = static_cast<int>((bits >> 52) & 0x7ff) - 1023;
  const double t = std::bit_cast<double>((bits & 0x000fffffffffffffULL) | 0x3ff0000000000000ULL) - 1.0;
  // least-squares fit of log2(1 + t) - t on t (1 - t) (a + b t + c t^2 + d t^3) over [0, 1]
  const double poly = 0.4417403028810778 + t * (-0.26602987708469306 + t * (0.14631433851976433 +
                                                                           t * -0.044004689773761055));
  return exponent + t + t * (1.0 - t) * poly;
}


// the binning constants of a config
struct Binning {
  double r_min, r_max, log2_r_min, ring_scale, z_min, height_scale;
  double w_per_m, w_const;  // a point's A/B weight: clamp(r) * w_per_m + w_const
  explicit Binning(const DescriptorConfig& c)
      : r_min(c.min_range_m),
        r_max(c.max_range_m),
        log2_r_min(fast_log2(c.min_range_m)),
        ring_scale(PolarHistogramDescriptor::kRings / (fast_log2(c.max_range_m) - log2_r_min)),
        z_min(c.z_min_m),
        height_scale(PolarHistogramDescriptor::kHeightBands / (c.z_max_m - c.z_min_m)),
        w_per_m(c.weight == "unit" ? 0.0 : 1.0 / c.max_range_m),
        w_const(c.weight == "unit" ? 1.0 : 0.0) {}
};

// every point's bins and weights, for one chunk of points
struct Chunk {
  static constexpr int kSize = 256;
  int ring[kSize], band[kSize], elev[kSize];
  double ring_f[kSize], band_f[kSize], elev_f[kSize], w[kSize], valid[kSize], c1[kSize], s1[kSize];
};

// the first pass for point @p p into slot @p i (the reference; the SSE2 pass below does the same operations)
[[maybe_unused]] inline void first_pass(const Vec3d& p, const Binning& b, int i, Chunk& chunk) {
  constexpr int R = PolarHistogramDescriptor::kRings, H = PolarHistogramDescriptor::kHeightBands,
                E = PolarHistogramDescriptor::kElevationBands;
  const double x = p.x(), y = p.y(), z = p.z();
  // no-returns and invalid points get weight 0 (their coordinates are replaced by a harmless one)
  const bool ok = std::isfinite(x) && std::isfinite(y) && std::isfinite(z) && (x != 0.0 || y != 0.0 || z != 0.0);
  const double xs = ok ? x : 1.0, ys = ok ? y : 0.0, zs = ok ? z : 0.0;
  const double r = std::sqrt(xs * xs + ys * ys);
  const double inv_r = 1.0 / std::max(r, 1e-12);  // a point on the z axis: no azimuth, elevation +-90 deg
  const double rc = std::clamp(r, b.r_min, b.r_max);
  chunk.valid[i] = ok ? 1.0 : 0.0;
  chunk.w[i] = ok ? rc * b.w_per_m + b.w_const : 0.0;
  soft_bin((fast_log2(rc) - b.log2_r_min) * b.ring_scale, R, chunk.ring[i], chunk.ring_f[i]);
  soft_bin((zs - b.z_min) * b.height_scale, H, chunk.band[i], chunk.band_f[i]);
  soft_bin((std::clamp(zs * inv_r, -1.0, 1.0) + 1.0) * (0.5 * E), E, chunk.elev[i], chunk.elev_f[i]);
  chunk.c1[i] = xs * inv_r;
  chunk.s1[i] = ys * inv_r;
}

#if defined(__SSE2__)
// first_pass for two points at once (slots i and i + 1; i + 1 may be a scratch slot past the chunk's points).
// Each lane performs first_pass's IEEE operations in the same order, so the results are the same bits:
// std::clamp(v, lo, hi) is min(hi, max(lo, v)) and std::max(v, c) is max(c, v) with SSE2's operand rules
// (max_pd(a, b) = a > b ? a : b), truncation is cvttpd2dq, and fast_log2 reads the same exponent and mantissa bits.
inline __m128d clamp_pd(__m128d v, double lo, double hi) {
  return _mm_min_pd(_mm_set1_pd(hi), _mm_max_pd(_mm_set1_pd(lo), v));
}
inline __m128d select_pd(__m128d mask, __m128d a, __m128d b) {
  return _mm_or_pd(_mm_and_pd(mask, a), _mm_andnot_pd(mask, b));
}
// soft_bin for two coordinates
inline void soft_bin_pd(__m128d u, int bins, int* lo, double* f) {
  const __m128d c = clamp_pd(_mm_sub_pd(u, _mm_set1_pd(0.5)), 0.0, static_cast<double>(bins - 1));
  const __m128d lo_d = _mm_min_pd(_mm_set1_pd(static_cast<double>(bins - 2)), _mm_cvtepi32_pd(_mm_cvttpd_epi32(c)));
  _mm_storel_epi64(reinterpret_cast<__m128i*>(lo), _mm_cvttpd_epi32(lo_d));
  _mm_storeu_pd(f, _mm_sub_pd(c, lo_d));
}
// fast_log2 for two values
inline __m128d fast_log2_pd(__m128d x) {
  const __m128i bits = _mm_castpd_si128(x);
  // the biased exponents (x > 0: bits 52..62) as two int32, then as doubles
  const __m128i biased = _mm_shuffle_epi32(_mm_srli_epi64(bits, 52), _MM_SHUFFLE(3, 1, 2, 0));
  const __m128d exponent = _mm_cvtepi32_pd(_mm_sub_epi32(biased, _mm_set1_epi32(1023)));
  const __m128i mantissa_bits = _mm_or_si128(_mm_and_si128(bits, _mm_set1_epi64x(0x000fffffffffffffLL)),
                                             _mm_set1_epi64x(0x3ff0000000000000LL));
  const __m128d one = _mm_set1_pd(1.0);
  const __m128d t = _mm_sub_pd(_mm_castsi128_pd(mantissa_bits), one);
  __m128d poly = _mm_mul_pd(t, _mm_set1_pd(-0.044004689773761055));
  poly = _mm_mul_pd(t, _mm_add_pd(_mm_set1_pd(0.14631433851976433), poly));
  poly = _mm_mul_pd(t, _mm_add_pd(_mm_set1_pd(-0.26602987708469306), poly));
  poly = _mm_add_pd(_mm_set1_pd(0.4417403028810778), poly);
  return _mm_add_pd(_mm_add_pd(exponent, t), _mm_mul_pd(_mm_mul_pd(t, _mm_sub_pd(one, t)), poly));
}
inline void first_pass_sse2(const Vec3d& p0, const Vec3d& p1, const Binning& b, int i, Chunk& chunk) {
  constexpr int R = PolarHistogramDescriptor::kRings, H = PolarHistogramDescriptor::kHeightBands,
                E = PolarHistogramDescriptor::kElevationBands;
  const __m128d x = _mm_set_pd(p1.x(), p0.x()), y = _mm_set_pd(p1.y(), p0.y()), z = _mm_set_pd(p1.z(), p0.z());
  // finite: |v| <= max double (false for inf and NaN); then not all zero
  const __m128d abs_mask = _mm_castsi128_pd(_mm_set1_epi64x(0x7fffffffffffffffLL));
  const __m128d max_finite = _mm_set1_pd(std::numeric_limits<double>::max());
  const __m128d finite = _mm_and_pd(_mm_and_pd(_mm_cmple_pd(_mm_and_pd(x, abs_mask), max_finite),
                                               _mm_cmple_pd(_mm_and_pd(y, abs_mask), max_finite)),
                                    _mm_cmple_pd(_mm_and_pd(z, abs_mask), max_finite));
  const __m128d zero = _mm_setzero_pd(), one = _mm_set1_pd(1.0);
  const __m128d nonzero = _mm_or_pd(_mm_or_pd(_mm_cmpneq_pd(x, zero), _mm_cmpneq_pd(y, zero)), _mm_cmpneq_pd(z, zero));
  const __m128d ok = _mm_and_pd(finite, nonzero);
  const __m128d xs = select_pd(ok, x, one), ys = _mm_and_pd(ok, y), zs = _mm_and_pd(ok, z);
  const __m128d r = _mm_sqrt_pd(_mm_add_pd(_mm_mul_pd(xs, xs), _mm_mul_pd(ys, ys)));
  const __m128d inv_r = _mm_div_pd(one, _mm_max_pd(_mm_set1_pd(1e-12), r));
  const __m128d rc = clamp_pd(r, b.r_min, b.r_max);
  _mm_storeu_pd(chunk.valid + i, _mm_and_pd(ok, one));
  _mm_storeu_pd(chunk.w + i,
                _mm_and_pd(ok, _mm_add_pd(_mm_mul_pd(rc, _mm_set1_pd(b.w_per_m)), _mm_set1_pd(b.w_const))));
  soft_bin_pd(_mm_mul_pd(_mm_sub_pd(fast_log2_pd(rc), _mm_set1_pd(b.log2_r_min)), _mm_set1_pd(b.ring_scale)), R,
              chunk.ring + i, chunk.ring_f + i);
  soft_bin_pd(_mm_mul_pd(_mm_sub_pd(zs, _mm_set1_pd(b.z_min)), _mm_set1_pd(b.height_scale)), H, chunk.band + i,
              chunk.band_f + i);
  soft_bin_pd(_mm_mul_pd(_mm_add_pd(clamp_pd(_mm_mul_pd(zs, inv_r), -1.0, 1.0), one), _mm_set1_pd(0.5 * E)), E,
              chunk.elev + i, chunk.elev_f + i);
  _mm_storeu_pd(chunk.c1 + i, _mm_mul_pd(xs, inv_r));
  _mm_storeu_pd(chunk.s1 + i, _mm_mul_pd(ys, inv_r));
}
#endif

using Phd = PolarHistogramDescriptor;
using SideSums = std::array<double, Phd::kRings * Phd::kHeightBands>;
using HarmonicSums = std::array<double, Phd::kRings * Phd::kHarmonics * 2>;
using ElevationSums = std::array<double, Phd::kElevationBands>;

/// The descriptor from a scan's sums (A: weight per (ring, height band), B: sum of w e^{i k theta} per (ring,
/// harmonic), re and im interleaved, C: count per elevation band; the total weight and the point count): each
/// block normalised and weighed by its share, then one L2 normalisation.
std::vector<float> descriptor_of(const SideSums& side, const HarmonicSums& harmonics, const ElevationSums& elevation,
                                 double total_w, double count) {
  constexpr int R = Phd::kRings, H = Phd::kHeightBands, K = Phd::kHarmonics, E = Phd::kElevationBands;
  constexpr int kDimension = Phd::kDimension, kOffsetA = Phd::kOffsetA, kOffsetB = Phd::kOffsetB,
                kOffsetC = Phd::kOffsetC, kOffsetEmpty = Phd::kOffsetEmpty;
  std::vector<float> out(kDimension, 0.0f);
  // an empty scan is the fixed unit vector e_255
  if (count == 0.0) {
    out[kOffsetEmpty] = 1.0f;
    return out;
  }

  // A, C: normalise by total weight, square-root (Hellinger; each block's squares then sum to 1), share
  std::array<double, kDimension> d{};
  const double inv_w = 1.0 / total_w;
  for (int i = 0; i < R * H; ++i) d[kOffsetA + i] = std::sqrt(kShareA * side[i] * inv_w);
  for (int i = 0; i < E; ++i) d[kOffsetC + i] = std::sqrt(kShareC * elevation[i] / count);
  // B: per ring the anisotropy |c_k| / W_ring in [0, 1], weighted by sqrt(W_ring / W) and sqrt(share / K), so its
  // squares sum to at most the share (reached only where every ring is maximally anisotropic)
  const double scale_b = std::sqrt(kShareB / K);
  for (int ring = 0; ring < R; ++ring) {
    double w_ring = 0.0;
    for (int b = 0; b < H; ++b) w_ring += side[ring * H + b];
    if (!(w_ring > 0.0)) continue;
    const double scale = scale_b / std::sqrt(w_ring * total_w);
    for (int k = 0; k < K; ++k) {
      const int i = ring * K + k;
      d[kOffsetB + i] = scale * std::hypot(harmonics[2 * i], harmonics[2 * i + 1]);
    }
  }
  // one L2 normalisation over all blocks
  double norm = 0.0;
  for (double v : d) norm += v * v;
  const double inv_norm = 1.0 / std::sqrt(norm);
  for (int i = 0; i < kDimension; ++i) out[i] = static_cast<float>(d[i] * inv_norm);
  return out;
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
  constexpr int H = kHeightBands, K = kHarmonics;
  SideSums side{};            // A: weight per (ring, height band)
  HarmonicSums harmonics{};   // B: sum of w e^{i k theta} per (ring, harmonic): re, im interleaved
  ElevationSums elevation{};  // C: count per elevation band
  double total_w = 0.0;
  double count = 0.0;

  const Binning bins(config_);

  // points go in chunks: a branch-free pass computes every point's bins and weights, a second pass adds them to
  // the histograms; no heap allocation
  Chunk chunk;
  const std::size_t n = points_sensor.size();
  for (std::size_t start = 0; start < n; start += Chunk::kSize) {
    const int m = static_cast<int>(std::min<std::size_t>(Chunk::kSize, n - start));
    const Vec3d* pts = points_sensor.data() + start;
#if defined(__SSE2__)
    // two points per step: every lane does the scalar pass's operations in its order (bit-identical)
    for (int i = 0; i < m; i += 2) first_pass_sse2(pts[i], pts[std::min(i + 1, m - 1)], bins, i, chunk);
#else
    for (int i = 0; i < m; ++i) first_pass(pts[i], bins, i, chunk);
#endif
    for (int i = 0; i < m; ++i) {
      // A: soft 2-D histogram over (log ring, height band), weighted by the clamped horizontal range
      const double w = chunk.w[i];
      const double w0 = w * (1.0 - chunk.ring_f[i]), w1 = w * chunk.ring_f[i];
      double* row0 = side.data() + chunk.ring[i] * H + chunk.band[i];
      double* row1 = row0 + H;
      row0[0] += w0 * (1.0 - chunk.band_f[i]);
      row0[1] += w0 * chunk.band_f[i];
      row1[0] += w1 * (1.0 - chunk.band_f[i]);
      row1[1] += w1 * chunk.band_f[i];
      total_w += w;

      // B: e^{i k theta}, k = 1..K, by repeated complex multiplication, added to both rings
      const double c1 = chunk.c1[i], s1 = chunk.s1[i];
      double power[2 * K];
      power[0] = c1;
      power[1] = s1;
      for (int k = 1; k < K; ++k) {
        power[2 * k] = power[2 * k - 2] * c1 - power[2 * k - 1] * s1;
        power[2 * k + 1] = power[2 * k - 2] * s1 + power[2 * k - 1] * c1;
      }
      double* h0 = harmonics.data() + chunk.ring[i] * 2 * K;
      double* h1 = h0 + 2 * K;
      for (int j = 0; j < 2 * K; ++j) {
        h0[j] += w0 * power[j];
        h1[j] += w1 * power[j];
      }

      // C: soft histogram over tan(elevation) = z / r in [-1, 1] (steeper points clamp into the end bands)
      const double v = chunk.valid[i];
      elevation[chunk.elev[i]] += v * (1.0 - chunk.elev_f[i]);
      elevation[chunk.elev[i] + 1] += v * chunk.elev_f[i];
      count += v;
    }
  }

  return descriptor_of(side, harmonics, elevation, total_w, count);
}

}  // namespace kf
