#include "kf/sim/scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <type_traits>

#include "kf/io/yaml_document.hpp"

namespace kf::sim {
namespace {

/// Reads one YAML mapping into a struct through its fields(); remembers which keys it consumed.
class YamlReader {
 public:
  YamlReader(const YAML::Node& node, std::string source, std::string prefix)
      : node_(node), source_(std::move(source)), prefix_(std::move(prefix)) {}

  template <class T>
  void num(const char* key, T& value, double lo, double hi, const char* unit) {
    const YAML::Node n = take(key);
    if (!n) return;
    const std::string text = scalar(key, n, "a number");
    // parse strictly: the whole scalar must be a number; integers are range-checked as parsed (64-bit), before
    // they are narrowed to the field's type
    bool ok = false;
    try {
      std::size_t used = 0;
      if constexpr (std::is_unsigned_v<T>) {
        ok = !text.empty() && text[0] != '-';
        if (ok) {
          const unsigned long long v = std::stoull(text, &used, 10);
          ok = used == text.size() && static_cast<long double>(v) >= lo && static_cast<long double>(v) <= hi;
          if (ok) value = static_cast<T>(v);
        }
      } else if constexpr (std::is_integral_v<T>) {
        const long long v = std::stoll(text, &used, 10);
        ok = used == text.size() && static_cast<long double>(v) >= lo && static_cast<long double>(v) <= hi;
        if (ok) value = static_cast<T>(v);
      } else {
        const double parsed = std::stod(text, &used);
        ok = used == text.size() && std::isfinite(parsed) && parsed >= lo && parsed <= hi;
        if (ok) value = static_cast<T>(parsed);
      }
    } catch (const std::exception&) {
      ok = false;
    }
    if (!ok)
      fail(n, key, text, std::string(std::is_integral_v<T> ? "an integer" : "a number") + range_text(lo, hi, unit));
  }

  void flag(const char* key, bool& value) {
    const YAML::Node n = take(key);
    if (!n) return;
    const std::string text = scalar(key, n, "true or false");
    if (text == "true") value = true;
    else if (text == "false") value = false;
    else fail(n, key, text, "true or false");
  }

  void text(const char* key, std::string& value) {
    const YAML::Node n = take(key);
    if (n) value = utf8(key, n, scalar(key, n, "a string"));
  }

  template <class Choices = std::initializer_list<const char*>> void choice(const char* key, std::string& value, const Choices& choices) {
    const YAML::Node n = take(key);
    if (!n) return;
    const std::string text = utf8(key, n, scalar(key, n, "a string"));
    std::string expected = "one of";
    for (const auto& c : choices) {
      if (text == c) {
        value = text;
        return;
      }
      expected += std::string(" ") + c;
    }
    fail(n, key, text, expected);
  }

  void vec3(const char* key, Vec3d& value, const char* unit) {
    const YAML::Node n = take(key);
    if (!n) return;
    const std::string want = std::string("a list of 3 numbers [") + unit + "]";
    if (!n.IsSequence() || n.size() != 3) fail(n, key, YAML::Dump(n), want);
    for (int i = 0; i < 3; ++i) {
      const YAML::Node& e = n[static_cast<std::size_t>(i)];
      try {
        value[i] = e.as<double>();
      } catch (const YAML::Exception&) {
        fail(e, key, YAML::Dump(e), want);
      }
      if (!std::isfinite(value[i])) fail(e, key, YAML::Dump(e), want);
    }
  }

  void points2(const char* key, std::vector<Vec2d>& value, const char* unit) {
    const YAML::Node n = take(key);
    if (!n) return;
    const std::string want = std::string("a list of [x, y] pairs [") + unit + "]";
    if (!n.IsSequence()) fail(n, key, YAML::Dump(n), want);
    value.clear();
    for (std::size_t i = 0; i < n.size(); ++i) {
      const YAML::Node& e = n[i];
      const std::string item = std::string(key) + "[" + std::to_string(i) + "]";
      if (!e.IsSequence() || e.size() != 2) fail(e, item.c_str(), YAML::Dump(e), want);
      Vec2d p;
      for (std::size_t k = 0; k < 2; ++k) {
        try {
          p[static_cast<int>(k)] = e[k].as<double>();
        } catch (const YAML::Exception&) {
          fail(e, item.c_str(), YAML::Dump(e), want);
        }
      }
      if (!p.allFinite()) fail(e, item.c_str(), YAML::Dump(e), want);
      value.push_back(p);
    }
  }

  template <class S>
  void sub(const char* key, S& value) {
    const YAML::Node n = take(key);
    if (!n || n.IsNull()) return;
    if (!n.IsMap()) fail(n, key, YAML::Dump(n), "a mapping of keys");
    read_struct(n, source_, path(key), value);
  }

  /// A list of mappings, each read into a copy of @p prototype (so an item gives only what differs).
  template <class S>
  void list(const char* key, std::vector<S>& value, const S& prototype) {
    const YAML::Node n = take(key);
    if (!n || n.IsNull()) return;
    if (!n.IsSequence()) fail(n, key, YAML::Dump(n), "a list of mappings");
    value.clear();
    for (std::size_t i = 0; i < n.size(); ++i) {
      const std::string item = std::string(key) + "[" + std::to_string(i) + "]";
      if (!n[i].IsMap()) fail(n[i], item.c_str(), YAML::Dump(n[i]), "a mapping of keys");
      S element = prototype;
      read_struct(n[i], source_, path(item.c_str()), element);
      value.push_back(std::move(element));
    }
  }

