// The descriptor on analytic clouds: unit norm, determinism, yaw invariance by construction, small distance for a
// slightly moved copy and a resampled scan, large distance for another scene, the documented empty-scan vector,
// and the name table's errors.
#include "kf/core/descriptor.hpp"
#include "kf/core/learned_descriptor.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "synthetic_clouds.hpp"

using namespace kf;
using kf::test::corridor_points;
using kf::test::make_pose;
using kf::test::room_points;
using kf::test::transformed;

namespace {

double norm_of(const std::vector<float>& d) {
  double s = 0.0;
  for (float v : d) s += static_cast<double>(v) * v;
  return std::sqrt(s);
}

float max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  float m = 0.0f;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

// the room as seen from a sensor at @p position (room frame): points in that sensor's frame
std::vector<Vec3d> room_from(const Vec3d& position, std::uint64_t seed = 1, double spacing = 0.15) {
  return transformed(room_points(seed, spacing), make_pose(0, 0, 0, -position));
}

// collects the options of a config's "type" choice
struct ChoiceLister {
  std::vector<std::string> options;
  template <class Choices = std::initializer_list<const char*>> void choice(const char* key, std::string&, const Choices& choices) {
    if (std::string(key) == "type")
      for (const auto& c : choices) options.emplace_back(c);
  }
  template <class T> void num(const char*, T&, double, double, const char*) {}
  void text(const char*, std::string&) {}
};

// The descriptor exactly as first written: one scalar pass per point (no chunks, no SIMD), the same operations in
// the same order, for the bit-equality test below. compute() must reproduce it to the last bit (keyframe decisions
// depend on the values).
double reference_log2(double x) {
  const auto bits = std::bit_cast<std::uint64_t>(x);
  const int exponent = static_cast<int>((bits >> 52) & 0x7ff) - 1023;
  const double t = std::bit_cast<double>((bits & 0x000fffffffffffffULL) | 0x3ff0000000000000ULL) - 1.0;
  const double poly = 0.4417403028810778 + t * (-0.26602987708469306 + t * (0.14631433851976433 +
                                                                           t * -0.044004689773761055));
  return exponent + t + t * (1.0 - t) * poly;
}
void reference_bin(double u, int bins, int& lo, double& f) {
  const double c = std::clamp(u - 0.5, 0.0, static_cast<double>(bins - 1));
  lo = std::min(static_cast<int>(c), bins - 2);
  f = c - lo;
}
std::vector<float> reference_descriptor(const std::vector<Vec3d>& points, const DescriptorConfig& config) {
  using D = PolarHistogramDescriptor;
  constexpr int R = D::kRings, H = D::kHeightBands, K = D::kHarmonics, E = D::kElevationBands;
  std::array<double, R * H> side{};
  std::array<double, R * K * 2> harmonics{};
  std::array<double, E> elevation{};
  double total_w = 0.0, count = 0.0;
  const double r_min = config.min_range_m, r_max = config.max_range_m;
  const double log2_r_min = reference_log2(r_min);
  const double ring_scale = R / (reference_log2(r_max) - log2_r_min);
  const double height_scale = H / (config.z_max_m - config.z_min_m);
  for (const Vec3d& p : points) {
    const double x = p.x(), y = p.y(), z = p.z();
    const bool ok = std::isfinite(x) && std::isfinite(y) && std::isfinite(z) && (x != 0.0 || y != 0.0 || z != 0.0);
    const double xs = ok ? x : 1.0, ys = ok ? y : 0.0, zs = ok ? z : 0.0;
    const double r = std::sqrt(xs * xs + ys * ys);
    const double inv_r = 1.0 / std::max(r, 1e-12);
    const double rc = std::clamp(r, r_min, r_max);
    const double w_point = config.weight == "unit" ? 1.0 : rc * (1.0 / r_max);
    const double valid = ok ? 1.0 : 0.0, w = ok ? w_point : 0.0;
    int ring = 0, band = 0, elev = 0;
    double ring_f = 0.0, band_f = 0.0, elev_f = 0.0;
    reference_bin((reference_log2(rc) - log2_r_min) * ring_scale, R, ring, ring_f);
    reference_bin((zs - config.z_min_m) * height_scale, H, band, band_f);
    reference_bin((std::clamp(zs * inv_r, -1.0, 1.0) + 1.0) * (0.5 * E), E, elev, elev_f);
    const double w0 = w * (1.0 - ring_f), w1 = w * ring_f;
    side[ring * H + band] += w0 * (1.0 - band_f);
    side[ring * H + band + 1] += w0 * band_f;
    side[(ring + 1) * H + band] += w1 * (1.0 - band_f);
    side[(ring + 1) * H + band + 1] += w1 * band_f;
    total_w += w;
    const double c1 = xs * inv_r, s1 = ys * inv_r;
    double power[2 * K];
    power[0] = c1;
    power[1] = s1;
    for (int k = 1; k < K; ++k) {
      power[2 * k] = power[2 * k - 2] * c1 - power[2 * k - 1] * s1;
      power[2 * k + 1] = power[2 * k - 2] * s1 + power[2 * k - 1] * c1;
    }
    for (int j = 0; j < 2 * K; ++j) {
      harmonics[ring * 2 * K + j] += w0 * power[j];
      harmonics[(ring + 1) * 2 * K + j] += w1 * power[j];
    }
    elevation[elev] += valid * (1.0 - elev_f);
    elevation[elev + 1] += valid * elev_f;
    count += valid;
  }
  std::vector<float> out(D::kDimension, 0.0f);
  if (count == 0.0) {
    out[D::kOffsetEmpty] = 1.0f;
    return out;
  }
  std::array<double, D::kDimension> d{};
  const double inv_w = 1.0 / total_w;
  for (int i = 0; i < R * H; ++i) d[D::kOffsetA + i] = std::sqrt(0.60 * side[i] * inv_w);
  for (int i = 0; i < E; ++i) d[D::kOffsetC + i] = std::sqrt(0.10 * elevation[i] / count);
  const double scale_b = std::sqrt(0.30 / K);
  for (int ring = 0; ring < R; ++ring) {
    double w_ring = 0.0;
    for (int b = 0; b < H; ++b) w_ring += side[ring * H + b];
    if (!(w_ring > 0.0)) continue;
    const double scale = scale_b / std::sqrt(w_ring * total_w);
    for (int k = 0; k < K; ++k) {
      const int i = ring * K + k;
      d[D::kOffsetB + i] = scale * std::hypot(harmonics[2 * i], harmonics[2 * i + 1]);
    }
  }
  double norm = 0.0;
  for (double v : d) norm += v * v;
  const double inv_norm = 1.0 / std::sqrt(norm);
  for (int i = 0; i < D::kDimension; ++i) out[i] = static_cast<float>(d[i] * inv_norm);
  return out;
}

}  // namespace

