#include "kf/core/keyframe_policies.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace kf {

namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

// distance from @p position to the nearest keyframe (ties: lowest index), its index, and how many keyframes
// lie within @p nearby_radius_m
struct Nearest {
  double distance_m = 0.0;
  std::size_t index = 0;
  int num_nearby = 0;
};

Nearest nearest_keyframe(const Vec3d& position, const std::vector<KeyframeInfo>& keyframes,
                         double nearby_radius_m) {
  Nearest out;
  out.distance_m = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < keyframes.size(); ++i) {
    const double d = (keyframes[i].T_world_sensor.translation() - position).norm();
    if (d <= nearby_radius_m) ++out.num_nearby;
    if (d < out.distance_m) out.distance_m = d, out.index = i;
  }
  return out;
}


// DLIO's adaptive distance: the smoothed spaciousness clamped (setAdaptiveParams) [m]
double adaptive_distance_m(const ScanStats& stats, const DlioKeyframeConfig& config) {
  const double m = std::isfinite(stats.spaciousness_m) ? stats.spaciousness_m : 0.0;
  return std::clamp(m, config.adaptive_min_m, config.adaptive_max_m);
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// keyframe baselines

KeyframeDecision FixedDistanceKeyframePolicy::decide(const Iso3d& T_world_sensor, const ScanStats& /*stats*/,
                                                     const std::vector<KeyframeInfo>& keyframes) {
  if (keyframes.empty()) return {true, "first"};
  if (nearest_keyframe(T_world_sensor.translation(), keyframes, 0.0).distance_m > config_.distance_m)
    return {true, "distance"};
  return {};
}

KeyframeDecision DlioKeyframePolicy::decide(const Iso3d& T_world_sensor, const ScanStats& stats,
                                            const std::vector<KeyframeInfo>& keyframes) {
  // distance threshold: clamped spaciousness (DLIO's setAdaptiveParams) or fixed
  threshold_m_ = config_.adaptive ? adaptive_distance_m(stats, config_) : config_.distance_m;
  if (keyframes.empty()) return {true, "first"};

  // nearest keyframe and the number of keyframes nearby
  const Nearest nearest =
      nearest_keyframe(T_world_sensor.translation(), keyframes, config_.nearby_factor * threshold_m_);
  if (nearest.distance_m > threshold_m_) return {true, "distance"};

  // rotation to the nearest keyframe, only where few keyframes are around
  if (config_.rotation_deg <= 0.0) return {};
  const Mat3d R_kf_sensor = keyframes[nearest.index].T_world_sensor.linear().transpose() * T_world_sensor.linear();
  const double theta = Eigen::AngleAxisd(R_kf_sensor).angle();
  if (theta > config_.rotation_deg * kDegToRad && nearest.num_nearby <= config_.max_nearby) return {true, "rotation"};
  return {};
}

// ---------------------------------------------------------------------------------------------------------------
// the paper's Alg. 1

namespace {

// "spaced": no keyframe within DLIO's adaptive distance (its clamp bounds, DlioKeyframeConfig's defaults)
bool spaced_from_keyframes(const Iso3d& T_world_sensor, const ScanStats& stats,
                           const std::vector<KeyframeInfo>& keyframes) {
  return nearest_keyframe(T_world_sensor.translation(), keyframes, 0.0).distance_m >
         adaptive_distance_m(stats, DlioKeyframeConfig{});
}

double distance(std::span<const float> a, std::span<const float> b) {
  double sum = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = static_cast<double>(a[i]) - static_cast<double>(b[i]);
    sum += d * d;
  }
  return std::sqrt(sum);
}

}  // namespace

bool DescriptorKeyframePolicy::degeneracy_keyframe_allowed(const Iso3d& T_world_sensor, const ScanStats& stats,
                                                           const std::vector<KeyframeInfo>& keyframes) const {
  return config_.degeneracy_rule == "paper" || spaced_from_keyframes(T_world_sensor, stats, keyframes);
}

