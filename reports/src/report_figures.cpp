// report.md's figures (report_parts.hpp): gnuplot figures over the run and OSMesa snapshots per strategy.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>

#include "kf/core/point_cloud.hpp"
#include "kf/reports/map_check.hpp"
#include "kf/reports/map_source.hpp"
#include "kf/reports/render.hpp"
#include "kf/scenes/scene.hpp"
#include "kf/sim/scenario.hpp"
#include "report_parts.hpp"

namespace kf::reports::report_parts {
namespace fs = std::filesystem;
namespace {

const char* const kGroundTruthColor = "#000000";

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

// what a run kept of a strategy's map (DIR/NAME/keyframes/*.pcd), in the ground-truth frame: each cloud's points,
// by keyframe id (the PCD's name; -1 for the keyframe-free map.pcd)
using KeptClouds = std::map<int, std::vector<Vec3d>>;

KeptClouds kept_clouds(const fs::path& dir, const Iso3d& T_gt_est) {
  KeptClouds kept;
  std::error_code ec;
  if (!fs::is_directory(dir / "keyframes", ec)) return kept;
  for (const auto& e : fs::directory_iterator(dir / "keyframes", ec)) {
    if (e.path().extension() != ".pcd") continue;
    const std::string stem = e.path().stem().string();
    const bool numbered = !stem.empty() && stem.size() <= 9 && std::all_of(stem.begin(), stem.end(), ::isdigit);
    Iso3d T_viewpoint;
    std::vector<Vec3d>& points = kept[numbered ? std::stoi(stem) : -1 - static_cast<int>(kept.size())];
    for (const Vec3d& p : read_pcd_points(e.path(), &T_viewpoint)) points.push_back(T_gt_est * (T_viewpoint * p));
  }
  return kept;
}

// the kept clouds merged and voxel-filtered, only those of keyframes @p only when given
std::vector<Vec3d> merged_map(const KeptClouds& kept, double voxel, const std::set<int>* only = nullptr) {
  std::vector<Vec3d> map;
  for (const auto& [id, points] : kept)
    if (only == nullptr || only->count(id)) map.insert(map.end(), points.begin(), points.end());
  return voxel_downsample(map, voxel);
}

// the keyframe ids of an Alg. 3 summary the run wrote (NAME/keyframes/summary_K.txt, one per line); empty when
// there is none
std::set<int> summary_ids(const fs::path& file) {
  std::set<int> ids;
  std::ifstream in(file);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.empty()) continue;
    std::size_t used = 0;
    int id = -1;
    try {
      id = std::stoi(line, &used);
    } catch (const std::exception&) {
    }
    if (id < 0 || used != line.size())
      throw std::runtime_error(file.string() + ": line " + std::to_string(n) + ": '" + line +
                               "' is not a keyframe id (a non-negative integer)");
    ids.insert(id);
  }
  return ids;
}

// what strategy @p d's snapshot draws, in the ground-truth frame: ground truth, the aligned estimate and its
// keyframes (the scans.csv rows that added one, matched to the estimate by stamp)
RenderInput snapshot_tracks(const RunData& run, const StrategyData& d) {
  RenderInput input;
  for (const StampedPose& g : run.ground_truth) input.ground_truth.push_back(g.T.translation());
  std::map<TimeNs, Iso3d> estimate_at;
  for (const StampedPose& e : d.estimate) {
    input.estimate.push_back(d.T_gt_est * e.T.translation());
    estimate_at[e.t] = e.T;
  }
  for (std::size_t k = 0; k < d.scans.stamp_ns.size(); ++k)
    if (d.scans.keyframe_added[k])
      if (const auto it = estimate_at.find(d.scans.stamp_ns[k]); it != estimate_at.end())
        input.keyframes_T_world_sensor.push_back(d.T_gt_est * it->second);
  return input;
}

