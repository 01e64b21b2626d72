// The sweep file and its grid (sweep.hpp load_sweep): keys, seeds, resources, bootstrap, axes, base scenarios,
// and one resolved scenario per run, each checked by the scenario parser.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include "kf/io/config_io.hpp"
#include "kf/io/yaml_document.hpp"
#include "kf/sim/scenario.hpp"
#include "kf/sim/simulation.hpp"
#include "sweep_parts.hpp"

namespace kf::reports {
namespace fs = std::filesystem;
using sweep_parts::read_text;
namespace {

std::string flow_yaml(const YAML::Node& n) {
  if (n.IsScalar()) return n.Scalar();
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

bool parse_number(const std::string& text, double* value) {
  try {
    std::size_t used = 0;
    *value = std::stod(text, &used);
    return used == text.size() && std::isfinite(*value);
  } catch (const std::exception&) {
    return false;
  }
}

// ---------------------------------------------------------------------------------------------------------------
// the sweep file

[[noreturn]] void fail(const fs::path& file, const std::string& key, const std::string& message) {
  throw SweepError(file.string() + ": " + key + ": " + message);
}

// one block of the sweep file read over its fields() (io's YamlReader), its errors as SweepError
template <class S>
void read_block(const fs::path& file, const char* key, const YAML::Node& n, S& value) {
  try {
    io::YamlReader::read_struct(n, file.string(), key, value);
  } catch (const io::ConfigError& e) {
    throw SweepError(e.what());
  }
}

std::uint64_t parse_seed(const fs::path& file, const std::string& key, const YAML::Node& n) {
  const std::string text = n.IsScalar() ? n.Scalar() : flow_yaml(n);
  try {
    std::size_t used = 0;
    if (!n.IsScalar() || text.empty() || text[0] == '-') throw std::invalid_argument("sign");
    const unsigned long long v = std::stoull(text, &used, 10);
    if (used != text.size()) throw std::invalid_argument("trailing");
    return v;
  } catch (const std::exception&) {
    fail(file, key, "got '" + text + "', expected a non-negative integer");
  }
}

/// The sweep file's seed range {from: A, to: B}, both inclusive.
struct SeedRange {
  std::uint64_t from = 0, to = 0;
  template <class V> void fields(V& v) {
    v.seed("from", from);
    v.seed("to", to);
  }
};

std::vector<std::uint64_t> parse_seeds(const fs::path& file, const YAML::Node& n) {
  std::vector<std::uint64_t> seeds;
  if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i) seeds.push_back(parse_seed(file, "seeds[" + std::to_string(i) + "]", n[i]));
  } else if (n.IsMap()) {
    SeedRange range;
    read_block(file, "seeds", n, range);
    if (!n["from"] || !n["to"]) fail(file, "seeds", "a range needs both from and to (inclusive), e.g. {from: 1, to: 5}");
    const std::uint64_t from = range.from, to = range.to;
    if (to < from) fail(file, "seeds", "to " + std::to_string(to) + " is below from " + std::to_string(from));
    if (to - from >= 100000) fail(file, "seeds", "more than 100000 seeds");
    for (std::uint64_t s = from; s <= to; ++s) seeds.push_back(s);
  } else {
    fail(file, "seeds", "got '" + flow_yaml(n) + "', expected a list of seeds or {from: A, to: B}");
  }
  if (seeds.empty()) fail(file, "seeds", "empty: give at least one seed");
  std::set<std::uint64_t> unique(seeds.begin(), seeds.end());
  if (unique.size() != seeds.size()) fail(file, "seeds", "a seed is listed twice");
  return seeds;
}

// a scenario given as a path (relative to the sweep file) or an inline mapping; its YAML and its label
YAML::Node load_base(const fs::path& file, const std::string& key, const YAML::Node& n, std::string* label) {
  if (n.IsMap()) {
    *label = n["name"] && n["name"].IsScalar() ? n["name"].Scalar() : flow_yaml(n);
    return YAML::Clone(n);
  }
  if (!n.IsScalar() || n.Scalar().empty())
    fail(file, key, "got '" + flow_yaml(n) + "', expected a scenario file path or an inline scenario mapping");
  fs::path path = n.Scalar();
  if (path.is_relative()) path = file.parent_path() / path;
  *label = path.stem().string();
  (void)sim::load_scenario(path.string());  // a clear error for a missing or bad file, before any override
  YAML::Node root = io::load_yaml_document(read_text(path), path.string());  // checked by load_scenario above
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  return root;
}

// sets @p value at the dotted @p field of @p root, creating mappings on the way; a mapping value is merged
void apply_override(const fs::path& file, YAML::Node root, const std::string& field, const YAML::Node& value) {
  std::vector<std::string> parts;
  std::stringstream ss(field);
  for (std::string p; std::getline(ss, p, '.');) parts.push_back(p);
  YAML::Node cur = root;
  std::string walked;
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    walked += (walked.empty() ? "" : ".") + parts[i];
    if (!cur[parts[i]] || cur[parts[i]].IsNull()) cur[parts[i]] = YAML::Node(YAML::NodeType::Map);
    YAML::Node next = cur[parts[i]];
    if (!next.IsMap()) fail(file, "axes." + field, "'" + walked + "' is not a mapping in the base scenario");
    cur.reset(next);
  }
  const std::string& last = parts.back();
  if (value.IsMap() && cur[last] && cur[last].IsMap()) {
    YAML::Node target = cur[last];
    for (const auto& kv : value) target[kv.first.Scalar()] = YAML::Clone(kv.second);
  } else {
    cur[last] = YAML::Clone(value);
  }
}

