#include "kf/reports/report.hpp"

#include <embree3/rtcore_config.h>
#include <mujoco/mujoco.h>
#include <pcl/pcl_config.h>
#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

#include "kf/core/metrics.hpp"
#include "kf/core/point_cloud.hpp"
#include "kf/reports/map_source.hpp"
#include "kf/reports/plot.hpp"
#include "kf/reports/render.hpp"
#include "kf/reports/comparison.hpp"
#include "kf/scenes/scene.hpp"
#include "kf/sim/output.hpp"
#include "kf/sim/scenario.hpp"

// build facts, from CMake (reports/CMakeLists.txt); defaults for a build that does not set them
#ifndef KF_GIT_COMMIT
#define KF_GIT_COMMIT "unknown"
#endif
#ifndef KF_GIT_DIRTY
#define KF_GIT_DIRTY "unknown"
#endif
#ifndef KF_BUILD_TYPE
#define KF_BUILD_TYPE "unknown"
#endif
#ifndef KF_CXX_COMPILER
#define KF_CXX_COMPILER "unknown"
#endif
#ifndef KF_CXX_FLAGS
#define KF_CXX_FLAGS "unknown"
#endif
#ifndef KF_MESA_VERSION
#define KF_MESA_VERSION "unknown"
#endif
#ifndef KF_YAML_CPP_VERSION
#define KF_YAML_CPP_VERSION "unknown"
#endif

namespace kf::reports {
namespace fs = std::filesystem;
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* const kGroundTruthColor = "#000000";

std::string read_text(const fs::path& file, const std::string& what) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw std::runtime_error(file.string() + ": missing (" + what + ")");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error(file.string() + ": cannot open (" + what + ")");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string format(const char* fmt, double value) {
  if (!std::isfinite(value)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, value);
  return buf;
}

// a number at @p pointer of @p j, formatted; "n/a" when missing or null
std::string cell(const nlohmann::json& j, const char* pointer, const char* fmt, double scale = 1.0) {
  const nlohmann::json::json_pointer ptr(pointer);
  if (!j.contains(ptr) || !j[ptr].is_number()) return "n/a";
  return format(fmt, j[ptr].get<double>() * scale);
}

std::string text_at(const nlohmann::json& j, const char* pointer, const std::string& fallback = "n/a") {
  const nlohmann::json::json_pointer ptr(pointer);
  if (!j.contains(ptr) || j[ptr].is_null()) return fallback;
  return j[ptr].is_string() ? j[ptr].get<std::string>() : j[ptr].dump();
}

// a run of `kfsim run --bag` (metrics.json's input block says so)
bool is_bag_run(const nlohmann::json& m) { return text_at(m, "/input/kind") == "bag"; }

// what a bag run read: scans, IMU samples, ground truth, extrinsic
std::string bag_input_summary(const nlohmann::json& m) {
  const std::string truth = text_at(m, "/input/ground_truth_poses", "0");
  return text_at(m, "/input/scans") + " scans on " + text_at(m, "/input/topics/points") + ", " +
         text_at(m, "/input/imu_samples") + " IMU samples on " + text_at(m, "/input/topics/imu") + ", " +
         (truth == "0" ? std::string("no ground truth") : truth + " ground-truth poses on " +
                                                             text_at(m, "/input/topics/truth")) +
         ", extrinsic from " + text_at(m, "/input/extrinsic_source");
}

// ---------------------------------------------------------------------------------------------------------------
// inputs: one strategy's scans.csv and trajectory

/// The scans.csv columns the report uses, one entry per row (NaN for an empty cell).
struct ScanTable {
  std::vector<double> t_s;              ///< since the first scan [s]
  std::vector<std::string> status;
  std::vector<double> total_ms, submap_keyframes, lambda_min_tt, position_error_m;
  std::vector<int> degenerate, correspondences, keyframe_added;
  std::vector<TimeNs> stamp_ns;

