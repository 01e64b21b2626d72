/// @file porous_crowns.cpp
/// Porous crowns as Embree user geometries (porous_crowns.hpp): the crown's chord by the ray, the Beer-Lambert
/// free path, the leaf normal, and the callbacks that report the hit to Embree.

#include "kf/sim/porous_crowns.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

namespace kf::sim {

namespace {

using scenes::CrownVolume;
using scenes::LeafAngle;

constexpr double kPi = std::numbers::pi;
constexpr double kHalfPi = 0.5 * std::numbers::pi;
// the draws of a ray crossing a crown, keyed further by (scan, pixel, object id)
constexpr std::uint64_t kStreamCrown = stream_id("lidar_crown");
// inclination bins of the G integral (midpoint rule; G is within 1e-6 of the closed forms at 0 and 90 deg)
constexpr int kInclinationBins = 4096;
constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr float kInfinityF = std::numeric_limits<float>::infinity();

/// g(theta_L) / max g of de Wit's distributions (their densities over the inclination theta_L in [0, pi/2]:
/// spherical sin, planophile 2/pi (1 + cos 2t) = 4/pi cos^2, erectophile 2/pi (1 - cos 2t) = 4/pi sin^2).
double relative_g(LeafAngle leaf_angle, double t) {
  switch (leaf_angle) {
    case LeafAngle::Spherical: return std::sin(t);
    case LeafAngle::Planophile: return std::cos(t) * std::cos(t);
    case LeafAngle::Erectophile: return std::sin(t) * std::sin(t);
  }
  return std::sin(t);
}

/// psi(theta, theta_L): the mean of |a + b cos phi| over the leaf azimuth phi, a = |cos theta| cos theta_L,
/// b = sin theta sin theta_L. Where a >= b the sum never changes sign (psi = a); otherwise it is positive for
/// |phi| < phi0 = acos(-a / b), and integrating the two signs gives (a (2 phi0 - pi) + 2 b sin phi0) / pi.
double psi(double theta, double theta_l) {
  const double a = std::abs(std::cos(theta)) * std::cos(theta_l);
  const double b = std::abs(std::sin(theta)) * std::sin(theta_l);
  if (a >= b) return a;
  const double phi0 = std::acos(-a / b);
  return (a * (2.0 * phi0 - kPi) + 2.0 * b * std::sin(phi0)) / kPi;
}

/// The ray-parameter interval where z(t) = z0 + dz t lies in [lo, hi]; false if none.
bool slab(double z0, double dz, double lo, double hi, double& t0, double& t1) {
  if (dz == 0.0) {
    t0 = -kInfinity;
    t1 = kInfinity;
    return z0 >= lo && z0 <= hi;
  }
  const double a = (lo - z0) / dz, b = (hi - z0) / dz;
  t0 = std::min(a, b);
  t1 = std::max(a, b);
  return true;
}

/// The sphere's chord: roots of |o - c + t d|^2 = R^2.
bool sphere_chord(const CrownVolume& v, const Vec3d& o, const Vec3d& d, double& t_in, double& t_out) {
  const Vec3d p = o - v.centre;
  const double a = d.squaredNorm(), b = p.dot(d), c = p.squaredNorm() - v.radius * v.radius;
  const double disc = b * b - a * c;
  if (disc < 0.0 || a == 0.0) return false;
  const double root = std::sqrt(disc);
  t_in = (-b - root) / a;
  t_out = (-b + root) / a;
  return true;
}

/// The cone's chord: the solid below the apex A = base + h z with k^2 (z - z_A)^2 >= (x - x_A)^2 + (y - y_A)^2
/// (k = R / h) and z >= z_base. On the ray, q(t) = k^2 z(t)^2 - x(t)^2 - y(t)^2 (apex-relative) is quadratic; q >= 0
/// is one interval or two half-lines (the two nappes), and the lower nappe is the piece within the slab
/// z_base <= z <= z_A (a convex solid meets a line in one interval).
bool cone_chord(const CrownVolume& v, const Vec3d& o, const Vec3d& d, double& t_in, double& t_out) {
  if (v.height <= 0.0) return false;
  const double k2 = (v.radius / v.height) * (v.radius / v.height);
  const Vec3d p = o - (v.centre + Vec3d(0.0, 0.0, v.height));  // apex-relative origin
  const double A = k2 * d.z() * d.z() - d.x() * d.x() - d.y() * d.y();
  const double B = 2.0 * (k2 * p.z() * d.z() - p.x() * d.x() - p.y() * d.y());
  const double C = k2 * p.z() * p.z() - p.x() * p.x() - p.y() * p.y();
  // the pieces of q >= 0
  double pieces[2][2];
  int n = 0;
  const double scale = d.squaredNorm() * (1.0 + k2);
  if (std::abs(A) <= 1e-12 * scale) {
    if (B == 0.0) {
      if (C < 0.0) return false;
      pieces[n][0] = -kInfinity, pieces[n][1] = kInfinity, ++n;
    } else {
      const double r = -C / B;
      if (B > 0.0) pieces[n][0] = r, pieces[n][1] = kInfinity, ++n;
      else pieces[n][0] = -kInfinity, pieces[n][1] = r, ++n;
    }
  } else {
    const double disc = B * B - 4.0 * A * C;
    if (disc < 0.0) {
      if (A < 0.0) return false;
      pieces[n][0] = -kInfinity, pieces[n][1] = kInfinity, ++n;
    } else {
      const double root = std::sqrt(disc);
      // the numerically stable pair of roots
      const double qq = -0.5 * (B + (B >= 0.0 ? root : -root));
      double r1 = qq / A, r2 = qq != 0.0 ? C / qq : r1;
      if (r1 > r2) std::swap(r1, r2);
      if (A < 0.0) {
        pieces[n][0] = r1, pieces[n][1] = r2, ++n;
      } else {
        pieces[n][0] = -kInfinity, pieces[n][1] = r1, ++n;
        pieces[n][0] = r2, pieces[n][1] = kInfinity, ++n;
      }
    }
  }
  // within the slab between the base and the apex
  double s0 = 0.0, s1 = 0.0;
  if (!slab(p.z(), d.z(), -v.height, 0.0, s0, s1)) return false;
  bool found = false;
  for (int i = 0; i < n; ++i) {
    const double a = std::max(pieces[i][0], s0), b = std::min(pieces[i][1], s1);
    if (a < b && (!found || b - a > t_out - t_in)) {
      t_in = a;
      t_out = b;
      found = true;
    }
  }
  return found && std::isfinite(t_in) && std::isfinite(t_out);
}

// ---- the Embree callbacks ----

void crown_bounds(const RTCBoundsFunctionArguments* args) {
  const auto* crown = static_cast<const PorousCrowns::Crown*>(args->geometryUserPtr);
  const CrownVolume& v = crown->volume;
  const double top = v.shape == CrownVolume::Shape::Sphere ? v.radius : v.height;
  const double bottom = v.shape == CrownVolume::Shape::Sphere ? v.radius : 0.0;
  RTCBounds* b = args->bounds_o;
  // float bounds rounded outward by a relative margin (the chord is computed in double)
  const double pad = 1e-5 * (std::abs(v.centre.x()) + std::abs(v.centre.y()) + std::abs(v.centre.z()) + v.radius +
                             v.height + 1.0);
  b->lower_x = static_cast<float>(v.centre.x() - v.radius - pad);
  b->lower_y = static_cast<float>(v.centre.y() - v.radius - pad);
  b->lower_z = static_cast<float>(v.centre.z() - bottom - pad);
  b->upper_x = static_cast<float>(v.centre.x() + v.radius + pad);
  b->upper_y = static_cast<float>(v.centre.y() + v.radius + pad);
  b->upper_z = static_cast<float>(v.centre.z() + top + pad);
}

// lane i of a ray packet through @p crown: where it returns, if it does before the ray's tfar (the draw keyed by the
// context's seed and scan and the lane's pixel)
std::optional<PorousCrowns::Crossing> lane_crossing(const PorousCrowns::Crown& crown,
                                                    const RTCIntersectContext* context, RTCRayN* ray, unsigned N,
                                                    unsigned i) {
  const auto* ctx = reinterpret_cast<const CrownRayContext*>(context);
  const Vec3d o(RTCRayN_org_x(ray, N, i), RTCRayN_org_y(ray, N, i), RTCRayN_org_z(ray, N, i));
  const Vec3d d(RTCRayN_dir_x(ray, N, i), RTCRayN_dir_y(ray, N, i), RTCRayN_dir_z(ray, N, i));
  const float tnear = RTCRayN_tnear(ray, N, i);
  const std::uint64_t pixel = std::uint64_t{ctx->row} * ctx->columns + ctx->column0 + RTCRayN_id(ray, N, i) +
                               (std::uint64_t{ctx->sub_ray} << 32);
  const PorousCrowns::Crossing c =
      PorousCrowns::cross(crown, o, d, tnear, RTCRayN_tfar(ray, N, i), ctx->seed, ctx->scan, pixel);
  const auto t = static_cast<float>(c.t);
  if (!(c.hit && t >= tnear && t < RTCRayN_tfar(ray, N, i))) return std::nullopt;
  return c;
}

void crown_intersect(const RTCIntersectFunctionNArguments* args) {
  const auto* crown = static_cast<const PorousCrowns::Crown*>(args->geometryUserPtr);
  const unsigned N = args->N;
  RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, N);
  RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, N);
  for (unsigned i = 0; i < N; ++i) {
    if (args->valid[i] != -1) continue;
    const std::optional<PorousCrowns::Crossing> crossing = lane_crossing(*crown, args->context, ray, N, i);
    if (!crossing) continue;
    const PorousCrowns::Crossing& c = *crossing;
    RTCRayN_tfar(ray, N, i) = static_cast<float>(c.t);
    RTCHitN_Ng_x(hit, N, i) = static_cast<float>(c.normal.x());
    RTCHitN_Ng_y(hit, N, i) = static_cast<float>(c.normal.y());
    RTCHitN_Ng_z(hit, N, i) = static_cast<float>(c.normal.z());
    RTCHitN_u(hit, N, i) = 0.0f;
    RTCHitN_v(hit, N, i) = 0.0f;
    RTCHitN_primID(hit, N, i) = args->primID;
    RTCHitN_geomID(hit, N, i) = args->geomID;
    RTCHitN_instID(hit, N, i, 0) = args->context->instID[0];
  }
}

