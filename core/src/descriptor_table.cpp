// The descriptor table. It sits above every descriptor's file (descriptor.cpp: the interface and the default;
// learned_descriptor.cpp: the learned one), so none of them names another.
#include "kf/core/descriptor.hpp"
#include "kf/core/learned_descriptor.hpp"

#include <memory>

namespace kf {

DescriptorRegistry& descriptors() {
  static DescriptorRegistry table(
      "descriptor.type",
      {{PolarHistogramDescriptor::kName,
        "training-free and yaw invariant: range x height histogram, azimuthal harmonics, elevation profile",
        "descriptor: {min_range, max_range, z_min, z_max, weight}",
        [](const DescriptorConfig& c) { return std::make_unique<PolarHistogramDescriptor>(c); }},
       {LearnedDescriptor::kName, "a slim OverlapTransformer on a range image (libtorch; shipped weights)",
        "descriptor: {weights, rows, columns}",
        [](const DescriptorConfig& c) { return std::make_unique<LearnedDescriptor>(c); }}});
  return table;
}

const std::vector<std::string>& descriptor_names() { return descriptors().names(); }

std::unique_ptr<ScanDescriptor> make_descriptor(const DescriptorConfig& config) {
  return descriptors().at(config.type).make(config);
}

}  // namespace kf
