#include "kf/sim/scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <type_traits>

#include "kf/io/config_io.hpp"
#include "kf/io/yaml_document.hpp"

namespace kf::sim {
namespace {

constexpr double kMaxRouteLeg = 1e5;  // [m]
constexpr std::uintmax_t kMaxScenarioBytes = 1 << 20;

/// Checks that involve more than one field; names the file and the keys.
void validate(const Scenario& s, const std::string& source) {
  try {
    make_intrinsics(s.lidar);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(source + ": " + e.what());
  }
  // the hallway's own cross-field limits (its bend)
  if (s.scene.type == "hallway") {
    try {
      scenes::check_hallway(s.scene.hallway);
    } catch (const std::invalid_argument& e) {
      throw ConfigError(source + ": " + e.what());
    }
  }
  // a custom route's legs are split into 2 m pieces later: a leg longer than any terrain must not get there
  const auto& route = s.scene.route;
  for (std::size_t i = 0; i + 1 < route.size(); ++i)
    if (!((route[i + 1] - route[i]).stableNorm() <= kMaxRouteLeg)) {
      std::ostringstream msg;
      msg << source << ": scene.route[" << i << "] to scene.route[" << i + 1 << "]: a leg of "
          << (route[i + 1] - route[i]).stableNorm() << " m, expected at most " << kMaxRouteLeg << " m";
      throw ConfigError(msg.str());
    }
  // strategies: unique names that can name a folder, and an odometry each that can be built
  std::set<std::string> names;
  for (std::size_t i = 0; i < s.strategies.size(); ++i) {
    const std::string key = "strategies[" + std::to_string(i) + "]";
    const std::string& name = s.strategies[i].name;
    const bool safe = !name.empty() && name.size() <= 64 && name != "." && name != ".." &&
                      name.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.") ==
                          std::string::npos;
    if (!safe)
      throw ConfigError(source + ": " + key + ".name: got '" + name +
                        "', expected 1-64 characters of letters, digits, '_', '-' or '.'");
    if (!names.insert(name).second) throw ConfigError(source + ": " + key + ".name: '" + name + "' is used twice");
    try {
      Odometry check(s.strategies[i].odometry);
    } catch (const std::invalid_argument& e) {
      throw ConfigError(source + ": " + key + ": " + e.what());
    }
  }
  try {
    Odometry check(s.odometry);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(source + ": " + e.what());
  }
  if (s.vehicle.physics_dt > 0.0 && s.vehicle.physics_dt > 1.0 / s.imu.rate_hz + 1e-12) {
    std::ostringstream msg;
    msg << source << ": vehicle.physics_dt: got '" << s.vehicle.physics_dt << "', expected at most the IMU period "
        << 1.0 / s.imu.rate_hz << " s (imu.rate_hz " << s.imu.rate_hz << ")";
    throw ConfigError(msg.str());
  }
}

}  // namespace

Scenario parse_scenario(const std::string& yaml_text, const std::string& source) {
  YAML::Node root;
  try {
    root = io::load_yaml_document(yaml_text, source);
  } catch (const io::YamlError& e) {
    throw ConfigError(e.what());
  }
  Scenario scenario;
  if (root.IsNull()) return scenario;  // an empty file means all defaults
  if (!root.IsMap()) throw ConfigError(source + ": expected a mapping of keys at the top level");
  io::YamlReader::read_struct(root, source, "", scenario);
  validate(scenario, source);
  return scenario;
}

Scenario default_comparison_scenario() {
  return parse_scenario(R"(name: default_comparison
duration: 40
scene: {type: campus}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular_steady}}
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
)",
                        "<built-in default comparison>");
}

Scenario load_scenario(const std::string& path) {
  // a regular file of bounded size only: a FIFO or device would block or never end
  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::status(path, ec);
  if (ec) throw ConfigError(path + ": cannot open scenario file: " + ec.message());
  if (!std::filesystem::is_regular_file(st)) throw ConfigError(path + ": not a regular file (scenario files are YAML files)");
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) throw ConfigError(path + ": cannot open scenario file: " + ec.message());
  if (size > kMaxScenarioBytes)
    throw ConfigError(path + ": " + std::to_string(size) + " bytes, expected a scenario file of at most " +
                      std::to_string(kMaxScenarioBytes) + " bytes (1 MiB)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open scenario file");
  std::string text(static_cast<std::size_t>(size) + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (in.bad()) throw ConfigError(path + ": read error");
  text.resize(static_cast<std::size_t>(in.gcount()));
  if (text.size() > kMaxScenarioBytes) throw ConfigError(path + ": grew beyond 1 MiB while being read");
  return parse_scenario(text, path);
}

void check_scene(const Scenario& scenario, const scenes::Scene& scene, const std::string& source) {
  // the user's own waypoints on the terrain grid, by the user's index (before any leg is split)
  const auto& hf = scene.terrain;
  const Vec2d lo = hf.origin, hi = hf.origin + Vec2d((hf.nx - 1) * hf.cell, (hf.ny - 1) * hf.cell);
  const auto& route = scenario.scene.route;
  for (std::size_t i = 0; i < route.size(); ++i) {
    const Vec2d& w = route[i];
    if (w.x() >= lo.x() && w.x() <= hi.x() && w.y() >= lo.y() && w.y() <= hi.y()) continue;
    std::ostringstream msg;
    msg << source << ": scene.route[" << i << "] = (" << w.x() << ", " << w.y()
        << ") is outside the terrain grid [" << lo.x() << ", " << hi.x() << "] x [" << lo.y() << ", " << hi.y()
        << "] m";
    throw ConfigError(msg.str());
  }
}

nlohmann::json to_json(const Scenario& scenario) {
  Scenario copy = scenario;
  return io::JsonWriter::write_struct(copy);
}

}  // namespace kf::sim
