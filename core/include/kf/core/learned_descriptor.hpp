#pragma once
/// @file learned_descriptor.hpp
/// The learned descriptor "learned": a slim OverlapTransformer (Ma et al. 2022; DESIGN.md Sec. 5) in libtorch,
/// behind the ScanDescriptor interface, and the trainer `kfsim train-descriptor` drives. This header is plain
/// C++: the torch code lives in one source file (learned_descriptor_torch.cpp), built only with KF_WITH_TORCH
/// (CMake finds Debian's libtorch-dev). Without it learned_descriptor_available() is false and every entry point
/// below throws std::invalid_argument saying the build has no libtorch.
///
/// The network, per scan:
///   range image  1 x R x W (R rows uniform in elevation over [elevation_min, elevation_max], W columns uniform
///                in azimuth; each pixel 1 - nearest range / max_range in [0, 1), 0 for no return)
///   -> 5 convolutions with k x 1 kernels (5x1, 3x1 /2, 3x1 /2, 3x1 /2, then one that spans the rest), ReLU:
///      the height collapses to 1, every column is processed alone -> W tokens of d_model
///   -> one transformer encoder layer (multi-head self-attention + feed-forward), no positional encoding
///   -> concatenation [conv features, transformer features], a 1x1 convolution to d_model, L2 per column
///   -> NetVLAD with K clusters (soft assignment, residual sums over the columns, intra-normalised)
///   -> linear K*d_model -> 256, L2 normalisation.
/// Yaw invariance by construction: rotating the scan about z by whole columns permutes the tokens; convolutions
/// are per column, self-attention without positional encoding is permutation-equivariant and NetVLAD sums over
/// the columns, so the descriptor changes only by floating-point summation order (about 1e-7). A rotation by a
/// fraction of a column moves points between pixels and changes it slightly.
///
/// Weights file (libtorch's serialize archive, torch::save format): "format" (int64 version, 2: the pixel
/// encoding above), "input" (int64
/// [rows, columns]), "geometry" (float64 [elevation_min_deg, elevation_max_deg, max_range_m]), "net" (int64
/// LearnedNetConfig fields) and the module's parameters under "module". Loading checks each against the
/// DescriptorConfig; a mismatch names the file, the entry and both values.
///
/// Threads: libtorch's intra- and inter-op pools and OpenBLAS are set to one thread each, once per process
/// (set_learned_threads), so results do not depend on kfsim --threads and two pools do not fight over the cores.

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "kf/core/descriptor.hpp"

namespace kf {

/// True when this build has libtorch (KF_WITH_TORCH), so "learned" can be built and trained.
bool learned_descriptor_available();

/// The weights shipped with the source tree (core/models/learned_descriptor.pt, compiled in from CMake); used
/// when DescriptorConfig::weights is empty.
std::string default_learned_weights_path();

/// What BLAS libtorch runs on (OpenBLAS's own config string, or "reference BLAS (no openblas_get_config)"), for
/// reports and the benchmark.
std::string learned_blas_info();

/// Spherical projection of a scan onto the range image the network sees.
struct RangeImageGeometry {
  int rows = 32;                    ///< R: elevation bins
  int columns = 256;                ///< W: azimuth bins (column c covers azimuth [c, c+1) * 360 / W deg - 180)
  double elevation_min_deg = -45.0; ///< lower edge of the bottom row [deg]; covers OS0-32 (-45.4) and OS1-128
  double elevation_max_deg = 45.0;  ///< upper edge of the top row [deg]
  double max_range_m = 80.0;        ///< ranges are divided by this and clamped to 1
};

/// The range image of a scan: rows * columns floats, row-major, row 0 the highest elevation. Each pixel holds
/// 1 - r / max_range for the nearest range r of the points falling into it (r clamped to max_range), 0 where
/// none does: near structure is bright, open space (far or no return) dark.
/// Points outside the elevation band, non-finite ones and all-zero ones (no return) are skipped.
std::vector<float> range_image(std::span<const Vec3d> points_sensor, const RangeImageGeometry& geometry);

/// The range image geometry a descriptor config asks for (rows, columns; the rest fixed defaults).
RangeImageGeometry range_geometry(const DescriptorConfig& config);

/// Sizes of the network (stored in the weights file; the loaded net is built from the file's values).
struct LearnedNetConfig {
  int conv1 = 16;           ///< channels after the first (5x1) convolution
  int conv2 = 32;           ///< after the second (3x1, stride 2)
  int conv3 = 64;           ///< after the third (3x1, stride 2)
  int conv4 = 64;           ///< after the fourth (3x1, stride 2); the fifth maps to d_model
  int d_model = 64;         ///< token width of the transformer and NetVLAD features
  int heads = 4;            ///< attention heads (d_model must be a multiple)
  int feedforward = 128;    ///< hidden width of the transformer's feed-forward block
  int clusters = 16;        ///< NetVLAD clusters K
  int dimension = 256;      ///< output length (the descriptor interface wants 256)