// compute() (chunked, two points per SIMD step) gives the reference's bits for every entry: realistic rooms,
// invalid and degenerate points (NaN, inf, no return, on the z axis, inside min_range, beyond max_range and the
// height bands, huge and tiny coordinates, -0), point counts that leave every remainder of the chunks and lanes,
// and a non-default config
TEST(Descriptor, ComputeIsBitIdenticalToTheOnePassReference) {
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Vec3d> odd = {{nan, 1, 2}, {1, nan, 2}, {1, 2, nan}, {1, inf, 2}, {1, 2, -inf}, {0, 0, 0}, {-0.0, 0.0, -0.0}, {0, 0, 3},
                            {0, 0, -2}, {0.2, 0.1, 0.0}, {120, -50, 1}, {3, 4, 40}, {3, 4, -40}, {1e200, 1e200, 1},
                            {1e-300, 0, 1e-300}, {-1e-200, 1e-200, 5}, {5, -0.0, 0.5}, {-7, 2, 1e300}};
  std::uint64_t state = 7;
  auto uniform = [&state] {  // splitmix64 in [-1, 1)
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * 0x1.0p-52 - 1.0;
  };
  std::vector<Vec3d> random;
  for (int i = 0; i < 5000; ++i) random.emplace_back(90 * uniform(), 90 * uniform(), 8 * uniform());
  DescriptorConfig other;
  other.min_range_m = 0.5;
  other.max_range_m = 40.0;
  other.z_min_m = -2.0;
  other.z_max_m = 3.0;
  other.weight = "range";
  DescriptorConfig range_weights;
  range_weights.weight = "range";
  int cases = 0;
  for (const DescriptorConfig& config : {DescriptorConfig{}, other, range_weights}) {
    const PolarHistogramDescriptor desc(config);
    auto check = [&](const std::vector<Vec3d>& points, const char* what) {
      const std::vector<float> got = desc.compute(points), want = reference_descriptor(points, config);
      ASSERT_EQ(got.size(), want.size());
      EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(float)), 0)
          << what << ", " << points.size() << " points, max difference " << max_abs_diff(got, want);
      ++cases;
    };
    check(room_from(Vec3d(1.0, 2.0, 0.5)), "room");
    check(odd, "odd points");
    for (std::size_t n : {1, 2, 3, 63, 64, 65, 255, 256, 257, 511, 513, 5000}) {
      std::vector<Vec3d> mixed(random.begin(), random.begin() + static_cast<std::ptrdiff_t>(n));
      for (std::size_t k = 0; k < odd.size(); ++k) mixed[(k * 37) % n] = odd[k];
      check(mixed, "random with odd points");
    }
  }
  EXPECT_EQ(cases, 42);
}