  /// Fails on the first key that no field consumed.
  void finish() const {
    for (const auto& kv : node_) {
      const std::string key = kv.first.as<std::string>();
      if (!seen_.count(key)) {
        std::string known;
        for (const auto& k : order_) known += (known.empty() ? "" : ", ") + k;
        throw ConfigError(where(kv.first) + "unknown key '" + path(key.c_str()) + "' (known keys here: " + known +
                          ")");
      }
    }
  }

  template <class S>
  static void read_struct(const YAML::Node& node, const std::string& source, const std::string& prefix, S& value) {
    YamlReader reader(node, source, prefix);
    reader.refuse_duplicates();
    value.fields(reader);
    reader.finish();
  }

 private:
  /// A key given twice is an error naming it and both lines (yaml-cpp would silently keep the first).
  void refuse_duplicates() const {
    std::map<std::string, YAML::Mark> first;
    for (const auto& kv : node_) {
      const std::string key = kv.first.Scalar();
      const auto [it, fresh] = first.emplace(key, kv.first.Mark());
      if (!fresh)
        throw ConfigError(where(kv.first) + "duplicate key '" + path(key.c_str()) + "' (lines " +
                          std::to_string(it->second.line + 1) + " and " + std::to_string(kv.first.Mark().line + 1) +
                          ")");
    }
  }
  /// The string if it is valid UTF-8; otherwise an error naming the key (nlohmann-json's strict dump checks it).
  std::string utf8(const char* key, const YAML::Node& n, const std::string& text) const {
    try {
      (void)nlohmann::json(text).dump();
    } catch (const nlohmann::json::type_error&) {
      throw ConfigError(where(n) + path(key) + ": not valid UTF-8 text");
    }
    return text;
  }
  YAML::Node take(const char* key) {
    seen_.insert(key);
    order_.emplace_back(key);
    return node_[key];
  }
  std::string scalar(const char* key, const YAML::Node& n, const char* want) const {
    if (!n.IsScalar()) fail(n, key, YAML::Dump(n), want);
    return n.Scalar();
  }
  std::string path(const char* key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  std::string where(const YAML::Node& n) const {
    // appended piece by piece (GCC 12 warns falsely about chains of operator+ on strings)
    const YAML::Mark m = n.Mark();
    std::string text = source_;
    if (m.line >= 0) text.append(":").append(std::to_string(m.line + 1)).append(":").append(std::to_string(m.column + 1));
    return text.append(": ");
  }
  static std::string range_text(double lo, double hi, const char* unit) {
    std::ostringstream s;
    s << " in [" << lo << ", " << hi << "]" << (unit && *unit ? std::string(" ") + unit : "");
    return s.str();
  }
  [[noreturn]] void fail(const YAML::Node& n, const char* key, const std::string& value,
                         const std::string& expected) const {
    throw ConfigError(where(n) + path(key) + ": got '" + value + "', expected " + expected);
  }

  const YAML::Node node_;
  std::string source_, prefix_;
  std::set<std::string> seen_;
  std::vector<std::string> order_;
};

/// Writes a struct's fields into JSON.
class JsonWriter {
 public:
  explicit JsonWriter(nlohmann::json& out) : out_(out) {}
  template <class T>
  void num(const char* key, T& value, double, double, const char*) { out_[key] = value; }
  void flag(const char* key, bool& value) { out_[key] = value; }
  void text(const char* key, std::string& value) { out_[key] = value; }
  template <class Choices = std::initializer_list<const char*>> void choice(const char* key, std::string& value, const Choices&) { out_[key] = value; }
  void vec3(const char* key, Vec3d& value, const char*) { out_[key] = {value.x(), value.y(), value.z()}; }
  void points2(const char* key, std::vector<Vec2d>& value, const char*) {
    out_[key] = nlohmann::json::array();
    for (const Vec2d& p : value) out_[key].push_back({p.x(), p.y()});
  }
  template <class S>
  void sub(const char* key, S& value) {
    nlohmann::json child = nlohmann::json::object();
    JsonWriter w(child);
    value.fields(w);
    out_[key] = std::move(child);
  }
  template <class S>
  void list(const char* key, std::vector<S>& value, const S&) {
    out_[key] = nlohmann::json::array();
    for (S& element : value) {
      nlohmann::json child = nlohmann::json::object();
      JsonWriter w(child);
      element.fields(w);
      out_[key].push_back(std::move(child));
    }
  }

 private:
  nlohmann::json& out_;
};

constexpr double kMaxRouteLeg = 1e5;  // [m]
constexpr std::uintmax_t kMaxScenarioBytes = 1 << 20;

/// Checks that involve more than one field; names the file and the keys.
void validate(const Scenario& s, const std::string& source) {
  try {
    make_intrinsics(s.lidar);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(source + ": " + e.what());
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
  YamlReader::read_struct(root, source, "", scenario);
  validate(scenario, source);
  return scenario;
}

Scenario default_comparison_scenario() {
  return parse_scenario(R"(name: default_comparison
duration: 40
scene: {type: campus}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
strategies:
  - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {keyframe_policy: descriptor, submap_policy: submodular}}
  - {name: fixed5_dlio, odometry: {keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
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
  nlohmann::json out = nlohmann::json::object();
  Scenario copy = scenario;
  JsonWriter w(out);
  copy.fields(w);
  return out;
}

}  // namespace kf::sim
