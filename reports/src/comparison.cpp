#include "kf/reports/comparison.hpp"

#include <cstdio>
#include <functional>
#include <optional>
#include <vector>

namespace kf::reports {
namespace {

using io::StrategyMetrics;
using Figure = std::function<std::optional<double>(const StrategyMetrics&)>;

// one comparison cell; "n/a" for a figure without data
std::string table_cell(const std::optional<double>& value, const char* format, double scale) {
  if (!value) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, *value * scale);
  return buf;
}

struct Column {
  const char* title;
  Figure figure;  // the figure of a strategy's metrics
  const char* format;
  double scale;
};

// the mean of a timing column, or none when it was not timed
Figure time_mean(const char* part, bool p95 = false) {
  return [part, p95](const StrategyMetrics& m) -> std::optional<double> {
    const io::TimeSummary* t = m.time(part);
    if (t == nullptr) return std::nullopt;
    return p95 ? t->p95 : t->mean;
  };
}

// an ATE figure of the position + yaw or SE(3) alignment, none without ground truth
Figure ate(double io::AteMetrics::*field, bool se3 = false) {
  return [field, se3](const StrategyMetrics& m) -> std::optional<double> {
    if (!m.ate) return std::nullopt;
    return (se3 ? m.ate->se3_aligned : m.ate->position_yaw_aligned).*field;
  };
}

const std::vector<Column>& comparison_columns() {
  static const std::vector<Column> columns = {
      {"keyframes", [](const StrategyMetrics& m) { return std::optional<double>(m.keyframes.count); }, "%.0f", 1.0},
      {"keyframe MB", [](const StrategyMetrics& m) { return std::optional<double>(m.keyframes.bytes); }, "%.2f", 1e-6},
      {"map MB", [](const StrategyMetrics& m) { return std::optional<double>(m.odometry_map_bytes); }, "%.2f", 1e-6},
      {"ATE 4-DoF [m]", ate(&io::AteMetrics::rmse_m), "%.3f", 1.0},
      {"ATE SE(3) [m]", ate(&io::AteMetrics::rmse_m, true), "%.3f", 1.0},
      {"tilt rms [deg]", ate(&io::AteMetrics::tilt_rmse_deg), "%.2f", 1.0},
      {"RPE 10-50 m [%]",
       [](const StrategyMetrics& m) { return m.rpe ? m.rpe->short_segments.translation_percent : std::nullopt; },
       "%.2f", 1.0},
      {"keyframes/submap", [](const StrategyMetrics& m) { return m.submap_keyframes.mean; }, "%.2f", 1.0},
      {"lambda_min [1/m^2]", [](const StrategyMetrics& m) { return m.lambda_min_tt_per_correspondence.mean; }, "%.1f",
       1.0},
      {"ms/scan", time_mean("total"), "%.1f", 1.0},
      {"ms/scan p95", time_mean("total", true), "%.1f", 1.0},
      {"submap ms", time_mean("submap"), "%.2f", 1.0},
      {"align ms", time_mean("alignment"), "%.1f", 1.0},
      {"not ok", [](const StrategyMetrics& m) { return std::optional<double>(m.scans_not_ok); }, "%.0f", 1.0},
      {"degenerate", [](const StrategyMetrics& m) { return std::optional<double>(m.degenerate.scans); }, "%.0f", 1.0},
  };
  return columns;
}

}  // namespace

std::string comparison_table(const std::vector<io::NamedStrategyMetrics>& strategies) {
  // appended piece by piece (GCC 12 warns falsely about chains of operator+ on strings)
  std::string md = "| strategy | keyframe policy | submap policy |", rule = "|---|---|---|";
  for (const Column& c : comparison_columns()) {
    md.append(" ").append(c.title).append(" |");
    rule.append("---|");
  }
  md.append("\n").append(rule).append("\n");
  for (const auto& s : strategies) {
    md.append("| ").append(s.name);
    md.append(" | ").append(s.metrics.keyframes.policy);
    md.append(" | ").append(s.metrics.submap.policy).append(" |");
    for (const Column& c : comparison_columns())
      md.append(" ").append(table_cell(c.figure(s.metrics), c.format, c.scale)).append(" |");
    md.append("\n");
  }
  return md;
}

}  // namespace kf::reports
