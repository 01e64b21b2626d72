// Scenario files: defaults, field-by-field parsing, and errors that name the file, key, value and expectation.
#include "kf/sim/scenario.hpp"

#include <gtest/gtest.h>

#include <filesystem>

using kf::sim::ConfigError;
using kf::sim::parse_scenario;

namespace {

/// The message of the ConfigError that parsing @p yaml throws ("" if none).
std::string error_of(const std::string& yaml) {
  try {
    parse_scenario(yaml, "test.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Scenario, EmptyTextGivesDefaults) {
  const auto s = parse_scenario("", "test.yaml");
  const kf::sim::Scenario d;
  EXPECT_EQ(s.seed, d.seed);
  EXPECT_EQ(s.scene.type, d.scene.type);
  EXPECT_EQ(s.lidar.model, d.lidar.model);
  EXPECT_DOUBLE_EQ(s.duration, d.duration);
}

TEST(Scenario, ReadsNestedFields) {
  const auto s = parse_scenario(R"(
name: corridor
seed: 42
duration: 3.5
scene:
  type: hallway
  hallway: {length: 120, closed_end: true, feature_density: 0.25}
vehicle: {speed: 1.5, sensor_xyz: [0.1, 0.0, 0.9]}
lidar: {model: os0-32, columns: 2048, rate_hz: 10}
imu: {rate_hz: 400, noise: false}
)",
                                "test.yaml");
  EXPECT_EQ(s.name, "corridor");
  EXPECT_EQ(s.seed, 42u);
  EXPECT_DOUBLE_EQ(s.duration, 3.5);
  EXPECT_DOUBLE_EQ(s.scene.hallway.length, 120.0);
  EXPECT_TRUE(s.scene.hallway.closed_end);
  EXPECT_DOUBLE_EQ(s.scene.hallway.feature_density, 0.25);
  EXPECT_DOUBLE_EQ(s.vehicle.speed, 1.5);
  EXPECT_DOUBLE_EQ(s.vehicle.sensor_xyz.z(), 0.9);
  EXPECT_EQ(s.lidar.model, "os0-32");
  EXPECT_EQ(s.lidar.columns, 2048);
  EXPECT_DOUBLE_EQ(s.imu.rate_hz, 400.0);
  EXPECT_FALSE(s.imu.noise);
}

TEST(Scenario, UnknownKeyIsNamedWithItsPath) {
  const std::string e = error_of("scene:\n  hallway:\n    lenght: 20\n");
  EXPECT_NE(e.find("test.yaml:3:"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key 'scene.hallway.lenght'"), std::string::npos) << e;
  EXPECT_NE(e.find("length"), std::string::npos) << e;  // lists the known keys
}

TEST(Scenario, OutOfRangeValueNamesKeyValueAndRange) {
  const std::string e = error_of("scene: {hallway: {width: 0.5}}\n");
  EXPECT_NE(e.find("scene.hallway.width"), std::string::npos) << e;
  EXPECT_NE(e.find("'0.5'"), std::string::npos) << e;
  EXPECT_NE(e.find("[2, 20] m"), std::string::npos) << e;
}

TEST(Scenario, WrongTypesAreErrors) {
  EXPECT_NE(error_of("duration: soon\n").find("duration: got 'soon', expected a number"), std::string::npos);
  EXPECT_NE(error_of("lidar: {columns: 1024.5}\n").find("lidar.columns"), std::string::npos);
  EXPECT_NE(error_of("seed: -3\n").find("seed: got '-3'"), std::string::npos);
  EXPECT_NE(error_of("imu: {noise: maybe}\n").find("expected true or false"), std::string::npos);
  EXPECT_NE(error_of("vehicle: {sensor_xyz: [1, 2]}\n").find("vehicle.sensor_xyz"), std::string::npos);
  EXPECT_NE(error_of("scene: 3\n").find("scene: got '3', expected a mapping"), std::string::npos);
  EXPECT_NE(error_of("duration: .nan\n").find("duration"), std::string::npos);
}

TEST(Scenario, UnknownChoiceListsTheChoices) {
  const std::string e = error_of("lidar: {model: os2-64}\n");
  EXPECT_NE(e.find("lidar.model: got 'os2-64', expected one of os0-32 os1-128"), std::string::npos) << e;
  EXPECT_NE(error_of("scene: {type: moon}\n").find("forest hallway campus"), std::string::npos);
}

TEST(Scenario, MalformedYamlNamesTheFileAndLine) {
  const std::string e = error_of("scene: {type: hallway\nlidar: [\n");
  EXPECT_NE(e.find("test.yaml:"), std::string::npos) << e;
  EXPECT_NE(e.find("malformed YAML"), std::string::npos) << e;
}

TEST(Scenario, MissingFileIsAnError) {
  EXPECT_THROW(kf::sim::load_scenario("/nonexistent/scenario.yaml"), ConfigError);
}

TEST(Scenario, JsonHoldsEveryResolvedField) {
  const auto j = kf::sim::to_json(parse_scenario("seed: 7\nscene: {type: forest}\n"));
  EXPECT_EQ(j["seed"], 7);
  EXPECT_EQ(j["scene"]["type"], "forest");
  EXPECT_TRUE(j["scene"]["forest"].contains("tree_density"));
  EXPECT_TRUE(j["lidar"].contains("motion_distortion"));
}

TEST(Scenario, ShippedExamplesParse) {
  int count = 0;
  for (const auto& e : std::filesystem::directory_iterator(KF_SOURCE_DIR "/scenes/scenarios")) {
    if (e.path().extension() != ".yaml") continue;
    SCOPED_TRACE(e.path().string());
    EXPECT_NO_THROW(kf::sim::load_scenario(e.path().string()));
    ++count;
  }
  EXPECT_GE(count, 4);
}
