#include "kf/scenes/primitives.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <utility>

namespace kf::scenes {

namespace {

constexpr int kMinSegments = 3;

int add_vertex(TriangleMesh& mesh, const Vec3d& p) {
  mesh.vertices.push_back(p.cast<float>());
  return static_cast<int>(mesh.vertices.size()) - 1;
}

/// Point on the circle of @p radius around @p centre at the angle of segment @p i of @p segments.
Vec3d ring_point(const Vec3d& centre, double radius, int i, int segments, double z) {
  const double angle = 2.0 * M_PI * static_cast<double>(i % segments) / static_cast<double>(segments);
  return centre + Vec3d(radius * std::cos(angle), radius * std::sin(angle), z);
}

}  // namespace

TriangleMesh make_box(const Vec3d& center, const Vec3d& half_extents, double yaw) {
  TriangleMesh mesh;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Vec3d::UnitZ()).toRotationMatrix();
  // corners: bit 0 -> +x, bit 1 -> +y, bit 2 -> +z
  for (int k = 0; k < 8; ++k) {
    const Vec3d s((k & 1) ? 1.0 : -1.0, (k & 2) ? 1.0 : -1.0, (k & 4) ? 1.0 : -1.0);
    add_vertex(mesh, center + R * s.cwiseProduct(half_extents));
  }
  // two counter-clockwise triangles per face, seen from outside
  constexpr std::array<std::array<int, 4>, 6> kFaces = {{
      {0, 2, 3, 1},  // -z
      {4, 5, 7, 6},  // +z
      {0, 1, 5, 4},  // -y
      {2, 6, 7, 3},  // +y
      {0, 4, 6, 2},  // -x
      {1, 3, 7, 5},  // +x
  }};
  for (const auto& f : kFaces) {
    mesh.triangles.emplace_back(f[0], f[1], f[2]);
    mesh.triangles.emplace_back(f[0], f[2], f[3]);
  }
  return mesh;
}

TriangleMesh make_cylinder(const Vec3d& base, double radius, double height, int segments, bool caps) {
  TriangleMesh mesh;
  segments = std::max(segments, kMinSegments);
  // bottom ring at even indices, top ring at odd indices
  for (int i = 0; i < segments; ++i) {
    add_vertex(mesh, ring_point(base, radius, i, segments, 0.0));
    add_vertex(mesh, ring_point(base, radius, i, segments, height));
  }
  // side: one quad per segment, outward because the ring runs counter-clockwise seen from above
  for (int i = 0; i < segments; ++i) {
    const int b0 = 2 * i, t0 = b0 + 1, b1 = 2 * ((i + 1) % segments), t1 = b1 + 1;
    mesh.triangles.emplace_back(b0, b1, t1);
    mesh.triangles.emplace_back(b0, t1, t0);
  }
  if (!caps) return mesh;
  // caps: fans around a centre vertex, bottom facing -z and top facing +z
  const int cb = add_vertex(mesh, base);
  const int ct = add_vertex(mesh, base + Vec3d(0, 0, height));
  for (int i = 0; i < segments; ++i) {
    const int b0 = 2 * i, t0 = b0 + 1, b1 = 2 * ((i + 1) % segments), t1 = b1 + 1;
    mesh.triangles.emplace_back(cb, b1, b0);
    mesh.triangles.emplace_back(ct, t0, t1);
  }
  return mesh;
}

TriangleMesh make_cone(const Vec3d& base, double radius, double height, int segments) {
  TriangleMesh mesh;
  segments = std::max(segments, kMinSegments);
  // base ring, then apex and base centre
  for (int i = 0; i < segments; ++i) add_vertex(mesh, ring_point(base, radius, i, segments, 0.0));
  const int apex = add_vertex(mesh, base + Vec3d(0, 0, height));
  const int centre = add_vertex(mesh, base);
  // side facets rise counter-clockwise to the apex; the bottom disc faces -z
  for (int i = 0; i < segments; ++i) {
    const int b0 = i, b1 = (i + 1) % segments;
    mesh.triangles.emplace_back(b0, b1, apex);
    mesh.triangles.emplace_back(centre, b1, b0);
  }
  return mesh;
}

TriangleMesh make_sphere(const Vec3d& center, double radius, int subdivisions) {
  // unit icosahedron: 12 vertices at the cyclic permutations of (0, +-1, +-phi)
  const double phi = 0.5 * (1.0 + std::sqrt(5.0));
  std::vector<Vec3d> unit = {{-1, phi, 0}, {1, phi, 0}, {-1, -phi, 0}, {1, -phi, 0},
                             {0, -1, phi}, {0, 1, phi}, {0, -1, -phi}, {0, 1, -phi},
                             {phi, 0, -1}, {phi, 0, 1}, {-phi, 0, -1}, {-phi, 0, 1}};
  for (auto& p : unit) p.normalize();
  std::vector<Eigen::Vector3i> faces = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                        {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                        {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                        {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  // make every face counter-clockwise seen from outside (normal along the face centroid)
  for (auto& f : faces) {
    const Vec3d n = (unit[f[1]] - unit[f[0]]).cross(unit[f[2]] - unit[f[0]]);
    if (n.dot(unit[f[0]] + unit[f[1]] + unit[f[2]]) < 0) std::swap(f[1], f[2]);
  }
  // subdivide: split each triangle into four, pushing edge midpoints onto the sphere (shared via a cache)
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      unit.push_back((unit[a] + unit[b]).normalized());
      const int idx = static_cast<int>(unit.size()) - 1;
      midpoint.emplace(key, idx);
      return idx;
    };
    std::vector<Eigen::Vector3i> next;
    next.reserve(faces.size() * 4);
    for (const auto& f : faces) {
      const int ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      next.emplace_back(f[0], ab, ca);
      next.emplace_back(f[1], bc, ab);
      next.emplace_back(f[2], ca, bc);
      next.emplace_back(ab, bc, ca);
    }
    faces = std::move(next);
  }
  // scale and place
  TriangleMesh mesh;
  mesh.vertices.reserve(unit.size());
  for (const auto& p : unit) add_vertex(mesh, center + radius * p);
  mesh.triangles = std::move(faces);
  return mesh;
}

TriangleMesh make_quad(const Vec3d& corner, const Vec3d& edge_u, const Vec3d& edge_v) {
  TriangleMesh mesh;
  add_vertex(mesh, corner);
  add_vertex(mesh, corner + edge_u);
  add_vertex(mesh, corner + edge_u + edge_v);
  add_vertex(mesh, corner + edge_v);
  mesh.triangles.emplace_back(0, 1, 2);
  mesh.triangles.emplace_back(0, 2, 3);
  return mesh;
}

}  // namespace kf::scenes
