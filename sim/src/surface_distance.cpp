#include "kf/sim/surface_distance.hpp"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <thread>

namespace kf::sim {

Vec3d closest_point_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  // Voronoi regions of the vertices, then of the edges, else the face (Ericson 2005, Sec. 5.1.5)
  const Vec3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
  const Vec3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double sum = va + vb + vc;
  // a degenerate triangle (zero area) leaves no face region: its nearest edge point is the answer
  if (!(sum > 0)) {
    const auto on_segment = [&](const Vec3d& u, const Vec3d& v) {
      const Vec3d d = v - u;
      const double len2 = d.squaredNorm();
      return len2 > 0 ? Vec3d(u + std::clamp((p - u).dot(d) / len2, 0.0, 1.0) * d) : u;
    };
    Vec3d best = on_segment(a, b);
    for (const Vec3d& q : {on_segment(b, c), on_segment(c, a)})
      if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
    return best;
  }
  return a + (vb / sum) * ab + (vc / sum) * ac;
}

namespace {

// what the point query's callback reads and updates
struct Query {
  const scenes::Scene* scene;
  Vec3d p;
  double best_sq;
};

// one candidate triangle (or porous crown leaf: its object's hull mesh, every triangle) of the BVH
bool visit(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<Query*>(args->userPtr);
  const scenes::SceneObject& object = q->scene->objects[args->geomID];
  const TriangleMesh& mesh = object.mesh;
  auto triangle_distance = [&](std::size_t t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    const Vec3d a = mesh.vertices[static_cast<std::size_t>(tri[0])].cast<double>();
    const Vec3d b = mesh.vertices[static_cast<std::size_t>(tri[1])].cast<double>();
    const Vec3d c = mesh.vertices[static_cast<std::size_t>(tri[2])].cast<double>();
    return (closest_point_on_triangle(q->p, a, b, c) - q->p).squaredNorm();
  };
  double d2 = q->best_sq;
  if (object.volume) {
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) d2 = std::min(d2, triangle_distance(t));
  } else {
    d2 = std::min(d2, triangle_distance(args->primID));
  }
  if (d2 >= q->best_sq) return false;
  q->best_sq = d2;
  args->query->radius = static_cast<float>(std::sqrt(d2));  // shrink the search
  return true;
}

}  // namespace

double SurfaceDistance::distance(const Vec3d& p, double max_m) const {
  RTCPointQuery query;
  query.x = static_cast<float>(p.x());
  query.y = static_cast<float>(p.y());
  query.z = static_cast<float>(p.z());
  query.time = 0.0f;
  query.radius = static_cast<float>(max_m);
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  Query q{&scene_, p, max_m * max_m};
  rtcPointQuery(caster_.scene(), &query, &context, visit, &q);
  return std::min(max_m, std::sqrt(q.best_sq));
}

// ---------------------------------------------------------------------------------------------------------------
// voxels

std::uint64_t VoxelSet::key(const Vec3d& p) const {
  const Eigen::Vector3i v = (p / voxel_m_).array().floor().cast<int>();
  auto bits = [](int c) { return static_cast<std::uint64_t>(static_cast<std::uint32_t>(c) & 0x1fffffu); };
  return bits(v.x()) | (bits(v.y()) << 21) | (bits(v.z()) << 42);
}

void VoxelSet::insert(const Vec3d& p) {
  if (p.allFinite()) keys_.insert(key(p));
}

bool VoxelSet::contains(const Vec3d& p) const { return p.allFinite() && keys_.count(key(p)) > 0; }

std::size_t VoxelSet::bytes() const {
  // per key a node (key, next pointer, cached hash) and a bucket pointer
  return keys_.size() * (sizeof(std::uint64_t) + 2 * sizeof(void*)) + keys_.bucket_count() * sizeof(void*);
}

// ---------------------------------------------------------------------------------------------------------------
// a map against the scene

MapAccuracy map_accuracy(const SurfaceDistance& surfaces, std::span<const Vec3d> points, const VoxelSet& seen,
                         double max_m, int num_threads) {
  MapAccuracy out;
  out.points = points.size();
  out.max_m = max_m;
  out.voxel_m = seen.voxel_m();
  // distances, each point on its own (contiguous chunks per thread)
  std::vector<double> d(points.size());
  const std::size_t threads = std::max<std::size_t>(
      1, std::min<std::size_t>(points.size() / 1024 + 1, num_threads > 0
                                                             ? static_cast<std::size_t>(num_threads)
                                                             : std::max(1u, std::thread::hardware_concurrency())));
  std::vector<std::thread> pool;
  for (std::size_t t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      for (std::size_t i = t * points.size() / threads; i < (t + 1) * points.size() / threads; ++i)
        d[i] = surfaces.distance(points[i], max_m);
    });
  for (std::thread& th : pool) th.join();
  // mean in index order, nearest-rank percentile, points at the cap
  double sum = 0;
  for (double di : d) {
    sum += di;
    if (di >= max_m) ++out.far_points;
  }
  if (!d.empty()) {
    out.mean_m = sum / static_cast<double>(d.size());
    const std::size_t rank = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(d.size()))) - 1;
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(rank), d.end());
    out.p95_m = d[rank];
  }
  // coverage of the seen voxels
  VoxelSet map_voxels(seen.voxel_m());
  for (const Vec3d& p : points) map_voxels.insert(p);
  out.seen_voxels = seen.size();
  for (std::uint64_t k : map_voxels.keys()) out.covered_voxels += seen.keys().count(k);
  out.coverage =
      out.seen_voxels > 0 ? static_cast<double>(out.covered_voxels) / static_cast<double>(out.seen_voxels) : 0.0;
  return out;
}

}  // namespace kf::sim