/// The sweep file's bootstrap block: the resamples and the seed of the intervals.
struct BootstrapFields {
  int resamples = 4000;
  std::uint64_t seed = 1;
  template <class V> void fields(V& v) {
    v.num("resamples", resamples, 100, 1e6, "");
    v.seed("seed", seed);
  }
};

/// The sweep file's top-level keys, read over fields() (io's YamlReader): name, reference, resources and bootstrap
/// as values; base, seeds, axes and strategies as YAML, which the functions above and the scenario parser check
/// (scenario YAML, a key of two forms, axes in the file's order).
struct SweepFile {
  std::string name;       // empty: the file's stem
  std::string reference;  // empty: the first strategy
  YAML::Node base{YAML::NodeType::Undefined}, seeds{YAML::NodeType::Undefined};
  YAML::Node axes{YAML::NodeType::Undefined}, strategies{YAML::NodeType::Undefined};
  SweepResources resources;
  BootstrapFields bootstrap;
  template <class V> void fields(V& v) {
    v.text("name", name);
    v.node("base", base);
    v.node("seeds", seeds);
    v.node("axes", axes);
    v.node("strategies", strategies);
    v.text("reference", reference);
    v.sub("resources", resources);
    v.sub("bootstrap", bootstrap);
  }
};

/// The names SweepFile::fields() reads, sorted (for the unknown-key message).
struct SweepKeys {
  std::set<std::string> names;
  void text(const char* key, std::string&) { names.insert(key); }
  void node(const char* key, YAML::Node&) { names.insert(key); }
  template <class S> void sub(const char* key, S&) { names.insert(key); }
};

// the file: a mapping of known keys, read into a SweepFile; the partition must be a name Slurm takes
SweepFile read_sweep_file(const fs::path& file) {
  if (!fs::is_regular_file(file)) throw SweepError(file.string() + ": no such sweep file");
  YAML::Node root;
  try {
    root = io::load_yaml_document(read_text(file), file.string());
  } catch (const io::YamlError& e) {
    throw SweepError(e.what());
  }
  if (!root.IsMap()) throw SweepError(file.string() + ": expected a mapping of keys (base, seeds, axes, ...)");
  SweepFile f;
  SweepKeys keys;
  f.fields(keys);
  for (const auto& kv : root)
    if (!keys.names.count(kv.first.Scalar())) {
      std::string known;
      for (const auto& k : keys.names) known += (known.empty() ? "" : ", ") + k;
      fail(file, kv.first.Scalar(), "unknown key (known keys: " + known + ")");
    }
  read_block(file, "", root, f);
  // reference: absent means the first strategy; given, it must name one
  if (root["reference"] && f.reference.empty())
    fail(file, "reference", "got '', expected one of the strategies' names (or leave the key out: the first)");
  const std::string& partition = f.resources.partition;
  if (partition.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.,") !=
      std::string::npos)
    fail(file, "resources.partition", "got '" + partition + "', expected letters, digits, '_', '-', '.', ','");
  return f;
}

// a mapping's label in figures and tables: its values without the keys ({model: os0-32, columns: 1024,
// rate_hz: 10} -> "os0-32 1024 10")
std::string short_label(const YAML::Node& map) {
  std::string out;
  for (const auto& kv : map)
    out += (out.empty() ? "" : " ") + (kv.second.IsScalar() ? kv.second.Scalar() : flow_yaml(kv.second));
  return out;
}

