#pragma once
/// @file train_descriptor.hpp
/// `kfsim train-descriptor CONFIG.yaml --out DIR`: trains the learned descriptor (kf/core/learned_descriptor.hpp)
/// on simulated scans labelled by their true voxel Jaccard overlap, and grades it against the default
/// descriptor on seeds never used in training.
///
/// Data: one drive per (scene, seed, lidar) of the config (descriptor_drive: about laps x the route at 3 m/s, so
/// loops are revisited), every keep_every-th scan, deskewed with the ground-truth column poses (sensor frame at
/// the scan stamp). Each kept scan gives its range image (plus one copy rotated about z by a random angle, for
/// sub-column yaw robustness) and its 0.5 m voxel set in the world frame; the overlap of two scans of one drive is
/// their Jaccard (kf::jaccard_overlap's definition; scans of different drives are never paired).
/// Batches: an anchor scan, half the rest drawn from its overlapping scans (J > 0.1), half from the whole drive;
/// the loss is LearnedTrainer's graded in-batch triplet loss. One epoch: as many batches as training scans /
/// batch. Every draw comes from kf::CounterRng(seed, ...), the weights from torch::manual_seed(seed), one thread:
/// the same config gives the same weights, log and figures.
///
/// Output folder DIR (staged, train.json marks it):
///   learned_descriptor.pt  the weights (LearnedDescriptor loads them)
///   training_log.csv       epoch, train loss terms, validation loss, validation Spearman, seconds
///   loss.png               the losses and the validation Spearman per epoch (gnuplot)
///   train.json             the resolved config, data sizes, parameter count, BLAS, times, final figures
///   grading.json           learned vs polar_histogram on the test seeds: Spearman per (scene, lidar) and
///                          recall@1 on loop revisits (grade_descriptors), only when test_seeds is not empty

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "kf/core/descriptor.hpp"
#include "kf/core/learned_descriptor.hpp"
#include "kf/sim/scenario.hpp"

namespace kf::reports {

/// The training configuration (YAML, field by field; unknown keys are errors).
struct TrainDescriptorConfig {
  std::uint64_t seed = 1;                        ///< weights init, batch draws, yaw augmentation
  std::vector<std::string> scenes = {"forest", "hallway", "campus"};
  std::vector<std::string> lidars = {"os0-32", "os1-128"};
  std::vector<std::uint64_t> seeds = {101, 102};             ///< training drives
  std::vector<std::uint64_t> validation_seeds = {103};       ///< per-epoch validation (not trained on)
  std::vector<std::uint64_t> test_seeds = {};                ///< graded after training (grading.json)
  double laps = 1.3;            ///< drive length in laps of the scene's route
  double max_duration = 30.0;   ///< cap of one drive [s]
  int keep_every = 3;           ///< every k-th scan of a drive is a sample
  double voxel_m = 0.5;         ///< voxel edge of the overlap labels [m]
  int epochs = 20;
  int batch = 16;               ///< scans per batch (anchor + batch - 1)
  LearnedTrainerOptions trainer;
  LearnedNetConfig net;
  int rows = 32;                ///< range image rows (DescriptorConfig::rows)
  int columns = 256;            ///< range image columns (DescriptorConfig::columns)
};

/// Reads a training config. Throws sim::ConfigError naming the file, the key and the value.
TrainDescriptorConfig load_train_config(const std::string& path);
/// The resolved config, every field.
nlohmann::json to_json(const TrainDescriptorConfig& config);

/// Trains and writes DIR (see the file comment); returns train.json's content. Progress goes to stderr.
nlohmann::json train_descriptor(const TrainDescriptorConfig& config, const std::filesystem::path& out, bool force);

/// The drive descriptors are trained and graded on (as tests/sim/descriptor_sim_test.cpp): scene @p scene with
/// doors and pillars in the hallway, loop radii 10 m (forest) and 12 m (campus), 3 m/s, @p lidar at 512 x 10 Hz.
sim::Scenario descriptor_drive(const std::string& scene, const std::string& lidar, std::uint64_t seed,
                               double duration_s);

/// Grades descriptors side by side on one seed: per (scene, lidar), the Spearman correlation between descriptor
/// distance and true Jaccard over all pairs of every 5th scan of a 10 s drive (the descriptor_sim_test
/// protocol), and for forest and campus recall@1 on the second lap (1.5 laps, every 2nd scan; a query after one
/// lap hits when its nearest candidate at least half a lap earlier lies within 5 m). Returns
/// {"seed", "rows": [{"scene", "lidar", "test", "<descriptor name>": value, ...}], "mean": {...}}.
nlohmann::json grade_descriptors(const std::vector<const ScanDescriptor*>& descriptors, std::uint64_t seed,
                                 const std::vector<std::string>& scenes = {"forest", "hallway", "campus"},
                                 const std::vector<std::string>& lidars = {"os0-32", "os1-128"});

}  // namespace kf::reports
