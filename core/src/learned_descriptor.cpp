// The torch-free half of the learned descriptor: the range image, the shipped weights' path, and (in a build
// without libtorch) the entry points that say so. The network is in learned_descriptor_torch.cpp.
#include "kf/core/learned_descriptor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#ifndef KF_LEARNED_WEIGHTS
#define KF_LEARNED_WEIGHTS "core/models/learned_descriptor.pt"
#endif

namespace kf {

std::string default_learned_weights_path() { return KF_LEARNED_WEIGHTS; }

RangeImageGeometry range_geometry(const DescriptorConfig& config) {
  RangeImageGeometry g;
  g.rows = config.rows;
  g.columns = config.columns;
  return g;
}

std::vector<float> range_image(std::span<const Vec3d> points_sensor, const RangeImageGeometry& g) {
  const int R = g.rows, W = g.columns;
  constexpr float kEmpty = std::numeric_limits<float>::infinity();
  std::vector<float> image(static_cast<std::size_t>(R) * static_cast<std::size_t>(W), kEmpty);
  const double deg = M_PI / 180.0;
  const double el_max = g.elevation_max_deg * deg;
  const double row_scale = R / ((g.elevation_max_deg - g.elevation_min_deg) * deg);
  const double col_scale = W / (2.0 * M_PI);
  const double inv_range = 1.0 / g.max_range_m;
  // each point goes to its (elevation, azimuth) pixel, which keeps the nearest range
  for (const Vec3d& p : points_sensor) {
    if (!p.allFinite() || (p.x() == 0.0 && p.y() == 0.0 && p.z() == 0.0)) continue;
    const double horizontal = std::hypot(p.x(), p.y());
    const double row_f = (el_max - std::atan2(p.z(), horizontal)) * row_scale;
    if (!(row_f >= 0.0 && row_f < R)) continue;
    const int row = static_cast<int>(row_f);
    const int col = std::min(static_cast<int>((std::atan2(p.y(), p.x()) + M_PI) * col_scale), W - 1);
    const float value = static_cast<float>(std::min(p.norm() * inv_range, 1.0));
    float& pixel = image[static_cast<std::size_t>(row) * static_cast<std::size_t>(W) + static_cast<std::size_t>(col)];
    pixel = std::min(pixel, value);
  }
  // near returns bright, far ones and no return dark: 1 - range / max_range, 0 where none
  for (float& v : image) v = v == kEmpty ? 0.0f : 1.0f - v;
  return image;
}

#ifndef KF_WITH_TORCH
// a build without libtorch: the table still names "learned", and choosing it is a clear error

namespace {
[[noreturn]] void no_torch(const char* what) {
  throw std::invalid_argument(std::string("descriptor.type: 'learned' (") + what +
                              "): kfsim was built without libtorch (install libtorch-dev and configure again "
                              "with -DKF_WITH_TORCH=ON); use 'polar_histogram'");
}
}  // namespace

bool learned_descriptor_available() { return false; }
std::string learned_blas_info() { return "none (built without libtorch)"; }
void set_learned_threads(int) {}

struct LearnedDescriptor::Impl {};
LearnedDescriptor::LearnedDescriptor(const DescriptorConfig&) { no_torch("inference"); }
LearnedDescriptor::~LearnedDescriptor() = default;
std::vector<float> LearnedDescriptor::compute(std::span<const Vec3d>) const { no_torch("inference"); }
std::vector<float> LearnedDescriptor::compute_image(std::span<const float>) const { no_torch("inference"); }
int LearnedDescriptor::dimension() const { return net_.dimension; }

struct LearnedTrainer::Impl {};
LearnedTrainer::LearnedTrainer(const LearnedNetConfig&, const RangeImageGeometry&, const LearnedTrainerOptions&) {
  no_torch("training");
}
LearnedTrainer::~LearnedTrainer() = default;
LearnedStepLoss LearnedTrainer::step(const std::vector<std::vector<float>>&, const std::vector<float>&) {
  no_torch("training");
}
LearnedStepLoss LearnedTrainer::evaluate(const std::vector<std::vector<float>>&, const std::vector<float>&) {
  no_torch("training");
}
std::vector<std::vector<float>> LearnedTrainer::embed(const std::vector<std::vector<float>>&) { no_torch("training"); }
void LearnedTrainer::save(const std::string&) const { no_torch("training"); }
std::int64_t LearnedTrainer::parameter_count() const { return 0; }
#endif

}  // namespace kf
