/// @file footprint.cpp
/// The beam footprint's sub-ray pattern and the returns formed from its hits (footprint.hpp).

#include "kf/sim/footprint.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace kf::sim {

namespace {

/// The pattern's points [sigma]: the centre, then rings of 6 at @p radii, ring j starting at angle @p start_deg[j].
std::vector<SubRay> lattice(std::span<const double> radii, std::span<const double> start_deg) {
  std::vector<SubRay> pattern{SubRay{}};
  for (std::size_t j = 0; j < radii.size(); ++j)
    for (int k = 0; k < 6; ++k) {
      const double a = (start_deg[j] + 60.0 * k) * std::numbers::pi / 180.0;
      pattern.push_back({radii[j] * std::cos(a), radii[j] * std::sin(a), 0.0});
    }
  return pattern;
}

/// Sets each point's weight to the standard 2-D Gaussian's energy in its Voronoi cell: midpoint rule in polar
/// coordinates (kAngles x kRadii cells out to kRadius sigma, where the energy left is exp(-kRadius^2 / 2) < 1e-10),
/// each cell given to its nearest point (the lower index on a tie), then normalised to sum 1.
void voronoi_weights(std::vector<SubRay>& pattern) {
  constexpr int kAngles = 1440, kRadii = 1400;
  constexpr double kRadius = 7.0;
  const double dr = kRadius / kRadii, dtheta = 2.0 * std::numbers::pi / kAngles;
  std::vector<double> energy(pattern.size(), 0.0);
  for (int a = 0; a < kAngles; ++a) {
    const double theta = (a + 0.5) * dtheta, c = std::cos(theta), s = std::sin(theta);
    for (int j = 0; j < kRadii; ++j) {
      const double r = (j + 0.5) * dr, x = r * c, y = r * s;
      std::size_t nearest = 0;
      double best = 1e300;
      for (std::size_t k = 0; k < pattern.size(); ++k) {
        const double d = (x - pattern[k].x) * (x - pattern[k].x) + (y - pattern[k].y) * (y - pattern[k].y);
        if (d < best - 1e-12) best = d, nearest = k;
      }
      energy[nearest] += std::exp(-0.5 * r * r) * r * dr * dtheta / (2.0 * std::numbers::pi);
    }
  }
  double total = 0.0;
  for (double e : energy) total += e;
  for (std::size_t k = 0; k < pattern.size(); ++k) pattern[k].weight = energy[k] / total;
}

std::vector<SubRay> make_pattern(int count) {
  std::vector<SubRay> pattern;
  if (count == 7) {
    constexpr std::array<double, 1> radii = {2.0}, start = {0.0};
    pattern = lattice(radii, start);
  } else {
    constexpr std::array<double, 3> start = {0.0, 30.0, 0.0};
    const std::array<double, 3> radii = {1.0, std::sqrt(3.0), 2.0};
    pattern = lattice(radii, start);
  }
  voronoi_weights(pattern);
  return pattern;
}

}  // namespace

const std::vector<SubRay>& footprint_pattern(int count) {
  // built once each, on first use (thread-safe static initialisation)
  if (count == 7) {
    static const std::vector<SubRay> seven = make_pattern(7);
    return seven;
  }
  if (count == 19) {
    static const std::vector<SubRay> nineteen = make_pattern(19);
    return nineteen;
  }
  throw std::invalid_argument("lidar.footprint.sub_rays: " + std::to_string(count) + " (expected 7 or 19)");
}

int form_returns(std::span<SubRayHit> hits, double min_separation, FootprintReturn (&out)[2]) {
  // by range, ties by sub-ray (insertion sort: at most 19 hits, and a stable, fixed order)
  for (std::size_t a = 1; a < hits.size(); ++a)
    for (std::size_t b = a; b > 0; --b) {
      const SubRayHit &p = hits[b - 1], &q = hits[b];
      if (q.range < p.range || (q.range == p.range && q.sub_ray < p.sub_ray)) std::swap(hits[b - 1], hits[b]);
      else break;
    }

  // peaks: runs of hits whose consecutive ranges lie within min_separation; keep the strongest two
  int found = 0;
  std::size_t begin = 0;
  while (begin < hits.size()) {
    std::size_t end = begin + 1;
    while (end < hits.size() && hits[end].range - hits[end - 1].range <= min_separation) ++end;
    // the peak's signal-weighted range, share of the beam, reflectivity and signal; its dominant sub-ray
    FootprintReturn peak;
    double weighted_range = 0.0, best = -1.0;
    for (std::size_t k = begin; k < end; ++k) {
      const SubRayHit& h = hits[k];
      const double r = std::max(static_cast<double>(h.range), 0.1);
      const double signal = static_cast<double>(h.weight) * std::max(static_cast<double>(h.reflectivity), 1e-3) *
                            static_cast<double>(h.cos_incidence) / (r * r);
      peak.weight += h.weight;
      peak.reflectivity += static_cast<double>(h.weight) * h.reflectivity;
      peak.signal += signal;
      weighted_range += signal * h.range;
      if (signal > best) best = signal, peak.dominant = static_cast<int>(k);
    }
    peak.range = weighted_range / peak.signal;
    // insert among the two kept, strongest first (a tie keeps the nearer, found first)
    if (found < 2) out[found++] = peak;
    else if (peak.signal > out[1].signal) out[1] = peak;
    if (found == 2 && out[1].signal > out[0].signal) std::swap(out[0], out[1]);
    begin = end;
  }
  return found;
}

}  // namespace kf::sim