  /// A scan aligned against a submap (ok and not the first keyframe): the figures' samples.
  bool aligned(std::size_t i) const { return status[i] == "ok" && correspondences[i] > 0; }
};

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
  const auto column = [&](const char* name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) throw std::runtime_error(file.string() + ": no column '" + name + "' in the header");
    return static_cast<std::size_t>(it - header.begin());
  };
  const std::size_t c_stamp = column("stamp_ns"), c_status = column("status"), c_total = column("total_ms"),
                    c_submap = column("submap_keyframes"), c_lambda = column("lambda_min_tt"),
                    c_degenerate = column("degenerate"), c_corr = column("correspondences"),
                    c_keyframe = column("keyframe_added"), c_error = column("position_error_m");
  const std::size_t needed = std::max({c_stamp, c_status, c_total, c_submap, c_lambda, c_degenerate, c_corr,
                                       c_keyframe, c_error}) + 1;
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
  }
  return t;
}

/// One strategy as the report sees it.
struct StrategyData {
  std::string name;
  nlohmann::json metrics;
  ScanTable scans;
  std::vector<StampedPose> estimate;
  Iso3d T_gt_est = Iso3d::Identity();  ///< position + yaw alignment of the estimate to ground truth
  std::string color;
};

Iso3d align_to(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& ground_truth) {
  std::vector<Vec3d> src, dst;
  for (const auto& [i_est, i_gt] : associate_by_time(estimate, ground_truth)) {
    src.push_back(estimate[i_est].T.translation());
    dst.push_back(ground_truth[i_gt].T.translation());
  }
  return align_position_yaw(src, dst);
}

// ---------------------------------------------------------------------------------------------------------------
// per-scan figures of the text

struct Stat {
  int n = 0;
  double mean = kNaN, min = kNaN, max = kNaN, p95 = kNaN;
};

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