// a top view framing @p box (xy); z from everything drawn
RenderOptions snapshot_view(const RenderInput& input, const ReportOptions& options, const Eigen::AlignedBox2d& box,
                            double spacing) {
  RenderOptions r;
  r.width = options.snapshot_width;
  r.height = options.snapshot_height;
  r.view = "top";
  r.point_size_m = 1.6 * spacing;  // samples are about a spacing apart, not on a grid: no gaps
  r.axis_length_m = 0.025 * box.sizes().norm();  // keyframe axes visible at this scale
  double z_lo = std::numeric_limits<double>::infinity(), z_hi = -z_lo;
  for (const Vec3d& p : input.points_world) z_lo = std::min(z_lo, p.z()), z_hi = std::max(z_hi, p.z());
  for (const Vec3d& p : input.ground_truth) z_lo = std::min(z_lo, p.z()), z_hi = std::max(z_hi, p.z());
  for (const Vec3d& p : input.estimate) z_lo = std::min(z_lo, p.z()), z_hi = std::max(z_hi, p.z());
  if (std::isfinite(z_lo)) {
    r.bounds_min = Vec3d(box.min().x(), box.min().y(), z_lo - 1.0);
    r.bounds_max = Vec3d(box.max().x(), box.max().y(), z_hi + 1.0);
  }
  return r;
}

}  // namespace

void draw_submap_figure(const RunData& run, const PlotOptions& plot, const ReportFiles& files) {
  Panel kf{"keyframes per submap", "", "keyframes", {}, {}, false};
  Panel lambda{"lambda_min of H_tt per correspondence", "", "lambda_min [1/m^2]", {}, {}, true};
  Panel time{"time per scan", "time since the first scan [s]", "ms", {}, {}, false};
  for (const StrategyData& d : run.strategies) {
    // a keyframe-free map has no keyframes per submap to draw (metrics: null)
    if (d.metrics.submap_keyframes.mean)
      kf.series.push_back({d.name, d.scans.t_s, on_aligned(d.scans, d.scans.submap_keyframes), d.color});
    lambda.series.push_back({d.name, d.scans.t_s, on_aligned(d.scans, d.scans.lambda_min_tt), d.color});
    time.series.push_back({d.name, d.scans.t_s, processed_total_ms(d.scans), d.color});
  }
  PlotOptions o = plot;
  o.title = "submaps over the run";
  plot_panels(files.path("report_submap.png"), {kf, lambda, time}, o);
}

void draw_memory_figure(const RunData& run, const PlotOptions& plot, const ReportFiles& files) {
  Panel map{"map per strategy (keyframes and merged submap)", "", "MB", {}, {}, false};
  Panel rss{"resident memory of the process (every strategy, the simulation and the scene)",
            "time since the first scan [s]", "MB", {}, {}, false};
  for (const StrategyData& d : run.strategies) map.series.push_back({d.name, d.scans.t_s, d.scans.map_mb, d.color});
  rss.series.push_back({"RSS", run.memory.t_s, run.memory.rss_mb, kGroundTruthColor});
  PlotOptions o = plot;
  o.title = "memory over the run";
  plot_panels(files.path("report_memory.png"), {map, rss}, o);
}

Eigen::AlignedBox2d draw_trajectory_figure(const RunData& run, const PlotOptions& plot, const ReportFiles& files) {
  // each estimate aligned by position + yaw
  Eigen::AlignedBox2d xy_box;
  Panel p{"trajectory from above (estimates aligned by position + yaw)", "x [m]", "y [m]", {}, {}, false};
  Series gt{"ground truth", {}, {}, kGroundTruthColor};
  for (const StampedPose& g : run.ground_truth) {
    gt.x.push_back(g.T.translation().x());
    gt.y.push_back(g.T.translation().y());
    xy_box.extend(g.T.translation().head<2>());
  }
  p.series.push_back(gt);
  for (const StrategyData& d : run.strategies) {
    Series s{d.name, {}, {}, d.color};
    for (const StampedPose& e : d.estimate) {
      const Vec3d q = d.T_gt_est * e.T.translation();
      s.x.push_back(q.x());
      s.y.push_back(q.y());
      xy_box.extend(q.head<2>());
    }
    p.series.push_back(s);
  }
  plot_xy(files.path("report_trajectory.png"), p, plot);
  return xy_box;
}

void draw_error_figure(const RunData& run, const PlotOptions& plot, const ReportFiles& files) {
  // every strategy on one axis; shaded where any strategy flagged its scan degenerate (the flag depends mostly on
  // the scene; the text gives each strategy's own count)
  Panel p{"4-DoF position error (shaded: scans a strategy flagged degenerate)", "time since the first scan [s]",
          "error [m]", {}, {}, false};
  for (const StrategyData& d : run.strategies) {
    p.series.push_back({d.name, d.scans.t_s, d.scans.position_error_m, d.color});
    for (const Interval& iv : degenerate_stretches(d.scans)) p.shaded.push_back(iv);
  }
  p.shaded = merged(p.shaded);
  PlotOptions o = plot;
  o.title = "position error along the run";
  plot_lines(files.path("report_error.png"), p, o);
}

