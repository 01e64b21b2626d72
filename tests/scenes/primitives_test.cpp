// Primitive meshes against analytic answers: vertex distances, areas, volumes and outward normals.
#include "kf/scenes/primitives.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace kf::scenes {
namespace {

constexpr double kTol = 1e-5;  // float vertices, metre-sized shapes

double triangle_area(const TriangleMesh& m, int i) {
  const auto& t = m.triangles[static_cast<size_t>(i)];
  const Vec3d a = m.vertices[static_cast<size_t>(t[0])].cast<double>();
  const Vec3d b = m.vertices[static_cast<size_t>(t[1])].cast<double>();
  const Vec3d c = m.vertices[static_cast<size_t>(t[2])].cast<double>();
  return 0.5 * (b - a).cross(c - a).norm();
}

double surface_area(const TriangleMesh& m) {
  double sum = 0;
  for (int i = 0; i < static_cast<int>(m.triangles.size()); ++i) sum += triangle_area(m, i);
  return sum;
}

/// Signed volume by the divergence theorem; positive iff the closed mesh is oriented outward.
double signed_volume(const TriangleMesh& m) {
  double sum = 0;
  for (const auto& t : m.triangles) {
    const Vec3d a = m.vertices[static_cast<size_t>(t[0])].cast<double>();
    const Vec3d b = m.vertices[static_cast<size_t>(t[1])].cast<double>();
    const Vec3d c = m.vertices[static_cast<size_t>(t[2])].cast<double>();
    sum += a.dot(b.cross(c)) / 6.0;
  }
  return sum;
}

Vec3d centroid(const TriangleMesh& m, int i) {
  const auto& t = m.triangles[static_cast<size_t>(i)];
  return (m.vertices[static_cast<size_t>(t[0])] + m.vertices[static_cast<size_t>(t[1])] +
          m.vertices[static_cast<size_t>(t[2])])
             .cast<double>() /
         3.0;
}

/// Every triangle's normal points away from @p inside (a point inside a convex mesh).
void expect_outward(const TriangleMesh& m, const Vec3d& inside) {
  for (int i = 0; i < static_cast<int>(m.triangles.size()); ++i)
    EXPECT_GT(triangle_normal(m, i).cast<double>().dot(centroid(m, i) - inside), 0.0) << "triangle " << i;
}

TEST(MakeBox, AxisAlignedAreaVolumeAndNormals) {
  const Vec3d c(1, 2, 3), h(0.5, 1.0, 2.0);
  const TriangleMesh m = make_box(c, h);
  ASSERT_EQ(m.vertices.size(), 8u);
  ASSERT_EQ(m.triangles.size(), 12u);
  // area 8 (hx hy + hy hz + hz hx), volume 8 hx hy hz
  EXPECT_NEAR(surface_area(m), 8 * (0.5 * 1.0 + 1.0 * 2.0 + 2.0 * 0.5), kTol);
  EXPECT_NEAR(signed_volume(m), 8 * 0.5 * 1.0 * 2.0, kTol);
  expect_outward(m, c);
  // every normal is one of the six axis directions and matches the face it sits on
  for (int i = 0; i < 12; ++i) {
    const Vec3d n = triangle_normal(m, i).cast<double>();
    EXPECT_NEAR(n.cwiseAbs().maxCoeff(), 1.0, kTol);
    const Vec3d offset = centroid(m, i) - c;
    int axis = 0;
    n.cwiseAbs().maxCoeff(&axis);
    EXPECT_NEAR(std::abs(offset[axis]), h[axis], kTol);
  }
}

TEST(MakeBox, YawRotatesCornersAboutCentre) {
  const Vec3d c(0, 0, 1), h(2, 1, 1);
  const TriangleMesh m = make_box(c, h, M_PI / 2);
  // after 90 degrees the long side lies along y
  double max_x = 0, max_y = 0;
  for (const auto& v : m.vertices) {
    max_x = std::max(max_x, std::abs(static_cast<double>(v.x())));
    max_y = std::max(max_y, std::abs(static_cast<double>(v.y())));
    EXPECT_NEAR((v.cast<double>() - c).norm(), h.norm(), kTol);
  }
  EXPECT_NEAR(max_x, 1.0, kTol);
  EXPECT_NEAR(max_y, 2.0, kTol);
  EXPECT_NEAR(signed_volume(m), 16.0, kTol);
  expect_outward(m, c);
}

TEST(MakeCylinder, SideVerticesOnCircleAndOutward) {
  const Vec3d base(1, -1, 0.5);
  const double r = 0.3, height = 2.0;
  const int n = 24;
  const TriangleMesh m = make_cylinder(base, r, height, n);
  ASSERT_EQ(m.triangles.size(), static_cast<size_t>(4 * n));
  for (size_t i = 0; i < static_cast<size_t>(2 * n); ++i) {
    const Vec3d v = m.vertices[i].cast<double>() - base;
    EXPECT_NEAR(std::hypot(v.x(), v.y()), r, kTol);
    EXPECT_TRUE(std::abs(v.z()) < kTol || std::abs(v.z() - height) < kTol);
  }
  // inscribed n-gon: perimeter 2 n r sin(pi/n), area (n/2) r^2 sin(2 pi/n); sides + caps, volume = area * h
  const double polygon_area = 0.5 * n * r * r * std::sin(2 * M_PI / n);
  const double perimeter = 2 * n * r * std::sin(M_PI / n);
  EXPECT_NEAR(surface_area(m), perimeter * height + 2 * polygon_area, kTol);
  EXPECT_NEAR(signed_volume(m), polygon_area * height, kTol);
  expect_outward(m, base + Vec3d(0, 0, height / 2));
}

TEST(MakeCylinder, WithoutCapsHasOnlySides) {
  const TriangleMesh m = make_cylinder(Vec3d::Zero(), 1.0, 1.0, 8, false);
  EXPECT_EQ(m.triangles.size(), 16u);
  for (int i = 0; i < 16; ++i) EXPECT_NEAR(triangle_normal(m, i).z(), 0.0, kTol);
}

TEST(MakeCone, ApexBaseAndVolume) {
  const Vec3d base(0, 0, 1);
  const double r = 1.5, height = 3.0;
  const int n = 16;
  const TriangleMesh m = make_cone(base, r, height, n);
  ASSERT_EQ(m.triangles.size(), static_cast<size_t>(2 * n));
  for (size_t i = 0; i < static_cast<size_t>(n); ++i) {
    const Vec3d v = m.vertices[i].cast<double>() - base;
    EXPECT_NEAR(std::hypot(v.x(), v.y()), r, kTol);
    EXPECT_NEAR(v.z(), 0.0, kTol);
  }
  double top = -1e9;
  for (const auto& v : m.vertices) top = std::max(top, static_cast<double>(v.z()));
  EXPECT_NEAR(top, base.z() + height, kTol);
  // volume of a pyramid over the inscribed polygon: area * h / 3
  const double polygon_area = 0.5 * n * r * r * std::sin(2 * M_PI / n);
  EXPECT_NEAR(signed_volume(m), polygon_area * height / 3.0, kTol);
  expect_outward(m, base + Vec3d(0, 0, height / 4));
}

TEST(MakeSphere, VerticesOnSphereCountsAndNormals) {
  const Vec3d c(3, 4, 5);
  const double r = 2.0;
  for (int s = 0; s <= 3; ++s) {
    const TriangleMesh m = make_sphere(c, r, s);
    const size_t faces = 20u << (2 * s);
    EXPECT_EQ(m.triangles.size(), faces);
    EXPECT_EQ(m.vertices.size(), faces / 2 + 2);  // Euler: V = F/2 + 2 for a closed triangulated sphere
    for (const auto& v : m.vertices) EXPECT_NEAR((v.cast<double>() - c).norm(), r, 1e-5 * r);
    expect_outward(m, c);
    // inscribed polyhedron: volume below the sphere's, approaching it as s grows
    const double ball = 4.0 / 3.0 * M_PI * r * r * r;
    EXPECT_LT(signed_volume(m), ball);
    if (s == 3) {
      EXPECT_GT(signed_volume(m), 0.98 * ball);
    }
  }
}

TEST(MakeQuad, NormalIsUCrossVAndAreaMatches) {
  const Vec3d corner(1, 1, 1), u(2, 0, 0), v(0.5, 0, 3);  // a parallelogram in the xz plane
  const TriangleMesh m = make_quad(corner, u, v);
  ASSERT_EQ(m.triangles.size(), 2u);
  const Vec3d expected = u.cross(v).normalized();
  for (int i = 0; i < 2; ++i) EXPECT_NEAR((triangle_normal(m, i).cast<double>() - expected).norm(), 0.0, kTol);
  EXPECT_NEAR(surface_area(m), u.cross(v).norm(), kTol);
  EXPECT_NEAR((m.vertices[2].cast<double>() - (corner + u + v)).norm(), 0.0, kTol);
}

}  // namespace
}  // namespace kf::scenes