  template <class V> void fields(V& v) {
    v.num("conv1", conv1, 1, 1024, "");
    v.num("conv2", conv2, 1, 1024, "");
    v.num("conv3", conv3, 1, 1024, "");
    v.num("conv4", conv4, 1, 1024, "");
    v.num("d_model", d_model, 4, 1024, "");
    v.num("heads", heads, 1, 64, "");
    v.num("feedforward", feedforward, 1, 4096, "");
    v.num("clusters", clusters, 1, 256, "");
    v.num("dimension", dimension, 256, 256, "");
  }
};

/// Sets libtorch (intra-op and inter-op) and OpenBLAS to @p threads threads. Only the first call in a process
/// takes effect (libtorch allows the inter-op count to be set once); later calls are ignored.
void set_learned_threads(int threads);

/// The learned descriptor: range_image -> network -> unit 256-d vector. Immutable after construction;
/// compute() is const and may run concurrently on one object (no-grad inference, no state).
class LearnedDescriptor final : public ScanDescriptor {
 public:
  /// Loads config.weights (empty: default_learned_weights_path()). Throws std::invalid_argument naming the file
  /// for a missing or unreadable file, a file that is not such an archive, or one made for another range image
  /// size (config.rows x config.columns) or format; and saying so when the build has no libtorch.
  explicit LearnedDescriptor(const DescriptorConfig& config = {});
  ~LearnedDescriptor() override;
  std::vector<float> compute(std::span<const Vec3d> points_sensor) const override;
  /// The descriptor of a range image made with geometry() (rows * columns floats).
  std::vector<float> compute_image(std::span<const float> image) const;
  static constexpr const char* kName = "learned";
  const char* name() const override { return kName; }
  int dimension() const override;
  const RangeImageGeometry& geometry() const { return geometry_; }
  /// The network sizes read from the weights file.
  const LearnedNetConfig& net() const { return net_; }

 private:
  struct Impl;
  RangeImageGeometry geometry_;
  LearnedNetConfig net_;
  std::unique_ptr<Impl> impl_;
};

/// Options of one training run (the optimiser side; the data side is in reports/train_descriptor.hpp).
struct LearnedTrainerOptions {
  std::uint64_t seed = 1;          ///< torch::manual_seed for the initial weights
  double learning_rate = 1e-3;     ///< Adam step size
  double weight_decay = 0.0;       ///< Adam L2 penalty
  double margin = 1.0;             ///< ranking margin per unit of overlap difference (see step())
  double min_overlap_gap = 0.05;   ///< triples whose two overlaps differ by less are ignored
  double alpha_target = 0.196;     ///< calibration: wanted distance at overlap in [calib_low, calib_high]
  double calib_low = 0.30;         ///< overlap band of the calibration term
  double calib_high = 0.45;
  double calib_weight = 1.0;       ///< weight of the calibration term (0: off)

  template <class V> void fields(V& v) {  // seed comes from the training config's top level
    v.num("learning_rate", learning_rate, 1e-6, 1.0, "");
    v.num("weight_decay", weight_decay, 0.0, 1.0, "");
    v.num("margin", margin, 0.0, 10.0, "");
    v.num("min_overlap_gap", min_overlap_gap, 0.0, 1.0, "");
    v.num("alpha_target", alpha_target, 0.0, 2.0, "");
    v.num("calib_low", calib_low, 0.0, 1.0, "");
    v.num("calib_high", calib_high, 0.0, 1.0, "");
    v.num("calib_weight", calib_weight, 0.0, 100.0, "");
  }
};

/// One batch's loss terms.
struct LearnedStepLoss {
  double total = 0.0;        ///< ranking + calib_weight * calibration
  double ranking = 0.0;      ///< mean hinge over the valid triples
  double calibration = 0.0;  ///< mean squared distance error in the calibration band (0 when no pair is there)
  int triples = 0;           ///< valid triples (anchor, closer, farther)
};

/// Trains the network of LearnedDescriptor from range images labelled by ground-truth overlap, with a graded
/// in-batch triplet loss: for every anchor i and every pair (j, k) of other scans in the batch with
/// J(i, j) >= J(i, k) + min_overlap_gap, the hinge max(0, d(i, j) - d(i, k) + margin * (J(i, j) - J(i, k))):
/// the more overlap, the smaller the distance, by a margin that grows with the overlap difference (the
/// triplet loss of OverlapTransformer with all in-batch triples and graded margins). A calibration term pulls
/// the distance of pairs with overlap in [calib_low, calib_high] to alpha_target, so Alg. 1's threshold alpha
/// means the same with either descriptor. Deterministic for a given seed and data order (one thread).
class LearnedTrainer {
 public:
  LearnedTrainer(const LearnedNetConfig& net, const RangeImageGeometry& geometry, const LearnedTrainerOptions& options);
  ~LearnedTrainer();
  /// One optimiser step on a batch. @p images: B range images; @p overlap: B*B row-major true Jaccard overlaps.
  LearnedStepLoss step(const std::vector<std::vector<float>>& images, const std::vector<float>& overlap);
  /// The same loss without a step (evaluation mode, no gradients).
  LearnedStepLoss evaluate(const std::vector<std::vector<float>>& images, const std::vector<float>& overlap);
  /// Descriptors of range images with the current weights.
  std::vector<std::vector<float>> embed(const std::vector<std::vector<float>>& images);
  /// Writes the weights file (under PATH.tmp, renamed when complete). Throws std::runtime_error naming the file.
  void save(const std::string& path) const;
  /// Number of trainable parameters.
  std::int64_t parameter_count() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kf
