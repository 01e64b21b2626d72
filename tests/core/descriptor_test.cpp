// The descriptor on analytic clouds: unit norm, determinism, yaw invariance by construction, small distance for a
// slightly moved copy and a resampled scan, large distance for another scene, the documented empty-scan vector,
// and the name table's errors.
#include "kf/core/descriptor.hpp"
#include "kf/core/learned_descriptor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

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

}  // namespace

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
