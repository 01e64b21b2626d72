// A run's metrics.json (run_metrics.hpp): written and read over the blocks' fields(), in this one place.
#include "kf/io/run_metrics.hpp"

#include <fstream>
#include <sstream>

#include "kf/io/output.hpp"

namespace kf::io {
namespace fs = std::filesystem;

nlohmann::json to_json(const StrategyMetrics& metrics) {
  StrategyMetrics copy = metrics;  // the visitor takes fields by reference
  return JsonWriter::write_struct(copy);
}

nlohmann::json to_json(const RunMetrics& metrics) {
  RunMetrics copy = metrics;
  return JsonWriter::write_struct(copy);
}

namespace {

// what the formats after kfsim-run-3 added to a strategy's metrics; older files are read with them null
constexpr const char* kAddedKeys[] = {"degenerate_stretches", "corridor",  // kfsim-run-4
                                      "descriptor_overlap",                // kfsim-run-5
                                      "map_check"};                        // kfsim-run-6

nlohmann::json with_added_keys(nlohmann::json strategy) {
  if (strategy.is_object())
    for (const char* key : kAddedKeys)
      if (!strategy.contains(key)) strategy[key] = nullptr;
  return strategy;
}

// a kfsim-run-3, -4 or -5 document as kfsim-run-6 (anything else unchanged: the reader names what is wrong)
nlohmann::json upgraded(const nlohmann::json& j) {
  if (!j.is_object()) return j;
  const std::string format = j.value("format", "");
  if (format != "kfsim-run-3" && format != "kfsim-run-4" && format != "kfsim-run-5") return j;
  nlohmann::json out = j;
  out["format"] = kRunMetricsFormat;
  if (out.contains("strategies") && out["strategies"].is_array())
    for (nlohmann::json& s : out["strategies"])
      if (s.is_object() && s.contains("metrics")) s["metrics"] = with_added_keys(s["metrics"]);
  return out;
}

}  // namespace

StrategyMetrics strategy_metrics_from_json(const nlohmann::json& j, const std::string& source) {
  StrategyMetrics metrics;
  JsonReader::read_struct(with_added_keys(j), source, "", metrics);
  return metrics;
}

nlohmann::json upgraded_run_metrics(const nlohmann::json& j) { return upgraded(j); }

RunMetrics run_metrics_from_json(const nlohmann::json& j, const std::string& source) {
  RunMetrics metrics;
  JsonReader::read_struct(upgraded(j), source, "", metrics);
  return metrics;
}

std::string metrics_text(const nlohmann::json& j) { return j.dump(2) + "\n"; }

void write_metrics(const fs::path& file, const StrategyMetrics& metrics) {
  write_file(file, metrics_text(to_json(metrics)));
}

void write_metrics(const fs::path& file, const RunMetrics& metrics) {
  write_file(file, metrics_text(to_json(metrics)));
}

nlohmann::json read_metrics_document(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec))
    throw ConfigError(file.string() + ": missing (a kfsim run's metrics; is this a finished kfsim run folder?)");
  std::ifstream in(file, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  if (!in && !in.eof()) throw ConfigError(file.string() + ": cannot read");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.str());
  } catch (const nlohmann::json::exception& e) {
    throw ConfigError(file.string() + ": not valid JSON (" + e.what() + ")");
  }
  if (!j.is_object()) throw ConfigError(file.string() + ": expected a JSON object");
  return j;
}

RunMetrics read_run_metrics(const fs::path& file) {
  return run_metrics_from_json(read_metrics_document(file), file.string());
}

StrategyMetrics read_strategy_metrics(const fs::path& file) {
  return strategy_metrics_from_json(read_metrics_document(file), file.string());
}

}  // namespace kf::io
