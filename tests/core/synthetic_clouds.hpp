#pragma once
// Analytic test clouds for the registration tests (no simulator): points sampled on the surfaces of a box room
// with boxes and pillars, and of a featureless corridor. Every draw comes from CounterRng, so a seed gives the
// same cloud everywhere; two seeds give two different samplings of the same surfaces.

#include "kf/core/geometry.hpp"
#include "kf/core/random.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace kf::test {

// jittered grid on the parallelogram origin + s*u + t*v, s, t in [0, 1]; about one point per spacing^2
inline void sample_rect(std::vector<Vec3d>& out, const Vec3d& origin, const Vec3d& u, const Vec3d& v,
                        double spacing, std::uint64_t seed, std::uint64_t surface) {
  const int nu = std::max(1, static_cast<int>(std::ceil(u.norm() / spacing)));
  const int nv = std::max(1, static_cast<int>(std::ceil(v.norm() / spacing)));
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      CounterRng rng(seed, stream_id("test_surface"), surface, static_cast<std::uint64_t>(i),
                     static_cast<std::uint64_t>(j));
      const double s = (i + rng.uniform()) / nu;
      const double t = (j + rng.uniform()) / nv;
      out.push_back(origin + s * u + t * v);
    }
}

// the five visible faces (no bottom) of an axis-aligned box [lo, hi]
inline void sample_box(std::vector<Vec3d>& out, const Vec3d& lo, const Vec3d& hi, double spacing,
                       std::uint64_t seed, std::uint64_t surface) {
  const Vec3d d = hi - lo;
  const Vec3d ex(d.x(), 0, 0), ey(0, d.y(), 0), ez(0, 0, d.z());
  sample_rect(out, lo, ey, ez, spacing, seed, surface + 0);                  // x = lo
  sample_rect(out, lo + ex, ey, ez, spacing, seed, surface + 1);             // x = hi
  sample_rect(out, lo, ex, ez, spacing, seed, surface + 2);                  // y = lo
  sample_rect(out, lo + ey, ex, ez, spacing, seed, surface + 3);             // y = hi
  sample_rect(out, lo + ez, ex, ey, spacing, seed, surface + 4);             // top
}

// vertical cylinder of radius r from z0 to z1 around (cx, cy)
inline void sample_pillar(std::vector<Vec3d>& out, double cx, double cy, double r, double z0, double z1,
                          double spacing, std::uint64_t seed, std::uint64_t surface) {
  const int na = static_cast<int>(std::ceil(2 * M_PI * r / spacing));
  const int nz = static_cast<int>(std::ceil((z1 - z0) / spacing));
  for (int i = 0; i < na; ++i)
    for (int j = 0; j < nz; ++j) {
      CounterRng rng(seed, stream_id("test_pillar"), surface, static_cast<std::uint64_t>(i),
                     static_cast<std::uint64_t>(j));
      const double a = 2 * M_PI * (i + rng.uniform()) / na;
      const double z = z0 + (z1 - z0) * (j + rng.uniform()) / nz;
      out.push_back(Vec3d(cx + r * std::cos(a), cy + r * std::sin(a), z));
    }
}

// inside of a 16 x 10 x 3.5 m room centred on the origin (floor at z = -1.5), with three boxes and two pillars
inline std::vector<Vec3d> room_points(std::uint64_t seed, double spacing = 0.15) {
  std::vector<Vec3d> p;
  const Vec3d lo(-8, -5, -1.5), hi(8, 5, 2.0);
  const Vec3d d = hi - lo;
  const Vec3d ex(d.x(), 0, 0), ey(0, d.y(), 0), ez(0, 0, d.z());
  sample_rect(p, lo, ex, ey, spacing, seed, 0);       // floor
  sample_rect(p, lo + ez, ex, ey, spacing, seed, 1);  // ceiling
  sample_rect(p, lo, ey, ez, spacing, seed, 2);       // walls
  sample_rect(p, lo + ex, ey, ez, spacing, seed, 3);
  sample_rect(p, lo, ex, ez, spacing, seed, 4);
  sample_rect(p, lo + ey, ex, ez, spacing, seed, 5);
  sample_box(p, Vec3d(2, 1, -1.5), Vec3d(3.5, 2, -0.5), spacing, seed, 10);
  sample_box(p, Vec3d(-5, -3.5, -1.5), Vec3d(-4, -1.5, 0.2), spacing, seed, 20);
  sample_box(p, Vec3d(-1, 3, -1.5), Vec3d(1.5, 4.2, -1.0), spacing, seed, 30);
  sample_pillar(p, 5, -2.5, 0.3, -1.5, 2.0, spacing, seed, 40);
  sample_pillar(p, -2.5, 1.5, 0.2, -1.5, 2.0, spacing, seed, 41);
  return p;
}

// corridor along x: walls at y = +-1.5, floor z = -1.5, ceiling z = 1.5, x in [-half_length, half_length];
// optionally an end wall at x = half_length
inline std::vector<Vec3d> corridor_points(std::uint64_t seed, bool end_wall, double half_length = 15.0,
                                          double spacing = 0.15) {
  std::vector<Vec3d> p;
  const Vec3d lo(-half_length, -1.5, -1.5);
  const Vec3d ex(2 * half_length, 0, 0), ey(0, 3, 0), ez(0, 0, 3);
  sample_rect(p, lo, ex, ey, spacing, seed, 0);       // floor
  sample_rect(p, lo + ez, ex, ey, spacing, seed, 1);  // ceiling
  sample_rect(p, lo, ex, ez, spacing, seed, 2);       // wall y = -1.5
  sample_rect(p, lo + ey, ex, ez, spacing, seed, 3);  // wall y = +1.5
  if (end_wall) sample_rect(p, lo + ex, ey, ez, spacing, seed, 4);
  return p;
}

// p_b = T_b_a p_a for every point
inline std::vector<Vec3d> transformed(const std::vector<Vec3d>& points_a, const Iso3d& T_b_a) {
  std::vector<Vec3d> out;
  out.reserve(points_a.size());
  for (const Vec3d& p : points_a) out.push_back(T_b_a * p);
  return out;
}

// T from roll, pitch, yaw [deg] (applied z * y * x) and a translation [m]
inline Iso3d make_pose(double roll_deg, double pitch_deg, double yaw_deg, const Vec3d& t) {
  const double k = M_PI / 180.0;
  Iso3d T = Iso3d::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw_deg * k, Vec3d::UnitZ()) * Eigen::AngleAxisd(pitch_deg * k, Vec3d::UnitY()) *
                Eigen::AngleAxisd(roll_deg * k, Vec3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = t;
  return T;
}

}  // namespace kf::test
