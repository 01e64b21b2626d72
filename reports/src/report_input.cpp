// report.md's inputs (report_parts.hpp): the run folder's metrics.json and ground truth, each strategy's
// scans.csv and estimate; and the per-scan figures the text quotes.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "kf/core/metrics.hpp"
#include "kf/reports/map_source.hpp"
#include "report_parts.hpp"

namespace kf::reports::report_parts {
namespace fs = std::filesystem;
namespace {

std::string read_text(const fs::path& file, const std::string& what) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw std::runtime_error(file.string() + ": missing (" + what + ")");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error(file.string() + ": cannot open (" + what + ")");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::size_t begin = 0;
  for (;;) {
    const std::size_t end = line.find(sep, begin);
    out.push_back(line.substr(begin, end == std::string::npos ? std::string::npos : end - begin));
    if (end == std::string::npos) return out;
    begin = end + 1;
  }
}

ScanTable read_scans(const fs::path& file) {
  const std::string text = read_text(file, "per-scan table of a strategy");
  std::istringstream in(text);
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error(file.string() + ": empty (expected a header line)");
  const std::vector<std::string> header = split(line, ',');
  // a column's position; an optional one past the last cell when absent
  const auto find_column = [&](const char* name) {
    return static_cast<std::size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const auto column = [&](const char* name) {
    const std::size_t c = find_column(name);
    if (c == header.size()) throw std::runtime_error(file.string() + ": no column '" + name + "' in the header");
    return c;
  };
  const std::size_t c_stamp = column("stamp_ns"), c_status = column("status"), c_total = column("total_ms"),
                    c_submap = column("submap_keyframes"), c_lambda = column("lambda_min_tt"),
                    c_degenerate = column("degenerate"), c_corr = column("correspondences"),
                    c_keyframe = column("keyframe_added"), c_error = column("position_error_m");
  const std::size_t needed = std::max({c_stamp, c_status, c_total, c_submap, c_lambda, c_degenerate, c_corr,
                                       c_keyframe, c_error}) + 1;
  const std::size_t c_map = find_column("map_bytes");  // optional: runs from before it was recorded lack it
  ScanTable t;
  for (int row = 2; std::getline(in, line); ++row) {
    if (line.empty()) continue;
    const std::vector<std::string> cells = split(line, ',');
    const auto bad = [&](const std::string& why) {
      return std::runtime_error(file.string() + ": line " + std::to_string(row) + ": " + why);
    };
    if (cells.size() < needed) throw bad("expected at least " + std::to_string(needed) + " cells");
    const auto number = [&](std::size_t c) {
      if (cells[c].empty()) return kNaN;
      char* end = nullptr;
      const double v = std::strtod(cells[c].c_str(), &end);
      if (end == cells[c].c_str() || *end != '\0') throw bad("column '" + header[c] + "': not a number: " + cells[c]);
      return v;
    };
    const double stamp = number(c_stamp);
    if (!std::isfinite(stamp)) throw bad("column 'stamp_ns' is empty");
    t.stamp_ns.push_back(static_cast<TimeNs>(std::llround(stamp)));
    t.t_s.push_back(static_cast<double>(t.stamp_ns.back() - t.stamp_ns.front()) * 1e-9);
    t.status.push_back(cells[c_status]);
    t.total_ms.push_back(number(c_total));
    t.submap_keyframes.push_back(number(c_submap));
    t.lambda_min_tt.push_back(number(c_lambda));
    t.position_error_m.push_back(number(c_error));
    t.degenerate.push_back(number(c_degenerate) == 1.0 ? 1 : 0);
    const double correspondences = number(c_corr);
    t.correspondences.push_back(std::isfinite(correspondences) ? static_cast<int>(correspondences) : 0);
    t.keyframe_added.push_back(number(c_keyframe) == 1.0 ? 1 : 0);
    t.map_mb.push_back(c_map < cells.size() ? number(c_map) * 1e-6 : kNaN);
  }
  return t;
}

MemoryTable read_memory(const fs::path& file) {
  MemoryTable m;
  if (!fs::exists(file)) return m;  // a run from before memory.csv
  std::istringstream in(read_text(file, "memory over the run"));
  std::string line;
  std::getline(in, line);
  if (line != "index,stamp_ns,rss_bytes")
    throw std::runtime_error(file.string() + ": unexpected header '" + line + "'");
  TimeNs first = 0;
  for (int row = 2; std::getline(in, line); ++row) {
    if (line.empty()) continue;
    long long index = 0, stamp = 0, rss = 0;
    if (std::sscanf(line.c_str(), "%lld,%lld,%lld", &index, &stamp, &rss) != 3)
      throw std::runtime_error(file.string() + ": line " + std::to_string(row) + ": expected index,stamp_ns,rss_bytes");
    if (m.t_s.empty()) first = stamp;
    m.t_s.push_back(static_cast<double>(stamp - first) * 1e-9);
    m.rss_mb.push_back(rss > 0 ? static_cast<double>(rss) * 1e-6 : kNaN);
  }
  return m;
}

Iso3d align_to(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& ground_truth) {
  std::vector<Vec3d> src, dst;
  for (const auto& [i_est, i_gt] : associate_by_time(estimate, ground_truth)) {
    src.push_back(estimate[i_est].T.translation());
    dst.push_back(ground_truth[i_gt].T.translation());
  }
  return align_position_yaw(src, dst);
}

}  // namespace

std::string format(const char* fmt, double value) {
  if (!std::isfinite(value)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, value);
  return buf;
}

// a number at @p pointer of @p j, formatted; "n/a" when missing or null
std::string cell(const nlohmann::json& j, const char* pointer, const char* fmt, double scale) {
  const nlohmann::json::json_pointer ptr(pointer);
  if (!j.contains(ptr) || !j[ptr].is_number()) return "n/a";
  return format(fmt, j[ptr].get<double>() * scale);
}

std::string cell(const std::optional<double>& value, const char* fmt, double scale) {
  return value ? format(fmt, *value * scale) : "n/a";
}

std::string text_at(const nlohmann::json& j, const char* pointer, const std::string& fallback) {
  const nlohmann::json::json_pointer ptr(pointer);
  if (!j.contains(ptr) || j[ptr].is_null()) return fallback;
  return j[ptr].is_string() ? j[ptr].get<std::string>() : j[ptr].dump();
}

Stat stat_of(std::vector<double> v) {
  std::erase_if(v, [](double x) { return !std::isfinite(x); });
  Stat s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  double sum = 0.0;
  for (double x : v) sum += x;
  s.n = static_cast<int>(v.size());
  s.mean = sum / static_cast<double>(v.size());
  s.min = v.front();
  s.max = v.back();
  s.p95 = v[static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(v.size()))) - 1];
  return s;
}

