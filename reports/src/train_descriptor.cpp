#include "kf/reports/train_descriptor.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <numeric>
#include <set>
#include <sstream>

#include "kf/core/metrics.hpp"
#include "kf/core/random.hpp"
#include "kf/io/config_io.hpp"
#include "kf/io/yaml_document.hpp"
#include "kf/reports/plot.hpp"
#include "kf/reports/stats.hpp"
#include "kf/io/output.hpp"
#include "kf/sim/simulation.hpp"

namespace fs = std::filesystem;

namespace kf::reports {

namespace {

constexpr const char* kMarker = "train.json";

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// ---------------------------------------------------------------------------------------------------------------
// config: kf_io's YamlReader / JsonWriter over the fields below (unknown keys are errors naming file and key)

// the config's fields (lists through the reader's own calls, so to_json and the reader stay in step)
template <class V> void visit(V& v, TrainDescriptorConfig& c) {
  v.num("seed", c.seed, 0.0, 1.8e19, "");
  v.strings("scenes", c.scenes, scenes::scene_type_names());
  v.strings("lidars", c.lidars, sim::lidar_model_names());
  v.seeds("seeds", c.seeds, false);
  v.seeds("validation_seeds", c.validation_seeds, true);
  v.seeds("test_seeds", c.test_seeds, true);
  v.num("laps", c.laps, 0.05, 10.0, "");
  v.num("max_duration", c.max_duration, 1.0, 600.0, "s");
  v.num("keep_every", c.keep_every, 1, 100, "");
  v.num("voxel", c.voxel_m, 0.05, 10.0, "m");
  v.num("epochs", c.epochs, 1, 10000, "");
  v.num("batch", c.batch, 3, 256, "");
  v.sub("trainer", c.trainer);
  v.sub("net", c.net);
  v.num("rows", c.rows, 16, 256, "");
  v.num("columns", c.columns, 8, 4096, "");
}

/// The training config as a fields() struct, for kf_io's visitors.
struct ConfigFields {
  TrainDescriptorConfig& config;
  template <class V> void fields(V& v) { visit(v, config); }
};

// ---------------------------------------------------------------------------------------------------------------
// data: simulated drives, kept scans, overlap labels

/// One kept scan of a drive: ground-truth pose, deskewed sensor-frame points, and (optionally) world voxels.
struct Sample {
  Iso3d T_world_sensor = Iso3d::Identity();
  std::vector<Vec3d> points_sensor;
  std::vector<VoxelKey> voxels;
};

/// Runs the drive and keeps every keep_every-th scan, deskewed with the ground-truth column poses.
std::vector<Sample> simulate_samples(const sim::Scenario& scenario, int keep_every, double voxel_m) {
  const scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
  std::vector<Sample> out;
  sim::run_simulation(scenario, scene, 0, [&](const sim::SimulationStep& step) {
    if (step.scan.index % keep_every != 0) return;
    Sample s;
    s.T_world_sensor = step.T_world_sensor;
    const Iso3d T_sensor_world = step.T_world_sensor.inverse();
    const std::vector<Vec3d> world = step.scan.world_points();
    s.points_sensor.reserve(world.size());
    for (const Vec3d& p : world) s.points_sensor.push_back(T_sensor_world * p);
    if (voxel_m > 0.0) s.voxels = voxel_keys(world, Iso3d::Identity(), voxel_m);
    out.push_back(std::move(s));
  });
  return out;
}

/// A drive ready for training: range images (plain and yaw-rotated) and the overlap matrix.
struct Drive {
  std::string name;
  std::vector<std::vector<float>> images, rotated;
  std::vector<std::vector<float>> baseline;  // the default descriptor of each scan, for comparison
  std::vector<float> overlap;  // n * n
  int size() const { return static_cast<int>(images.size()); }
  float J(int i, int j) const { return overlap[static_cast<std::size_t>(i) * images.size() + static_cast<std::size_t>(j)]; }
};

Drive make_drive(const TrainDescriptorConfig& c, const std::string& scene, const std::string& lidar,
                 std::uint64_t seed, const RangeImageGeometry& geometry) {
  sim::Scenario scenario = descriptor_drive(scene, lidar, seed, 1.0);
  const double lap_m = scenes::make_scene(scenario.scene, scenario.seed).route.length();
  scenario.duration = std::min(c.max_duration, c.laps * lap_m / scenario.vehicle.speed);
  const std::vector<Sample> samples = simulate_samples(scenario, c.keep_every, c.voxel_m);
  Drive d;
  d.name = scene + "/" + lidar + "/seed" + std::to_string(seed);
  const std::size_t n = samples.size();
  d.overlap.assign(n * n, 0.0f);
  const auto fallback = make_descriptor();
  for (std::size_t i = 0; i < n; ++i) {
    d.images.push_back(range_image(samples[i].points_sensor, geometry));
    d.baseline.push_back(fallback->compute(samples[i].points_sensor));
    // the same scan turned about z by a random angle: other pixels, same place
    CounterRng rng(c.seed, stream_id("train_yaw"), seed, i, std::hash<std::string>{}(scene + lidar) & 0xffff);
    const double yaw = 2.0 * M_PI * rng.uniform();
    const Eigen::AngleAxisd R(yaw, Vec3d::UnitZ());
    std::vector<Vec3d> turned(samples[i].points_sensor.size());
    for (std::size_t k = 0; k < turned.size(); ++k) turned[k] = R * samples[i].points_sensor[k];
    d.rotated.push_back(range_image(turned, geometry));
    d.overlap[i * n + i] = 1.0f;
    for (std::size_t j = 0; j < i; ++j)
      d.overlap[i * n + j] = d.overlap[j * n + i] = static_cast<float>(jaccard_index(samples[i].voxels, samples[j].voxels));
  }
  return d;
}

/// The batch around anchor @p a of drive @p d: half its overlapping scans (J > 0.1), half any scans.
void make_batch(const Drive& d, int a, int batch, CounterRng& rng, std::vector<std::vector<float>>& images,
                std::vector<float>& overlap) {
  const int n = d.size();
  std::vector<int> chosen{a}, near, all;
  for (int j = 0; j < n; ++j) {
    if (j == a) continue;
    all.push_back(j);
    if (d.J(a, j) > 0.1f) near.push_back(j);
  }
  auto draw = [&](std::vector<int>& pool, int count) {
    for (int k = 0; k < count && !pool.empty(); ++k) {
      const std::size_t pick = static_cast<std::size_t>(rng.bits() % pool.size());
      const int j = pool[pick];
      pool.erase(pool.begin() + static_cast<std::ptrdiff_t>(pick));
      if (std::find(chosen.begin(), chosen.end(), j) == chosen.end()) chosen.push_back(j);
      else --k;
    }
  };
  const int want = std::min(batch, n);
  draw(near, (want - 1) / 2);
  while (static_cast<int>(chosen.size()) < want && !all.empty()) draw(all, want - static_cast<int>(chosen.size()));
  const std::size_t b = chosen.size();
  images.clear();
  overlap.assign(b * b, 0.0f);
  for (std::size_t i = 0; i < b; ++i) {
    const bool turned = (rng.bits() & 1u) != 0;  // plain or rotated copy
    images.push_back(turned ? d.rotated[static_cast<std::size_t>(chosen[i])] : d.images[static_cast<std::size_t>(chosen[i])]);
    for (std::size_t j = 0; j < b; ++j) overlap[i * b + j] = d.J(chosen[i], chosen[j]);
  }
}

/// Spearman over all pairs of a drive for given descriptors.
double drive_spearman(const Drive& d, const std::vector<std::vector<float>>& phi) {
  std::vector<double> overlap, distance;
  for (int i = 0; i < d.size(); ++i)
    for (int j = i + 1; j < d.size(); ++j) {
      overlap.push_back(d.J(i, j));
      distance.push_back(descriptor_distance(phi[static_cast<std::size_t>(i)], phi[static_cast<std::size_t>(j)]));
    }
  return spearman(overlap, distance);
}

void write_text(const fs::path& file, const std::string& text) { io::write_file(file, text); }

}  // namespace

// ---------------------------------------------------------------------------------------------------------------

TrainDescriptorConfig load_train_config(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw sim::ConfigError(path + ": cannot read the training config");
  std::stringstream text;
  text << in.rdbuf();
  YAML::Node root;
  try {
    root = io::load_yaml_document(text.str(), path);
  } catch (const io::YamlError& e) {
    throw sim::ConfigError(e.what());
  }
  TrainDescriptorConfig c;
  if (root.IsNull()) return c;
  if (!root.IsMap()) throw sim::ConfigError(path + ": expected a mapping of keys at the top level");
  ConfigFields fields{c};
  io::YamlReader::read_struct(root, path, "", fields);
  if (c.net.d_model % c.net.heads != 0)
    throw sim::ConfigError(path + ": net.d_model: " + std::to_string(c.net.d_model) +
                           " is not a multiple of net.heads (" + std::to_string(c.net.heads) + ")");
  if (!(c.trainer.calib_low <= c.trainer.calib_high))
    throw sim::ConfigError(path + ": trainer.calib_low must not exceed trainer.calib_high");
  for (std::uint64_t s : c.seeds)
    if (std::count(c.validation_seeds.begin(), c.validation_seeds.end(), s) ||
        std::count(c.test_seeds.begin(), c.test_seeds.end(), s))
      throw sim::ConfigError(path + ": seeds: " + std::to_string(s) +
                             " is also a validation or test seed (they must be unseen in training)");
  return c;
}

nlohmann::json to_json(const TrainDescriptorConfig& config) {
  TrainDescriptorConfig c = config;
  ConfigFields fields{c};
  return io::JsonWriter::write_struct(fields);
}

sim::Scenario descriptor_drive(const std::string& scene, const std::string& lidar, std::uint64_t seed,
                               double duration_s) {
  sim::Scenario s;
  s.seed = seed;
  s.duration = duration_s;
  s.scene.type = scene;
  s.scene.hallway.feature_density = 0.3;  // doors and pillars: a featureless corridor looks the same everywhere
  s.scene.forest.loop_radius = 10.0;
  s.scene.campus.loop_radius = 12.0;
  s.vehicle.speed = 3.0;
  s.lidar.model = lidar;
  s.lidar.columns = 512;
  s.lidar.rate_hz = 10;
  return s;
}

nlohmann::json grade_descriptors(const std::vector<const ScanDescriptor*>& descriptors, std::uint64_t seed,
                                 const std::vector<std::string>& scenes, const std::vector<std::string>& lidars) {
  nlohmann::json rows = nlohmann::json::array();
  std::map<std::string, std::vector<double>> spearman_of, recall_of;
  for (const std::string& lidar : lidars)
    for (const std::string& scene : scenes) {
      // Spearman: every 5th scan of a 10 s drive (2 s of it standing still), all pairs
      {
        const std::vector<Sample> samples = simulate_samples(descriptor_drive(scene, lidar, seed, 10.0), 5, 0.5);
        nlohmann::json row = {{"scene", scene}, {"lidar", lidar}, {"test", "spearman"}};
        std::vector<double> overlap;
        for (std::size_t i = 0; i < samples.size(); ++i)
          for (std::size_t j = i + 1; j < samples.size(); ++j)
            overlap.push_back(jaccard_index(samples[i].voxels, samples[j].voxels));
        row["pairs"] = overlap.size();
        for (const ScanDescriptor* phi : descriptors) {
          std::vector<std::vector<float>> v;
          for (const Sample& s : samples) v.push_back(phi->compute(s.points_sensor));
          std::vector<double> distance;
          for (std::size_t i = 0; i < v.size(); ++i)
            for (std::size_t j = i + 1; j < v.size(); ++j) distance.push_back(descriptor_distance(v[i], v[j]));
          const double rho = spearman(overlap, distance);
          row[phi->name()] = rho;
          spearman_of[phi->name()].push_back(rho);
        }
        rows.push_back(row);
        std::fprintf(stderr, "grade seed %llu %s %s spearman: %s\n", static_cast<unsigned long long>(seed),
                     scene.c_str(), lidar.c_str(), row.dump().c_str());
      }
      if (scene == "hallway") continue;  // recall needs a loop
      // recall@1 on the second lap
      sim::Scenario scenario = descriptor_drive(scene, lidar, seed, 1.0);
      const double lap_m = scenes::make_scene(scenario.scene, scenario.seed).route.length();
      scenario.duration = 1.5 * lap_m / scenario.vehicle.speed;
      const std::vector<Sample> samples = simulate_samples(scenario, 2, 0.0);
      std::vector<double> along(samples.size(), 0.0);
      for (std::size_t i = 1; i < samples.size(); ++i)
        along[i] = along[i - 1] +
                   (samples[i].T_world_sensor.translation() - samples[i - 1].T_world_sensor.translation()).norm();
      nlohmann::json row = {{"scene", scene}, {"lidar", lidar}, {"test", "recall@1"}, {"lap_m", lap_m}};
      for (const ScanDescriptor* phi : descriptors) {
        std::vector<std::vector<float>> v;
        for (const Sample& s : samples) v.push_back(phi->compute(s.points_sensor));
        int queries = 0, hits = 0;
        for (std::size_t q = 0; q < samples.size(); ++q) {
          if (along[q] < lap_m) continue;
          double best = 1e9;
          std::size_t best_i = 0;
          for (std::size_t c = 0; c < q && along[c] <= along[q] - 0.5 * lap_m; ++c) {
            const double d = descriptor_distance(v[q], v[c]);
            if (d < best) best = d, best_i = c;
          }
          ++queries;
          if ((samples[q].T_world_sensor.translation() - samples[best_i].T_world_sensor.translation()).norm() < 5.0)
            ++hits;
        }
        const double recall = queries > 0 ? static_cast<double>(hits) / queries : 0.0;
        row[phi->name()] = recall;
        row["queries"] = queries;
        recall_of[phi->name()].push_back(recall);
      }
      rows.push_back(row);
      std::fprintf(stderr, "grade seed %llu %s %s recall: %s\n", static_cast<unsigned long long>(seed),
                   scene.c_str(), lidar.c_str(), row.dump().c_str());
    }
  nlohmann::json mean;
  for (const ScanDescriptor* phi : descriptors) {
    const auto avg = [](const std::vector<double>& v) {
      return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
    };
    mean[phi->name()] = {{"spearman", avg(spearman_of[phi->name()])}, {"recall@1", avg(recall_of[phi->name()])}};
  }
  return {{"seed", seed}, {"rows", rows}, {"mean", mean}};
}

namespace {

/// The drives simulated for training and validation.
struct Drives {
  std::vector<Drive> train, validation;
  int train_scans = 0;
  double seconds = 0.0;  ///< time to simulate them
};

// one drive per (scene, lidar, seed) of the config, simulated in memory
Drives simulate_drives(const TrainDescriptorConfig& c, const RangeImageGeometry& geometry,
                       std::chrono::steady_clock::time_point t_start) {
  Drives d;
  for (const std::string& scene : c.scenes)
    for (const std::string& lidar : c.lidars) {
      for (std::uint64_t seed : c.seeds) d.train.push_back(make_drive(c, scene, lidar, seed, geometry));
      for (std::uint64_t seed : c.validation_seeds) d.validation.push_back(make_drive(c, scene, lidar, seed, geometry));
      io::throw_if_interrupted();
      std::fprintf(stderr, "train-descriptor: simulated %s %s (%.0f s)\n", scene.c_str(), lidar.c_str(),
                   seconds_since(t_start));
    }
  d.seconds = seconds_since(t_start);
  for (const Drive& drive : d.train) d.train_scans += drive.size();
  return d;
}

/// The fixed validation batches (one per validation drive and anchor step) and the default descriptor's Spearman.
struct Validation {
  std::vector<std::vector<std::vector<float>>> images;
  std::vector<std::vector<float>> overlap;
  double default_rho = 0.0;
};

Validation validation_set(const TrainDescriptorConfig& c, const std::vector<Drive>& validation) {
  Validation v;
  for (std::size_t k = 0; k < validation.size(); ++k) {
    CounterRng rng(c.seed, stream_id("validation_batches"), k);
    for (int a = 0; a < validation[k].size(); a += std::max(1, c.batch / 2)) {
      v.images.emplace_back();
      v.overlap.emplace_back();
      make_batch(validation[k], a, c.batch, rng, v.images.back(), v.overlap.back());
    }
  }
  for (const Drive& d : validation) v.default_rho += drive_spearman(d, d.baseline) / static_cast<double>(validation.size());
  return v;
}

/// Per epoch its losses, validation figures and time, and the training log's lines.
struct History {
  std::ostringstream csv;
  std::vector<double> epochs_x, train_loss, val_loss, val_rho, epoch_seconds;
};

// one epoch: batches around anchors drawn from the training drives (by scan count); sums of the loss terms
LearnedStepLoss train_epoch(LearnedTrainer& trainer, const TrainDescriptorConfig& c, const Drives& drives,
                            int epoch, int steps_per_epoch) {
  LearnedStepLoss sum{};
  std::vector<std::vector<float>> images;
  std::vector<float> overlap;
  for (int s = 0; s < steps_per_epoch; ++s) {
    io::throw_if_interrupted();
    CounterRng rng(c.seed, stream_id("train_batches"), static_cast<std::uint64_t>(epoch), static_cast<std::uint64_t>(s));
    int pick = static_cast<int>(rng.bits() % static_cast<std::uint64_t>(drives.train_scans));
    std::size_t d = 0;
    while (pick >= drives.train[d].size()) pick -= drives.train[d].size(), ++d;
    make_batch(drives.train[d], pick, c.batch, rng, images, overlap);
    const LearnedStepLoss l = trainer.step(images, overlap);
    sum.total += l.total, sum.ranking += l.ranking, sum.calibration += l.calibration;
  }
  return sum;
}

// after an epoch: the fixed batches' loss and Spearman over all pairs of each validation drive, logged
void validate_epoch(LearnedTrainer& trainer, const Drives& drives, const Validation& v, int epoch,
                    int steps_per_epoch, const LearnedStepLoss& sum, double seconds, History& h) {
  double vt = 0.0, vr = 0.0;
  for (std::size_t b = 0; b < v.images.size(); ++b) vt += trainer.evaluate(v.images[b], v.overlap[b]).total;
  for (const Drive& d : drives.validation) vr += drive_spearman(d, trainer.embed(d.images));
  if (!v.images.empty()) vt /= static_cast<double>(v.images.size());
  if (!drives.validation.empty()) vr /= static_cast<double>(drives.validation.size());
  const double n = steps_per_epoch;
  char line[256];
  std::snprintf(line, sizeof(line), "%d,%.6f,%.6f,%.6f,%.6f,%.4f,%.1f\n", epoch, sum.total / n, sum.ranking / n,
                sum.calibration / n, vt, vr, seconds);
  h.csv << line;
  std::fprintf(stderr, "train-descriptor: epoch %s", line);
  h.epoch_seconds.push_back(seconds);
  h.epochs_x.push_back(epoch);
  h.train_loss.push_back(sum.total / n);
  h.val_loss.push_back(drives.validation.empty() ? NAN : vt);
  h.val_rho.push_back(drives.validation.empty() ? NAN : vr);
}

// loss.png: the losses and the validation Spearman per epoch, the default descriptor's as a line
void plot_history(const fs::path& png, const History& h, double default_rho) {
  Panel losses{"loss per epoch", "", "loss", {{"train", h.epochs_x, h.train_loss, ""}, {"validation", h.epochs_x, h.val_loss, ""}}, {}, false};
  Panel rho{"validation: Spearman(descriptor distance, true Jaccard)", "epoch", "Spearman rho",
            {{"learned", h.epochs_x, h.val_rho, ""},
             {"polar_histogram (default)", h.epochs_x, std::vector<double>(h.epochs_x.size(), default_rho), ""}},
            {},
            false};
  PlotOptions po;
  po.title = "learned descriptor training";
  po.height = 640;
  plot_panels(png, {losses, rho}, po);
}

// grading on unseen seeds: learned (the weights just written to @p weights) vs the default
nlohmann::json grade_weights(const TrainDescriptorConfig& c, const fs::path& weights) {
  DescriptorConfig learned_config;
  learned_config.type = "learned";
  learned_config.weights = weights.string();
  learned_config.rows = c.rows;
  learned_config.columns = c.columns;
  const auto learned = make_descriptor(learned_config);
  const auto fallback = make_descriptor();
  nlohmann::json grading = nlohmann::json::array();
  for (std::uint64_t seed : c.test_seeds) grading.push_back(grade_descriptors({learned.get(), fallback.get()}, seed, c.scenes, c.lidars));
  return grading;
}

}  // namespace

nlohmann::json train_descriptor(const TrainDescriptorConfig& c, const fs::path& out, bool force) {
  if (!learned_descriptor_available())
    throw std::invalid_argument("train-descriptor: kfsim was built without libtorch (install libtorch-dev and "
                                "configure again with -DKF_WITH_TORCH=ON)");
  io::StagedOutput staged(out, force, io::OutputKind::Folder, "descriptor-training");
  const auto t_start = std::chrono::steady_clock::now();
  RangeImageGeometry geometry;
  geometry.rows = c.rows;
  geometry.columns = c.columns;

  // the drives, simulated in memory, and the fixed validation batches
  const Drives drives = simulate_drives(c, geometry, t_start);
  LearnedTrainerOptions options = c.trainer;
  options.seed = c.seed;
  LearnedTrainer trainer(c.net, geometry, options);
  const int steps_per_epoch = std::max(1, drives.train_scans / c.batch);
  const Validation validation = validation_set(c, drives.validation);
  std::fprintf(stderr, "train-descriptor: %d training scans, %d steps per epoch; validation Spearman of the default "
               "descriptor %.4f\n", drives.train_scans, steps_per_epoch, validation.default_rho);

  // the epochs
  History h;
  h.csv << "epoch,train_total,train_ranking,train_calibration,validation_total,validation_spearman,seconds\n";
  for (int epoch = 1; epoch <= c.epochs; ++epoch) {
    const auto t_epoch = std::chrono::steady_clock::now();
    const LearnedStepLoss sum = train_epoch(trainer, c, drives, epoch, steps_per_epoch);
    validate_epoch(trainer, drives, validation, epoch, steps_per_epoch, sum, seconds_since(t_epoch), h);
  }
  const double train_seconds = seconds_since(t_start) - drives.seconds;

  // outputs: weights, log, plot
  const fs::path dir = staged.staging();
  trainer.save((dir / "learned_descriptor.pt").string());
  write_text(dir / "training_log.csv", h.csv.str());
  plot_history(dir / "loss.png", h, validation.default_rho);

  nlohmann::json j;
  j["config"] = to_json(c);
  j["command"] = "kfsim train-descriptor CONFIG --out DIR";
  j["data"] = {{"train_drives", drives.train.size()}, {"train_scans", drives.train_scans},
               {"validation_drives", drives.validation.size()}, {"seconds", drives.seconds}};
  j["parameters"] = trainer.parameter_count();
  j["blas"] = learned_blas_info();
  j["epochs"] = c.epochs;
  j["steps_per_epoch"] = steps_per_epoch;
  j["epoch_seconds_mean"] = std::accumulate(h.epoch_seconds.begin(), h.epoch_seconds.end(), 0.0) / c.epochs;
  j["train_seconds"] = train_seconds;
  j["final"] = {{"train_loss", h.train_loss.back()}, {"validation_loss", h.val_loss.back()},
                {"validation_spearman", h.val_rho.back()}, {"validation_spearman_default", validation.default_rho}};
  if (!c.test_seeds.empty()) {
    const nlohmann::json grading = grade_weights(c, dir / "learned_descriptor.pt");
    write_text(dir / "grading.json", grading.dump(2) + "\n");
    j["grading"] = grading;
  }
  j["total_seconds"] = seconds_since(t_start);
  write_text(dir / kMarker, j.dump(2) + "\n");
  staged.commit();
  return j;
}

}  // namespace kf::reports