void crown_occluded(const RTCOccludedFunctionNArguments* args) {
  const auto* crown = static_cast<const PorousCrowns::Crown*>(args->geometryUserPtr);
  const unsigned N = args->N;
  RTCRayN* ray = args->ray;
  for (unsigned i = 0; i < N; ++i)
    if (args->valid[i] == -1 && lane_crossing(*crown, args->context, ray, N, i))
      RTCRayN_tfar(ray, N, i) = -kInfinityF;  // occluded
}

}  // namespace

// ---- leaf angle distributions ----

LeafAngleModel::LeafAngleModel(LeafAngle leaf_angle) : leaf_angle_(leaf_angle) {
  // G(theta_j) = sum_i g(t_i) psi(theta_j, t_i) dt over midpoint bins t_i, with g normalised on the same bins
  constexpr double dt = kHalfPi / kInclinationBins;
  double norm = 0.0;
  std::vector<double> g(kInclinationBins);
  for (int i = 0; i < kInclinationBins; ++i) {
    g[static_cast<size_t>(i)] = relative_g(leaf_angle, (i + 0.5) * dt);
    norm += g[static_cast<size_t>(i)] * dt;
  }
  for (int j = 0; j < kTableSize; ++j) {
    const double theta = kHalfPi * j / (kTableSize - 1);
    double sum = 0.0;
    for (int i = 0; i < kInclinationBins; ++i) sum += g[static_cast<size_t>(i)] * psi(theta, (i + 0.5) * dt) * dt;
    table_[static_cast<size_t>(j)] = sum / norm;
  }
}

