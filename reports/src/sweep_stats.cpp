// A sweep's statistics and figures (sweep_parts.hpp): per cell and strategy the mean, median and bootstrap
// interval over the seeds where the strategy did not fail; the paired differences to the reference with the
// Wilcoxon signed-rank test; and one figure pair per axis (or over the seeds) with a line per strategy.
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>

#include "kf/reports/plot.hpp"
#include "sweep_parts.hpp"

namespace kf::reports {
namespace fs = std::filesystem;

const std::vector<SweepMetric>& sweep_metrics() {
  using M = io::StrategyMetrics;
  static const std::vector<SweepMetric> metrics = {
      {"ate_4dof_m",
       [](const M& m) { return m.ate ? std::optional<double>(m.ate->position_yaw_aligned.rmse_m) : std::nullopt; },
       1.0, "ATE 4-DoF [m]", false},
      {"keyframes", [](const M& m) { return std::optional<double>(m.keyframes.count); }, 1.0, "keyframes", false},
      {"keyframe_mb", [](const M& m) { return std::optional<double>(m.keyframes.bytes); }, 1e-6, "keyframe MB", false},
      {"keyframes_per_submap", [](const M& m) { return m.submap_keyframes.mean; }, 1.0, "keyframes/submap", false},
      {"lambda_min", [](const M& m) { return m.lambda_min_tt_per_correspondence.mean; }, 1.0, "lambda_min [1/m^2]",
       false},
      {"degenerate_share", [](const M& m) { return m.degenerate.share; }, 1.0, "degenerate share", false},
      {"along_drift_percent",
       [](const M& m) { return m.corridor ? std::optional<double>(m.corridor->along_drift_percent) : std::nullopt; },
       1.0, "along-axis drift [%]", false},
      {"cross_drift_percent",
       [](const M& m) { return m.corridor ? std::optional<double>(m.corridor->cross_drift_percent) : std::nullopt; },
       1.0, "cross-axis drift [%]", false},
      {"descriptor_overlap_rho",
       [](const M& m) { return m.descriptor_overlap ? m.descriptor_overlap->spearman : std::nullopt; }, 1.0,
       "rho(overlap, descriptor distance)", false},
      {"time_per_scan_ms",
       [](const M& m) { return m.time("total") ? std::optional<double>(m.time("total")->mean) : std::nullopt; },
       1.0, "ms/scan", true},
  };
  return metrics;
}

namespace sweep_parts {
namespace {

// strategy @p si's figure @p m in run @p r (scaled), none without data
std::optional<double> metric_of(const RunState& r, std::size_t si, const SweepMetric& m) {
  if (!r.metrics || si >= r.metrics->strategies.size()) return std::nullopt;
  const std::optional<double> v = m.figure(r.metrics->strategies[si].metrics);
  if (!v) return std::nullopt;
  return *v * m.scale;
}

nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json summary_json(const std::vector<double>& x, const BootstrapConfig& b) {
  const auto ci = bootstrap_mean_ci(x, b);
  return {{"n", x.size()},
          {"mean", number_or_null(mean_of(x))},
          {"median", number_or_null(median_of(x))},
          {"ci95", ci ? nlohmann::json::array({ci->low, ci->high}) : nlohmann::json(nullptr)}};
}

/// Per strategy and metric, each run's value in the cell's run order; none where the run is not done, the
/// strategy failed, or the metric has no number.
using RunValues = std::map<std::string, std::map<std::string, std::vector<std::optional<double>>>>;

// one strategy's statistics over the cell's runs; @p values gets its per-run values
nlohmann::json strategy_stats(const std::vector<RunState>& runs, const std::vector<int>& cell_runs,
                              const std::string& s, std::size_t si, const BootstrapConfig& boot, RunValues& values) {
  const auto& metrics = sweep_metrics();
  int used = 0, s_failed = 0, missing = 0;
  for (int index : cell_runs) {
    const RunState& r = runs[index];
    if (r.state == "not_done") {
      ++missing;
    } else if (r.strategy_failed.at(s)) {
      ++s_failed;
    } else {
      ++used;
    }
    for (const SweepMetric& m : metrics) {
      std::optional<double> v;
      if (r.state != "not_done" && !r.strategy_failed.at(s)) v = metric_of(r, si, m);
      values[s][m.key].push_back(v);
    }
  }
  nlohmann::json stats = nlohmann::json::object();
  for (const SweepMetric& m : metrics) {
    std::vector<double> x;
    for (const auto& v : values[s][m.key])
      if (v) x.push_back(*v);
    stats[m.key] = summary_json(x, boot);
  }
  return {{"name", s}, {"runs_used", used}, {"runs_failed", s_failed}, {"runs_not_done", missing},
          {"failed_share", used + s_failed > 0 ? nlohmann::json(static_cast<double>(s_failed) / (used + s_failed))
                                               : nlohmann::json(nullptr)},
          {"metrics", stats}};
}

// strategy @p s against the reference, on the runs (same seed, same scene) where both did not fail
nlohmann::json paired_stats(const std::string& s, const std::string& reference, RunValues& values,
                            const BootstrapConfig& boot) {
  nlohmann::json pm = nlohmann::json::object();
  for (const SweepMetric& m : sweep_metrics()) {
    std::vector<double> d;
    const auto& a = values[s][m.key];
    const auto& b = values[reference][m.key];
    for (std::size_t i = 0; i < a.size(); ++i)
      if (a[i] && b[i]) d.push_back(*a[i] - *b[i]);
    nlohmann::json j = summary_json(d, boot);
    const SignedRankResult w = wilcoxon_signed_rank(d);
    j["wilcoxon"] = {{"n_nonzero", w.n}, {"zeros", w.zeros}, {"w_plus", w.w_plus}, {"w_minus", w.w_minus},
                     {"p_value", w.p_value}, {"exact", w.exact}};
    pm[m.key] = j;
  }
  return {{"strategy", s}, {"reference", reference}, {"difference", s + " - " + reference}, {"metrics", pm}};
}

// ---------------------------------------------------------------------------------------------------------------
// figures

/// What a figure pair puts on x: one point per value, with tic labels for a non-numeric axis; at(point, strategy)
/// is the strategy's entry there (sweep.json's cells[].strategies[] layout), null for none.
struct FigureAxis {
  std::string stem, title, xlabel;
  std::vector<double> xs;
  std::vector<std::string> tics;
  std::function<nlohmann::json(std::size_t point, std::size_t si)> at;
};

// the panel of metric @p key (or the failed share) along @p fx: per strategy the mean with its 95% CI as bars
Panel metric_panel(const char* key, const FigureAxis& fx, const std::vector<std::string>& strategies) {
  static const SweepMetric kFailed = {"failed_share", nullptr, 1.0, "failed share", false};
  const auto& metrics = sweep_metrics();
  const bool failed_panel = std::string(key) == "failed_share";
  const SweepMetric& m = failed_panel ? kFailed : *std::find_if(metrics.begin(), metrics.end(), [&](const SweepMetric& x) {
    return std::string(x.key) == key;
  });
  const double span = fx.xs.size() > 1 ? (fx.xs.back() - fx.xs.front()) : 1.0;
  Panel p;
  p.ylabel = m.title;
  p.xlabel = fx.xlabel;
  for (std::size_t k = 0; k < fx.tics.size(); ++k) p.xtics.push_back({fx.xs[k], fx.tics[k]});
  for (std::size_t si = 0; si < strategies.size(); ++si) {
    Series ser;
    ser.name = strategies[si];
    // a small offset per strategy, so the bars do not hide each other
    const double dodge = 0.012 * span * (static_cast<double>(si) - 0.5 * (strategies.size() - 1.0));
    for (std::size_t k = 0; k < fx.xs.size(); ++k) {
      const nlohmann::json o = fx.at(k, si);
      const nlohmann::json v = !o.is_object() ? nlohmann::json(nullptr)
                               : failed_panel ? nlohmann::json{{"mean", o["failed_share"]}, {"ci95", nullptr}}
                                              : o["metrics"][m.key];
      const double nan = std::numeric_limits<double>::quiet_NaN();
      const bool has = v.is_object() && v["mean"].is_number();
      ser.x.push_back(fx.xs[k] + dodge);
      ser.y.push_back(has ? v["mean"].get<double>() : nan);
      const bool ci = has && v["ci95"].is_array();
      ser.y_low.push_back(ci ? v["ci95"][0].get<double>() : nan);
      ser.y_high.push_back(ci ? v["ci95"][1].get<double>() : nan);
    }
    p.series.push_back(std::move(ser));
  }
  return p;
}

// the figures along @p fx, accuracy and map (and, with @p corridor, the along- and cross-axis drift), each in
// DIR; their names appended to @p figures
void draw_figure_pair(const fs::path& dir, const FigureAxis& fx, const std::vector<std::string>& strategies,
                      bool corridor, std::vector<std::string>& figures) {
  // the failed share first in each figure: where a strategy failed, its other panels have no point
  std::vector<std::vector<const char*>> groups = {{"failed_share", "ate_4dof_m", "degenerate_share", "lambda_min"},
                                                  {"failed_share", "keyframes", "keyframe_mb", "keyframes_per_submap", "time_per_scan_ms"}};
  if (corridor) groups.push_back({"failed_share", "along_drift_percent", "cross_drift_percent"});
  const char* names[] = {"accuracy", "map", "corridor"};
  for (std::size_t g = 0; g < groups.size(); ++g) {
    std::vector<Panel> panels;
    for (const char* key : groups[g]) panels.push_back(metric_panel(key, fx, strategies));
    PlotOptions po;
    po.width = 760;
    po.height = 210 * static_cast<int>(panels.size()) + 40;
    po.title = fx.title + " (mean over seeds, bars: 95% bootstrap CI)";
    const std::string file = "plot_" + fx.stem + "_" + names[g] + ".png";
    stage_sweep_file(dir / file, [&](const fs::path& staging) { plot_panels(staging, panels, po); });
    figures.push_back(file);
  }
}

// a sweep of seeds only: the seeds on x, each run's own value (no interval)
FigureAxis seeds_axis(const nlohmann::json& plan, const std::vector<RunState>& runs) {
  FigureAxis fx;
  fx.stem = "seed";
  fx.title = plan["name"].get<std::string>();
  fx.xlabel = "seed";
  for (const auto& s : plan["seeds"]) {
    fx.xs.push_back(static_cast<double>(fx.xs.size()));
    fx.tics.push_back(std::to_string(s.get<std::uint64_t>()));
  }
  const std::vector<std::string> strategies = plan["strategies"];
  fx.at = [&runs, strategies](std::size_t point, std::size_t si) -> nlohmann::json {
    const RunState& r = runs[point];
    if (r.state == "not_done") return nullptr;
    const bool bad = r.strategy_failed.at(strategies[si]);
    nlohmann::json o = {{"failed_share", bad ? 1.0 : 0.0}, {"metrics", nlohmann::json::object()}};
    for (const SweepMetric& m : sweep_metrics()) {
      const auto v = bad ? std::nullopt : metric_of(r, si, m);
      o["metrics"][m.key] = {{"mean", v ? nlohmann::json(*v) : nlohmann::json(nullptr)}, {"ci95", nullptr}};
    }
    return o;
  };
  return fx;
}

// axis @p a on x, the other axes fixed at the values of @p base: the cells' statistics
FigureAxis cell_axis(const nlohmann::json& plan, std::size_t a, const std::vector<int>& base, const Cells& cells,
                     const nlohmann::json& cell_stats) {
  const nlohmann::json& axis = plan["axes"][a];
  const std::size_t n_axes = plan["axes"].size();
  FigureAxis fx;
  for (std::size_t k = 0; k < axis["labels"].size(); ++k) {
    fx.xs.push_back(axis["numeric"].get<bool>() ? axis["numbers"][k].get<double>() : static_cast<double>(k));
    if (!axis["numeric"].get<bool>()) fx.tics.push_back(axis["labels"][k].get<std::string>());
  }
  std::string rest, rest_slug;
  for (std::size_t k = 0; k < n_axes; ++k)
    if (k != a) {
      rest += (rest.empty() ? "" : ", ") + short_field(plan["axes"][k]["field"]) + "=" +
              plan["axes"][k]["labels"][base[k]].get<std::string>();
      rest_slug += "_" + std::to_string(base[k]);
    }
  const std::string field = axis["field"];
  fx.stem = file_slug(field) + rest_slug;
  fx.title = plan["name"].get<std::string>() + (rest.empty() ? "" : " (" + rest + ")");
  fx.xlabel = field;
  fx.at = [&cells, &cell_stats, a, base](std::size_t point, std::size_t si) -> nlohmann::json {
    std::vector<int> cell = base;
    cell[a] = static_cast<int>(point);
    const auto it = std::find(cells.order.begin(), cells.order.end(), cell);
    if (it == cells.order.end()) return nullptr;
    return cell_stats[static_cast<std::size_t>(it - cells.order.begin())]["strategies"][si];
  };
  return fx;
}

}  // namespace

Cells cells_of(const nlohmann::json& plan) {
  Cells cells;
  for (const auto& pr : plan["runs"]) {
    const std::vector<int> cell = pr["values"];
    if (!cells.runs.count(cell)) cells.order.push_back(cell);
    cells.runs[cell].push_back(pr["index"].get<int>());
  }
  return cells;
}

nlohmann::json cell_statistics(const nlohmann::json& plan, const std::vector<RunState>& runs, const Cells& cells,
                               const BootstrapConfig& boot) {
  const std::vector<std::string> strategies = plan["strategies"];
  const std::string reference = plan["reference"];
  nlohmann::json out = nlohmann::json::array();
  for (const auto& cell : cells.order) {
    nlohmann::json values = nlohmann::json::object();
    for (std::size_t k = 0; k < cell.size(); ++k)
      values[plan["axes"][k]["field"].get<std::string>()] = plan["axes"][k]["labels"][cell[k]];
    const std::vector<int>& cell_runs = cells.runs.at(cell);
    RunValues per_run;
    nlohmann::json per_strategy = nlohmann::json::array();
    for (std::size_t si = 0; si < strategies.size(); ++si)
      per_strategy.push_back(strategy_stats(runs, cell_runs, strategies[si], si, boot, per_run));
    nlohmann::json paired = nlohmann::json::array();
    for (const std::string& s : strategies)
      if (s != reference) paired.push_back(paired_stats(s, reference, per_run, boot));
    out.push_back({{"values", values}, {"value_index", cell}, {"seeds", cell_runs.size()},
                   {"strategies", per_strategy}, {"paired", paired}});
  }
  return out;
}

bool has_data(const nlohmann::json& cell_stats, const std::string& metric) {
  for (const auto& cell : cell_stats)
    for (const auto& s : cell["strategies"])
      if (s["metrics"][metric]["n"].get<int>() > 0) return true;
  return false;
}

std::vector<std::string> draw_figures(const fs::path& dir, const nlohmann::json& plan,
                                      const std::vector<RunState>& runs, const Cells& cells,
                                      const nlohmann::json& cell_stats) {
  // each axis with two or more values on x, one line per strategy (mean, bars: 95% CI); one figure per
  // combination of the other axes' values; no such axis (seeds only, or axes of one value that only set a
  // field): the seeds on x
  const std::vector<std::string> strategies = plan["strategies"];
  std::vector<std::string> figures;
  const std::size_t n_axes = plan["axes"].size();
  auto varied = [&](std::size_t a) { return plan["axes"][a]["labels"].size() > 1; };
  std::size_t n_varied = 0;
  for (std::size_t a = 0; a < n_axes; ++a) n_varied += varied(a);
  const bool corridor = has_data(cell_stats, "along_drift_percent");
  if (n_varied == 0 && !cell_stats.empty())
    draw_figure_pair(dir, seeds_axis(plan, runs), strategies, corridor, figures);
  for (std::size_t a = 0; a < n_axes; ++a)
    for (const auto& base : cells.order)
      if (varied(a) && base[a] == 0)
        draw_figure_pair(dir, cell_axis(plan, a, base, cells, cell_stats), strategies, corridor, figures);
  return figures;
}

}  // namespace sweep_parts
}  // namespace kf::reports