// The point weight in A: two rings at their centres (log-spaced, so no point splits between rings) with equal point
// counts hold equal mass with unit weights, and mass in the ratio of their ranges with range weights
TEST(Descriptor, UnitWeightsCountPointsRangeWeightsScaleThemByRange) {
  using D = PolarHistogramDescriptor;
  DescriptorConfig range_weights;
  range_weights.weight = "range";
  DescriptorConfig unit = range_weights;
  unit.weight = "unit";
  const double log2_span = std::log2(range_weights.max_range_m / range_weights.min_range_m);
  auto ring_centre = [&](int j) { return range_weights.min_range_m * std::exp2((j + 0.5) * log2_span / D::kRings); };
  const int near = 3, far = 11;
  const double z = 0.5;  // the centre of height band 3 (bands of 1 m from -3 m)
  std::vector<Vec3d> cloud;
  for (int ring : {near, far})
    for (int k = 0; k < 360; ++k) {
      const double a = k * M_PI / 180.0;
      cloud.emplace_back(ring_centre(ring) * std::cos(a), ring_centre(ring) * std::sin(a), z);
    }
  auto ring_mass = [](const std::vector<float>& d, int ring) {
    double s = 0.0;
    for (int b = 0; b < D::kHeightBands; ++b) s += static_cast<double>(d[D::kOffsetA + ring * D::kHeightBands + b]) *
                                                   d[D::kOffsetA + ring * D::kHeightBands + b];
    return s;
  };
  const std::vector<float> du = make_descriptor(unit)->compute(cloud);
  const std::vector<float> dr = make_descriptor(range_weights)->compute(cloud);
  EXPECT_NEAR(ring_mass(du, far) / ring_mass(du, near), 1.0, 1e-3);
  EXPECT_NEAR(ring_mass(dr, far) / ring_mass(dr, near), ring_centre(far) / ring_centre(near), 1e-3 * 8);
  EXPECT_NEAR(norm_of(du), 1.0, 1e-6);
}

TEST(Descriptor, UnitNormAndDimension) {
  const auto phi = make_descriptor();
  EXPECT_EQ(phi->dimension(), 256);
  for (const auto& cloud : {room_points(1), corridor_points(1, true), std::vector<Vec3d>{Vec3d(3, 4, 0)},
                            std::vector<Vec3d>{Vec3d(0, 0, 5)}}) {
    const std::vector<float> d = phi->compute(cloud);
    ASSERT_EQ(d.size(), 256u);
    EXPECT_NEAR(norm_of(d), 1.0, 1e-6);
    for (float v : d) EXPECT_GE(v, 0.0f);
    EXPECT_EQ(d[PolarHistogramDescriptor::kOffsetEmpty], 0.0f);  // the empty flag is off for a real scan
  }
}