// a dotted field name is well formed: no empty part
bool dotted_field(const std::string& field) {
  return !field.empty() && field.front() != '.' && field.back() != '.' && field.find("..") == std::string::npos;
}

// a value of the axis `set`: a mapping of a label and the dotted fields it sets together
void check_set_value(const fs::path& file, const std::string& key, const YAML::Node& v) {
  if (!v.IsMap() || !v["label"] || !v["label"].IsScalar() || v["label"].Scalar().empty())
    fail(file, key, "got '" + flow_yaml(v) + "', expected a mapping {label: NAME, dotted.field: value, ...}");
  for (const auto& kv : v) {
    const std::string field = kv.first.Scalar();
    if (field == "label") continue;
    if (!dotted_field(field) || field == "seed" || field == "strategies" || field == "scenario")
      fail(file, key + "." + field, "expected a dotted scenario field such as lidar.footprint");
  }
}

// one axis `field: [values]`; @p values gets each value's YAML (a scenario axis: the loaded base scenario)
SweepAxis parse_axis(const fs::path& file, const std::string& field, const YAML::Node& list,
                     std::vector<YAML::Node>* values) {
  SweepAxis axis;
  axis.field = field;
  const std::string key = "axes." + axis.field;
  if (axis.field == "seed") fail(file, key, "seeds are given by the top-level key seeds");
  if (axis.field == "strategies") fail(file, key, "strategies are given by the top-level key strategies");
  if (!dotted_field(axis.field))
    fail(file, key, "expected a dotted scenario field such as scene.hallway.feature_density");
  if (!list.IsSequence()) fail(file, key, "got '" + flow_yaml(list) + "', expected a list of values");
  if (list.size() == 0) fail(file, key, "empty axis: give at least one value");
  std::set<std::string> seen;
  std::vector<std::string> short_labels;
  axis.numeric = true;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const YAML::Node v = list[i];
    std::string label;
    if (axis.field == "scenario") {
      values->push_back(load_base(file, key + "[" + std::to_string(i) + "]", v, &label));
      axis.values_yaml.push_back(YAML::Dump(values->back()));
    } else if (axis.field == "set") {
      check_set_value(file, key + "[" + std::to_string(i) + "]", v);
      values->push_back(v);
      label = v["label"].Scalar();
      axis.values_yaml.push_back(YAML::Dump(v));
    } else {
      values->push_back(v);
      label = flow_yaml(v);
      axis.values_yaml.push_back(YAML::Dump(v));
    }
    if (!seen.insert(label).second) fail(file, key, "value '" + label + "' is listed twice");
    axis.labels.push_back(label);
    const bool named = axis.field == "scenario" || axis.field == "set";
    short_labels.push_back(v.IsMap() && !named ? short_label(v) : label);
    double x = 0;
    if (v.IsScalar() && !named && parse_number(v.Scalar(), &x))
      axis.numbers.push_back(x);
    else
      axis.numeric = false;
  }
  if (!axis.numeric) axis.numbers.clear();
  // mappings by their short labels where those tell them apart (figure tics, table cells)
  if (std::set<std::string>(short_labels.begin(), short_labels.end()).size() == short_labels.size())
    axis.labels = short_labels;
  return axis;
}

/// The sweep's axes and, per axis, its values as YAML; the index of the axis `scenario` (-1: none).
struct Axes {
  std::vector<std::vector<YAML::Node>> nodes;
  int scenario_axis = -1;
};

// the axes, in the file's order; `scenario` lists base scenarios
Axes parse_axes(const fs::path& file, const YAML::Node& axes, Sweep& sweep) {
  Axes out;
  if (!axes) return out;
  if (!axes.IsMap() && !axes.IsNull()) fail(file, "axes", "expected a mapping of field: [values]");
  for (const auto& kv : axes) {
    std::vector<YAML::Node> values;
    SweepAxis axis = parse_axis(file, kv.first.Scalar(), kv.second, &values);
    if (axis.field == "scenario") out.scenario_axis = static_cast<int>(sweep.axes.size());
    sweep.axes.push_back(std::move(axis));
    out.nodes.push_back(std::move(values));
  }
  return out;
}

