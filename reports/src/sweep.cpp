#include "kf/reports/sweep.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <optional>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "kf/io/yaml_document.hpp"
#include "kf/reports/plot.hpp"
#include "kf/reports/run.hpp"
#include "kf/reports/stats.hpp"
#include "kf/io/output.hpp"
#include "kf/sim/scenario.hpp"
#include "kf/sim/simulation.hpp"

extern char** environ;

namespace kf::reports {
namespace fs = std::filesystem;
namespace {

constexpr const char* kPlanFormat = "kfsim-sweep-plan-1";
constexpr const char* kSweepFormat = "kfsim-sweep-1";

// ---------------------------------------------------------------------------------------------------------------
// small helpers

std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw SweepError(file.string() + ": cannot open");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

nlohmann::json read_json_file(const fs::path& file) {
  try {
    return nlohmann::json::parse(read_text(file));
  } catch (const nlohmann::json::exception& e) {
    throw SweepError(file.string() + ": not valid JSON: " + e.what());
  }
}

// the whole of @p file, replaced atomically (written beside it, then renamed)
void write_atomic(const fs::path& file, const std::string& text) {
  const fs::path tmp = file.string() + ".partial-" + std::to_string(::getpid());
  io::write_file(tmp, text);
  std::error_code ec;
  fs::rename(tmp, file, ec);
  if (ec) throw io::OutputError(file.string() + ": cannot rename into place: " + ec.message());
}

std::string run_folder(int index) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%04d", index);
  return buf;
}

// a name fit for a file: letters, digits, '-' and '_' kept, anything else '_'
std::string file_slug(const std::string& text) {
  std::string out;
  for (char c : text) out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-') ? c : '_';
  return out;
}

// the last component of a dotted path, for short labels
std::string short_field(const std::string& field) {
  const auto dot = field.rfind('.');
  return dot == std::string::npos ? field : field.substr(dot + 1);
}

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

std::vector<std::uint64_t> parse_seeds(const fs::path& file, const YAML::Node& n) {
  std::vector<std::uint64_t> seeds;
  if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i) seeds.push_back(parse_seed(file, "seeds[" + std::to_string(i) + "]", n[i]));
  } else if (n.IsMap()) {
    for (const auto& kv : n)
      if (kv.first.Scalar() != "from" && kv.first.Scalar() != "to")
        fail(file, "seeds." + kv.first.Scalar(), "unknown key (expected from and to, or a list of seeds)");
    if (!n["from"] || !n["to"]) fail(file, "seeds", "a range needs both from and to (inclusive), e.g. {from: 1, to: 5}");
    const std::uint64_t from = parse_seed(file, "seeds.from", n["from"]), to = parse_seed(file, "seeds.to", n["to"]);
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

const std::set<std::string> kSweepKeys = {"name", "base", "seeds", "axes", "strategies", "reference", "resources",
                                          "bootstrap"};

SweepResources parse_resources(const fs::path& file, const YAML::Node& n) {
  SweepResources r;
  if (!n || n.IsNull()) return r;
  if (!n.IsMap()) fail(file, "resources", "expected a mapping {cpus, mem_mb, time_min, partition}");
  auto integer = [&](const char* key, int& value, int lo, int hi) {
    if (!n[key]) return;
    double v = 0;
    if (!n[key].IsScalar() || !parse_number(n[key].Scalar(), &v) || v != std::floor(v) || v < lo || v > hi)
      fail(file, std::string("resources.") + key,
           "got '" + flow_yaml(n[key]) + "', expected an integer in [" + std::to_string(lo) + ", " +
               std::to_string(hi) + "]");
    value = static_cast<int>(v);
  };
  for (const auto& kv : n) {
    const std::string k = kv.first.Scalar();
    if (k != "cpus" && k != "mem_mb" && k != "time_min" && k != "partition")
      fail(file, "resources." + k, "unknown key (known keys here: cpus, mem_mb, time_min, partition)");
  }
  integer("cpus", r.cpus, 1, 256);
  integer("mem_mb", r.mem_mb, 64, 4 * 1024 * 1024);
  integer("time_min", r.time_min, 1, 60 * 24 * 30);
  if (n["partition"]) {
    r.partition = n["partition"].Scalar();
    if (r.partition.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.,") !=
        std::string::npos)
      fail(file, "resources.partition", "got '" + r.partition + "', expected letters, digits, '_', '-', '.', ','");
  }
  return r;
}

}  // namespace

const std::vector<SweepMetric>& sweep_metrics() {
  static const std::vector<SweepMetric> metrics = {
      {"ate_4dof_m", "/ate/position_yaw_aligned/rmse_m", 1.0, "ATE 4-DoF [m]", false},
      {"keyframes", "/keyframes/count", 1.0, "keyframes", false},
      {"keyframe_mb", "/keyframes/bytes", 1e-6, "keyframe MB", false},
      {"keyframes_per_submap", "/submap_keyframes/mean", 1.0, "keyframes/submap", false},
      {"lambda_min", "/lambda_min_tt_per_correspondence/mean", 1.0, "lambda_min [1/m^2]", false},
      {"degenerate_share", "/degenerate/share", 1.0, "degenerate share", false},
      {"time_per_scan_ms", "/time_ms/total/mean", 1.0, "ms/scan", true},
  };
  return metrics;
}