double LeafAngleModel::G(double zenith_rad) const {
  if (leaf_angle_ == LeafAngle::Spherical) return 0.5;  // exactly, for every direction (Ross 1981)
  double theta = std::abs(zenith_rad);
  if (theta > kHalfPi) theta = kPi - theta;
  const double x = std::clamp(theta, 0.0, kHalfPi) / kHalfPi * (kTableSize - 1);
  const int j = std::min(static_cast<int>(x), kTableSize - 2);
  const double w = x - j;
  return (1.0 - w) * table_[static_cast<size_t>(j)] + w * table_[static_cast<size_t>(j + 1)];
}

double LeafAngleModel::G(const Vec3d& direction) const {
  if (leaf_angle_ == LeafAngle::Spherical) return 0.5;
  const double n = direction.norm();
  return G(std::acos(std::min(1.0, std::abs(direction.z()) / n)));
}

double LeafAngleModel::relative_density(double inclination_rad) const {
  return relative_g(leaf_angle_, inclination_rad);
}

Vec3d LeafAngleModel::sample_normal(const Vec3d& d, CounterRng& rng) const {
  Vec3d n = Vec3d::UnitZ();
  for (int k = 0; k < kMaxTries; ++k) {
    const double inclination = kHalfPi * rng.uniform();
    const double azimuth = 2.0 * kPi * rng.uniform();
    const double s = std::sin(inclination);
    n = Vec3d(s * std::cos(azimuth), s * std::sin(azimuth), std::cos(inclination));
    if (rng.uniform() < relative_g(leaf_angle_, inclination) * std::abs(n.dot(d))) break;
  }
  return n;
}