TEST(Descriptor, IdenticalScansAreAtDistanceZeroAndResultsAreDeterministic) {
  const std::vector<Vec3d> room = room_points(1);
  const std::vector<float> a = make_descriptor()->compute(room);
  const std::vector<float> b = make_descriptor()->compute(room_points(1));  // fresh object, fresh cloud
  EXPECT_EQ(a, b);  // bit for bit
  EXPECT_EQ(descriptor_distance(a, b), 0.0f);
}

TEST(Descriptor, YawAboutTheSensorZAxisChangesItByLessThan1e4) {
  const auto phi = make_descriptor();
  const std::vector<Vec3d> scan = room_from(Vec3d(1.3, -0.7, 0.2));
  const std::vector<float> d0 = phi->compute(scan);
  // angles that are and are not multiples of 6 deg (a 60-sector bin) or of any other bin width
  for (double yaw : {0.37, 1.0, 6.0, 17.3, 33.3, 90.0, 179.9, -123.4, 271.05}) {
    SCOPED_TRACE(yaw);
    const std::vector<float> d = phi->compute(transformed(scan, make_pose(0, 0, yaw, Vec3d::Zero())));
    EXPECT_LT(descriptor_distance(d0, d), 1e-4f);
    EXPECT_LT(max_abs_diff(d0, d), 1e-4f);
  }
  // a tilt is not a yaw: it must change the descriptor (the test can fail)
  const std::vector<float> tilted = phi->compute(transformed(scan, make_pose(20, 0, 0, Vec3d::Zero())));
  EXPECT_GT(descriptor_distance(d0, tilted), 1e-2f);
}

TEST(Descriptor, MovedCopyAndResampledScanStayCloseAnotherSceneIsFar) {
  const auto phi = make_descriptor();
  const std::vector<float> here = phi->compute(room_from(Vec3d::Zero()));
  const float moved_02 = descriptor_distance(here, phi->compute(room_from(Vec3d(0.2, 0.0, 0.0))));
  const float moved_1 = descriptor_distance(here, phi->compute(room_from(Vec3d(1.0, 0.5, 0.0))));
  const float moved_3 = descriptor_distance(here, phi->compute(room_from(Vec3d(3.0, 1.5, 0.0))));
  // another sampling of the same room, at half the density (a quarter of the points)
  const float resampled = descriptor_distance(here, phi->compute(room_from(Vec3d::Zero(), 7, 0.3)));
  const float corridor = descriptor_distance(here, phi->compute(corridor_points(1, true)));
  std::printf("distance: moved 0.2 m %.4f, 1.1 m %.4f, 3.4 m %.4f, resampled %.4f, corridor %.4f\n", moved_02,
              moved_1, moved_3, resampled, corridor);
  EXPECT_LT(moved_02, moved_1);
  EXPECT_LT(moved_1, moved_3);
  EXPECT_LT(moved_02, 0.1f * corridor);
  EXPECT_LT(resampled, 0.1f * corridor);
  EXPECT_LT(moved_3, corridor);
  EXPECT_GT(corridor, 0.3f);
}

TEST(Descriptor, InvalidPointsAreSkipped) {
  const auto phi = make_descriptor();
  std::vector<Vec3d> scan = room_points(1);
  const std::vector<float> clean = phi->compute(scan);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  scan.insert(scan.begin() + 10, Vec3d::Zero());
  scan.insert(scan.begin() + 100, Vec3d(nan, 1, 1));
  scan.push_back(Vec3d(1, inf, 1));
  scan.push_back(Vec3d::Zero());
  EXPECT_EQ(phi->compute(scan), clean);
}