Sweep load_sweep(const fs::path& file) {
  // the file: a mapping of known keys
  if (!fs::is_regular_file(file)) throw SweepError(file.string() + ": no such sweep file");
  YAML::Node root;
  try {
    root = io::load_yaml_document(read_text(file), file.string());
  } catch (const io::YamlError& e) {
    throw SweepError(e.what());
  }
  if (!root.IsMap()) throw SweepError(file.string() + ": expected a mapping of keys (base, seeds, axes, ...)");
  for (const auto& kv : root)
    if (!kSweepKeys.count(kv.first.Scalar())) {
      std::string known;
      for (const auto& k : kSweepKeys) known += (known.empty() ? "" : ", ") + k;
      fail(file, kv.first.Scalar(), "unknown key (known keys: " + known + ")");
    }

  Sweep sweep;
  sweep.file = file;
  sweep.name = root["name"] ? root["name"].Scalar() : file.stem().string();
  sweep.resources = parse_resources(file, root["resources"]);
  if (const YAML::Node b = root["bootstrap"]) {
    if (!b.IsMap()) fail(file, "bootstrap", "expected {resamples: N, seed: S}");
    for (const auto& kv : b)
      if (kv.first.Scalar() != "resamples" && kv.first.Scalar() != "seed")
        fail(file, "bootstrap." + kv.first.Scalar(), "unknown key (known keys here: resamples, seed)");
    if (b["resamples"]) {
      double v = 0;
      if (!parse_number(b["resamples"].Scalar(), &v) || v != std::floor(v) || v < 100 || v > 1e6)
        fail(file, "bootstrap.resamples", "got '" + flow_yaml(b["resamples"]) + "', expected an integer in [100, 1e6]");
      sweep.bootstrap_resamples = static_cast<int>(v);
    }
    if (b["seed"]) sweep.bootstrap_seed = parse_seed(file, "bootstrap.seed", b["seed"]);
  }

  // the axes, in the file's order; `scenario` lists base scenarios
  std::vector<std::vector<YAML::Node>> axis_nodes;
  int scenario_axis = -1;
  if (const YAML::Node axes = root["axes"]) {
    if (!axes.IsMap() && !axes.IsNull()) fail(file, "axes", "expected a mapping of field: [values]");
    for (const auto& kv : axes) {
      SweepAxis axis;
      axis.field = kv.first.Scalar();
      const std::string key = "axes." + axis.field;
      if (axis.field == "seed") fail(file, key, "seeds are given by the top-level key seeds");
      if (axis.field == "strategies") fail(file, key, "strategies are given by the top-level key strategies");
      if (axis.field.empty() || axis.field.front() == '.' || axis.field.back() == '.' ||
          axis.field.find("..") != std::string::npos)
        fail(file, key, "expected a dotted scenario field such as scene.hallway.feature_density");
      if (!kv.second.IsSequence()) fail(file, key, "got '" + flow_yaml(kv.second) + "', expected a list of values");
      if (kv.second.size() == 0) fail(file, key, "empty axis: give at least one value");
      std::vector<YAML::Node> values;
      std::set<std::string> seen;
      axis.numeric = true;
      for (std::size_t i = 0; i < kv.second.size(); ++i) {
        const YAML::Node v = kv.second[i];
        std::string label;
        if (axis.field == "scenario") {
          values.push_back(load_base(file, key + "[" + std::to_string(i) + "]", v, &label));
          axis.values_yaml.push_back(YAML::Dump(values.back()));
        } else {
          values.push_back(v);
          label = flow_yaml(v);
          axis.values_yaml.push_back(YAML::Dump(v));
        }
        if (!seen.insert(label).second) fail(file, key, "value '" + label + "' is listed twice");
        axis.labels.push_back(label);
        double x = 0;
        if (v.IsScalar() && axis.field != "scenario" && parse_number(v.Scalar(), &x))
          axis.numbers.push_back(x);
        else
          axis.numeric = false;
      }
      if (!axis.numeric) axis.numbers.clear();
      if (axis.field == "scenario") scenario_axis = static_cast<int>(sweep.axes.size());
      sweep.axes.push_back(std::move(axis));
      axis_nodes.push_back(std::move(values));
    }
  }
  std::string base_label;
  YAML::Node base;
  if (root["base"]) {
    if (scenario_axis >= 0) fail(file, "base", "give either base or the axis scenario, not both");
    base = load_base(file, "base", root["base"], &base_label);
  } else if (scenario_axis < 0) {
    fail(file, "base", "missing: give the base scenario (a path or an inline mapping) or an axis scenario");
  }
  if (root["seeds"]) sweep.seeds = parse_seeds(file, root["seeds"]);

  // expand the grid: axes as listed (the first outermost), seeds innermost
  std::vector<int> counter(sweep.axes.size(), 0);
  std::size_t points = 1;
  for (const SweepAxis& a : sweep.axes) points *= a.labels.size();
  for (std::size_t p = 0; p < points; ++p) {
    std::size_t rest = p;
    for (std::size_t k = sweep.axes.size(); k-- > 0;) {
      counter[k] = static_cast<int>(rest % sweep.axes[k].labels.size());
      rest /= sweep.axes[k].labels.size();
    }
    YAML::Node point = scenario_axis >= 0 ? YAML::Clone(axis_nodes[scenario_axis][counter[scenario_axis]])
                                          : YAML::Clone(base);
    std::string where;
    for (std::size_t k = 0; k < sweep.axes.size(); ++k) {
      where += (where.empty() ? "" : ", ") + sweep.axes[k].field + "=" + sweep.axes[k].labels[counter[k]];
      if (static_cast<int>(k) != scenario_axis) apply_override(file, point, sweep.axes[k].field, axis_nodes[k][counter[k]]);
    }
    if (root["strategies"]) point["strategies"] = YAML::Clone(root["strategies"]);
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
  // without a seeds key: the seeds the base scenarios give
  if (!root["seeds"]) {
    std::set<std::uint64_t> all;
    for (const SweepRun& r : sweep.runs) all.insert(r.seed);
    sweep.seeds.assign(all.begin(), all.end());
  }
  sweep.reference = root["reference"] ? root["reference"].Scalar() : sweep.strategies.front();
  if (std::find(sweep.strategies.begin(), sweep.strategies.end(), sweep.reference) == sweep.strategies.end()) {
    std::string names;
    for (const auto& s : sweep.strategies) names += (names.empty() ? "" : ", ") + s;
    fail(file, "reference", "got '" + sweep.reference + "', expected one of the strategies: " + names);
  }
  return sweep;
}

namespace {

// ---------------------------------------------------------------------------------------------------------------
// the plan: the expanded sweep as DIR/plan.json

nlohmann::json plan_json(const Sweep& s, const fs::path& kfsim) {
  nlohmann::json axes = nlohmann::json::array();
  for (const SweepAxis& a : s.axes)
    axes.push_back({{"field", a.field}, {"labels", a.labels}, {"numeric", a.numeric}, {"numbers", a.numbers}});
  nlohmann::json runs = nlohmann::json::array();
  for (const SweepRun& r : s.runs)
    runs.push_back({{"index", r.index}, {"folder", "runs/" + run_folder(r.index)}, {"seed", r.seed},
                    {"values", r.value_index}});
  return {{"format", kPlanFormat},
          {"name", s.name},
          {"sweep_file", fs::absolute(s.file).string()},
          {"kfsim", kfsim.string()},
          {"axes", axes},
          {"seeds", s.seeds},
          {"strategies", s.strategies},
          {"reference", s.reference},
          {"resources",
           {{"cpus", s.resources.cpus}, {"mem_mb", s.resources.mem_mb}, {"time_min", s.resources.time_min},
            {"partition", s.resources.partition}}},
          {"bootstrap", {{"resamples", s.bootstrap_resamples}, {"seed", s.bootstrap_seed}}},
          {"runs", runs}};
}

nlohmann::json load_plan(const fs::path& dir) {
  const fs::path file = dir / "plan.json";
  if (!fs::is_regular_file(file))
    throw SweepError(dir.string() + ": not a sweep folder (no plan.json; kfsim sweep SWEEP.yaml --out DIR makes one)");
  nlohmann::json plan = read_json_file(file);
  if (!plan.is_object() || plan.value("format", "") != kPlanFormat)
    throw SweepError(file.string() + ": expected format " + kPlanFormat);
  return plan;
}

fs::path self_exe() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw SweepError("cannot find this program's path (/proc/self/exe): " + ec.message());
  return p;
}

// DIR ready for this sweep: new, empty, or holding the same sweep (every run's scenario as before)
void prepare_folder(const Sweep& sweep, const fs::path& dir, const fs::path& kfsim) {
  std::error_code ec;
  const bool exists = fs::exists(dir, ec);
  if (exists && !fs::is_directory(dir)) throw SweepError(dir.string() + ": exists and is not a folder");
  // empty: nothing but the lock this process holds
  bool empty = true;
  if (exists)
    for (const auto& e : fs::directory_iterator(dir)) empty = empty && e.path().filename() == ".sweep.lock";
  if (!empty) {
    if (!fs::exists(dir / "plan.json"))
      throw SweepError(dir.string() + ": a folder that is not a sweep folder (no plan.json); give a new or empty --out");
    const nlohmann::json old = load_plan(dir);
    if (old["runs"].size() != sweep.runs.size())
      throw SweepError(dir.string() + ": holds a different sweep (" + std::to_string(old["runs"].size()) +
                       " runs, this one has " + std::to_string(sweep.runs.size()) + "); give another --out");
    for (const SweepRun& r : sweep.runs) {
      const fs::path f = dir / "runs" / run_folder(r.index) / "scenario.yaml";
      if (fs::exists(f) && read_text(f) != r.scenario_yaml)
        throw SweepError(dir.string() + ": holds a different sweep (" + f.string() +
                         " differs from this sweep's run " + std::to_string(r.index) + "); give another --out");
    }
  }
  fs::create_directories(dir / "runs");
  for (const SweepRun& r : sweep.runs) {
    const fs::path folder = dir / "runs" / run_folder(r.index);
    fs::create_directories(folder);
    if (!fs::exists(folder / "scenario.yaml")) write_atomic(folder / "scenario.yaml", r.scenario_yaml);
  }
  write_atomic(dir / "plan.json", plan_json(sweep, kfsim).dump(2) + "\n");
}

bool run_done(const fs::path& dir, int index) {
  return fs::is_regular_file(dir / "runs" / run_folder(index) / "run" / "metrics.json");
}

// ---------------------------------------------------------------------------------------------------------------
// executing runs: SIGINT/SIGTERM stop the pool and are passed on to the running children

volatile std::sig_atomic_t g_signal = 0;
void on_signal(int signal) { g_signal = signal; }

void install_sweep_handlers() {
  struct sigaction sa{};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a blocking wait returns EINTR
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

std::mutex g_children_mutex;
std::set<pid_t> g_children;

// spawns argv with stdout+stderr to @p log (and @p keep_fd inherited as fd 3); returns the pid
pid_t spawn(const std::vector<std::string>& args, const fs::path& log, int keep_fd) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  if (keep_fd >= 0) posix_spawn_file_actions_adddup2(&actions, keep_fd, 3);
  std::vector<std::string> copy = args;
  std::vector<char*> argv;
  for (std::string& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw SweepError("cannot run " + args[0] + ": " + std::strerror(rc));
  return pid;
}

// waits for @p pid; a signal that arrives meanwhile is passed on to it
int wait_child(pid_t pid) {
  int status = 0;
  for (;;) {
    if (::waitpid(pid, &status, 0) == pid) return status;
    if (errno != EINTR) throw SweepError(std::string("waiting for a run: ") + std::strerror(errno));
    if (g_signal != 0) ::kill(pid, g_signal);
  }
}

struct TaskResult {
  bool skipped = false;
  int exit_code = 0;
  int signal = 0;
  double wall_s = 0.0;
  std::string log;
};

// one run: lock it, skip it when done, else `kfsim run` it and record the attempt
TaskResult execute_run(const fs::path& dir, int index, int threads, const fs::path& kfsim) {
  const fs::path folder = dir / "runs" / run_folder(index);
  TaskResult result;
  // the run's lock: held by this process and inherited by its kfsim run (fd 3), so it lasts while either runs
  const int lock = ::open((folder / ".lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock < 0) throw SweepError((folder / ".lock").string() + ": cannot open: " + std::strerror(errno));
  while (::flock(lock, LOCK_EX) != 0) {
    if (errno != EINTR || g_signal != 0) {
      ::close(lock);
      result.signal = g_signal;
      result.skipped = true;
      return result;
    }
  }
  if (run_done(dir, index) || g_signal != 0) {
    ::close(lock);
    result.skipped = true;
    result.signal = g_signal;
    return result;
  }
  // attempt K: one more than the attempts begun before
  int attempt = 1;
  {
    std::ifstream in(folder / "attempts.log");
    for (std::string line; std::getline(in, line);)
      if (line.rfind("start ", 0) == 0) ++attempt;
  }
  const std::string log = "attempt-" + std::to_string(attempt) + ".log";
  auto note = [&](const std::string& line) {
    std::ofstream out(folder / "attempts.log", std::ios::app);
    out << line << "\n";
  };
  note("start " + std::to_string(attempt) + " pid " + std::to_string(::getpid()));

  const auto start = std::chrono::steady_clock::now();
  pid_t pid = 0;
  {
    std::lock_guard<std::mutex> guard(g_children_mutex);
    pid = spawn({kfsim.string(), "run", (folder / "scenario.yaml").string(), "--out", (folder / "run").string(),
                 "--threads", std::to_string(threads)},
                folder / log, lock);
    g_children.insert(pid);
  }
  const int status = wait_child(pid);
  {
    std::lock_guard<std::mutex> guard(g_children_mutex);
    g_children.erase(pid);
  }
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
  // a signal that reached kfsim run after its folder was complete (metrics.json is renamed in last) did not cut
  // the run short: it counts as finished, with the status its metrics give
  std::string after_signal;
  if (result.exit_code != 0 && run_done(dir, index)) {
    try {
      const int code = run_exit_code(read_json_file(folder / "run" / "metrics.json"));
      if (code != result.exit_code) after_signal = " (completed; exit " + std::to_string(result.exit_code) + " came after)";
      result.exit_code = code;
      result.signal = 0;
    } catch (const std::exception&) {
      // unreadable metrics: keep the exit status the run gave
    }
  }
  result.log = "runs/" + run_folder(index) + "/" + log;
  write_atomic(folder / "status.json", nlohmann::json{{"index", index},
                                                      {"attempt", attempt},
                                                      {"exit_code", result.exit_code},
                                                      {"signal", result.signal},
                                                      {"log", result.log},
                                                      {"wall_s", result.wall_s}}
                                               .dump(2) + "\n");
  note("end " + std::to_string(attempt) + " exit " + std::to_string(result.exit_code) + after_signal);
  ::close(lock);
  return result;
}

std::string run_label(const nlohmann::json& plan, const nlohmann::json& run) {
  std::string label;
  for (std::size_t k = 0; k < plan["axes"].size(); ++k)
    label += short_field(plan["axes"][k]["field"].get<std::string>()) + "=" +
             plan["axes"][k]["labels"][run["values"][k].get<int>()].get<std::string>() + " ";
  return label + "seed=" + std::to_string(run["seed"].get<std::uint64_t>());
}

// the local pool: @p jobs runs at once; returns the signal that stopped it (0 = none)
int execute_local(const fs::path& dir, const nlohmann::json& plan, const std::vector<int>& pending, int jobs,
                  const fs::path& kfsim) {
  const int threads = plan["resources"]["cpus"].get<int>();
  std::atomic<std::size_t> next{0};
  std::atomic<int> finished{0};
  std::mutex print;
  auto worker = [&]() {
    for (std::size_t k; g_signal == 0 && (k = next++) < pending.size();) {
      const int index = pending[k];
      TaskResult r;
      try {
        r = execute_run(dir, index, threads, kfsim);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> guard(print);
        std::fprintf(stderr, "kfsim: sweep: run %d: %s\n", index, e.what());
        continue;
      }
      std::lock_guard<std::mutex> guard(print);
      const int done = ++finished;
      if (r.skipped) continue;
      std::printf("[%d/%zu] run %s (%s): %s, %.1f s, log %s\n", done, pending.size(), run_folder(index).c_str(),
                  run_label(plan, plan["runs"][index]).c_str(),
                  r.exit_code == 0 ? "ok" : ("exit " + std::to_string(r.exit_code)).c_str(), r.wall_s, r.log.c_str());
      std::fflush(stdout);
    }
  };
  std::vector<std::thread> pool;
  for (int j = 0; j < std::max(1, jobs); ++j) pool.emplace_back(worker);
  // pass a signal on to the running children (the workers also do while they wait)
  std::atomic<bool> all_done{false};
  std::thread watcher([&]() {
    bool forwarded = false;
    while (!all_done) {
      if (g_signal != 0 && !forwarded) {
        std::lock_guard<std::mutex> guard(g_children_mutex);
        for (pid_t pid : g_children) ::kill(pid, g_signal);
        forwarded = true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
  for (std::thread& t : pool) t.join();
  all_done = true;
  watcher.join();
  return g_signal;
}

// "0-3,5,7-9": the array indices, consecutive ones as ranges
std::string array_spec(const std::vector<int>& indices) {
  std::string out;
  for (std::size_t i = 0; i < indices.size();) {
    std::size_t j = i;
    while (j + 1 < indices.size() && indices[j + 1] == indices[j] + 1) ++j;
    out += (out.empty() ? "" : ",") + std::to_string(indices[i]) + (j > i ? "-" + std::to_string(indices[j]) : "");
    i = j + 1;
  }
  return out;
}

std::string shell_quoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// runs @p args capturing stdout and stderr; returns the exit status, the output in @p output
int run_capture(const std::vector<std::string>& args, const fs::path& log, std::string* output) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  std::vector<std::string> copy = args;
  std::vector<char*> argv;
  for (std::string& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0)
    throw SweepError("cannot run '" + args[0] + "' (" + std::strerror(rc) +
                     "): --slurm needs Slurm's sbatch on PATH (Debian package slurm-wlm) or --sbatch PROGRAM");
  {
    std::lock_guard<std::mutex> guard(g_children_mutex);
    g_children.insert(pid);
  }
  const int status = wait_child(pid);
  {
    std::lock_guard<std::mutex> guard(g_children_mutex);
    g_children.erase(pid);
  }
  *output = read_text(log);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// the job array script and its submission; returns the signal that stopped a wait (0 = none)
int execute_slurm(const fs::path& dir, const nlohmann::json& plan, const std::vector<int>& pending,
                  const SweepOptions& o, const fs::path& kfsim) {
  const fs::path slurm = dir / "slurm";
  fs::create_directories(slurm);
  int k = 1;
  while (fs::exists(slurm / ("sweep-" + std::to_string(k) + ".sbatch"))) ++k;
  const fs::path script = slurm / ("sweep-" + std::to_string(k) + ".sbatch");
  const nlohmann::json& res = plan["resources"];
  std::string text = "#!/bin/bash\n# kfsim sweep " + plan["name"].get<std::string>() + ": one array task per run (" +
                     std::to_string(pending.size()) + " of " + std::to_string(plan["runs"].size()) + " runs)\n";
  text += "#SBATCH --job-name=" + shell_quoted("kfsim-" + file_slug(plan["name"].get<std::string>())) + "\n";
  text += "#SBATCH --array=" + array_spec(pending) + (o.jobs > 0 ? "%" + std::to_string(o.jobs) : "") + "\n";
  text += "#SBATCH --ntasks=1\n";
  text += "#SBATCH --cpus-per-task=" + std::to_string(res["cpus"].get<int>()) + "\n";
  text += "#SBATCH --mem=" + std::to_string(res["mem_mb"].get<int>()) + "M\n";
  text += "#SBATCH --time=" + std::to_string(res["time_min"].get<int>()) + "\n";
  if (!res["partition"].get<std::string>().empty())
    text += "#SBATCH --partition=" + res["partition"].get<std::string>() + "\n";
  text += "#SBATCH --output=" + (slurm / "task-%A_%a.log").string() + "\n";
  text += "#SBATCH --chdir=" + dir.string() + "\n";
  text += "exec " + shell_quoted(kfsim.string()) + " sweep task " + shell_quoted(dir.string()) +
          " \"$SLURM_ARRAY_TASK_ID\"\n";
  write_atomic(script, text);

  std::vector<std::string> args = {o.sbatch, "--parsable"};
  if (o.wait) args.push_back("--wait");
  args.push_back(script.string());
  std::printf("submitting %s (%zu tasks) with %s%s\n", script.string().c_str(), pending.size(), o.sbatch.c_str(),
              o.wait ? " --wait" : "");
  std::fflush(stdout);
  std::string output;
  const int code = run_capture(args, slurm / ("sbatch-" + std::to_string(k) + ".log"), &output);
  // the job id: the first line of --parsable's output ("JOBID" or "JOBID;CLUSTER")
  std::string job = output.substr(0, output.find_first_of(";\n"));
  const bool has_id = !job.empty() && job.find_first_not_of("0123456789") == std::string::npos;
  if (g_signal != 0) return g_signal;
  if (!has_id)
    throw SweepError(o.sbatch + " failed (exit " + std::to_string(code) + "): " +
                     (output.empty() ? std::string("no output") : output) + " (script " + script.string() + ")");
  {
    std::ofstream jobs(slurm / "jobs.txt", std::ios::app);
    jobs << job << " " << script.filename().string() << "\n";
  }
  if (!o.wait) {
    std::printf("submitted job %s: follow it with `squeue -j %s`; when it has ended: kfsim sweep collect %s\n",
                job.c_str(), job.c_str(), dir.string().c_str());
    return 0;
  }
  // with --wait, sbatch's exit code is the highest of its tasks': a task exits non-zero only when it could not
  // record its run (a run's own failure is in its status.json)
  std::printf("job %s ended (sbatch exit %d)\n", job.c_str(), code);
  if (code != 0)
    std::fprintf(stderr, "kfsim: sweep: job %s: some tasks failed to run; see %s/task-%s_*.log\n", job.c_str(),
                 slurm.string().c_str(), job.c_str());
  return 0;
}

}  // namespace

int run_sweep_task(const fs::path& dir, int index, const fs::path& kfsim_in) {
  install_sweep_handlers();
  const nlohmann::json plan = load_plan(dir);
  if (index < 0 || index >= static_cast<int>(plan["runs"].size()))
    throw SweepError(dir.string() + ": no run " + std::to_string(index) + " (the sweep has " +
                     std::to_string(plan["runs"].size()) + ")");
  const fs::path kfsim = kfsim_in.empty() ? self_exe() : kfsim_in;
  const TaskResult r = execute_run(dir, index, plan["resources"]["cpus"].get<int>(), kfsim);
  if (r.skipped) {
    std::printf("run %s: done already, skipped\n", run_folder(index).c_str());
    return r.signal != 0 ? 128 + r.signal : 0;
  }
  std::printf("run %s (%s): exit %d, %.1f s, log %s\n", run_folder(index).c_str(),
              run_label(plan, plan["runs"][index]).c_str(), r.exit_code, r.wall_s, r.log.c_str());
  return g_signal != 0 ? 128 + g_signal : 0;
}

int run_sweep(const fs::path& sweep_file, const SweepOptions& o) {
  // everything checked before any run starts
  const Sweep sweep = load_sweep(sweep_file);
  const int n = static_cast<int>(sweep.runs.size());
  if (n > o.max_runs && !o.yes)
    throw SweepError(sweep_file.string() + ": " + std::to_string(n) + " runs, more than --max-runs " +
                     std::to_string(o.max_runs) + "; pass --yes to run them all (or raise --max-runs)");
  if (o.slurm && n > 0 && sweep.runs.back().index > 100000)
    throw SweepError(sweep_file.string() + ": more than 100000 runs do not fit one Slurm job array");
  const fs::path dir = io::normalise_output_path(o.out);
  const fs::path kfsim = o.kfsim.empty() ? self_exe() : fs::absolute(o.kfsim);
  install_sweep_handlers();

  // one executor per folder at a time
  fs::create_directories(dir);
  const int lock = ::open((dir / ".sweep.lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock < 0 || ::flock(lock, LOCK_EX | LOCK_NB) != 0) {
    if (lock >= 0) ::close(lock);
    throw SweepError(dir.string() + ": another kfsim sweep is executing in this folder");
  }
  prepare_folder(sweep, dir, kfsim);
  const nlohmann::json plan = load_plan(dir);

  std::vector<int> pending;
  for (const SweepRun& r : sweep.runs)
    if (!run_done(dir, r.index)) pending.push_back(r.index);
  std::printf("sweep %s: %d runs (%zu strategies each), %d done, %zu to run %s\n", sweep.name.c_str(), n,
              sweep.strategies.size(), n - static_cast<int>(pending.size()), pending.size(),
              o.slurm ? "through Slurm" : ("here, " + std::to_string(std::max(1, o.jobs)) + " at once").c_str());
  std::fflush(stdout);
  int signal = 0;
  if (!pending.empty()) {
    if (o.slurm) {
      signal = execute_slurm(dir, plan, pending, o, kfsim);
      if (signal == 0 && !o.wait) {
        ::close(lock);
        return 0;
      }
    } else {
      signal = execute_local(dir, plan, pending, o.jobs, kfsim);
    }
  }
  ::close(lock);
  if (signal != 0) {
    std::fprintf(stderr, "kfsim: sweep: stopped by signal %d; run the same command again to continue\n", signal);
    return 128 + signal;
  }
  const nlohmann::json summary = collect_sweep(dir);
  const nlohmann::json& c = summary["counts"];
  std::printf("%s/report.md: %d runs, %d ok, %d failed, %d not done\n", dir.string().c_str(), c["runs"].get<int>(),
              c["ok"].get<int>(), c["failed"].get<int>(), c["not_done"].get<int>());
  return c["failed"].get<int>() == 0 && c["not_done"].get<int>() == 0 ? 0 : 1;
}

// ---------------------------------------------------------------------------------------------------------------
// collect

namespace {

struct RunData {
  int index = 0;
  std::string state;                            // ok | failed | not_done
  nlohmann::json status;                        // status.json, or null
  nlohmann::json metrics;                       // run/metrics.json, or null
  std::map<std::string, bool> strategy_failed;  // per strategy: left out of the statistics
  std::vector<std::string> failures;
};

std::optional<double> metric_of(const nlohmann::json& strategy_metrics, const SweepMetric& m) {
  const nlohmann::json::json_pointer ptr(m.pointer);
  if (!strategy_metrics.contains(ptr) || !strategy_metrics[ptr].is_number()) return std::nullopt;
  return strategy_metrics[ptr].get<double>() * m.scale;
}

nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json summary_json(const std::vector<double>& x, const BootstrapConfig& b) {
  const auto ci = bootstrap_mean_ci(x, b);
  return {{"n", x.size()},
          {"mean", number_or_null(mean_of(x))},
          {"median", number_or_null(median_of(x))},
          {"ci95", ci ? nlohmann::json::array({ci->low, ci->high}) : nlohmann::json(nullptr)}};
}

std::string fmt(const nlohmann::json& v, const char* format = "%.4g") {
  if (!v.is_number()) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v.get<double>());
  return buf;
}

std::string cell_label(const nlohmann::json& plan, const std::vector<int>& cell) {
  std::string label;
  for (std::size_t k = 0; k < cell.size(); ++k)
    label += (label.empty() ? "" : ", ") + short_field(plan["axes"][k]["field"].get<std::string>()) + "=" +
             plan["axes"][k]["labels"][cell[k]].get<std::string>();
  return label.empty() ? "all" : label;
}

}  // namespace

nlohmann::json collect_sweep(const fs::path& dir_in) {
  const fs::path dir = fs::absolute(dir_in);
  const nlohmann::json plan = load_plan(dir);
  const std::vector<std::string> strategies = plan["strategies"];
  const std::string reference = plan["reference"];
  BootstrapConfig boot;
  boot.resamples = plan["bootstrap"]["resamples"].get<int>();
  boot.seed = plan["bootstrap"]["seed"].get<std::uint64_t>();

  // every run: its state, its metrics, which strategies failed
  std::vector<RunData> runs;
  nlohmann::json runs_json = nlohmann::json::array();
  int ok = 0, failed = 0, not_done = 0;
  for (const auto& pr : plan["runs"]) {
    RunData r;
    r.index = pr["index"].get<int>();
    const fs::path folder = dir / pr["folder"].get<std::string>();
    if (fs::is_regular_file(folder / "status.json")) r.status = read_json_file(folder / "status.json");
    if (fs::is_regular_file(folder / "run" / "metrics.json")) r.metrics = read_json_file(folder / "run" / "metrics.json");
    const int exit_code = r.status.is_object() ? r.status["exit_code"].get<int>() : -1;
    if (r.metrics.is_null()) {
      r.state = r.status.is_object() ? "failed" : "not_done";
      if (r.status.is_object()) r.failures.push_back("kfsim run exited " + std::to_string(exit_code) + " without metrics");
      for (const auto& s : strategies) r.strategy_failed[s] = true;
    } else {
      // a strategy fails with the vehicle, or by a failure that names it
      bool vehicle = r.metrics["vehicle"]["off_route"].get<bool>() || r.metrics["vehicle"]["stuck"].get<bool>();
      for (const auto& f : r.metrics["failures"]) r.failures.push_back(f.get<std::string>());
      for (const auto& s : strategies) {
        bool bad = vehicle;
        for (const auto& f : r.failures) bad = bad || f.rfind(s + ":", 0) == 0;
        r.strategy_failed[s] = bad;
      }
      r.state = r.failures.empty() && exit_code <= 0 ? "ok" : "failed";
    }
    (r.state == "ok" ? ok : r.state == "failed" ? failed : not_done)++;
    nlohmann::json values = nlohmann::json::object();
    for (std::size_t k = 0; k < plan["axes"].size(); ++k)
      values[plan["axes"][k]["field"].get<std::string>()] = plan["axes"][k]["labels"][pr["values"][k].get<int>()];
    nlohmann::json failed_strategies = nlohmann::json::array();
    for (const auto& s : strategies)
      if (r.strategy_failed[s] && !r.metrics.is_null()) failed_strategies.push_back(s);
    runs_json.push_back({{"index", r.index},
                         {"folder", pr["folder"]},
                         {"seed", pr["seed"]},
                         {"values", values},
                         {"state", r.state},
                         {"exit_code", r.status.is_object() ? r.status["exit_code"] : nlohmann::json(nullptr)},
                         {"attempts", r.status.is_object() ? r.status["attempt"] : nlohmann::json(0)},
                         {"log", r.status.is_object() ? r.status["log"] : nlohmann::json(nullptr)},
                         {"wall_s", r.status.is_object() ? r.status["wall_s"] : nlohmann::json(nullptr)},
                         {"failures", r.failures},
                         {"failed_strategies", failed_strategies}});
    runs.push_back(std::move(r));
  }

  // cells: the combinations of axis values, in grid order; each holds its runs (one per seed)
  std::map<std::vector<int>, std::vector<int>> cell_runs;
  std::vector<std::vector<int>> cell_order;
  for (const auto& pr : plan["runs"]) {
    const std::vector<int> cell = pr["values"];
    if (!cell_runs.count(cell)) cell_order.push_back(cell);
    cell_runs[cell].push_back(pr["index"].get<int>());
  }
  const auto& metrics = sweep_metrics();
  nlohmann::json cells = nlohmann::json::array();
  for (const auto& cell : cell_order) {
    nlohmann::json values = nlohmann::json::object();
    for (std::size_t k = 0; k < cell.size(); ++k)
      values[plan["axes"][k]["field"].get<std::string>()] = plan["axes"][k]["labels"][cell[k]];
    // per strategy: the values over the seeds where it did not fail
    std::map<std::string, std::map<std::string, std::vector<std::optional<double>>>> per_run;  // strategy, metric
    nlohmann::json per_strategy = nlohmann::json::array();
    for (std::size_t si = 0; si < strategies.size(); ++si) {
      const std::string& s = strategies[si];
      int used = 0, s_failed = 0, missing = 0;
      for (int index : cell_runs[cell]) {
        const RunData& r = runs[index];
        if (r.state == "not_done") {
          ++missing;
        } else if (r.strategy_failed.at(s)) {
          ++s_failed;
        } else {
          ++used;
        }
        for (const SweepMetric& m : metrics) {
          std::optional<double> v;
          if (r.state != "not_done" && !r.strategy_failed.at(s)) v = metric_of(r.metrics["strategies"][si]["metrics"], m);
          per_run[s][m.key].push_back(v);
        }
      }
      nlohmann::json stats = nlohmann::json::object();
      for (const SweepMetric& m : metrics) {
        std::vector<double> x;
        for (const auto& v : per_run[s][m.key])
          if (v) x.push_back(*v);
        stats[m.key] = summary_json(x, boot);
      }
      per_strategy.push_back({{"name", s}, {"runs_used", used}, {"runs_failed", s_failed}, {"runs_not_done", missing},
                              {"failed_share", used + s_failed > 0 ? nlohmann::json(static_cast<double>(s_failed) /
                                                                                    (used + s_failed))
                                                                   : nlohmann::json(nullptr)},
                              {"metrics", stats}});
    }
    // paired: each strategy against the reference, on the runs (same seed, same scene) where both did not fail
    nlohmann::json paired = nlohmann::json::array();
    for (const std::string& s : strategies) {
      if (s == reference) continue;
      nlohmann::json pm = nlohmann::json::object();
      for (const SweepMetric& m : metrics) {
        std::vector<double> d;
        const auto& a = per_run[s][m.key];
        const auto& b = per_run[reference][m.key];
        for (std::size_t i = 0; i < a.size(); ++i)
          if (a[i] && b[i]) d.push_back(*a[i] - *b[i]);
        nlohmann::json j = summary_json(d, boot);
        const SignedRankResult w = wilcoxon_signed_rank(d);
        j["wilcoxon"] = {{"n_nonzero", w.n}, {"zeros", w.zeros}, {"w_plus", w.w_plus}, {"w_minus", w.w_minus},
                         {"p_value", w.p_value}, {"exact", w.exact}};
        pm[m.key] = j;
      }
      paired.push_back({{"strategy", s}, {"reference", reference}, {"difference", s + " - " + reference},
                        {"metrics", pm}});
    }
    cells.push_back({{"values", values}, {"value_index", cell}, {"seeds", cell_runs[cell].size()},
                     {"strategies", per_strategy}, {"paired", paired}});
  }

  nlohmann::json timing = nlohmann::json::array({"runs[].wall_s"});
  for (const SweepMetric& m : metrics)
    if (m.timing) timing.push_back(std::string("cells[].strategies[].metrics.") + m.key + ", cells[].paired[].metrics." + m.key);
  nlohmann::json out = {{"format", kSweepFormat},
                        {"name", plan["name"]},
                        {"sweep_file", plan["sweep_file"]},
                        {"axes", plan["axes"]},
                        {"seeds", plan["seeds"]},
                        {"strategies", strategies},
                        {"reference", reference},
                        {"bootstrap", plan["bootstrap"]},
                        {"counts", {{"runs", runs.size()}, {"ok", ok}, {"failed", failed}, {"not_done", not_done}}},
                        {"runs", runs_json},
                        {"cells", cells},
                        {"timing_fields", timing}};

  // ---- figures: each axis on x, one line per strategy (mean, bars: 95% CI); one figure per combination of the
  // other axes' values; a sweep of seeds only: the seeds on x
  std::vector<std::string> figures;
  const std::size_t n_axes = plan["axes"].size();
  auto draw = [&](const std::string& stem, const std::string& title, const std::string& xlabel,
                  const std::vector<double>& xs, const std::vector<std::string>& tics,
                  const std::function<nlohmann::json(std::size_t point, std::size_t si)>& at) {
    // the failed share first in each figure: where a strategy failed, its other panels have no point
    const std::vector<std::vector<const char*>> groups = {{"failed_share", "ate_4dof_m", "degenerate_share", "lambda_min"},
                                                          {"failed_share", "keyframes", "keyframe_mb", "keyframes_per_submap", "time_per_scan_ms"}};
    const char* names[] = {"accuracy", "map"};
    const double span = xs.size() > 1 ? (xs.back() - xs.front()) : 1.0;
    for (std::size_t g = 0; g < groups.size(); ++g) {
      std::vector<Panel> panels;
      for (const char* key : groups[g]) {
        static const SweepMetric kFailed = {"failed_share", "", 1.0, "failed share", false};
        const bool failed_panel = std::string(key) == "failed_share";
        const SweepMetric& m = failed_panel ? kFailed : *std::find_if(metrics.begin(), metrics.end(), [&](const SweepMetric& x) {
          return std::string(x.key) == key;
        });
        Panel p;
        p.ylabel = m.title;
        p.xlabel = xlabel;
        for (std::size_t k = 0; k < tics.size(); ++k) p.xtics.push_back({xs[k], tics[k]});
        for (std::size_t si = 0; si < strategies.size(); ++si) {
          Series ser;
          ser.name = strategies[si];
          // a small offset per strategy, so the bars do not hide each other
          const double dodge = 0.012 * span * (static_cast<double>(si) - 0.5 * (strategies.size() - 1.0));
          for (std::size_t k = 0; k < xs.size(); ++k) {
            const nlohmann::json o = at(k, si);
            const nlohmann::json v = !o.is_object() ? nlohmann::json(nullptr)
                                     : failed_panel ? nlohmann::json{{"mean", o["failed_share"]}, {"ci95", nullptr}}
                                                    : o["metrics"][m.key];
            const double nan = std::numeric_limits<double>::quiet_NaN();
            const bool has = v.is_object() && v["mean"].is_number();
            ser.x.push_back(xs[k] + dodge);
            ser.y.push_back(has ? v["mean"].get<double>() : nan);
            const bool ci = has && v["ci95"].is_array();
            ser.y_low.push_back(ci ? v["ci95"][0].get<double>() : nan);
            ser.y_high.push_back(ci ? v["ci95"][1].get<double>() : nan);
          }
          p.series.push_back(std::move(ser));
        }
        panels.push_back(std::move(p));
      }
      PlotOptions po;
      po.width = 760;
      po.height = 210 * static_cast<int>(panels.size()) + 40;
      po.title = title + " (mean over seeds, bars: 95% bootstrap CI)";
      const std::string file = "plot_" + stem + "_" + names[g] + ".png";
      plot_panels(dir / file, panels, po);
      figures.push_back(file);
    }
  };
  if (n_axes == 0 && !cells.empty()) {
    // seeds on x: each run's own value (no interval)
    std::vector<double> xs;
    std::vector<std::string> tics;
    for (const auto& s : plan["seeds"]) {
      xs.push_back(static_cast<double>(xs.size()));
      tics.push_back(std::to_string(s.get<std::uint64_t>()));
    }
    draw("seed", plan["name"].get<std::string>(), "seed", xs, tics,
         [&](std::size_t point, std::size_t si) -> nlohmann::json {
           const RunData& r = runs[point];
           if (r.state == "not_done") return nullptr;
           const bool bad = r.strategy_failed.at(strategies[si]);
           nlohmann::json o = {{"failed_share", bad ? 1.0 : 0.0}, {"metrics", nlohmann::json::object()}};
           for (const SweepMetric& m : metrics) {
             const auto v = bad ? std::nullopt : metric_of(r.metrics["strategies"][si]["metrics"], m);
             o["metrics"][m.key] = {{"mean", v ? nlohmann::json(*v) : nlohmann::json(nullptr)}, {"ci95", nullptr}};
           }
           return o;
         });
  }
  for (std::size_t a = 0; a < n_axes; ++a) {
    const nlohmann::json& axis = plan["axes"][a];
    const std::size_t nv = axis["labels"].size();
    std::vector<double> xs;
    std::vector<std::string> tics;
    for (std::size_t k = 0; k < nv; ++k) {
      xs.push_back(axis["numeric"].get<bool>() ? axis["numbers"][k].get<double>() : static_cast<double>(k));
      if (!axis["numeric"].get<bool>()) tics.push_back(axis["labels"][k].get<std::string>());
    }
    // the combinations of the other axes' values
    std::vector<std::vector<int>> others;
    for (const auto& cell : cell_order)
      if (cell[a] == 0) others.push_back(cell);
    for (const auto& base : others) {
      std::string rest, rest_slug;
      for (std::size_t k = 0; k < n_axes; ++k)
        if (k != a) {
          rest += (rest.empty() ? "" : ", ") + short_field(plan["axes"][k]["field"]) + "=" +
                  plan["axes"][k]["labels"][base[k]].get<std::string>();
          rest_slug += "_" + std::to_string(base[k]);
        }
      const std::string field = axis["field"];
      draw(file_slug(field) + rest_slug, plan["name"].get<std::string>() + (rest.empty() ? "" : " (" + rest + ")"),
           field, xs, tics, [&](std::size_t point, std::size_t si) -> nlohmann::json {
             std::vector<int> cell = base;
             cell[a] = static_cast<int>(point);
             const auto it = std::find(cell_order.begin(), cell_order.end(), cell);
             if (it == cell_order.end()) return nullptr;
             return cells[static_cast<std::size_t>(it - cell_order.begin())]["strategies"][si];
           });
    }
  }
  out["figures"] = figures;

  // ---- report.md
  std::string md = "# Sweep " + plan["name"].get<std::string>() + "\n\n";
  md += "Sweep file `" + plan["sweep_file"].get<std::string>() + "`; " + std::to_string(runs.size()) + " runs: ";
  std::string axes_text;
  for (const auto& a : plan["axes"]) {
    std::string labels;
    for (const auto& l : a["labels"]) labels += (labels.empty() ? "" : ", ") + l.get<std::string>();
    axes_text += "`" + a["field"].get<std::string>() + "` in {" + labels + "} x ";
  }
  std::string seeds_text;
  for (const auto& s : plan["seeds"]) seeds_text += (seeds_text.empty() ? "" : ", ") + std::to_string(s.get<std::uint64_t>());
  md += axes_text + "seeds {" + seeds_text + "}; strategies ";
  for (std::size_t i = 0; i < strategies.size(); ++i) md += (i ? ", " : "") + strategies[i];
  md += " (every strategy runs on the same simulated scans of a run).\n\n";
  md += "**" + std::to_string(ok) + " runs ok, " + std::to_string(failed) + " failed, " + std::to_string(not_done) +
        " not done.** Statistics are over seeds; a strategy that failed in a run (vehicle off route or stuck, scans "
        "not ok, estimate frozen, no estimate) is left out of them and counted in `failed`. Intervals: 95% "
        "percentile bootstrap of the mean (" + std::to_string(boot.resamples) + " resamples, seed " +
        std::to_string(boot.seed) + "). Paired: strategy minus " + reference +
        " on the same seed and scene, with the two-sided Wilcoxon signed-rank test (exact distribution up to " +
        std::to_string(kExactMaxN) + " pairs).\n\n";
  if (failed + not_done > 0) {
    md += "## Runs that failed or are not done\n\n| run | values | state | exit code | failures | log |\n|---|---|---|---|---|---|\n";
    for (const auto& r : runs_json) {
      if (r["state"] == "ok") continue;
      std::string f;
      for (const auto& x : r["failures"]) f += (f.empty() ? "" : "; ") + x.get<std::string>();
      md += "| " + r["folder"].get<std::string>() + " | " + run_label(plan, plan["runs"][r["index"].get<int>()]) + " | " +
            r["state"].get<std::string>() + " | " + (r["exit_code"].is_null() ? "-" : std::to_string(r["exit_code"].get<int>())) +
            " | " + f + " | " + (r["log"].is_null() ? "-" : r["log"].get<std::string>()) + " |\n";
    }
    md += "\n";
  }
  md += "## Per strategy (mean, median, [95% CI])\n\n";
  for (const SweepMetric& m : metrics) {
    md += "### " + std::string(m.title) + (m.timing ? " (a timing: depends on the machine and its load)" : "") + "\n\n";
    md += "| cell | strategy | n | failed | mean | median | 95% CI |\n|---|---|---|---|---|---|---|\n";
    for (std::size_t c = 0; c < cells.size(); ++c)
      for (const auto& s : cells[c]["strategies"]) {
        const auto& v = s["metrics"][m.key];
        md += "| " + cell_label(plan, cell_order[c]) + " | " + s["name"].get<std::string>() + " | " +
              std::to_string(v["n"].get<int>()) + " | " + std::to_string(s["runs_failed"].get<int>()) + " | " +
              fmt(v["mean"]) + " | " + fmt(v["median"]) + " | " +
              (v["ci95"].is_array() ? "[" + fmt(v["ci95"][0]) + ", " + fmt(v["ci95"][1]) + "]" : "n/a") + " |\n";
      }
    md += "\n";
  }
  md += "## Paired differences (strategy - " + reference + ", same seed and scene)\n\n";
  md += "Rows without a pair (no seed where both strategies did not fail) are left out.\n\n";
  md += "| cell | metric | difference | n | mean | median | 95% CI | W+ | W- | p (two-sided) |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n";
  for (std::size_t c = 0; c < cells.size(); ++c)
    for (const SweepMetric& m : metrics) {
      if (m.timing) continue;
      for (const auto& p : cells[c]["paired"]) {
        const auto& v = p["metrics"][m.key];
        const auto& w = v["wilcoxon"];
        if (v["n"].get<int>() == 0) continue;  // no seed where both did not fail
        md += "| " + cell_label(plan, cell_order[c]) + " | " + m.title + " | " + p["difference"].get<std::string>() +
              " | " + std::to_string(v["n"].get<int>()) + " | " + fmt(v["mean"]) + " | " + fmt(v["median"]) + " | " +
              (v["ci95"].is_array() ? "[" + fmt(v["ci95"][0]) + ", " + fmt(v["ci95"][1]) + "]" : "n/a") + " | " +
              fmt(w["w_plus"], "%.1f") + " | " + fmt(w["w_minus"], "%.1f") + " | " + fmt(w["p_value"], "%.3g") +
              (w["exact"].get<bool>() ? "" : " (normal approx.)") + " |\n";
      }
    }
  md += "\n## Figures\n\n";
  for (const auto& f : figures) md += "![" + f + "](" + f + ")\n\n";
  md += "Each run: `kfsim run runs/NNNN/scenario.yaml --out runs/NNNN/run`; per-run folders are not part of this "
        "report (sweep.json lists every run with its state, exit code and log).\n";

  write_atomic(dir / "sweep.json", out.dump(2) + "\n");
  write_atomic(dir / "report.md", md);
  return out;
}

}  // namespace kf::reports