std::vector<std::uint64_t> occupied_voxels(std::span<const Vec3d> points_sensor, const Iso3d& T_world_sensor,
                                           double voxel_m) {
  constexpr double kHalf = 1 << 20;  // keys are offset by 2^20 into [0, 2^21)
  std::vector<std::uint64_t> keys;
  keys.reserve(points_sensor.size());
  for (const Vec3d& p : points_sensor) {
    const Vec3d k = (T_world_sensor * p / voxel_m).array().floor() + kHalf;
    if (!(k.minCoeff() >= 0.0 && k.maxCoeff() < 2 * kHalf)) continue;
    keys.push_back(static_cast<std::uint64_t>(k.x()) << 42 | static_cast<std::uint64_t>(k.y()) << 21 |
                   static_cast<std::uint64_t>(k.z()));
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

double jaccard(const std::vector<std::uint64_t>& a, const std::vector<std::uint64_t>& b) {
  std::size_t common = 0;
  for (auto i = a.begin(), j = b.begin(); i != a.end() && j != b.end();) {
    if (*i < *j) ++i;
    else if (*j < *i) ++j;
    else ++common, ++i, ++j;
  }
  const std::size_t all = a.size() + b.size() - common;
  return all == 0 ? 0.0 : static_cast<double>(common) / static_cast<double>(all);
}

DescriptorKeyframePolicy::Novelty DescriptorKeyframePolicy::novelty(const Iso3d& T_world_sensor,
                                                                   const ScanStats& stats,
                                                                   const std::vector<KeyframeInfo>& keyframes,
                                                                   std::vector<std::uint64_t>& voxels) const {
  Novelty d;
  if (config_.novelty == "overlap") {
    // 1 - the best Jaccard overlap with a keyframe within the radius (none: 1)
    if (keyframe_voxels_.size() != keyframes.size())
      throw std::logic_error("descriptor keyframe policy: keyframes were added that it did not choose");
    voxels = occupied_voxels(stats.points_sensor, T_world_sensor, config_.overlap_voxel_m);
    double best = 0.0;
    for (std::size_t i = 0; i < keyframes.size(); ++i)
      if ((keyframes[i].T_world_sensor.translation() - T_world_sensor.translation()).norm() <= config_.overlap_radius_m)
        best = std::max(best, jaccard(voxels, keyframe_voxels_[i]));
    if (!keyframes.empty()) d.all = d.local = 1.0 - best;
    return d;
  }
  // the nearest keyframe in descriptor space, of all and of those within local_radius (keyframes of another
  // descriptor size are skipped)
  for (const KeyframeInfo& k : keyframes)
    if (!stats.descriptor.empty() && k.descriptor.size() == stats.descriptor.size()) {
      const double dk = distance(stats.descriptor, k.descriptor);
      d.all = std::min(d.all, dk);
      if ((k.T_world_sensor.translation() - T_world_sensor.translation()).norm() <= config_.local_radius_m)
        d.local = std::min(d.local, dk);
    }
  return d;
}

KeyframeDecision DescriptorKeyframePolicy::decide(const Iso3d& T_world_sensor, const ScanStats& stats,
                                                  const std::vector<KeyframeInfo>& keyframes) {
  KeyframeDecision out;
  // line 1: the novelty of the scan, d_min (descriptor distance to the nearest keyframe, or 1 - overlap)
  std::vector<std::uint64_t> voxels;
  const Novelty nov = novelty(T_world_sensor, stats, keyframes, voxels);
  const double d_min = nov.all;
  const bool has_novelty = config_.novelty == "overlap" || !stats.descriptor.empty();
  if (std::isfinite(d_min)) out.descriptor_distance = d_min;

  // a keyframe that is not novel enough counts at its marginal value alpha - gamma = d_min
  auto add_with_gamma = [&](const char* reason) {
    out.add = true, out.reason = reason;
    const double d = std::isfinite(d_min) ? d_min : 0.0;
    out.gamma = std::max(0.0, config_.alpha - d);
    objective_ += d;
    gamma_sum_ += out.gamma;
  };
  // lines 2-3: the first keyframe, or far in descriptor space: add with no suboptimality
  if (keyframes.empty()) {
    out.add = true, out.reason = "first";
  } else if (has_novelty && d_min > config_.alpha) {
    out.add = true, out.reason = "descriptor";
    objective_ += d_min;
  } else if (stats.degeneracy >= config_.beta && degeneracy_keyframe_allowed(T_world_sensor, stats, keyframes)) {
    add_with_gamma("degeneracy");  // lines 5-8: degenerate alignment
  } else if (config_.local_radius_m > 0.0 && has_novelty && nov.local > config_.alpha) {
    add_with_gamma("aliased");  // beyond the paper: alike only to keyframes beyond local_radius
  } else if (config_.max_gap_m > 0.0 &&
             nearest_keyframe(T_world_sensor.translation(), keyframes, 0.0).distance_m > config_.max_gap_m) {
    add_with_gamma("gap");  // beyond the paper: farther than max_gap from every keyframe
  }
  if (out.add && config_.novelty == "overlap") keyframe_voxels_.push_back(std::move(voxels));
  return out;
}

double keyframe_objective(const std::vector<std::span<const float>>& descriptors) {
  double f = 0.0;
  for (std::size_t i = 1; i < descriptors.size(); ++i) {
    double d_min = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < i; ++j) d_min = std::min(d_min, distance(descriptors[i], descriptors[j]));
    f += d_min;
  }
  return f;
}

// ---------------------------------------------------------------------------------------------------------------
// the name table

KeyframePolicyRegistry& keyframe_policies() {
  using R = KeyframePolicyRegistry;
  using C = KeyframePolicyConfigs;
  static R table("keyframe_policy",
                 {R::of<FixedDistanceKeyframePolicy>("a keyframe where the nearest one is farther than a fixed distance",
                                                     "fixed_keyframes", &C::fixed),
                  R::of<DlioKeyframePolicy>(
                      "DLIO's rule: distance above the clamped spaciousness, or rotation with few keyframes nearby",
                      "dlio_keyframes", &C::dlio),
                  R::of<DescriptorKeyframePolicy>(
                      "the paper's Alg. 1: descriptor distance above alpha, or degeneracy at or above beta",
                      "descriptor_keyframes", &C::descriptor),
                  {NoKeyframePolicy::kName, "no keyframes: for a keyframe-free map (submap_policy moving_cube)", "",
                   [](const C&) { return std::make_unique<NoKeyframePolicy>(); }}});
  return table;
}

const std::vector<std::string>& keyframe_policy_names() { return keyframe_policies().names(); }

std::unique_ptr<KeyframePolicy> make_keyframe_policy(const std::string& name, const KeyframePolicyConfigs& configs,
                                                     const std::string& key) {
  return keyframe_policies().at(name, key).make(configs);
}

}  // namespace kf