std::vector<std::vector<Snapshot>> draw_snapshots(const fs::path& run_dir, const RunData& run,
                                                  const ReportOptions& options, const Eigen::AlignedBox2d& xy_box,
                                                  const ReportFiles& files) {
  // the trajectories' box with a margin, sampled at about 1.5 px per sample
  const Vec2d size = xy_box.sizes();
  const double margin = std::max(5.0, 0.08 * size.maxCoeff());
  const Eigen::AlignedBox2d box(xy_box.min() - Vec2d::Constant(margin), xy_box.max() + Vec2d::Constant(margin));
  const double spacing = std::max(0.05, box.sizes().maxCoeff() / (options.snapshot_width / 1.5));
  const auto draw = [&](const std::string& file, const RenderInput& input, const char* view) {
    RenderOptions o = snapshot_view(input, options, box, spacing);
    o.view = view;
    write_png(files.path(file), render_map(input, o));
  };
  // the map: the strategy's keyframe clouds, else the scene (built once, for the first strategy that needs it)
  std::vector<std::vector<Snapshot>> out(run.strategies.size());
  SceneMap scene;
  bool scene_built = false;
  for (std::size_t i = 0; i < run.strategies.size(); ++i) {
    const StrategyData& d = run.strategies[i];
    const fs::path dir = run_dir / d.name;
    RenderInput input = snapshot_tracks(run, d);
    const KeptClouds kept = kept_clouds(dir, d.T_gt_est);
    const int clouds = static_cast<int>(kept.size());
    std::string note;
    if (clouds > 0) {
      input.points_world = merged_map(kept, spacing);
      note = d.metrics.submap_keyframes.mean
                 ? "the map is the strategy's " + std::to_string(clouds) + " keyframe clouds, aligned"
                 : std::string("the map is the strategy's own keyframe-free map, aligned");
    } else if (options.scene_map) {
      if (!scene_built) scene = scene_map(run.scenario, box, spacing);
      scene_built = true;
      input.points_world = scene.points;
      note = "the map is " + scene.note;
    } else {
      note = "no map drawn";
    }
    draw(d.name + "/snapshot.png", input, "top");
    out[i].push_back({d.name + "/snapshot.png", "top view; " + note});
    if (clouds == 0) continue;
    // a map the run kept: also in perspective, and each Alg. 3 summary it wrote, alone (its keyframes' axes only)
    draw(d.name + "/snapshot_oblique.png", input, "oblique");
    out[i].push_back({d.name + "/snapshot_oblique.png", "perspective view; " + note});
    const std::optional<io::MapCheckMetrics>& check = d.metrics.map_check;
    for (const int k : kMapCheckSummaries) {
      const std::set<int> ids = summary_ids(dir / "keyframes" / ("summary_" + std::to_string(k) + ".txt"));
      if (ids.empty()) continue;
      // its keyframes' axes: keyframe id n is the n-th keyframe of scans.csv (none drawn where they disagree)
      RenderInput s = input;
      s.points_world = merged_map(kept, spacing, &ids);
      s.keyframes_T_world_sensor.clear();
      if (static_cast<int>(input.keyframes_T_world_sensor.size()) == clouds)
        for (const int id : ids)
          if (id < clouds) s.keyframes_T_world_sensor.push_back(input.keyframes_T_world_sensor[id]);
      int chosen = 0;
      for (const int id : ids) chosen += static_cast<int>(kept.count(id));
      std::string caption = "top view; Alg. 3 summary: " + std::to_string(chosen) + " of the " +
                            std::to_string(clouds) + " keyframe clouds";
      const std::optional<io::MapAccuracyEntry>* e =
          !check ? nullptr : (k == 75 ? &check->summary_75 : &check->summary_300);
      if (e != nullptr && *e)
        caption += " (on the true scene: mean distance " + format("%.3f", (*e)->mean_m) + " m, coverage " +
                   format("%.1f", 100.0 * (*e)->coverage) + " %, " + format("%.1f", (*e)->bytes / 1e6) + " MB)";
      const std::string file = d.name + "/snapshot_summary_" + std::to_string(k) + ".png";
      draw(file, s, "top");
      out[i].push_back({file, caption});
    }
  }
  return out;
}

}  // namespace kf::reports::report_parts
