#include "kf/reports/comparison.hpp"

#include <cstdio>
#include <vector>

namespace kf::reports {
namespace {

// one comparison row, from a strategy's metrics; "n/a" for a figure without data
std::string table_cell(const nlohmann::json& value, const char* format, double scale = 1.0) {
  if (value.is_null()) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, value.get<double>() * scale);
  return buf;
}

struct Column {
  const char* title;
  const char* pointer;  // JSON pointer into a strategy's metrics
  const char* format;
  double scale;
};

const std::vector<Column>& comparison_columns() {
  static const std::vector<Column> columns = {
      {"keyframes", "/keyframes/count", "%.0f", 1.0},
      {"keyframe MB", "/keyframes/bytes", "%.2f", 1e-6},
      {"ATE 4-DoF [m]", "/ate/position_yaw_aligned/rmse_m", "%.3f", 1.0},
      {"ATE SE(3) [m]", "/ate/se3_aligned/rmse_m", "%.3f", 1.0},
      {"tilt rms [deg]", "/ate/position_yaw_aligned/tilt_rmse_deg", "%.2f", 1.0},
      {"RPE 10-50 m [%]", "/rpe/short/translation_percent", "%.2f", 1.0},
      {"keyframes/submap", "/submap_keyframes/mean", "%.2f", 1.0},
      {"lambda_min [1/m^2]", "/lambda_min_tt_per_correspondence/mean", "%.1f", 1.0},
      {"ms/scan", "/time_ms/total/mean", "%.1f", 1.0},
      {"ms/scan p95", "/time_ms/total/p95", "%.1f", 1.0},
      {"submap ms", "/time_ms/submap/mean", "%.2f", 1.0},
      {"align ms", "/time_ms/alignment/mean", "%.1f", 1.0},
      {"not ok", "/scans_not_ok", "%.0f", 1.0},
      {"degenerate", "/degenerate/scans", "%.0f", 1.0},
  };
  return columns;
}

}  // namespace

std::string comparison_table(const nlohmann::json& strategies) {
  // appended piece by piece (GCC 12 warns falsely about chains of operator+ on strings)
  std::string md = "| strategy | keyframe policy | submap policy |", rule = "|---|---|---|";
  for (const Column& c : comparison_columns()) {
    md.append(" ").append(c.title).append(" |");
    rule.append("---|");
  }
  md.append("\n").append(rule).append("\n");
  for (const auto& s : strategies) {
    const nlohmann::json& m = s["metrics"];
    md.append("| ").append(s["name"].get<std::string>());
    md.append(" | ").append(m["keyframes"]["policy"].get<std::string>());
    md.append(" | ").append(m["submap"]["policy"].get<std::string>()).append(" |");
    for (const Column& c : comparison_columns()) {
      const nlohmann::json::json_pointer ptr(c.pointer);
      md.append(" ").append(m.contains(ptr) ? table_cell(m[ptr], c.format, c.scale) : "n/a").append(" |");
    }
    md.append("\n");
  }
  return md;
}

}  // namespace kf::reports
