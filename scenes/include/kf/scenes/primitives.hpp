#pragma once
/// @file primitives.hpp
/// Closed (or, for quads, single-sided) triangle meshes of simple shapes, in the world frame, metres, z up.
/// Triangles are counter-clockwise seen from outside, so triangle_normal() points outward.

#include "kf/core/geometry.hpp"

namespace kf::scenes {

/// Box with 8 vertices and 12 triangles.
/// @param center        box centre [m]
/// @param half_extents  half side lengths along the box's own x, y, z [m]
/// @param yaw           rotation of the box about +z through its centre [rad]
TriangleMesh make_box(const Vec3d& center, const Vec3d& half_extents, double yaw = 0.0);

/// Cylinder with axis +z; every side vertex lies exactly on the circle of @p radius (the facets are inside it).
/// @param base      centre of the bottom disc [m]
/// @param radius    [m]
/// @param height    [m], along +z
/// @param segments  number of side facets (>= 3)
/// @param caps      close the bottom and top discs (fans around a centre vertex)
TriangleMesh make_cylinder(const Vec3d& base, double radius, double height, int segments = 24, bool caps = true);

/// Cone with axis +z, closed by a bottom disc; base vertices lie on the circle of @p radius.
/// @param base      centre of the bottom disc [m]
/// @param radius    base radius [m]
/// @param height    apex height above @p base [m]
/// @param segments  number of side facets (>= 3)
TriangleMesh make_cone(const Vec3d& base, double radius, double height, int segments = 16);

/// Icosphere: an icosahedron subdivided @p subdivisions times (20 * 4^s triangles), every vertex on the sphere.
/// @param center  [m]
/// @param radius  [m]
/// @param subdivisions  0 gives the plain icosahedron
TriangleMesh make_sphere(const Vec3d& center, double radius, int subdivisions = 3);

/// Parallelogram with corners corner, corner + u, corner + u + v, corner + v: 2 triangles, normal = u x v.
/// @param corner  [m]
/// @param edge_u  first edge [m]
/// @param edge_v  second edge [m]
TriangleMesh make_quad(const Vec3d& corner, const Vec3d& edge_u, const Vec3d& edge_v);

}  // namespace kf::scenes