// the column's values on aligned scans, NaN elsewhere (the line breaks there)
std::vector<double> on_aligned(const ScanTable& t, const std::vector<double>& column) {
  std::vector<double> out(column.size(), kNaN);
  for (std::size_t i = 0; i < column.size(); ++i)
    if (t.aligned(i)) out[i] = column[i];
  return out;
}

// runs of consecutive degenerate scans, each widened by half a scan period on both sides [s]
std::vector<Interval> degenerate_stretches(const ScanTable& t) {
  std::vector<Interval> out;
  const double half = t.t_s.size() > 1 ? 0.5 * (t.t_s.back() - t.t_s.front()) / (t.t_s.size() - 1) : 0.05;
  for (std::size_t i = 0; i < t.t_s.size();) {
    if (!t.degenerate[i]) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j + 1 < t.t_s.size() && t.degenerate[j + 1]) ++j;
    out.push_back({t.t_s[i] - half, t.t_s[j] + half});
    i = j + 1;
  }
  return out;
}

std::vector<double> processed_total_ms(const ScanTable& t) {
  std::vector<double> total = t.total_ms;
  for (std::size_t i = 0; i < total.size(); ++i)
    if (t.status[i] == "imu_calibrating") total[i] = kNaN;
  return total;
}

RunData read_run(const fs::path& run_dir) {
  RunData run;
  try {
    run.metrics = io::read_run_metrics(run_dir / "metrics.json");
  } catch (const io::ConfigError& e) {
    throw std::runtime_error(e.what());
  }
  if (run.metrics.strategies.empty())
    throw std::runtime_error((run_dir / "metrics.json").string() + ": no \"strategies\" list");
  run.ground_truth = read_tum(run_dir / "groundtruth_tum.txt");
  for (const io::NamedStrategyMetrics& s : run.metrics.strategies) {
    StrategyData d;
    d.name = s.name;
    d.metrics = s.metrics;
    d.scans = read_scans(run_dir / d.name / "scans.csv");
    d.estimate = read_tum(run_dir / d.name / "estimate_tum.txt");
    d.T_gt_est = align_to(d.estimate, run.ground_truth);
    d.color = palette_color(run.strategies.size());
    run.strategies.push_back(std::move(d));
  }
  run.memory = read_memory(run_dir / "memory.csv");
  run.scenario = run.metrics.scenario;
  run.failures = run.metrics.failures;
  return run;
}

}  // namespace kf::reports::report_parts