// ---- crowns ----

PorousCrowns::PorousCrowns() = default;
PorousCrowns::~PorousCrowns() = default;

bool PorousCrowns::chord(const CrownVolume& volume, const Vec3d& o, const Vec3d& d, double& t_in, double& t_out) {
  return volume.shape == CrownVolume::Shape::Sphere ? sphere_chord(volume, o, d, t_in, t_out)
                                                     : cone_chord(volume, o, d, t_in, t_out);
}

PorousCrowns::Crossing PorousCrowns::cross(const Crown& crown, const Vec3d& o, const Vec3d& d, double tnear,
                                           double tfar, std::uint64_t seed, std::uint64_t scan, std::uint64_t pixel) {
  Crossing result;
  double t_in = 0.0, t_out = 0.0;
  if (!chord(crown.volume, o, d, t_in, t_out)) return result;
  const double t0 = std::max(t_in, tnear);
  // no draws where the crown lies behind a nearer hit (the outcome there is a pass either way)
  if (!(t_out > t0) || !(t0 < tfar)) return result;
  const double speed = d.norm();  // metres per unit of the ray parameter
  const double length = (t_out - t0) * speed;
  const double kappa = crown.volume.plant_area_density * crown.lad->G(d);
  if (!(kappa > 0.0)) return result;
  // Beer-Lambert free path, s = -ln(u) / kappa (HELIOS++ DetailedVoxel.cpp l.75-76; u in (0, 1] here)
  CounterRng rng(seed, kStreamCrown, scan, pixel, crown.object_id);
  const double s = -std::log(1.0 - rng.uniform()) / kappa;
  if (s >= length) return result;
  const double t = t0 + s / speed;
  if (!(static_cast<float>(t) < tfar)) return result;  // behind a nearer hit: no leaf normal needed
  result.hit = true;
  result.t = t;
  result.normal = crown.lad->sample_normal(d / speed, rng);
  return result;
}

bool PorousCrowns::attach(RTCDevice device, RTCScene scene, unsigned geom_id, const CrownVolume& volume) {
  auto& model = models_[static_cast<size_t>(volume.leaf_angle)];
  if (!model) model = std::make_unique<LeafAngleModel>(volume.leaf_angle);
  crowns_.push_back(std::make_unique<Crown>(Crown{volume, model.get(), geom_id + 1}));
  RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
  if (!geometry) return false;
  rtcSetGeometryUserPrimitiveCount(geometry, 1);
  rtcSetGeometryUserData(geometry, crowns_.back().get());
  rtcSetGeometryBoundsFunction(geometry, crown_bounds, nullptr);
  rtcSetGeometryIntersectFunction(geometry, crown_intersect);
  rtcSetGeometryOccludedFunction(geometry, crown_occluded);
  rtcCommitGeometry(geometry);
  rtcAttachGeometryByID(scene, geometry, geom_id);
  rtcReleaseGeometry(geometry);
  return true;
}

}  // namespace kf::sim
