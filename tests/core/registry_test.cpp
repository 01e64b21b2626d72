// The name tables (registry.hpp): the template itself, and adding a keyframe policy from outside the library
// through the public table alone (issue 21: a policy is its class plus its entry, nothing else to edit).
#include "kf/core/registry.hpp"

#include "kf/core/odometry.hpp"
#include "synthetic_clouds.hpp"

#include <gtest/gtest.h>

#include <functional>
#include <initializer_list>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace kf {
namespace {

using IntTable = Registry<int(int)>;

IntTable small_table() {
  return IntTable("thing", {{"double", "twice", "", [](int x) { return 2 * x; }},
                            {"negate", "minus", "things: {sign}", [](int x) { return -x; }}});
}

// what() of the std::invalid_argument @p f throws
template <class F> std::string invalid_argument_of(F f) try {
  f();
  return "no exception";
} catch (const std::invalid_argument& e) {
  return e.what();
}

TEST(Registry, FindsBuildsAndListsInTableOrder) {
  const IntTable table = small_table();
  EXPECT_EQ(table.names(), (std::vector<std::string>{"double", "negate"}));
  EXPECT_EQ(table.at("double").make(4), 8);
  EXPECT_EQ(table.at("negate").make(4), -4);
  EXPECT_EQ(table.find("triple"), nullptr);
  EXPECT_EQ(table.entries()[1].options, "things: {sign}");
  EXPECT_EQ(table.allowed(), "\"double\", \"negate\"");
}

TEST(Registry, UnknownNameIsAnErrorNamingTheKeyAndTheNames) {
  const IntTable table = small_table();
  EXPECT_EQ(invalid_argument_of([&] { table.at("triple"); }), "thing: 'triple' is not one of \"double\", \"negate\"");
  EXPECT_EQ(invalid_argument_of([&] { table.at("triple", "config.thing"); }),
            "config.thing: 'triple' is not one of \"double\", \"negate\"");
}

TEST(Registry, AddAppendsAndRefusesDuplicatesAndEmptyEntries) {
  IntTable table = small_table();
  table.add({"square", "x^2", "", [](int x) { return x * x; }});
  EXPECT_EQ(table.names().back(), "square");
  EXPECT_EQ(table.at("square").make(3), 9);
  EXPECT_NE(invalid_argument_of([&] { table.add({"double", "again", "", [](int x) { return x; }}); })
                .find("'double' is already in the table"),
            std::string::npos);
  EXPECT_NE(invalid_argument_of([&] { table.add({"", "no name", "", [](int x) { return x; }}); }).find("needs a name"),
            std::string::npos);
  EXPECT_NE(invalid_argument_of([&] { table.add({"none", "no factory", "", nullptr}); }).find("needs a name"),
            std::string::npos);
  EXPECT_EQ(table.names().size(), 3u);
}

TEST(Registry, OptionsOfListsTheFieldsOfAConfigStruct) {
  EXPECT_EQ(options_of<DescriptorKeyframeConfig>("descriptor_keyframes"), "descriptor_keyframes: {alpha, beta, degeneracy_rule, novelty, overlap_voxel, overlap_radius, max_gap, local_radius}");
  EXPECT_EQ(options_of<FixedDistanceKeyframeConfig>("fixed_keyframes"), "fixed_keyframes: {distance}");
}

// ---------------------------------------------------------------------------------------------------------------
// a keyframe policy added from outside: its class and its entry, nothing else

class EveryScanPolicy final : public KeyframePolicy {
 public:
  static constexpr const char* kName = "every_scan";
  KeyframeDecision decide(const Iso3d&, const ScanStats&, const std::vector<KeyframeInfo>& keyframes) override {
    return {true, keyframes.empty() ? "first" : "every_scan"};
  }
  const char* name() const override { return kName; }
};

void register_every_scan() {
  if (keyframe_policies().find(EveryScanPolicy::kName)) return;
  keyframe_policies().add({EveryScanPolicy::kName, "every aligned scan is a keyframe (test only)", "",
                           [](const KeyframePolicyConfigs&) { return std::make_unique<EveryScanPolicy>(); }});
}

// choice lists of a config struct, by key
struct ChoiceLister {
  std::map<std::string, std::vector<std::string>> choices;
  template <class T> void num(const char*, T&, double, double, const char*) {}
  void flag(const char*, bool&) {}
  void text(const char*, std::string&) {}
  template <class Choices = std::initializer_list<const char*>>
  void choice(const char* key, std::string&, const Choices& c) {
    for (const auto& name : c) choices[key].push_back(name);
  }
  template <class Choices, class Apply> void preset(const char* key, std::string& v, const Choices& c, Apply&&) {
    choice(key, v, c);
  }
  void vec3(const char*, Vec3d&, const char*) {}
  template <class S> void sub(const char*, S&) {}
};

// a sensor creeping through the room along x, 5 cm a scan, without IMU; returns the odometry after kScans scans
constexpr int kScans = 6;
std::unique_ptr<Odometry> creep_through_room(const std::string& keyframe_policy) {
  OdometryConfig config;
  config.keyframe_policy = keyframe_policy;
  config.use_imu = false;  // constant velocity: no IMU, no calibration window
  config.imu_calibration_s = 0.0;
  config.preprocess = PreprocessConfig{};  // no vehicle body to crop
  config.preprocess.voxel_size_m = 0.3;
  auto odometry = std::make_unique<Odometry>(config);
  const std::vector<Vec3d> room = test::room_points(3, 0.2);
  for (int k = 0; k < kScans; ++k) {
    const Iso3d T_world_sensor = test::make_pose(0.0, 0.0, 0.0, Vec3d(0.05 * k, 0.0, 0.0));
    OdometryScan scan;
    scan.stamp = k * 100'000'000;
    scan.points_sensor = test::transformed(room, T_world_sensor.inverse());
    odometry->register_scan(scan, {});
  }
  return odometry;
}

TEST(KeyframePolicyRegistry, APolicyAddedThroughTheTableRunsInTheOdometry) {
  register_every_scan();
  // the configuration accepts it (its choice list is the table's)
  OdometryConfig config;
  ChoiceLister lister;
  config.fields(lister);
  EXPECT_EQ(lister.choices["keyframe_policy"].back(), "every_scan");

  // the odometry builds it by name, and every aligned scan becomes a keyframe
  const std::unique_ptr<Odometry> odometry = creep_through_room("every_scan");
  EXPECT_STREQ(odometry->keyframe_policy().name(), "every_scan");
  ASSERT_EQ(odometry->records().size(), static_cast<std::size_t>(kScans));
  for (const ScanRecord& r : odometry->records()) {
    EXPECT_EQ(r.status, ScanStatus::kOk) << r.message;
    EXPECT_TRUE(r.keyframe_added);
    EXPECT_EQ(r.keyframe_reason, r.index == 0 ? "first" : "every_scan");
  }
  EXPECT_EQ(odometry->keyframes().size(), static_cast<std::size_t>(kScans));
  // a built-in policy on the same drive keeps only the first (25 cm in all, below the 5 m default)
  EXPECT_EQ(creep_through_room("fixed")->keyframes().size(), 1u);
}

}  // namespace
}  // namespace kf