// the union of @p intervals as sorted, disjoint intervals
std::vector<Interval> merged(std::vector<Interval> intervals) {
  std::sort(intervals.begin(), intervals.end(), [](const Interval& a, const Interval& b) { return a.begin < b.begin; });
  std::vector<Interval> out;
  for (const Interval& iv : intervals) {
    if (!out.empty() && iv.begin <= out.back().end)
      out.back().end = std::max(out.back().end, iv.end);
    else
      out.push_back(iv);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// snapshots

// the scene's surfaces sampled about every @p spacing metres inside @p box (xy), canopy and ceilings left out;
// deterministic: a fixed low-discrepancy pattern per triangle, the sample count carried over from triangle to
// triangle so small triangles get their share
std::vector<Vec3d> sample_scene(const scenes::Scene& scene, const Eigen::AlignedBox2d& box, double spacing) {
  std::vector<Vec3d> out;
  const double per_m2 = 1.0 / (spacing * spacing);
  const double a1 = 0.7548776662466927, a2 = 0.5698402909980532;  // the R2 sequence (plastic number)
  double carry = 0.0;
  for (const scenes::SceneObject& object : scene.objects) {
    if (object.kind == scenes::SurfaceKind::Canopy || object.kind == scenes::SurfaceKind::Ceiling) continue;
    const TriangleMesh& mesh = object.mesh;
    for (const Eigen::Vector3i& tri : mesh.triangles) {
      const Vec3d a = mesh.vertices[tri[0]].cast<double>(), b = mesh.vertices[tri[1]].cast<double>(),
                  c = mesh.vertices[tri[2]].cast<double>();
      const Eigen::Vector2d lo = a.head<2>().cwiseMin(b.head<2>()).cwiseMin(c.head<2>());
      const Eigen::Vector2d hi = a.head<2>().cwiseMax(b.head<2>()).cwiseMax(c.head<2>());
      if (!box.intersects(Eigen::AlignedBox2d(lo, hi))) continue;
      carry += 0.5 * (b - a).cross(c - a).norm() * per_m2;
      const int n = static_cast<int>(std::floor(carry));
      carry -= n;
      for (int k = 0; k < n; ++k) {
        double u = std::fmod(0.5 + a1 * (k + 1), 1.0), v = std::fmod(0.5 + a2 * (k + 1), 1.0);
        if (u + v > 1.0) {
          u = 1.0 - u;
          v = 1.0 - v;
        }
        const Vec3d p = a + u * (b - a) + v * (c - a);
        if (box.contains(p.head<2>())) out.push_back(p);
      }
    }
  }
  return voxel_downsample(out, spacing);
}

/// The snapshot map all strategies share when they have no keyframe clouds: the scene, or why there is none.
struct SceneMap {
  std::vector<Vec3d> points;
  std::string note;  ///< what the map is, in words
};

SceneMap scene_map(const nlohmann::json& scenario_json, const Eigen::AlignedBox2d& box, double spacing) {
  SceneMap out;
  try {
    const sim::Scenario scenario = sim::parse_scenario(scenario_json.dump(), "metrics.json scenario");
    const scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
    out.points = sample_scene(scene, box, spacing);
    out.note = "the " + scene.type + " scene rebuilt from metrics.json's scenario (seed " +
               std::to_string(scenario.seed) + "), its surfaces sampled every " + format("%.2f", spacing) +
               " m, canopy and ceilings left out";
  } catch (const std::exception& e) {
    out.note = std::string("no map: the scene could not be rebuilt from metrics.json's scenario (") + e.what() + ")";
  }
  return out;
}

// the strategy's keyframe clouds in the ground-truth frame, when the run kept them (DIR/NAME/keyframes/*.pcd)
std::vector<Vec3d> keyframe_map(const fs::path& dir, const Iso3d& T_gt_est, double voxel, int* clouds) {
  std::vector<fs::path> files;
  std::error_code ec;
  if (fs::is_directory(dir / "keyframes", ec))
    for (const auto& e : fs::directory_iterator(dir / "keyframes", ec))
      if (e.path().extension() == ".pcd") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::vector<Vec3d> map;
  for (const fs::path& file : files) {
    Iso3d T_viewpoint;
    for (const Vec3d& p : read_pcd_points(file, &T_viewpoint)) map.push_back(T_gt_est * (T_viewpoint * p));
  }
  *clouds = static_cast<int>(files.size());
  return voxel_downsample(map, voxel);
}

// ---------------------------------------------------------------------------------------------------------------
// the manifest

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0) {
      const std::size_t colon = line.find(':');
      if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
    }
  return "unknown (/proc/cpuinfo has no model name)";
}

std::string content_hash(const nlohmann::json& m) {
  if (!m.contains("content_hash") || m["content_hash"].is_null()) return "not computed";
  const nlohmann::json& h = m["content_hash"];
  if (h.is_string()) return h.get<std::string>();
  if (h.is_object() && h.contains("value")) {
    std::string s = h["value"].is_string() ? h["value"].get<std::string>() : h["value"].dump();
    if (h.contains("algorithm") && h["algorithm"].is_string()) s += " (" + h["algorithm"].get<std::string>() + ")";
    return s;
  }
  return h.dump();
}

std::string escape_cell(std::string s) {
  for (char& c : s)
    if (c == '|' || c == '\n') c = c == '|' ? '/' : ' ';
  return s;
}

// where the report file @p relative goes: a new file in @p dir, never written through a link into an older run
class ReportFiles {
 public:
  explicit ReportFiles(const fs::path& dir) : dir_(dir) {}
  fs::path path(const fs::path& relative) const { return io::fresh_output_file(dir_ / relative); }

 private:
  fs::path dir_;
};

}  // namespace

