#include "kf/core/submap_generation.hpp"

#include "kf/core/random.hpp"
#include "parallel_blocks.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace kf {

// ---------------------------------------------------------------------------------------------------------------
// configuration and names

namespace {

[[noreturn]] void bad_config(const char* key, const std::string& value, const std::string& expected) {
  throw std::invalid_argument(std::string("submap_generation.") + key + ": " + value + " is not " + expected);
}

std::string number_text(double value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

}  // namespace

SubmapPruning parse_submap_pruning(const std::string& name) {
  for (std::size_t i = 0; i < kSubmapPruningNames.size(); ++i)
    if (name == kSubmapPruningNames[i]) return static_cast<SubmapPruning>(i);
  std::string expected = "one of";
  for (const char* n : kSubmapPruningNames) expected += std::string(" \"") + n + "\"";
  bad_config("pruning", "'" + name + "'", expected);
}

void validate(const SubmodularSubmapConfig& config) {
  if (config.max_keyframes < 1) bad_config("max_keyframes", std::to_string(config.max_keyframes), ">= 1");
  if (!(config.sample_fraction > 0.0 && config.sample_fraction <= 1.0))
    bad_config("sample_fraction", number_text(config.sample_fraction), "in (0, 1]");
  if (!(config.sensor_range_m >= 0.0 && std::isfinite(config.sensor_range_m)))
    bad_config("sensor_range", number_text(config.sensor_range_m), "a finite value >= 0 [m]");
  if (!(config.min_relative_gain >= 0.0 && std::isfinite(config.min_relative_gain)))
    bad_config("min_relative_gain", number_text(config.min_relative_gain), "a finite value >= 0");
  parse_submap_pruning(config.pruning);
  if (config.objective != kSubmapObjectiveNames[0] && config.objective != kSubmapObjectiveNames[1])
    bad_config("objective", "'" + config.objective + "'",
               std::string("one of \"") + kSubmapObjectiveNames[0] + "\" \"" + kSubmapObjectiveNames[1] + "\"");
  if (!(config.rotation_length_m > 0.0 && std::isfinite(config.rotation_length_m)))
    bad_config("rotation_length", number_text(config.rotation_length_m), "a finite value > 0 [m]");
  if (!(config.keep_distance_m >= 0.0 && std::isfinite(config.keep_distance_m)))
    bad_config("keep_distance", number_text(config.keep_distance_m), "a finite value >= 0 [m]");
  if (!(config.keep_angle_deg >= 0.0 && config.keep_angle_deg <= 180.0))
    bad_config("keep_angle", number_text(config.keep_angle_deg), "in [0, 180] [deg]");
  if (config.sample_budget < -1)
    bad_config("sample_budget", std::to_string(config.sample_budget), ">= 0 (0: off), or -1 (the policy's default)");
  if (!((config.steady_ratio >= 0.0 && config.steady_ratio < 1.0) || config.steady_ratio == -1.0))
    bad_config("steady_ratio", number_text(config.steady_ratio), "in [0, 1) (0: off), or -1 (the policy's default)");
}

SubmodularSubmapConfig resolve_policy_defaults(SubmodularSubmapConfig config, bool steady) {
  if (config.sample_budget == -1) config.sample_budget = steady ? kSteadySampleBudget : 0;
  if (config.steady_ratio == -1.0) config.steady_ratio = steady ? kSteadyRatio : 0.0;
  return config;
}

const char* to_string(SubmapStopReason reason) {
  const auto i = static_cast<std::size_t>(reason);
  return i < kSubmapStopReasonNames.size() ? kSubmapStopReasonNames[i] : "unknown";
}

// ---------------------------------------------------------------------------------------------------------------
// sample and per-candidate correspondences

namespace {

// the objective's matrix: D = 3, H_tt (objective "translation"); D = 6, the scaled pose Hessian ("pose")
template <int D> using MatD = Eigen::Matrix<double, D, D>;
template <int D> using VecD = Eigen::Matrix<double, D, 1>;

// symmetric D x D matrix as its upper triangle, row by row (D = 3: xx, xy, xz, yy, yz, zz)
template <int D> struct Sym {
  static constexpr int kSize = D * (D + 1) / 2;
  double a[kSize] = {};
  void add(const Sym& o) {
    for (int k = 0; k < kSize; ++k) a[k] += o.a[k];
  }
  static Sym of(const MatD<D>& M) {
    Sym s;
    int k = 0;
    for (int r = 0; r < D; ++r)
      for (int c = r; c < D; ++c) s.a[k++] = M(r, c);
    return s;
  }
  MatD<D> matrix() const {
    MatD<D> M;
    int k = 0;
    for (int r = 0; r < D; ++r)
      for (int c = r; c < D; ++c) M(r, c) = M(c, r) = a[k++];
    return M;
  }
};

// smallest eigenvalue and its unit eigenvector; D = 3 is min_eigen itself (gicp.hpp)
template <int D> struct EigMin {
  double value = 0.0;
  VecD<D> vector = VecD<D>::UnitX();
};
EigMin<3> eig_min(const Mat3d& H) {
  const MinEigen e = min_eigen(H);
  return EigMin<3>{e.value, e.vector};
}
EigMin<6> eig_min(const Mat6d& H) {
  const Eigen::SelfAdjointEigenSolver<Mat6d> solver(H);
  return EigMin<6>{solver.eigenvalues()[0], solver.eigenvectors().col(0)};
}
double eig_max(const Mat3d& H) { return max_eigenvalue(H); }
double eig_max(const Mat6d& H) { return Eigen::SelfAdjointEigenSolver<Mat6d>(H, Eigen::EigenvaluesOnly).eigenvalues()[5]; }

// the seeded sample: indices of scan points kept (finite point and covariance), ascending
std::vector<std::uint32_t> sample_points(const PointCloud& scan, const SubmodularSubmapConfig& config,
                                         std::uint64_t scan_index) {
  // the share: the paper's, or less where it would exceed the budget
  double share = config.sample_fraction;
  if (config.sample_budget > 0 && !scan.points.empty())
    share = std::min(share, static_cast<double>(config.sample_budget) / static_cast<double>(scan.size()));
  std::vector<std::uint32_t> sample;
  sample.reserve(static_cast<std::size_t>(static_cast<double>(scan.size()) * share) + 16);
  for (std::size_t i = 0; i < scan.size(); ++i) {
    CounterRng rng(config.seed, stream_id("submap_sample"), scan_index, i);
    if (rng.uniform() >= share) continue;
    if (!scan.points[i].allFinite() || !scan.covariances[i].allFinite()) continue;
    sample.push_back(static_cast<std::uint32_t>(i));
  }
  return sample;
}

// bounding sphere of the sampled points, sensor frame [m]
struct SampleSphere {
  Vec3d center = Vec3d::Zero();
  double radius = -1.0;  // < 0: empty sample
};

SampleSphere sphere_of(const PointCloud& scan, const std::vector<std::uint32_t>& sample) {
  SampleSphere out;
  if (sample.empty()) return out;
  // the box's centre, then the farthest point from it
  Vec3d lo = scan.points[sample[0]], hi = lo;
  for (std::uint32_t i : sample) lo = lo.cwiseMin(scan.points[i]), hi = hi.cwiseMax(scan.points[i]);
  out.center = 0.5 * (lo + hi);
  double r2 = 0.0;
  for (std::uint32_t i : sample) r2 = std::max(r2, (scan.points[i] - out.center).squaredNorm());
  out.radius = std::sqrt(r2);
  return out;
}

// a keyframe's bounds grown by the correspondence distance (and a rounding margin, so the test never drops a
// point the kd-tree would find)
KeyframeBounds grown(const KeyframeBounds& b, double distance_m) {
  const double g = distance_m * (1.0 + 1e-9) + 1e-9 * (1.0 + b.hi.cwiseAbs().maxCoeff() + b.lo.cwiseAbs().maxCoeff());
  return KeyframeBounds{b.lo - Vec3d::Constant(g), b.hi + Vec3d::Constant(g)};
}

bool inside(const KeyframeBounds& b, const Vec3d& q) {
  return q.x() >= b.lo.x() && q.y() >= b.lo.y() && q.z() >= b.lo.z() && q.x() <= b.hi.x() && q.y() <= b.hi.y() &&
         q.z() <= b.hi.z();
}

// distance from q to box b (0 inside) [m]
double distance_to(const KeyframeBounds& b, const Vec3d& q) {
  return (q.cwiseMax(b.lo).cwiseMin(b.hi) - q).norm();
}

// what the bounds test needs for one candidate: its grown box (null: no test) and the sample's sphere
struct BoundsTest {
  const KeyframeBounds* bounds = nullptr;  // the keyframe's own, not grown; null: every point is searched
  SampleSphere sphere;
};

// one candidate keyframe: its correspondences with the sample and their weights, cached for the whole call
template <int D> struct Candidate {
  int id = -1;
  Mat3d R_world_kf = Mat3d::Identity();
  std::vector<std::uint32_t> points;  // positions in the sample with a correspondence, ascending
  std::vector<Sym<D>> M;              // their weights: D = 3, M in the keyframe frame; D = 6, J^T M J, world [1/m^2]
  MatD<D> H_world = MatD<D>::Zero();  // H_K of the sample, world frame [1/m^2]
  MatD<D> dH_last = MatD<D>::Zero();  // its latest evaluated sub-Hessian (H_K before any), world frame [1/m^2]
  double lambda_min = 0.0;            // of H_K
  double lambda_max = 0.0;            // of H_K
  std::size_t queries = 0;            // kd-tree searches made
  std::size_t skipped = 0;            // searches the bounds test skipped
};

// sum of the weights over the candidate's correspondences whose sample point is not yet matched, world frame
template <int D> MatD<D> masked_sum(const Candidate<D>& c, const std::vector<std::uint8_t>& matched) {
  Sym<D> s;
  for (std::size_t k = 0; k < c.points.size(); ++k)
    if (matched[c.points[k]] == 0) s.add(c.M[k]);
  if constexpr (D == 3) return c.R_world_kf * s.matrix() * c.R_world_kf.transpose();
  else return s.matrix();
}

// one correspondence's weight: D = 3, M (keyframe frame); D = 6, J^T M_world J with J = [[r]x / L, -I] for the
// scan pose perturbation (rotation scaled by L = rotation_length_m, so a rotation counts as the displacement it
// gives a point L away), r the scan point's lever arm in the world frame
template <int D>
Sym<D> weight_of(const GicpFactor& f, const Vec3d& a_scan, const Mat3d& R_world_kf, const Mat3d& R_world_scan,
                 double rotation_length_m) {
  if constexpr (D == 3) {
    return Sym<3>::of(f.M);
  } else {
    const Mat3d M_world = R_world_kf * f.M * R_world_kf.transpose();
    Eigen::Matrix<double, 3, 6> J;
    J.leftCols<3>() = skew(R_world_scan * a_scan) / rotation_length_m;
    J.rightCols<3>() = -Mat3d::Identity();
    return Sym<6>::of(J.transpose() * M_world * J);
  }
}

// correspondences of the sample with keyframe kf (nearest neighbour within range, as hessian_tt), then H_K;
// with bounds, points (or the whole sample) outside the keyframe's grown box are not searched
template <int D>
void find_correspondences(const PointCloud& scan, const std::vector<std::uint32_t>& sample, const Keyframe& kf,
                          const Iso3d& T_world_scan, const GicpConfig& gicp, const BoundsTest& test,
                          double rotation_length_m, Candidate<D>* c) {
  c->id = kf.id;
  c->R_world_kf = kf.T_world_sensor.linear();
  const PointCloud& target = kf.cloud.cloud;
  const bool usable = target.has_covariances() && kf.cloud.tree.size() == target.size();
  const Iso3d T_kf_scan = kf.T_world_sensor.inverse() * T_world_scan;
  // the bounds test: the keyframe's box grown by the correspondence distance; the sample's sphere misses it
  const KeyframeBounds box = test.bounds != nullptr ? grown(*test.bounds, gicp.max_correspondence_distance_m)
                                                    : KeyframeBounds{};
  const bool whole_miss = test.bounds != nullptr &&
                          (test.bounds->lo.x() > test.bounds->hi.x() ||
                           distance_to(box, T_kf_scan * test.sphere.center) > test.sphere.radius * (1.0 + 1e-9));
  if (usable && whole_miss) c->skipped = sample.size();
  if (usable && !whole_miss) {
    const double max_sq = gicp.max_correspondence_distance_m * gicp.max_correspondence_distance_m;
    for (std::size_t s = 0; s < sample.size(); ++s) {
      const std::uint32_t i = sample[s];
      // nearest keyframe point of the mapped scan point (none outside the grown box)
      const Vec3d q = T_kf_scan * scan.points[i];
      if (test.bounds != nullptr && !inside(box, q)) {
        ++c->skipped;
        continue;
      }
      ++c->queries;
      std::uint32_t j = 0;
      double d2 = 0.0;
      if (!kf.cloud.tree.nearest(q, max_sq, &j, &d2)) continue;
      // its weight
      GicpFactor f;
      if (!gicp_factor(scan.points[i], scan.covariances[i], target.points[j], target.covariances[j], T_kf_scan, &f))
        continue;
      c->points.push_back(static_cast<std::uint32_t>(s));
      c->M.push_back(weight_of<D>(f, scan.points[i], c->R_world_kf, T_world_scan.linear(), rotation_length_m));
    }
  }
  // H_K with nothing masked (the very sum a first-round evaluation computes)
  const std::vector<std::uint8_t> none(sample.size(), 0);
  c->H_world = masked_sum(*c, none);
  c->dH_last = c->H_world;
  c->lambda_min = eig_min(c->H_world).value;
  c->lambda_max = eig_max(c->H_world);
}

// candidates for the keyframes @p ids, searched in parallel (each candidate is independent, so the answer does
// not depend on the thread count); @p bounds: the keyframes' bounds by id (null: no bounds test)
template <int D>
std::vector<Candidate<D>> make_candidates(const PointCloud& scan, const std::vector<std::uint32_t>& sample,
                                          const KeyframeStore& store, const std::vector<int>& ids,
                                          const Iso3d& T_world_scan, const GicpConfig& gicp,
                                          const SubmapGenerationCache* bounds, double rotation_length_m = 1.0) {
  std::vector<Candidate<D>> candidates(ids.size());
  BoundsTest test;
  test.sphere = sphere_of(scan, sample);
  detail::for_each_block(ids.size(), 1, gicp.num_threads, [&](std::size_t, std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      BoundsTest t = test;
      t.bounds = bounds != nullptr ? &bounds->bounds(ids[k]) : nullptr;
      find_correspondences<D>(scan, sample, store[ids[k]], T_world_scan, gicp, t, rotation_length_m, &candidates[k]);
    }
  });
  return candidates;
}

// boundary checks shared by both entry points
void check_input(const PointCloud& scan, const Iso3d& T_world_sensor, const SubmodularSubmapConfig& config) {
  validate(config);
  if (!scan.points.empty() && scan.covariances.size() != scan.points.size())
    throw std::invalid_argument("generate_submap: the scan has " + std::to_string(scan.points.size()) +
                                " points but " + std::to_string(scan.covariances.size()) +
                                " covariances (run estimate_covariances)");
  if (!T_world_sensor.matrix().allFinite())
    throw std::invalid_argument("generate_submap: T_world_sensor is not finite");
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// per-keyframe bounds

KeyframeBounds bounds_of(const PointCloud& cloud) {
  KeyframeBounds b;
  bool any = false;
  for (const Vec3d& p : cloud.points) {
    if (!p.allFinite()) continue;
    b.lo = any ? Vec3d(b.lo.cwiseMin(p)) : p;
    b.hi = any ? Vec3d(b.hi.cwiseMax(p)) : p;
    any = true;
  }
  return b;
}

std::size_t SubmapGenerationCache::update(const KeyframeStore& store) {
  // a smaller store is another store: start afresh; then the keyframes not seen yet
  if (store.size() < bounds_.size()) bounds_.clear(), last_order.clear();
  const std::size_t before = bounds_.size();
  for (std::size_t k = before; k < store.size(); ++k) bounds_.push_back(bounds_of(store[static_cast<int>(k)].cloud.cloud));
  return store.size() - before;
}

// ---------------------------------------------------------------------------------------------------------------
// Alg. 2

namespace {

// the greedy state: the chosen sub-Hessians' sum, its lambda_min, the matched sample points
template <int D> struct Greedy {
  MatD<D> H = MatD<D>::Zero();
  EigMin<D> lam;  // of H: value 0, any unit vector
  std::vector<std::uint8_t> matched;
  std::size_t unmatched = 0;
  explicit Greedy(std::size_t sample_size) : matched(sample_size, 0), unmatched(sample_size) {}
  // take keyframe @p c, whose sub-Hessian on the still unmatched points is @p dH: add it, mark its points matched
  void take(const Candidate<D>& c, const MatD<D>& dH) {
    H = H + dH;
    lam = eig_min(H);
    for (std::uint32_t s : c.points)
      if (matched[s] == 0) matched[s] = 1, --unmatched;
  }
};

// whether the greedy stops before a round, and why
bool stop_before_round(const SubmapGeneration& out, const SubmodularSubmapConfig& config, std::size_t remaining,
                       std::size_t unmatched, SubmapStopReason* reason) {
  if (out.order.size() == static_cast<std::size_t>(config.max_keyframes)) {
    *reason = SubmapStopReason::kCardinality;
    return true;
  }
  if (remaining == 0) {
    *reason = out.order.empty() ? SubmapStopReason::kNoCandidates : SubmapStopReason::kCandidatesExhausted;
    return true;
  }
  if (unmatched == 0) {
    *reason = out.order.empty() ? SubmapStopReason::kEmptySample : SubmapStopReason::kAllPointsMatched;
    return true;
  }
  return false;
}

// one greedy round: the remaining candidates' gain bounds, best first, then evaluations until no bound can beat
// the best gain (ties: lower id); returns the best gain and sets *best (index into candidates) and *best_dH
template <int D>
double greedy_round(std::vector<Candidate<D>>& candidates, const std::vector<std::size_t>& remaining,
                    const Greedy<D>& g, SubmapPruning pruning, bool first_round, SubmapGeneration* out,
                    std::size_t* best, MatD<D>* best_dH) {
  // upper bounds of every remaining candidate's gain, widened against eigen-solver rounding; best bound first
  struct Ranked {
    std::size_t k;
    double bound;
  };
  std::vector<Ranked> ranked;
  const double lambda_max_H = first_round ? 0.0 : eig_max(g.H);
  for (std::size_t k : remaining) {
    const Candidate<D>& c = candidates[k];
    double bound = std::numeric_limits<double>::infinity();
    if (pruning == SubmapPruning::kWeyl) bound = c.lambda_max;
    if (pruning == SubmapPruning::kDirectional)
      bound = first_round ? c.lambda_min : g.lam.vector.dot(c.H_world * g.lam.vector);
    if (pruning == SubmapPruning::kLoewner)
      bound = first_round ? c.lambda_min : eig_min(MatD<D>(g.H + c.dH_last)).value - g.lam.value;
    bound += 1e-9 * (lambda_max_H + c.lambda_max);
    ranked.push_back({k, bound});
  }
  std::sort(ranked.begin(), ranked.end(), [&](const Ranked& a, const Ranked& b) {
    if (a.bound != b.bound) return a.bound > b.bound;
    return candidates[a.k].id < candidates[b.k].id;
  });

  // evaluate in bound order until no remaining bound can beat the best gain (ties: lower id)
  double best_gain = -std::numeric_limits<double>::infinity();
  *best = 0;
  for (std::size_t r = 0; r < ranked.size(); ++r) {
    if (pruning != SubmapPruning::kNone && ranked[r].bound < best_gain) {
      out->evaluations_pruned += ranked.size() - r;
      break;
    }
    Candidate<D>& c = candidates[ranked[r].k];
    const MatD<D> dH = masked_sum(c, g.matched);
    c.dH_last = dH;
    const double gain = eig_min(MatD<D>(g.H + dH)).value - g.lam.value;
    ++out->evaluations;
    if (gain > best_gain || (gain == best_gain && c.id < candidates[*best].id)) {
      best_gain = gain;
      *best = ranked[r].k;
      *best_dH = dH;
    }
  }
  return best_gain;
}

// keyframes within the candidate radius of the scan, ascending ids
std::vector<int> candidate_ids(const KeyframeStore& store, const Iso3d& T_world_sensor,
                               const SubmodularSubmapConfig& config) {
  const double radius_sq = config.candidate_radius_m() * config.candidate_radius_m();
  std::vector<int> ids;
  for (std::size_t k = 0; k < store.size(); ++k) {
    const Keyframe& kf = store[static_cast<int>(k)];
    if ((kf.T_world_sensor.translation() - T_world_sensor.translation()).squaredNorm() <= radius_sq)
      ids.push_back(kf.id);
  }
  return ids;
}

}  // namespace

namespace {

// the greedy for the objective's dimension D (3: "translation", 6: "pose")
template <int D>
SubmapGeneration generate(const PointCloud& scan_sensor, const Iso3d& T_world_sensor, const KeyframeStore& store,
                          const SubmodularSubmapConfig& config, const GicpConfig& gicp, std::uint64_t scan_index,
                          SubmapGenerationCache* cache) {
  const SubmapPruning pruning = parse_submap_pruning(config.pruning);
  SubmapGeneration out;

  // candidates: keyframes within twice the sensor range
  const std::vector<int> ids = candidate_ids(store, T_world_sensor, config);
  out.candidates = ids.size();

  // the keyframes' bounds for the bounds test: the caller's cache (new keyframes added), else this call's own
  SubmapGenerationCache local;
  SubmapGenerationCache* bounds = config.skip_outside_bounds ? (cache != nullptr ? cache : &local) : nullptr;
  if (bounds != nullptr) bounds->update(store);

  // the seeded sample, and each candidate's correspondences with it, H_K and its eigenvalue bounds
  const std::vector<std::uint32_t> sample = sample_points(scan_sensor, config, scan_index);
  out.sampled_points = sample.size();
  std::vector<Candidate<D>> candidates =
      make_candidates<D>(scan_sensor, sample, store, ids, T_world_sensor, gicp, bounds, config.rotation_length_m);
  for (const Candidate<D>& c : candidates) out.queries += c.queries, out.queries_skipped += c.skipped;

  // greedy rounds until a stop rule holds
  std::vector<std::size_t> remaining(candidates.size());
  for (std::size_t k = 0; k < remaining.size(); ++k) remaining[k] = k;
  Greedy<D> g(sample.size());
  while (!stop_before_round(out, config, remaining.size(), g.unmatched, &out.stop_reason)) {
    const bool first_round = out.order.empty();
    std::size_t best = 0;
    MatD<D> best_dH = MatD<D>::Zero();
    const double best_gain = greedy_round(candidates, remaining, g, pruning, first_round, &out, &best, &best_dH);

    // stop when the best keyframe adds (almost) nothing
    if (best_gain <= (first_round ? 0.0 : config.min_relative_gain * g.lam.value)) {
      out.stop_reason = SubmapStopReason::kZeroGain;
      break;
    }

    // take it: add its sub-Hessian, remove its matched points from the sample
    const Candidate<D>& chosen = candidates[best];
    g.take(chosen, best_dH);
    out.order.push_back(chosen.id);
    out.gains.push_back(best_gain);
    remaining.erase(std::find(remaining.begin(), remaining.end(), best));
  }

  // the steady rule: the previous submap stands when every keyframe of it is still a candidate and the greedy's
  // is barely better on this sample (its own order, each point counted for its first keyframe)
  if (config.steady_ratio > 0.0 && cache != nullptr && !cache->last_order.empty() && !out.order.empty()) {
    Greedy<D> prev(sample.size());
    std::vector<double> gains;
    bool all_candidates = true;
    for (int id : cache->last_order) {
      const auto it = std::lower_bound(ids.begin(), ids.end(), id);
      if (it == ids.end() || *it != id) {
        all_candidates = false;
        break;
      }
      const Candidate<D>& c = candidates[static_cast<std::size_t>(it - ids.begin())];
      const double before = prev.lam.value;
      prev.take(c, masked_sum(c, prev.matched));
      gains.push_back(prev.lam.value - before);
    }
    std::vector<int> prev_ids = cache->last_order, new_ids = out.order;
    std::sort(prev_ids.begin(), prev_ids.end());
    std::sort(new_ids.begin(), new_ids.end());
    if (all_candidates && prev_ids != new_ids && prev.lam.value >= (1.0 - config.steady_ratio) * g.lam.value) {
      g = std::move(prev);
      out.order = cache->last_order;
      out.gains = std::move(gains);
      out.stop_reason = SubmapStopReason::kSteady;
    }
  }
  if (cache != nullptr) cache->last_order = out.order;

  // the chosen submap
  out.ids = out.order;
  std::sort(out.ids.begin(), out.ids.end());
  out.matched_points = sample.size() - g.unmatched;
  if constexpr (D == 3) {
    out.H_tt_world = g.H;
    out.lambda_min_vector = out.order.empty() ? Vec3d::UnitX() : g.lam.vector;
  } else {
    // the pose objective: its value; the translational block and its weakest direction
    out.H_tt_world = g.H.template bottomRightCorner<3, 3>();
    out.lambda_min_vector = out.order.empty() ? Vec3d::UnitX() : min_eigen(out.H_tt_world).vector;
  }
  out.lambda_min = out.order.empty() ? 0.0 : g.lam.value;
  return out;
}

}  // namespace

SubmapGeneration generate_submap(const PointCloud& scan_sensor, const Iso3d& T_world_sensor,
                                 const KeyframeStore& store, const SubmodularSubmapConfig& config,
                                 const GicpConfig& gicp, std::uint64_t scan_index, SubmapGenerationCache* cache) {
  check_input(scan_sensor, T_world_sensor, config);
  if (config.objective == kSubmapObjectiveNames[1])
    return generate<6>(scan_sensor, T_world_sensor, store, config, gicp, scan_index, cache);
  return generate<3>(scan_sensor, T_world_sensor, store, config, gicp, scan_index, cache);
}

SubmapHessian submap_hessian(const PointCloud& scan_sensor, const Iso3d& T_world_sensor,
                             const KeyframeStore& store, std::span<const int> ids_in_order,
                             const SubmodularSubmapConfig& config, const GicpConfig& gicp,
                             std::uint64_t scan_index) {
  check_input(scan_sensor, T_world_sensor, config);
  for (int id : ids_in_order)
    if (id < 0 || static_cast<std::size_t>(id) >= store.size())
      throw std::invalid_argument("submap_hessian: keyframe id " + std::to_string(id) + " is not in the store (" +
                                  std::to_string(store.size()) + " keyframes)");
  // the first occurrence of each id, in list order
  std::vector<int> ids;
  for (int id : ids_in_order)
    if (std::find(ids.begin(), ids.end(), id) == ids.end()) ids.push_back(id);

  // same sample and correspondences as generate_submap; each point counts for the first keyframe matching it
  SubmapHessian out;
  const std::vector<std::uint32_t> sample = sample_points(scan_sensor, config, scan_index);
  out.sampled_points = sample.size();
  const std::vector<Candidate<3>> candidates =
      make_candidates<3>(scan_sensor, sample, store, ids, T_world_sensor, gicp, nullptr);
  std::vector<std::uint8_t> matched(sample.size(), 0);
  Mat3d H = Mat3d::Zero();
  for (const Candidate<3>& c : candidates) {
    H = H + masked_sum(c, matched);
    for (std::uint32_t s : c.points)
      if (matched[s] == 0) matched[s] = 1, ++out.matched_points;
  }
  out.H_tt_world = H;
  if (!candidates.empty()) {
    const MinEigen e = min_eigen(H);
    out.lambda_min = e.value;
    out.lambda_min_vector = e.vector;
  }
  return out;
}

}  // namespace kf