// the runs of one grid point @p point (one per seed; without seeds, the point's own), checked by the scenario
// parser; @p where names the point
void add_point_runs(const fs::path& file, YAML::Node point, const std::vector<int>& counter, const std::string& where,
                    Sweep& sweep) {
  const std::vector<std::uint64_t> seeds =
      sweep.seeds.empty() ? std::vector<std::uint64_t>{sim::parse_scenario(YAML::Dump(point), file.string()).seed}
                          : sweep.seeds;
  for (std::uint64_t seed : seeds) {
    point["seed"] = seed;
    SweepRun run;
    run.index = static_cast<int>(sweep.runs.size());
    run.seed = seed;
    run.value_index = counter;
    run.scenario_yaml = YAML::Dump(point) + "\n";
    // the scenario parser checks every field; an unknown one is named with the axis that put it there
    const std::string source = file.string() + " (run " + std::to_string(run.index) +
                               (where.empty() ? "" : ": " + where) + ", seed " + std::to_string(seed) + ")";
    const sim::Scenario scenario = sim::parse_scenario(run.scenario_yaml, source);
    std::vector<std::string> names;
    for (const sim::Strategy& s : sim::run_strategies(scenario)) names.push_back(s.name);
    if (sweep.runs.empty())
      sweep.strategies = names;
    else if (names != sweep.strategies)
      throw SweepError(source + ": its strategies differ from run 0's; every run needs the same strategy list "
                       "(give it with the sweep's key strategies)");
    sweep.runs.push_back(std::move(run));
  }
}

// the grid: axes as listed (the first outermost), seeds innermost
void expand_grid(const fs::path& file, const SweepFile& f, const YAML::Node& base, const Axes& axes,
                 Sweep& sweep) {
  std::vector<int> counter(sweep.axes.size(), 0);
  std::size_t points = 1;
  for (const SweepAxis& a : sweep.axes) points *= a.labels.size();
  for (std::size_t p = 0; p < points; ++p) {
    std::size_t rest = p;
    for (std::size_t k = sweep.axes.size(); k-- > 0;) {
      counter[k] = static_cast<int>(rest % sweep.axes[k].labels.size());
      rest /= sweep.axes[k].labels.size();
    }
    const int sa = axes.scenario_axis;
    YAML::Node point = sa >= 0 ? YAML::Clone(axes.nodes[sa][counter[sa]]) : YAML::Clone(base);
    std::string where;
    for (std::size_t k = 0; k < sweep.axes.size(); ++k) {
      where += (where.empty() ? "" : ", ") + sweep.axes[k].field + "=" + sweep.axes[k].labels[counter[k]];
      const YAML::Node& value = axes.nodes[k][counter[k]];
      if (sweep.axes[k].field == "set") {  // several fields at once
        for (const auto& kv : value)
          if (kv.first.Scalar() != "label") apply_override(file, point, kv.first.Scalar(), kv.second);
      } else if (static_cast<int>(k) != sa) {
        apply_override(file, point, sweep.axes[k].field, value);
      }
    }
    if (f.strategies) point["strategies"] = YAML::Clone(f.strategies);
    add_point_runs(file, point, counter, where, sweep);
  }
}

}  // namespace

Sweep load_sweep(const fs::path& file) {
  const SweepFile f = read_sweep_file(file);
  Sweep sweep;
  sweep.file = file;
  sweep.name = f.name.empty() ? file.stem().string() : f.name;
  sweep.resources = f.resources;
  sweep.bootstrap_resamples = f.bootstrap.resamples;
  sweep.bootstrap_seed = f.bootstrap.seed;

  // the axes, then the base scenario: given once, or by the axis scenario
  const Axes axes = parse_axes(file, f.axes, sweep);
  std::string base_label;
  YAML::Node base;
  if (f.base) {
    if (axes.scenario_axis >= 0) fail(file, "base", "give either base or the axis scenario, not both");
    base = load_base(file, "base", f.base, &base_label);
  } else if (axes.scenario_axis < 0) {
    fail(file, "base", "missing: give the base scenario (a path or an inline mapping) or an axis scenario");
  }
  if (f.seeds) sweep.seeds = parse_seeds(file, f.seeds);
  expand_grid(file, f, base, axes, sweep);

  // without a seeds key: the seeds the base scenarios give
  if (!f.seeds) {
    std::set<std::uint64_t> all;
    for (const SweepRun& r : sweep.runs) all.insert(r.seed);
    sweep.seeds.assign(all.begin(), all.end());
  }
  sweep.reference = f.reference.empty() ? sweep.strategies.front() : f.reference;
  if (std::find(sweep.strategies.begin(), sweep.strategies.end(), sweep.reference) == sweep.strategies.end()) {
    std::string names;
    for (const auto& s : sweep.strategies) names += (names.empty() ? "" : ", ") + s;
    fail(file, "reference", "got '" + sweep.reference + "', expected one of the strategies: " + names);
  }
  return sweep;
}

}  // namespace kf::reports
