#include "kf/core/gicp.hpp"

#include "parallel_blocks.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

namespace kf {

const char* to_string(RegistrationStatus status) {
  switch (status) {
    case RegistrationStatus::kOk: return "ok";
    case RegistrationStatus::kEmptySource: return "empty_source";
    case RegistrationStatus::kEmptyTarget: return "empty_target";
    case RegistrationStatus::kMissingCovariances: return "missing_covariances";
    case RegistrationStatus::kNonFiniteInput: return "non_finite_input";
    case RegistrationStatus::kTooFewPoints: return "too_few_points";
    case RegistrationStatus::kTooFewCorrespondences: return "too_few_correspondences";
    case RegistrationStatus::kSingularSystem: return "singular_system";
    case RegistrationStatus::kMaskSizeMismatch: return "mask_size_mismatch";
  }
  return "unknown";
}

namespace {

// an eigenvector with a fixed sign: its largest-magnitude component is positive
Vec3d fixed_sign(const Vec3d& v) {
  Eigen::Index k = 0;
  v.cwiseAbs().maxCoeff(&k);
  return v(k) < 0.0 ? Vec3d(-v) : v;
}

}  // namespace

MinEigen min_eigen(const Mat3d& H) {
  const Eigen::SelfAdjointEigenSolver<Mat3d> eig(H);
  MinEigen out;
  out.value = eig.eigenvalues()(0);
  out.vector = fixed_sign(eig.eigenvectors().col(0));
  return out;
}

double max_eigenvalue(const Mat3d& H) {
  return Eigen::SelfAdjointEigenSolver<Mat3d>(H, Eigen::EigenvaluesOnly).eigenvalues()(2);
}

GicpConfig dlio_gicp_preset() {
  // DLIO cfg/params.yaml odom/gicp, with OdomNode::setAdaptiveParams' halving of the correspondence distance
  GicpConfig c;
  c.max_correspondence_distance_m = 0.25;  // 0.5 * maxCorrespondenceDistance 0.5
  c.max_iterations = 32;                   // maxIterations
  c.translation_tolerance_m = 0.01;        // transformationEpsilon
  c.rotation_tolerance_rad = 0.01;         // rotationEpsilon
  c.lm_initial_lambda = 1e-9;              // initLambdaFactor (nano_gicp's default optimiser is LM)
  return c;
}

// ---------------------------------------------------------------------------------------------------------------
// the per-correspondence factor

namespace {

// Fixed-size 3x3 products written out. Each coefficient is summed in the order Eigen 3.4 uses for these products
// in an SSE2 build (rows 0 and 1 as one packet, left to right; row 2 by the scalar unroller, a0 + (a1 + a2)), so
// the results are bit-identical to the Eigen expressions they replace (R C R^T, M [q]x, ...); gicp_test checks
// both against Eigen. The products with a skew matrix [q]x have one zero term per entry, so their two-term sums
// are exact in any order.
template <int row>
inline double product_coeff(double a0, double b0, double a1, double b1, double a2, double b2) {
  if constexpr (row < 2) {
    return (a0 * b0 + a1 * b1) + a2 * b2;
  } else {
    return a0 * b0 + (a1 * b1 + a2 * b2);
  }
}

// C = C_b + R C_a R^T (as Eigen evaluates it: R C_a first, then times R^T)
inline Mat3d combined_covariance(const Mat3d& R, const Mat3d& C_a, const Mat3d& C_b) {
  Mat3d RC, C;
  for (int j = 0; j < 3; ++j) {
    RC(0, j) = product_coeff<0>(R(0, 0), C_a(0, j), R(0, 1), C_a(1, j), R(0, 2), C_a(2, j));
    RC(1, j) = product_coeff<1>(R(1, 0), C_a(0, j), R(1, 1), C_a(1, j), R(1, 2), C_a(2, j));
    RC(2, j) = product_coeff<2>(R(2, 0), C_a(0, j), R(2, 1), C_a(1, j), R(2, 2), C_a(2, j));
  }
  for (int j = 0; j < 3; ++j) {
    C(0, j) = C_b(0, j) + product_coeff<0>(RC(0, 0), R(j, 0), RC(0, 1), R(j, 1), RC(0, 2), R(j, 2));
    C(1, j) = C_b(1, j) + product_coeff<1>(RC(1, 0), R(j, 0), RC(1, 1), R(j, 1), RC(1, 2), R(j, 2));
    C(2, j) = C_b(2, j) + product_coeff<2>(RC(2, 0), R(j, 0), RC(2, 1), R(j, 1), RC(2, 2), R(j, 2));
  }
  return C;
}

// M = (C_b + R C_a R^T)^-1; false when the combined covariance is not invertible
inline bool information(const Mat3d& R, const Mat3d& C_a, const Mat3d& C_b, Mat3d* M) {
  const Mat3d C = combined_covariance(R, C_a, C_b);
  bool invertible = false;
  double det = 0.0;
  C.computeInverseAndDetWithCheck(*M, det, invertible, 1e-300);
  return invertible && M->allFinite();
}

// factor for a source point already mapped into the target frame (q = R a + t)
bool factor_at(const Vec3d& q, const Mat3d& R, const Mat3d& C_a, const Vec3d& b, const Mat3d& C_b,
               GicpFactor* f) {
  if (!information(R, C_a, C_b, &f->M)) return false;
  f->q = q;
  f->e = b - q;
  return true;
}

// adds one factor (q, e, M) to H, g and cost: J = [ [q]x , -I ] for the left increment q' = Exp(omega) q + v,
// by blocks with S = [q]x (S^T = -S): J^T M J = [ -S M S , S M ; -M S , M ],  J^T M e = [ -S M e ; -M e ]
inline void add_factor(const Vec3d& q, const Vec3d& e, const Mat3d& M, Mat6d& H, Vec6d& g, double& cost) {
  const double x = q.x(), y = q.y(), z = q.z();
  // MS = M S (column-major), SM = S M
  double MS[9], SM[9];
  for (int i = 0; i < 3; ++i) {
    MS[0 + i] = M(i, 1) * z - M(i, 2) * y;
    MS[3 + i] = M(i, 2) * x - M(i, 0) * z;
    MS[6 + i] = M(i, 0) * y - M(i, 1) * x;
  }
  for (int j = 0; j < 3; ++j) {
    SM[3 * j + 0] = y * M(2, j) - z * M(1, j);
    SM[3 * j + 1] = z * M(0, j) - x * M(2, j);
    SM[3 * j + 2] = x * M(1, j) - y * M(0, j);
  }
  // the four blocks of H
  for (int j = 0; j < 3; ++j) {
    const double* c = MS + 3 * j;
    H(0, j) -= y * c[2] - z * c[1];
    H(1, j) -= z * c[0] - x * c[2];
    H(2, j) -= x * c[1] - y * c[0];
    for (int i = 0; i < 3; ++i) {
      H(i, 3 + j) += SM[3 * j + i];
      H(3 + i, j) -= MS[3 * j + i];
      H(3 + i, 3 + j) += M(i, j);
    }
  }
  // gradient and cost
  const Vec3d Me = M * e;
  g(0) -= y * Me(2) - z * Me(1);
  g(1) -= z * Me(0) - x * Me(2);
  g(2) -= x * Me(1) - y * Me(0);
  g(3) -= Me(0);
  g(4) -= Me(1);
  g(5) -= Me(2);
  cost += e.dot(Me);
}

}  // namespace

bool gicp_factor(const Vec3d& a_source, const Mat3d& C_a, const Vec3d& b_target, const Mat3d& C_b,
                 const Iso3d& T_target_source, GicpFactor* factor) {
  return factor_at(T_target_source * a_source, T_target_source.linear(), C_a, b_target, C_b, factor);
}

void GicpLinearSystem::add(const GicpFactor& f) {
  add_factor(f.q, f.e, f.M, H, g, cost);
  ++num_correspondences;
}

GicpLinearSystem& GicpLinearSystem::operator+=(const GicpLinearSystem& other) {
  H += other.H;
  g += other.g;
  cost += other.cost;
  num_correspondences += other.num_correspondences;
  return *this;
}

Iso3d apply_left_increment(const Vec6d& delta, const Iso3d& T) {
  const Vec3d omega = delta.head<3>();
  const double angle = omega.norm();
  const Mat3d dR = angle > 0.0 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix() : Mat3d::Identity();
  // compose as quaternions and renormalise so the rotation stays orthonormal over many updates
  const Eigen::Quaterniond q = (Eigen::Quaterniond(dR) * Eigen::Quaterniond(T.linear())).normalized();
  Iso3d out = Iso3d::Identity();
  out.linear() = q.toRotationMatrix();
  out.translation() = dR * T.translation() + delta.tail<3>();
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// solution remapping (gicp.hpp, "Degenerate directions")

void sensor_centred(const Mat6d& H, const Vec6d& g, const Vec3d& t, Mat6d* H_centred, Vec6d* g_centred) {
  Mat6d B = Mat6d::Identity();
  B.block<3, 3>(3, 0) = skew(t);
  *H_centred = B.transpose() * H * B;
  *g_centred = B.transpose() * g;
}

DegenerateDirections degenerate_directions(const Mat6d& H_centred, double threshold, bool rotation) {
  DegenerateDirections out;
  std::vector<Vec6d> held;
  // block 0: rotation about the sensor [rad], block 1: the sensor's translation [m]; eigenvalues ascending
  for (int block = 0; block < 2; ++block) {
    if (block == 0 && !rotation) continue;
    const Eigen::SelfAdjointEigenSolver<Mat3d> eig(H_centred.block<3, 3>(3 * block, 3 * block));
    const double mean = eig.eigenvalues().sum() / 3.0;
    for (int i = 0; i < 3; ++i) {
      const double lambda = eig.eigenvalues()(i);
      if (mean > 0.0 && lambda > 0.0 && mean / lambda < threshold) continue;
      Vec6d direction = Vec6d::Zero();
      direction.segment<3>(3 * block) = eig.eigenvectors().col(i);
      held.push_back(direction);
      if (block == 0) {
        ++out.rotations;
      } else if (out.translations++ == 0) {
        out.weakest_translation = fixed_sign(eig.eigenvectors().col(i));
      }
    }
  }
  out.held.resize(6, static_cast<Eigen::Index>(held.size()));
  for (std::size_t j = 0; j < held.size(); ++j) out.held.col(static_cast<Eigen::Index>(j)) = held[j];
  return out;
}

bool remapped_step(const Mat6d& H_centred, const Vec6d& g_centred, const DegenerateDirections& directions,
                   Vec6d* delta_centred) {
  // the unconstrained step (minimum-norm where H' is singular), then its held components removed
  const Vec6d unconstrained = H_centred.completeOrthogonalDecomposition().solve(-g_centred);
  if (!unconstrained.allFinite()) return false;
  const Eigen::Matrix<double, 6, Eigen::Dynamic>& D = directions.held;
  *delta_centred = unconstrained - D * (D.transpose() * unconstrained);
  return true;
}

Iso3d sensor_centred_increment(const Vec6d& delta_centred, const Iso3d& T) {
  Vec6d rotation_only = delta_centred;
  rotation_only.tail<3>().setZero();
  Iso3d out = apply_left_increment(rotation_only, T);
  out.translation() = T.translation() + delta_centred.tail<3>();
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// correspondence loop (one driver for GICP and hessian_tt)

namespace {

// whether every point and covariance of @p c is finite
bool cloud_finite(const PointCloud& c) {
  for (std::size_t i = 0; i < c.size(); ++i)
    if (!c.points[i].allFinite() || !c.covariances[i].allFinite()) return false;
  return true;
}

// the source's own checks, for a target that needs none of its own (the moving-cube map)
RegistrationStatus validate_source(const PointCloud& source, const Iso3d& T, std::string* message) {
  auto bad = [message](RegistrationStatus s, std::string text) {
    *message = std::move(text);
    return s;
  };
  if (source.empty()) return bad(RegistrationStatus::kEmptySource, "source cloud has no points");
  if (!source.has_covariances())
    return bad(RegistrationStatus::kMissingCovariances,
               "source needs one covariance per point (run estimate_covariances)");
  if (!T.matrix().allFinite()) return bad(RegistrationStatus::kNonFiniteInput, "initial pose is not finite");
  if (!cloud_finite(source))
    return bad(RegistrationStatus::kNonFiniteInput, "source has non-finite points or covariances");
  return RegistrationStatus::kOk;
}

// checks shared by align_gicp and hessian_tt, for one target or a list of keyframe targets; empty message means ok
RegistrationStatus validate(const PointCloud& source, std::span<const KeyframeTarget> targets, const Iso3d& T,
                            std::string* message) {
  auto bad = [message](RegistrationStatus s, std::string text) {
    *message = std::move(text);
    return s;
  };
  const bool many = targets.size() != 1;
  auto name = [many](std::size_t k) { return many ? "keyframe target " + std::to_string(k) : std::string("target"); };
  if (source.empty()) return bad(RegistrationStatus::kEmptySource, "source cloud has no points");
  std::size_t total = 0;
  for (std::size_t k = 0; k < targets.size(); ++k) {
    const KeyframeTarget& t = targets[k];
    if (t.cloud == nullptr || t.tree == nullptr)
      return bad(RegistrationStatus::kEmptyTarget, name(k) + " has no cloud or no kd-tree");
    if (t.tree->size() != t.cloud->size())
      return bad(RegistrationStatus::kEmptyTarget, name(k) + " cloud has no points or its kd-tree does not match it (" +
                                                       std::to_string(t.cloud->size()) + " points, tree " +
                                                       std::to_string(t.tree->size()) + ")");
    total += t.cloud->size();
  }
  if (total == 0)
    return bad(RegistrationStatus::kEmptyTarget, many ? "no keyframe target has points"
                                                      : "target cloud has no points or its kd-tree does not match it "
                                                        "(0 points, tree 0)");
  bool covariances = source.has_covariances();
  for (const KeyframeTarget& t : targets) covariances = covariances && (t.cloud->empty() || t.cloud->has_covariances());
  if (!covariances)
    return bad(RegistrationStatus::kMissingCovariances,
               "source and target need one covariance per point (run estimate_covariances)");
  if (!T.matrix().allFinite()) return bad(RegistrationStatus::kNonFiniteInput, "initial pose is not finite");
  for (std::size_t k = 0; k < targets.size(); ++k)
    if (!targets[k].T_world_keyframe.matrix().allFinite())
      return bad(RegistrationStatus::kNonFiniteInput, name(k) + " pose is not finite");
  // one pass over every cloud for NaN / inf
  if (!cloud_finite(source))
    return bad(RegistrationStatus::kNonFiniteInput, "source has non-finite points or covariances");
  for (std::size_t k = 0; k < targets.size(); ++k)
    if (!cloud_finite(*targets[k].cloud))
      return bad(RegistrationStatus::kNonFiniteInput, name(k) + " has non-finite points or covariances");
  return RegistrationStatus::kOk;
}

// a target point matched to a source point: point and covariance in the target (world) frame, and an index
// that names it across the whole target (for fixed correspondences)
struct TargetMatch {
  Vec3d b = Vec3d::Zero();
  Mat3d C_b = Mat3d::Zero();
  std::uint32_t index = 0;
};

// the correspondence drivers: match(i, q, max_sq, fn) calls fn(index, b, C_b) for the nearest target point of q
// (if any within range), and at(index, match) gives a target point by its index. One cloud with its kd-tree, in
// the target frame (the merged submap):
// with @p memo (one per source point, kept across the iterations of one alignment) a search is skipped while
// the point has provably the same nearest target point (nearest_memo); the matches are those of a fresh search
struct CloudTarget {
  const PointCloud& cloud;
  const KdTree& tree;
  std::vector<NearestMemo>* memo = nullptr;
  // the memo's search radius over the correspondence distance: points without a match within it need no search
  // until they moved by the difference
  static constexpr double kMemoRadiusFactor = 1.5;
  template <class Fn>
  bool match(std::size_t i, const Vec3d& q, double max_sq, Fn&& fn) const {
    std::uint32_t j = 0;
    double d2 = 0.0;
    if (memo == nullptr) {
      if (!tree.nearest(q, max_sq, &j, &d2)) return false;
    } else if (!nearest_memo(tree, cloud.points, q, max_sq, memo_radius_m, (*memo)[i], &j, &d2)) {
      return false;
    }
    fn(j, cloud.points[j], cloud.covariances[j]);
    return true;
  }
  void at(std::uint32_t j, TargetMatch* m) const {
    m->b = cloud.points[j];
    m->C_b = cloud.covariances[j];
    m->index = j;
  }
  double memo_radius_m = 0.0;  // kMemoRadiusFactor * the correspondence distance [m]
};

// several keyframes, each in its own frame with its own kd-tree: every tree is searched at q_k = T_k^-1 q, the
// nearest over all wins (strictly nearer replaces, so ties go to the earlier keyframe); the match is mapped to
// the world frame exactly as SubmapBuilder merges a keyframe (T_k b, R_k C R_k^T)
class KeyframeSetTarget {
 public:
  explicit KeyframeSetTarget(std::span<const KeyframeTarget> targets) : targets_(targets) {
    std::uint32_t offset = 0;
    for (const KeyframeTarget& t : targets_) {
      T_keyframe_world_.push_back(t.T_world_keyframe.inverse(Eigen::Isometry));
      offsets_.push_back(offset);
      offset += static_cast<std::uint32_t>(t.cloud->size());
    }
  }
  template <class Fn>
  bool match(std::size_t, const Vec3d& q_world, double max_sq, Fn&& fn) const {
    std::size_t best = targets_.size();
    std::uint32_t best_j = 0;
    double best_d2 = max_sq;
    for (std::size_t k = 0; k < targets_.size(); ++k) {
      std::uint32_t j = 0;
      double d2 = 0.0;
      if (targets_[k].tree->nearest(T_keyframe_world_[k] * q_world, best_d2, &j, &d2)) best = k, best_j = j, best_d2 = d2;
    }
    if (best == targets_.size()) return false;
    TargetMatch m;
    fill(best, best_j, &m);
    fn(m.index, m.b, m.C_b);
    return true;
  }
  void at(std::uint32_t index, TargetMatch* m) const {
    const std::size_t k =
        static_cast<std::size_t>(std::upper_bound(offsets_.begin(), offsets_.end(), index) - offsets_.begin()) - 1;
    fill(k, index - offsets_[k], m);
  }

 private:
  void fill(std::size_t k, std::uint32_t j, TargetMatch* m) const {
    const Iso3d& T = targets_[k].T_world_keyframe;
    const Mat3d R = T.linear();
    m->b = T * targets_[k].cloud->points[j];
    m->C_b = R * targets_[k].cloud->covariances[j] * R.transpose();
    m->index = offsets_[k] + j;
  }
  std::span<const KeyframeTarget> targets_;
  std::vector<Iso3d> T_keyframe_world_;
  std::vector<std::uint32_t> offsets_;  // first target-wide index of each keyframe
};

// the moving-cube map (local_map.hpp): one world-frame cloud behind its dynamic kd-tree
struct LocalMapTarget {
  const MovingCubeMap& map;
  template <class Fn>
  bool match(std::size_t, const Vec3d& q_world, double max_sq, Fn&& fn) const {
    std::uint32_t j = 0;
    double d2 = 0.0;
    if (!map.nearest(q_world, max_sq, &j, &d2)) return false;
    fn(j, map.point(j), map.covariance(j));
    return true;
  }
  void at(std::uint32_t j, TargetMatch* m) const {
    m->b = map.point(j);
    m->C_b = map.covariance(j);
    m->index = j;
  }
};

// for every (masked) source point with a target match within range: on_factor(i, index, q, b, M, acc) with
// q = T a, b the target point and M = (C_b + R C_a R^T)^-1
template <class Acc, class Target, class OnFactor>
Acc reduce_correspondences(const PointCloud& source, const Target& target, const Iso3d& T_target_source,
                           const GicpConfig& config, std::span<const std::uint8_t> mask, OnFactor&& on_factor) {
  const Mat3d R = T_target_source.linear();
  const double max_sq = config.max_correspondence_distance_m * config.max_correspondence_distance_m;
  return detail::reduce_blocks<Acc>(
      source.size(), static_cast<std::size_t>(config.block_size), config.num_threads,
      [&](std::size_t i, Acc& acc) {
        if (!mask.empty() && mask[i] == 0) return;
        // nearest target point of the mapped source point, then the factor of the correspondence
        const Vec3d q = T_target_source * source.points[i];
        target.match(i, q, max_sq, [&](std::uint32_t j, const Vec3d& b, const Mat3d& C_b) {
          Mat3d M;
          if (information(R, source.covariances[i], C_b, &M)) on_factor(i, j, q, b, M, acc);
        });
      });
}

// Gauss-Newton system at T; if @p corr is given, records each source point's target index (kNoMatch if none)
constexpr std::uint32_t kNoMatch = 0xffffffffu;

template <class Target>
GicpLinearSystem linearize(const PointCloud& source, const Target& target, const Iso3d& T_target_source,
                           const GicpConfig& config, std::vector<std::uint32_t>* corr = nullptr) {
  if (corr) corr->assign(source.size(), kNoMatch);
  std::uint32_t* out = corr ? corr->data() : nullptr;
  return reduce_correspondences<GicpLinearSystem>(
      source, target, T_target_source, config, {},
      [out](std::size_t i, std::uint32_t j, const Vec3d& q, const Vec3d& b, const Mat3d& M, GicpLinearSystem& acc) {
        add_factor(q, b - q, M, acc.H, acc.g, acc.cost);
        ++acc.num_correspondences;
        if (out) out[i] = j;
      });
}

// cost sum e^T M e at T with the correspondences fixed (for the Levenberg-Marquardt acceptance test)
template <class Target>
double fixed_cost(const PointCloud& source, const Target& target, const std::vector<std::uint32_t>& corr,
                  const Iso3d& T_target_source, const GicpConfig& config) {
  struct Sum {
    double cost = 0.0;
    Sum& operator+=(const Sum& o) {
      cost += o.cost;
      return *this;
    }
  };
  const Mat3d R = T_target_source.linear();
  return detail::reduce_blocks<Sum>(source.size(), static_cast<std::size_t>(config.block_size), config.num_threads,
                                    [&](std::size_t i, Sum& acc) {
                                      const std::uint32_t j = corr[i];
                                      if (j == kNoMatch) return;
                                      TargetMatch m;
                                      target.at(j, &m);
                                      GicpFactor f;
                                      if (!factor_at(T_target_source * source.points[i], R, source.covariances[i],
                                                     m.b, m.C_b, &f))
                                        return;
                                      acc.cost += f.e.dot(f.M * f.e);
                                    })
      .cost;
}

struct HttSum {
  Mat3d H = Mat3d::Zero();
  std::size_t count = 0;
  HttSum& operator+=(const HttSum& o) {
    H += o.H;
    count += o.count;
    return *this;
  }
};

}  // namespace

HessianTtResult hessian_tt(const PointCloud& source, const PointCloud& target, const KdTree& target_tree,
                           const Iso3d& T_target_source, const GicpConfig& config,
                           std::span<const std::uint8_t> source_mask, std::vector<std::uint8_t>* matched) {
  HessianTtResult out;
  if (matched) matched->assign(source.size(), 0);
  // input checks
  std::string message;
  const KeyframeTarget one{&target, &target_tree, Iso3d::Identity()};
  out.status = validate(source, std::span<const KeyframeTarget>(&one, 1), T_target_source, &message);
  if (out.status != RegistrationStatus::kOk) return out;
  if (!source_mask.empty() && source_mask.size() != source.size()) {
    out.status = RegistrationStatus::kMaskSizeMismatch;
    return out;
  }
  // sum of M over correspondences (each point writes only its own matched flag)
  std::uint8_t* flags = matched ? matched->data() : nullptr;
  const HttSum sum = reduce_correspondences<HttSum>(
      source, CloudTarget{target, target_tree}, T_target_source, config, source_mask,
      [flags](std::size_t i, std::uint32_t, const Vec3d&, const Vec3d&, const Mat3d& M, HttSum& acc) {
        acc.H += M;
        ++acc.count;
        if (flags) flags[i] = 1;
      });
  out.H_tt = sum.H;
  out.num_correspondences = sum.count;
  return out;
}

// ---------------------------------------------------------------------------------------------------------------
// GICP

namespace {

// one step from the linearisation @p lin at @p T: (H + lm_lambda diag(H)) delta = -g, or, with directions held
// (solution remapping, chosen anew at every linearisation so that a direction that looked unconstrained from a
// poor guess is solved once the correspondences are right), the sensor-centred step without them; @p held gets
// the held directions. False when the system cannot be solved.
bool solve_step(const GicpLinearSystem& lin, const Iso3d& T, double lm_lambda, const GicpConfig& config,
                DegenerateDirections* held, Vec6d* delta, Iso3d* T_new) {
  Mat6d H_centred;
  Vec6d g_centred;
  if (config.remap_threshold > 0.0) {
    sensor_centred(lin.H, lin.g, T.translation(), &H_centred, &g_centred);
    *held = degenerate_directions(H_centred, config.remap_threshold, config.remap_rotation);
  }
  if (!held->any()) {
    Mat6d A = lin.H;
    if (lm_lambda > 0.0) A.diagonal() *= 1.0 + lm_lambda;
    const Eigen::LDLT<Mat6d> ldlt(A);
    *delta = ldlt.solve(-lin.g);
    *T_new = apply_left_increment(*delta, T);
    return ldlt.info() == Eigen::Success && delta->allFinite();
  }
  Mat6d A = H_centred;
  if (lm_lambda > 0.0) A.diagonal() *= 1.0 + lm_lambda;
  const bool solvable = remapped_step(A, g_centred, *held, delta);
  *T_new = sensor_centred_increment(*delta, T);
  return solvable;
}

/// The result at the returned pose @p T: its Hessian (and the translation block's weakest direction), the
/// correspondences and cost of its linearisation @p lin, and the directions remapping held there.
void report_at(const Iso3d& T, const GicpLinearSystem& lin, const DegenerateDirections& held, GicpResult& result) {
  result.T_target_source = T;
  result.H = lin.H;
  result.H_tt = lin.H.block<3, 3>(3, 3);
  const MinEigen e = min_eigen(result.H_tt);
  result.lambda_min_tt = e.value;
  result.lambda_min_tt_vector = e.vector;
  result.num_correspondences = lin.num_correspondences;
  result.cost = lin.cost;
  result.remapped_translations = held.translations;
  result.remapped_rotations = held.rotations;
  result.remapped_axis = held.weakest_translation;
}

// the iteration, for any correspondence driver; @p check validates the input (returns the status and writes the
// message) before @p make_target builds the driver
template <class Check, class MakeTarget>
GicpResult align_with(const PointCloud& source, Check&& check, MakeTarget&& make_target,
                      const Iso3d& T_target_source_guess, const GicpConfig& config) {
  GicpResult result;
  result.T_target_source = T_target_source_guess;
  auto fail = [&](RegistrationStatus s, std::string message) {
    result.status = s;
    result.message = std::move(message);
    return result;
  };

  // input checks
  std::string message;
  const RegistrationStatus valid = check(&message);
  if (valid != RegistrationStatus::kOk) return fail(valid, message);
  std::vector<NearestMemo> memo(source.size());  // per source point, for a target that keeps search memos
  const auto target = make_target(&memo);
  const std::size_t min_corr = static_cast<std::size_t>(std::max(config.min_correspondences, 1));
  if (source.size() < min_corr)
    return fail(RegistrationStatus::kTooFewPoints, "source has " + std::to_string(source.size()) +
                                                       " points, fewer than min_correspondences = " +
                                                       std::to_string(min_corr));

  // linearise at the guess
  Iso3d T = T_target_source_guess;
  double lambda = config.lm_initial_lambda;
  const bool use_lm = lambda > 0.0;
  std::vector<std::uint32_t> corr;  // LM only: the correspondences of the current linearisation
  GicpLinearSystem lin = linearize(source, target, T, config, use_lm ? &corr : nullptr);
  int retries = 0;
  DegenerateDirections held;  // solution remapping: the directions held at the current linearisation

  for (;;) {
    if (lin.num_correspondences < min_corr)
      return fail(RegistrationStatus::kTooFewCorrespondences,
                  std::to_string(lin.num_correspondences) + " correspondences after " +
                      std::to_string(result.iterations) + " iterations, fewer than min_correspondences = " +
                      std::to_string(min_corr));
    if (result.converged || result.iterations >= config.max_iterations) break;

    // the step (remapped where a direction is held); false: the normal equations cannot be solved
    Vec6d delta;
    Iso3d T_new;
    if (!solve_step(lin, T, use_lm ? lambda : 0.0, config, &held, &delta, &T_new))
      return fail(RegistrationStatus::kSingularSystem,
                  "normal equations not solvable at iteration " + std::to_string(result.iterations));
    const bool small_step = delta.head<3>().norm() < config.rotation_tolerance_rad &&
                            delta.tail<3>().norm() < config.translation_tolerance_m;

    // Gauss-Newton: always take the step, then relinearise with fresh correspondences
    if (!use_lm) {
      T = T_new;
      ++result.iterations;
      result.converged = small_step;
      if (small_step && !config.relinearize_converged) break;
      lin = linearize(source, target, T, config);
      continue;
    }
    // Levenberg-Marquardt: take the step only if it lowers the cost of the current correspondences
    if (fixed_cost(source, target, corr, T_new, config) <= lin.cost) {
      T = T_new;
      lin = linearize(source, target, T, config, &corr);
      ++result.iterations;
      result.converged = small_step;
      lambda = std::max(lambda * 0.1, 1e-12);
      retries = 0;
    } else if (small_step) {
      result.converged = true;  // the rejected step is already below tolerance: at the minimum
    } else if (++retries > config.lm_max_retries) {
      break;  // not converged
    } else {
      lambda *= 10.0;
    }
  }

  report_at(T, lin, held, result);
  return result;
}

}  // namespace

GicpResult align_gicp(const PointCloud& source, const PointCloud& target, const KdTree& target_tree,
                      const Iso3d& T_target_source_guess, const GicpConfig& config) {
  const KeyframeTarget one{&target, &target_tree, Iso3d::Identity()};
  return align_with(
      source,
      [&](std::string* message) {
        return validate(source, std::span<const KeyframeTarget>(&one, 1), T_target_source_guess, message);
      },
      [&](std::vector<NearestMemo>* memo) {
        const double max_sq = config.max_correspondence_distance_m * config.max_correspondence_distance_m;
        return CloudTarget{target, target_tree, memo, CloudTarget::kMemoRadiusFactor * std::sqrt(max_sq)};
      },
      T_target_source_guess, config);
}

GicpResult align_gicp(const PointCloud& source, std::span<const KeyframeTarget> targets,
                      const Iso3d& T_world_source_guess, const GicpConfig& config) {
  return align_with(
      source, [&](std::string* message) { return validate(source, targets, T_world_source_guess, message); },
      [&](std::vector<NearestMemo>*) { return KeyframeSetTarget(targets); }, T_world_source_guess, config);
}

GicpResult align_gicp(const PointCloud& source, const MovingCubeMap& map, const Iso3d& T_world_source_guess,
                      const GicpConfig& config) {
  return align_with(
      source,
      [&](std::string* message) {
        if (map.empty()) {
          *message = "local map has no points";
          return RegistrationStatus::kEmptyTarget;
        }
        // the source's checks (the map's points and covariances were checked as they were inserted)
        return validate_source(source, T_world_source_guess, message);
      },
      [&](std::vector<NearestMemo>*) { return LocalMapTarget{map}; }, T_world_source_guess, config);
}

}  // namespace kf