TEST(Descriptor, EmptyScanIsTheFixedUnitVectorSqrt2FromEveryScan) {
  const auto phi = make_descriptor();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<float> real = phi->compute(room_points(1));
  for (const auto& cloud : {std::vector<Vec3d>{}, std::vector<Vec3d>(100, Vec3d::Zero()),
                            std::vector<Vec3d>{Vec3d(nan, 0, 0), Vec3d::Zero()}}) {
    const std::vector<float> d = phi->compute(cloud);
    std::vector<float> e255(256, 0.0f);
    e255[255] = 1.0f;
    EXPECT_EQ(d, e255);
    EXPECT_NEAR(descriptor_distance(d, real), std::sqrt(2.0), 1e-6);
  }
}

TEST(Descriptor, DistanceIsEuclidean) {
  const std::vector<float> a = {1, 0, 0}, b = {0, 1, 0}, c = {0.6f, 0.8f, 0};
  EXPECT_FLOAT_EQ(descriptor_distance(a, b), std::sqrt(2.0f));
  EXPECT_FLOAT_EQ(descriptor_distance(a, c), std::sqrt(0.16f + 0.64f));
  EXPECT_THROW(descriptor_distance(a, std::vector<float>{1, 0}), std::invalid_argument);
}

TEST(DescriptorTable, NamesBuildAndUnknownNamesAreErrorsNamingTheKey) {
  ASSERT_FALSE(descriptor_names().empty());
  EXPECT_EQ(descriptor_names().front(), DescriptorConfig{}.type);  // the first name is the default
  for (const std::string& name : descriptor_names()) {
    DescriptorConfig config;
    config.type = name;
    if (name == "learned" && !learned_descriptor_available()) {
      EXPECT_THROW(make_descriptor(config), std::invalid_argument);  // "built without libtorch"
      continue;
    }
    EXPECT_EQ(make_descriptor(config)->name(), name);
  }
  // the config's choice list and the table agree
  ChoiceLister lister;
  DescriptorConfig config;
  config.fields(lister);
  EXPECT_EQ(lister.options, descriptor_names());

  config.type = "scan_context";
  try {
    make_descriptor(config);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("descriptor.type"), std::string::npos) << what;
    EXPECT_NE(what.find("scan_context"), std::string::npos) << what;
    for (const std::string& name : descriptor_names()) EXPECT_NE(what.find(name), std::string::npos) << what;
  }
}

TEST(DescriptorTable, BadOptionsAreErrorsNamingTheField) {
  DescriptorConfig config;
  config.min_range_m = 90.0;  // beyond max_range
  EXPECT_THROW(
      {
        try {
          make_descriptor(config);
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("descriptor.min_range"), std::string::npos) << e.what();
          throw;
        }
      },
      std::invalid_argument);
  config = DescriptorConfig{};
  config.z_min_m = 6.0;
  EXPECT_THROW(make_descriptor(config), std::invalid_argument);
}

// ---- the table, every entry swept ----

class DescriptorEntry : public ::testing::TestWithParam<std::string> {};

TEST_P(DescriptorEntry, BuildsItsNameAndComputesUnitDescriptorsThatTellScenesApart) {
  const DescriptorRegistry::Entry& entry = descriptors().at(GetParam());
  EXPECT_FALSE(entry.doc.empty());
  EXPECT_FALSE(entry.options.empty());
  DescriptorConfig config;
  config.type = GetParam();
  if (GetParam() == LearnedDescriptor::kName && !learned_descriptor_available())
    GTEST_SKIP() << "built without libtorch (DescriptorTable checks the error)";
  const auto phi = make_descriptor(config);
  EXPECT_EQ(phi->name(), GetParam());
  const std::vector<float> room = phi->compute(room_points(1));
  ASSERT_EQ(room.size(), static_cast<std::size_t>(phi->dimension()));
  EXPECT_NEAR(norm_of(room), 1.0, 1e-5);
  // the same room resampled is nearer than a corridor
  const std::vector<float> resampled = phi->compute(room_points(2));
  const std::vector<float> corridor = phi->compute(corridor_points(1, true));
  EXPECT_LT(descriptor_distance(room, resampled), descriptor_distance(room, corridor));
}

INSTANTIATE_TEST_SUITE_P(Table, DescriptorEntry, ::testing::ValuesIn(descriptor_names()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });
