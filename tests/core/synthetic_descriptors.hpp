#pragma once
// Seeded synthetic descriptors with the structure of a drive, for the summarizer's tests and benchmarks: a loop of
// `places` anchor descriptors (random unit vectors, non-negative, 16 non-zero entries of 256, so two anchors are
// about sqrt(2) apart, like scans with no overlap), driven `laps` times; scan t at loop position s interpolates
// the two nearest anchors (consecutive scans are close, a revisit lands near the first visit) plus noise (0.005 per
// entry, norm about 0.08), then is L2-normalised. Descriptors within distance 1 of each other (a.b > 0.5) span about one anchor spacing.
#include <Eigen/Core>

#include <cmath>

#include "kf/core/random.hpp"
#include "kf/core/summarizer.hpp"

namespace kf::testing {

inline DescriptorMatrix loop_descriptors(int n, int places, int laps, std::uint64_t seed, int dimension = 256) {
  Eigen::MatrixXf anchors = Eigen::MatrixXf::Zero(dimension, places);
  for (int j = 0; j < places; ++j) {
    CounterRng rng(seed, stream_id("anchor"), static_cast<std::uint64_t>(j));
    for (int k = 0; k < 16; ++k) anchors(static_cast<int>(rng.bits() % dimension), j) += static_cast<float>(0.2 + rng.uniform());
    anchors.col(j).normalize();
  }
  DescriptorMatrix E(dimension, n);
  for (int t = 0; t < n; ++t) {
    const double s = static_cast<double>(t) * places * laps / n;  // position along the loop [anchors]
    const int a = static_cast<int>(std::floor(s)) % places, b = (a + 1) % places;
    const auto f = static_cast<float>(s - std::floor(s));
    CounterRng rng(seed, stream_id("scan_noise"), static_cast<std::uint64_t>(t));
    Eigen::VectorXf x = (1.0f - f) * anchors.col(a) + f * anchors.col(b);
    for (int k = 0; k < dimension; ++k) x[k] = std::abs(x[k] + static_cast<float>(0.02 / std::sqrt(16.0) * rng.normal()));
    E.col(t) = x.normalized();
  }
  return E;
}

/// Independent uniformly random unit vectors (no structure: every scan is about sqrt(2) from every other).
inline DescriptorMatrix random_descriptors(int n, std::uint64_t seed, int dimension = 256) {
  DescriptorMatrix E(dimension, n);
  for (int t = 0; t < n; ++t) {
    CounterRng rng(seed, stream_id("random_descriptor"), static_cast<std::uint64_t>(t));
    for (int k = 0; k < dimension; ++k) E(k, t) = static_cast<float>(rng.normal());
    E.col(t).normalize();
  }
  return E;
}

}  // namespace kf::testing