void write_report(const fs::path& run_dir, const ReportOptions& options, const fs::path& out_dir) {
  // every input first: a missing or broken file is named before anything is written
  const fs::path metrics_file = run_dir / "metrics.json";
  nlohmann::json m;
  try {
    m = nlohmann::json::parse(read_text(metrics_file, "the run's metrics; is this a finished kfsim run folder?"));
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(metrics_file.string() + ": not valid JSON (" + e.what() + ")");
  }
  if (!m.contains("strategies") || !m["strategies"].is_array() || m["strategies"].empty())
    throw std::runtime_error(metrics_file.string() + ": no \"strategies\" list");
  const std::vector<StampedPose> ground_truth = read_tum(run_dir / "groundtruth_tum.txt");
  std::vector<StrategyData> strategies;
  for (const auto& s : m["strategies"]) {
    if (!s.contains("name") || !s["name"].is_string() || !s.contains("metrics") || !s["metrics"].is_object())
      throw std::runtime_error(metrics_file.string() + ": a strategy without \"name\" or \"metrics\"");
    StrategyData d;
    d.name = s["name"].get<std::string>();
    d.metrics = s["metrics"];
    d.scans = read_scans(run_dir / d.name / "scans.csv");
    d.estimate = read_tum(run_dir / d.name / "estimate_tum.txt");
    d.T_gt_est = align_to(d.estimate, ground_truth);
    d.color = palette_color(strategies.size());
    strategies.push_back(std::move(d));
  }
  const nlohmann::json empty = nlohmann::json::object();
  const nlohmann::json& scenario = m.contains("scenario") ? m["scenario"] : empty;
  const nlohmann::json failures = m.value("failures", nlohmann::json::array());

  const ReportFiles staged(out_dir.empty() ? run_dir : out_dir);
  PlotOptions plot;
  plot.width = options.plot_width;
  plot.height = options.plot_height;
  plot.gnuplot = options.gnuplot;

  // figure 1: the three submap panels, one line per strategy
  {
    Panel kf{"keyframes per submap", "", "keyframes", {}, {}, false};
    Panel lambda{"lambda_min of H_tt per correspondence", "", "lambda_min [1/m^2]", {}, {}, true};
    Panel time{"time per scan", "time since the first scan [s]", "ms", {}, {}, false};
    for (const StrategyData& d : strategies) {
      kf.series.push_back({d.name, d.scans.t_s, on_aligned(d.scans, d.scans.submap_keyframes), d.color});
      lambda.series.push_back({d.name, d.scans.t_s, on_aligned(d.scans, d.scans.lambda_min_tt), d.color});
      std::vector<double> total = d.scans.total_ms;
      for (std::size_t i = 0; i < total.size(); ++i)
        if (d.scans.status[i] == "imu_calibrating") total[i] = kNaN;
      time.series.push_back({d.name, d.scans.t_s, total, d.color});
    }
    PlotOptions o = plot;
    o.title = "submaps over the run";
    plot_panels(staged.path("report_submap.png"), {kf, lambda, time}, o);
  }

  // figure 2: the trajectories from above, each estimate aligned by position + yaw
  Eigen::AlignedBox2d xy_box;
  {
    Panel p{"trajectory from above (estimates aligned by position + yaw)", "x [m]", "y [m]", {}, {}, false};
    Series gt{"ground truth", {}, {}, kGroundTruthColor};
    for (const StampedPose& g : ground_truth) {
      gt.x.push_back(g.T.translation().x());
      gt.y.push_back(g.T.translation().y());
      xy_box.extend(g.T.translation().head<2>());
    }
    p.series.push_back(gt);
    for (const StrategyData& d : strategies) {
      Series s{d.name, {}, {}, d.color};
      for (const StampedPose& e : d.estimate) {
        const Vec3d q = d.T_gt_est * e.T.translation();
        s.x.push_back(q.x());
        s.y.push_back(q.y());
        xy_box.extend(q.head<2>());
      }
      p.series.push_back(s);
    }
    plot_xy(staged.path("report_trajectory.png"), p, plot);
  }

  // figure 3: the position error along the run, every strategy on one axis; shaded where any strategy flagged
  // its scan degenerate (the flag depends mostly on the scene; the text gives each strategy's own count)
  {
    Panel p{"4-DoF position error (shaded: scans a strategy flagged degenerate)", "time since the first scan [s]",
            "error [m]", {}, {}, false};
    for (const StrategyData& d : strategies) {
      p.series.push_back({d.name, d.scans.t_s, d.scans.position_error_m, d.color});
      for (const Interval& iv : degenerate_stretches(d.scans)) p.shaded.push_back(iv);
    }
    p.shaded = merged(p.shaded);
    PlotOptions o = plot;
    o.title = "position error along the run";
    plot_lines(staged.path("report_error.png"), p, o);
  }

  // snapshots: the map (keyframe clouds, else the scene), ground truth, the estimate and its keyframes
  std::vector<std::string> snapshot_notes(strategies.size());
  if (options.snapshots) {
    const Vec2d size = xy_box.sizes();
    const double margin = std::max(5.0, 0.08 * size.maxCoeff());
    const Eigen::AlignedBox2d box(xy_box.min() - Vec2d::Constant(margin), xy_box.max() + Vec2d::Constant(margin));
    // about 1.5 px per sample
    const double spacing = std::max(0.05, box.sizes().maxCoeff() / (options.snapshot_width / 1.5));
    SceneMap scene;
    bool scene_built = false;
    for (std::size_t i = 0; i < strategies.size(); ++i) {
      const StrategyData& d = strategies[i];
      RenderInput input;
      for (const StampedPose& g : ground_truth) input.ground_truth.push_back(g.T.translation());
      std::map<TimeNs, Iso3d> estimate_at;
      for (const StampedPose& e : d.estimate) {
        input.estimate.push_back(d.T_gt_est * e.T.translation());
        estimate_at[e.t] = e.T;
      }
      for (std::size_t k = 0; k < d.scans.stamp_ns.size(); ++k)
        if (d.scans.keyframe_added[k])
          if (const auto it = estimate_at.find(d.scans.stamp_ns[k]); it != estimate_at.end())
            input.keyframes_T_world_sensor.push_back(d.T_gt_est * it->second);
      int clouds = 0;
      input.points_world = keyframe_map(run_dir / d.name, d.T_gt_est, spacing, &clouds);
      if (clouds > 0) {
        snapshot_notes[i] = "the map is the strategy's " + std::to_string(clouds) + " keyframe clouds, aligned";
      } else if (options.scene_map) {
        if (!scene_built) scene = scene_map(scenario, box, spacing);
        scene_built = true;
        input.points_world = scene.points;
        snapshot_notes[i] = "the map is " + scene.note;
      } else {
        snapshot_notes[i] = "no map drawn";
      }
      // frame the trajectories' box; z from everything drawn
      RenderOptions r;
      r.width = options.snapshot_width;
      r.height = options.snapshot_height;
      r.view = "top";
      r.point_size_m = 1.6 * spacing;
      r.axis_length_m = 0.025 * box.sizes().norm();  // keyframe axes visible at this scale  // samples are about a spacing apart, not on a grid: no gaps
      double z_lo = std::numeric_limits<double>::infinity(), z_hi = -z_lo;
      for (const Vec3d& p : input.points_world) z_lo = std::min(z_lo, p.z()), z_hi = std::max(z_hi, p.z());
      for (const Vec3d& p : input.ground_truth) z_lo = std::min(z_lo, p.z()), z_hi = std::max(z_hi, p.z());
      for (const Vec3d& p : input.estimate) z_lo = std::min(z_lo, p.z()), z_hi = std::max(z_hi, p.z());
      if (std::isfinite(z_lo)) {
        r.bounds_min = Vec3d(box.min().x(), box.min().y(), z_lo - 1.0);
        r.bounds_max = Vec3d(box.max().x(), box.max().y(), z_hi + 1.0);
      }
      write_png(staged.path(fs::path(d.name) / "snapshot.png"), render_map(input, r));
    }
  }

  // report.md
  std::string md;
  const std::string name = text_at(scenario, "/name", run_dir.filename().string());
  md += "# kfsim run report: " + name + "\n\n";
  if (!failures.empty()) {
    md += "> **FAILURES (" + std::to_string(failures.size()) + "): this run did not go as it should.**\n>\n";
    for (const auto& f : failures) md += "> - **" + (f.is_string() ? f.get<std::string>() : f.dump()) + "**\n";
    md += "\n";
  } else {
    md += "No failures: the vehicle stayed on its route, every strategy processed every scan and moved with it.\n\n";
  }
  const nlohmann::json& vehicle = m.contains("vehicle") ? m["vehicle"] : empty;
  const std::string runs = std::to_string(strategies.size()) + " strategies on the same scans; " +
                           cell(m, "/wall_seconds", "%.1f") + " s wall time.\n\n";
  if (is_bag_run(m)) {
    // a recorded bag: no scenario or vehicle, what was read instead
    md += "Input: bag **" + escape_cell(text_at(m, "/input/bag")) + "**: " + bag_input_summary(m) + "; " + runs;
  } else {
    md += "Scenario **" + name + "**: " + text_at(scenario, "/scene/type") + " scene, " +
          text_at(scenario, "/lidar/model") + " " + text_at(scenario, "/lidar/columns") + "x" +
          text_at(scenario, "/lidar/rate_hz") + " Hz, " + cell(scenario, "/duration", "%.1f") +
          " s simulated, seed " + text_at(scenario, "/seed") + ". Vehicle: " + cell(vehicle, "/distance_m", "%.1f") +
          " m driven, " + cell(vehicle, "/route_fraction", "%.0f", 100.0) + " % of the route" +
          (text_at(vehicle, "/finished") == "true" ? ", route finished" : "") +
          (text_at(vehicle, "/stuck") == "true" ? ", **stuck**" : "") +
          (text_at(vehicle, "/off_route") == "true" ? ", **off route**" : "") + "; " + runs;
  }

  md += "## End-to-end comparison\n\n" + comparison_table(m["strategies"]) + "\n";
  md += "Peak RSS " + cell(m, "/peak_rss_bytes", "%.0f", 1e-6) +
        " MB (one process ran every strategy; keyframe bytes are per strategy).\n\n";
  md += "Time per scan and its split [ms, mean over processed scans]:\n\n"
        "| strategy | total | total p95 | deskew | preprocess | descriptor | submap | submap select | alignment | "
        "keyframe |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const StrategyData& d : strategies) {
    const nlohmann::json& t = d.metrics;
    md += "| " + d.name + " | " + cell(t, "/time_ms/total/mean", "%.2f") + " | " + cell(t, "/time_ms/total/p95", "%.2f");
    for (const char* part : {"deskew", "preprocess", "descriptor", "submap", "submap_select", "alignment", "keyframe"})
      md += " | " + cell(t, ("/time_ms/" + std::string(part) + "/mean").c_str(), "%.2f");
    md += " |\n";
  }
  md += "\nScans and keyframes:\n\n| strategy | scans | calibrating | not ok | aligned | degenerate | "
        "RPE KITTI 100-800 m [%] | RPE 10-50 m [deg/m] | keyframes added by reason |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  for (const StrategyData& d : strategies) {
    const nlohmann::json& t = d.metrics;
    std::string reasons;
    if (t.contains("/keyframes/reasons"_json_pointer) && t["keyframes"]["reasons"].is_object())
      for (const auto& [reason, count] : t["keyframes"]["reasons"].items())
        reasons += (reasons.empty() ? "" : ", ") + reason + " " + count.dump();
    md += "| " + d.name + " | " + cell(t, "/scans", "%.0f") + " | " + cell(t, "/scans_imu_calibrating", "%.0f") +
          " | " + cell(t, "/scans_not_ok", "%.0f") + " | " + cell(t, "/degenerate/scans_aligned", "%.0f") + " | " +
          cell(t, "/degenerate/scans", "%.0f") + " (" + cell(t, "/degenerate/share", "%.0f", 100.0) + " %) | " +
          cell(t, "/rpe/kitti/translation_percent", "%.2f") + " | " + cell(t, "/rpe/short/rotation_deg_per_m", "%.4f") +
          " | " + escape_cell(reasons.empty() ? "none" : reasons) + " |\n";
  }

  // the figures, with their numbers in words
  md += "\n## Submaps over the run\n\n![keyframes per submap, lambda_min, time per scan](report_submap.png)\n\n";
  for (const StrategyData& d : strategies) {
    const Stat k = stat_of(on_aligned(d.scans, d.scans.submap_keyframes));
    const Stat l = stat_of(on_aligned(d.scans, d.scans.lambda_min_tt));
    std::vector<double> total = d.scans.total_ms;
    for (std::size_t i = 0; i < total.size(); ++i)
      if (d.scans.status[i] == "imu_calibrating") total[i] = kNaN;
    const Stat t = stat_of(total);
    md += "- **" + d.name + "** (" + text_at(d.metrics, "/keyframes/policy") + " keyframes, " +
          text_at(d.metrics, "/submap/policy") + " submaps): " + format("%.2f", k.mean) + " keyframes per submap (" +
          format("%.0f", k.min) + " to " + format("%.0f", k.max) + ") over " + std::to_string(k.n) +
          " aligned scans; lambda_min per correspondence mean " + format("%.1f", l.mean) + " 1/m^2 (min " +
          format("%.1f", l.min) + "); " + format("%.2f", t.mean) + " ms per scan (p95 " + format("%.2f", t.p95) +
          ", max " + format("%.2f", t.max) + ").\n";
  }
  md += "\n## Trajectory\n\n![trajectory from above](report_trajectory.png)\n\n";
  for (const StrategyData& d : strategies) {
    const Stat e = stat_of(d.scans.position_error_m);
    double final_error = kNaN;
    for (double v : d.scans.position_error_m)
      if (std::isfinite(v)) final_error = v;
    md += "- **" + d.name + "**: ATE 4-DoF " + cell(d.metrics, "/ate/position_yaw_aligned/rmse_m", "%.3f") +
          " m rms (max " + cell(d.metrics, "/ate/position_yaw_aligned/max_m", "%.3f") + " m), SE(3) " +
          cell(d.metrics, "/ate/se3_aligned/rmse_m", "%.3f") + " m; error at the last pose " +
          format("%.3f", final_error) + " m; estimated path " + cell(d.metrics, "/estimate_path_length_m", "%.1f") +
          " m of " + cell(d.metrics, "/path_length_m", "%.1f") + " m" + (e.n == 0 ? " (no error samples)" : "") +
          ".\n";
  }
  md += "\n## Position error along the run\n\n![position error, degenerate scans shaded](report_error.png)\n\n";
  for (const StrategyData& d : strategies) {
    const std::vector<Interval> stretches = degenerate_stretches(d.scans);
    double seconds = 0.0;
    for (const Interval& iv : stretches) seconds += iv.end - iv.begin;
    std::vector<double> inside, outside;
    for (std::size_t i = 0; i < d.scans.position_error_m.size(); ++i)
      (d.scans.degenerate[i] ? inside : outside).push_back(d.scans.position_error_m[i]);
    md += "- **" + d.name + "**: " + std::to_string(stretches.size()) + " degenerate stretches, " +
          format("%.1f", seconds) + " s in all; mean position error " + format("%.3f", stat_of(inside).mean) +
          " m on degenerate scans, " + format("%.3f", stat_of(outside).mean) + " m on the others; largest " +
          format("%.3f", stat_of(d.scans.position_error_m).max) + " m.\n";
  }
  if (options.snapshots) {
    md += "\n## Snapshots\n\nTop views rendered off-screen (OSMesa): ground truth black, the strategy's estimate "
          "orange (aligned by position + yaw), its keyframes as small axes, the map coloured by height.\n\n";
    for (std::size_t i = 0; i < strategies.size(); ++i)
      md += "**" + strategies[i].name + "** (" + snapshot_notes[i] + ")\n\n![" + strategies[i].name + " snapshot](" +
            strategies[i].name + "/snapshot.png)\n\n";
  }

  // the manifest
  const int threads = options.threads > 0 ? options.threads : scenario.value("threads", 0);
  const std::string commit = options.git_commit.empty()
                                 ? std::string(KF_GIT_COMMIT) + " (read when the build was configured; tree " +
                                       KF_GIT_DIRTY + ")"
                                 : options.git_commit;
  md += "## Manifest\n\n| | |\n|---|---|\n";
  if (is_bag_run(m)) {
    md += "| input | bag " + escape_cell(text_at(m, "/input/bag")) + ": " + escape_cell(bag_input_summary(m)) + " |\n";
    md += "| strategies from | " + escape_cell(text_at(m, "/input/strategies_from")) + " |\n";
  } else {
    md += "| scenario | " + escape_cell(name) + ": " + text_at(scenario, "/scene/type") + ", " +
          text_at(scenario, "/lidar/model") + " " + text_at(scenario, "/lidar/columns") + "x" +
          text_at(scenario, "/lidar/rate_hz") + ", " + cell(scenario, "/duration", "%.1f") +
          " s (full scenario in metrics.json) |\n";
    md += "| seed | " + text_at(scenario, "/seed") + " |\n";
  }
  md += "| run format | " + text_at(m, "/format") + " |\n";
  md += "| git commit | " + escape_cell(commit) + " |\n";
  md += "| build | " + std::string(KF_BUILD_TYPE) + ", " + KF_CXX_COMPILER + ", flags `" + KF_CXX_FLAGS + "` |\n";
  md += "| CPU | " + escape_cell(cpu_model()) + ", " + std::to_string(std::thread::hardware_concurrency()) +
        " hardware threads |\n";
  md += "| LiDAR threads | " +
        (threads > 0 ? std::to_string(threads) : "all hardware threads (" +
                                                      std::to_string(std::thread::hardware_concurrency()) + ")") +
        "; odometry: one thread per strategy, strategies one after another |\n";
  md += "| libraries | Embree " RTC_VERSION_STRING ", MuJoCo " + std::string(mj_versionString()) +
        ", PCL " PCL_VERSION_PRETTY ", Eigen " + std::to_string(EIGEN_WORLD_VERSION) + "." +
        std::to_string(EIGEN_MAJOR_VERSION) + "." + std::to_string(EIGEN_MINOR_VERSION) + ", nlohmann_json " +
        std::to_string(NLOHMANN_JSON_VERSION_MAJOR) + "." + std::to_string(NLOHMANN_JSON_VERSION_MINOR) + "." +
        std::to_string(NLOHMANN_JSON_VERSION_PATCH) + ", yaml-cpp " KF_YAML_CPP_VERSION ", Mesa (OSMesa) "
        KF_MESA_VERSION " |\n";
  md += "| content hash of the simulated scans | " + escape_cell(content_hash(m)) + " |\n";

  sim::write_file(staged.path("report.md"), md);
}

void update_report(const fs::path& run_dir, const ReportOptions& options) {
  // the whole run folder staged (its files linked, not copied) and swapped in once the report is complete
  io::StagedOutput staged(run_dir, true, io::OutputKind::Folder, "run");
  staged.start_from_target();
  write_report(staged.target(), options, staged.staging());
  staged.commit();
}

}  // namespace kf::reports
