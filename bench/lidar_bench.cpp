// LiDAR simulator benchmarks. Every goal is a ratio against a reference measured in the same benchmark, timed on
// the thread's own CPU clock (CLOCK_THREAD_CPUTIME_ID), so other load on a shared machine moves both alike:
//  (1) BM_FullVsRaw: the full sensor path (per-column poses, ray generation, tracing, noise, point output, one
//      thread) against raw Embree packet tracing of the very same rays in the same packets and the same order
//      (64-column chunks, rows outside; BM_PacketShape shape 7: whole rows instead trace 4-7 % slower in the
//      forest, 4 % slower on the campus and 1-2 % faster in the hallway, so with whole rows as the reference
//      the forest's and campus's ratios read about 0.05 too high); counter
//      full_vs_raw = raw time / full time (1 = the sensor model is free), x_rt_full / x_rt_raw = scans
//      simulated per second / the scan rate (OS1-128 1024x20: 20 Hz). ISA variants show what pinning costs.
//  (2) BM_PacketShape: raw Embree with another packet shape against today's (one beam over 8 columns,
//      rtcIntersect8) on the same rays: speed_vs_cols8 = cols8 time / shape time.
//  (3) BM_BuildVariant: raw Embree on a scene built another way (build quality, scene flags, leaf type,
//      instancing of repeated objects) against today's build: speed_vs_default = default time / variant time.
//  (3b) BM_GeometryClass: raw Embree on the scene without one class of surface (terrain, trunks, canopy...) against
//      the whole scene: the class's share of tracing, ms_saved = whole time - time without it; triangles of the
//      class, and its share of the whole scan's hits (hit_share). Class "-1" keeps every object but puts the
//      terrain mesh in its own BVH, instanced with the identity (a two-level scene).
//  (4) BM_Threads: one scan on 1 and on 2 threads (wall clock); speedup = wall(1) / wall(2), cores_used = CPU
//      time of all threads / wall time during the 2-thread scan (what the machine gave us; cores_used_1T the
//      same for the 1-thread scan), cpu_2T_vs_1T = CPU time of the 2-thread scan / of the 1-thread scan (above 1:
//      work the second thread adds, e.g. contention; speedup = cores_used / cores_used_1T / cpu_2T_vs_1T), and
//      halves_imbalance = the slower / the mean of raw Embree over columns 0-511 and 512-1023 (the old split into
//      fixed halves capped the speedup at 2 / halves_imbalance; columns now go in 64-column chunks to whichever
//      thread is free).
//  (5) BM_RealTime: simulated seconds per wall second for OS1-128 1024x20 and OS0-32 1024x10, 1 and 2 threads.
//  (6) BM_PorousCrowns: the full path (OS1-128 1024x20, one thread) in the scene with porous crowns (the default
//      plant area density and leaf angles, the same trees) against the same scene with solid crowns, alternating
//      in one loop: porous_vs_solid = porous time / solid time (above 1: what the crowns' user geometry costs),
//      and the returns per scan of each.
//  (7) BM_RangeModel: the full path (OS1-128 1024x20, one thread) with lidar.range_model datasheet (its defaults:
//      50 cm threshold, 100 klx) against the simple model, alternating in one loop on the same scene:
//      datasheet_vs_simple = datasheet time / simple time, and the returns per scan of each.

#include <benchmark/benchmark.h>

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kf/sim/lidar.hpp"

namespace {

using namespace kf;
using namespace kf::sim;

const char* kSceneNames[] = {"forest", "hallway", "campus"};

// scenes are generated once per process
const scenes::Scene& scene(int which) {
  static std::map<int, std::unique_ptr<scenes::Scene>> cache;
  auto& slot = cache[which];
  if (!slot) {
    scenes::SceneConfig config;
    config.type = kSceneNames[which];
    slot = std::make_unique<scenes::Scene>(scenes::make_scene(config, 1));
  }
  return *slot;
}

// a sensor driving along the scene's first route leg at 2 m/s, 0.8 m above the terrain, turning at 0.3 rad/s
PoseAt route_pose(const scenes::Scene& s) {
  Vec2d start = Vec2d::Zero(), heading = Vec2d::UnitX();
  if (s.route.waypoints.size() >= 2) {
    start = s.route.waypoints[0];
    heading = (s.route.waypoints[1] - s.route.waypoints[0]).normalized();
  }
  const double z = s.terrain.nx > 0 ? s.terrain.height(start.x(), start.y()) + 0.8 : 0.8;
  const double yaw0 = std::atan2(heading.y(), heading.x());
  return [=](TimeNs t) {
    const double sec = to_sec(t);
    Iso3d T = Iso3d::Identity();
    T.linear() = Eigen::AngleAxisd(yaw0 + 0.3 * sec, Vec3d::UnitZ()).toRotationMatrix();
    T.translation() = Vec3d(start.x() + 2.0 * sec * heading.x(), start.y() + 2.0 * sec * heading.y(), z);
    return T;
  };
}

LidarConfig config_of(const char* model, int columns, int rate_hz) {
  LidarConfig config;  // noise and dropouts on, motion distortion on
  config.model = model;
  config.columns = columns;
  config.rate_hz = rate_hz;
  return config;
}

std::string isa_name(int isa) { return isa == 0 ? "sse4.2" : isa == 1 ? "avx2" : "avx512"; }

// this thread's CPU time [s]
double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
// the process's CPU time, all threads [s]
double process_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
double wall_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// ---- the rays of one OS1-128 1024x20 scan, world frame, as LidarSimulator casts them ----

struct Rays {
  int rows = 0, columns = 0;
  float t_far = 0.0f;
  std::vector<float> origin[3], direction[3];  // index row * columns + column
};

Rays scan_rays(const scenes::Scene& s, const SensorIntrinsics& in) {
  const PoseAt pose = route_pose(s);
  Rays r;
  r.rows = in.rows();
  r.columns = in.columns;
  r.t_far = static_cast<float>(in.max_range - in.beam_origin_offset);
  for (int a = 0; a < 3; ++a) {
    r.origin[a].resize(static_cast<size_t>(r.rows * r.columns));
    r.direction[a].resize(r.origin[a].size());
  }
  for (int m = 0; m < r.columns; ++m) {
    const Iso3d T_world_lidar = pose(column_time_ns(in, m)) * in.T_sensor_lidar;
    for (int i = 0; i < r.rows; ++i) {
      const BeamRay ray = beam_ray(in, m, i);
      const Vec3d o = T_world_lidar * ray.origin, d = T_world_lidar.linear() * ray.direction;
      for (int a = 0; a < 3; ++a) {
        r.origin[a][static_cast<size_t>(i * r.columns + m)] = static_cast<float>(o[a]);
        r.direction[a][static_cast<size_t>(i * r.columns + m)] = static_cast<float>(d[a]);
      }
    }
  }
  return r;
}

// packet shapes: one beam over N consecutive columns (beams outside), N consecutive beams of one column (columns
// outside), single rays (beam-major), or one beam's whole row as a stream (rtcIntersect1M); kCols8Chunks is the
// simulator's own order: 1 beam x 8 columns, beams outside, within chunks of LidarSimulator::kChunkColumns
enum Shape { kSingle, kCols8, kBeams8, kCols16, kBeams16, kCols4, kStreamRow, kCols8Chunks, kShapes };
const char* kShapeNames[] = {"single rays",         "1 beam x 8 columns",  "8 beams x 1 column",
                             "1 beam x 16 columns", "16 beams x 1 column", "1 beam x 4 columns",
                             "row stream (rtcIntersect1M)", "1 beam x 8 columns in 64-column chunks"};

template <int N, class Packet>
double trace_packets(RTCScene scene, const Rays& r, bool by_column, int m_begin, int m_end) {
  Packet p;
  alignas(64) int valid[N];
  for (int k = 0; k < N; ++k) valid[k] = -1;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  double sum = 0;
  auto run = [&](const int* idx) {
    for (int k = 0; k < N; ++k) {
      const auto j = static_cast<size_t>(idx[k]);
      p.ray.org_x[k] = r.origin[0][j];
      p.ray.org_y[k] = r.origin[1][j];
      p.ray.org_z[k] = r.origin[2][j];
      p.ray.dir_x[k] = r.direction[0][j];
      p.ray.dir_y[k] = r.direction[1][j];
      p.ray.dir_z[k] = r.direction[2][j];
      p.ray.tnear[k] = 0.0f;
      p.ray.tfar[k] = r.t_far;
      p.ray.time[k] = 0.0f;
      p.ray.mask[k] = 0xffffffffu;
      p.ray.flags[k] = 0;
      p.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      p.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    if constexpr (N == 4) rtcIntersect4(valid, scene, &context, &p);
    if constexpr (N == 8) rtcIntersect8(valid, scene, &context, &p);
    if constexpr (N == 16) rtcIntersect16(valid, scene, &context, &p);
    for (int k = 0; k < N; ++k) sum += p.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID ? p.ray.tfar[k] : 0.0f;
  };
  int idx[N];
  if (by_column) {
    for (int i = 0; i < r.rows; ++i)
      for (int m0 = m_begin; m0 < m_end; m0 += N) {
        for (int k = 0; k < N; ++k) idx[k] = i * r.columns + m0 + k;
        run(idx);
      }
  } else {
    for (int m = m_begin; m < m_end; ++m)
      for (int i0 = 0; i0 < r.rows; i0 += N) {
        for (int k = 0; k < N; ++k) idx[k] = (i0 + k) * r.columns + m;
        run(idx);
      }
  }
  return sum;
}

// traces every ray of the scan (columns m_begin .. m_end - 1) in the given shape; returns a checksum of the hits
double trace(RTCScene scene, const Rays& r, Shape shape, int m_begin = 0, int m_end = -1) {
  if (m_end < 0) m_end = r.columns;
  switch (shape) {
    case kCols4: return trace_packets<4, RTCRayHit4>(scene, r, true, m_begin, m_end);
    case kCols8: return trace_packets<8, RTCRayHit8>(scene, r, true, m_begin, m_end);
    case kBeams8: return trace_packets<8, RTCRayHit8>(scene, r, false, m_begin, m_end);
    case kCols16: return trace_packets<16, RTCRayHit16>(scene, r, true, m_begin, m_end);
    case kBeams16: return trace_packets<16, RTCRayHit16>(scene, r, false, m_begin, m_end);
    case kCols8Chunks: {
      double sum = 0;
      for (int m = m_begin; m < m_end; m += LidarSimulator::kChunkColumns)
        sum += trace_packets<8, RTCRayHit8>(scene, r, true, m, std::min(m_end, m + LidarSimulator::kChunkColumns));
      return sum;
    }
    default: break;
  }
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  double sum = 0;
  std::vector<RTCRayHit> row(static_cast<size_t>(m_end - m_begin));
  for (int i = 0; i < r.rows; ++i) {
    for (int m = m_begin; m < m_end; ++m) {
      const auto j = static_cast<size_t>(i * r.columns + m);
      RTCRayHit& h = row[static_cast<size_t>(m - m_begin)];
      h.ray.org_x = r.origin[0][j];
      h.ray.org_y = r.origin[1][j];
      h.ray.org_z = r.origin[2][j];
      h.ray.dir_x = r.direction[0][j];
      h.ray.dir_y = r.direction[1][j];
      h.ray.dir_z = r.direction[2][j];
      h.ray.tnear = 0.0f;
      h.ray.tfar = r.t_far;
      h.ray.time = 0.0f;
      h.ray.mask = 0xffffffffu;
      h.ray.flags = 0;
      h.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      h.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
      if (shape == kSingle) rtcIntersect1(scene, &context, &h);
    }
    if (shape == kStreamRow)
      rtcIntersect1M(scene, &context, row.data(), static_cast<unsigned>(row.size()), sizeof(RTCRayHit));
    for (const RTCRayHit& h : row) sum += h.hit.geomID != RTC_INVALID_GEOMETRY_ID ? h.ray.tfar : 0.0f;
  }
  return sum;
}

// a reference and a variant way of tracing the same rays, timed alternately on this thread's CPU clock: their
// total seconds over the benchmark's iterations, and the hit sums (checksums) of the last iteration
struct Timed {
  double reference_s = 0, variant_s = 0, reference_sum = 0, variant_sum = 0;
};
template <class Reference, class Variant>
Timed time_alternately(benchmark::State& state, Reference reference, Variant variant) {
  Timed t;
  for (auto _ : state) {
    const double t0 = thread_cpu_s();
    t.reference_sum = reference();
    const double t1 = thread_cpu_s();
    t.variant_sum = variant();
    const double t2 = thread_cpu_s();
    t.reference_s += t1 - t0;
    t.variant_s += t2 - t1;
  }
  return t;
}

// ---- scenes built other ways (raw Embree only; RayCaster builds the default) ----

enum Build { kDefault, kMedium, kLow, kCompact, kRobust, kTriangle4v, kInstanced, kBuilds };
const char* kBuildNames[] = {"default: high quality, bvh8.triangle4",
                             "medium quality",
                             "low quality",
                             "RTC_SCENE_FLAG_COMPACT",
                             "RTC_SCENE_FLAG_ROBUST",
                             "tri_accel=bvh8.triangle4v",
                             "instancing (repeated meshes as scaled instances)"};

void attach_mesh(RTCDevice device, RTCScene scene, const TriangleMesh& mesh, unsigned id, RTCBuildQuality quality) {
  RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                        3 * sizeof(float), mesh.vertices.size()));
  auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                           3 * sizeof(unsigned), mesh.triangles.size()));
  for (size_t k = 0; k < mesh.vertices.size(); ++k)
    for (int a = 0; a < 3; ++a) v[3 * k + static_cast<size_t>(a)] = mesh.vertices[k][a];
  for (size_t k = 0; k < mesh.triangles.size(); ++k)
    for (int a = 0; a < 3; ++a) t[3 * k + static_cast<size_t>(a)] = static_cast<unsigned>(mesh.triangles[k][a]);
  rtcSetGeometryBuildQuality(g, quality);
  rtcCommitGeometry(g);
  rtcAttachGeometryByID(scene, g, id);
  rtcReleaseGeometry(g);
}

// objects with the same topology (vertex and triangle lists, at least 4 of them: trunks, cones, icospheres) share
// one prototype mesh, each placed by the affine map that fits its vertices (least squares; kept only where it
// reproduces them within 0.1 mm, so jittered rocks stay flat); the rest are attached as they are
RTCScene build_instanced(RTCDevice device, const scenes::Scene& s, int& instances) {
  RTCScene top = rtcNewScene(device);
  rtcSetSceneBuildQuality(top, RTC_BUILD_QUALITY_HIGH);
  std::map<std::pair<size_t, size_t>, std::vector<size_t>> groups;
  for (size_t i = 0; i < s.objects.size(); ++i)
    if (!s.objects[i].mesh.empty())
      groups[{s.objects[i].mesh.vertices.size(), s.objects[i].mesh.triangles.size()}].push_back(i);
  instances = 0;
  for (const auto& [key, members] : groups) {
    const TriangleMesh& first = s.objects[members[0]].mesh;
    if (members.size() < 4) {
      for (size_t i : members) attach_mesh(device, top, s.objects[i].mesh, static_cast<unsigned>(i), RTC_BUILD_QUALITY_HIGH);
      continue;
    }
    // the prototype: the first member, centred on its vertex mean
    Vec3d centre = Vec3d::Zero();
    for (const auto& v : first.vertices) centre += v.cast<double>();
    centre /= static_cast<double>(first.vertices.size());
    TriangleMesh prototype = first;
    for (auto& v : prototype.vertices) v = (v.cast<double>() - centre).cast<float>();
    RTCScene proto = rtcNewScene(device);
    rtcSetSceneBuildQuality(proto, RTC_BUILD_QUALITY_HIGH);
    attach_mesh(device, proto, prototype, 0, RTC_BUILD_QUALITY_HIGH);
    rtcCommitScene(proto);
    const auto n = static_cast<Eigen::Index>(prototype.vertices.size());
    Eigen::MatrixXd X(n, 4);
    for (Eigen::Index k = 0; k < n; ++k) {
      X.block<1, 3>(k, 0) = prototype.vertices[static_cast<size_t>(k)].cast<double>().transpose();
      X(k, 3) = 1.0;
    }
    const auto qr = X.colPivHouseholderQr();
    for (size_t i : members) {
      const TriangleMesh& mesh = s.objects[i].mesh;
      Eigen::MatrixXd Y(n, 3);
      for (Eigen::Index k = 0; k < n; ++k) Y.row(k) = mesh.vertices[static_cast<size_t>(k)].cast<double>().transpose();
      const Eigen::MatrixXd B = qr.solve(Y);  // 4 x 3: rows 0-2 the linear map (transposed), row 3 the offset
      if (mesh.triangles != first.triangles || (X * B - Y).cwiseAbs().maxCoeff() > 1e-4) {
        attach_mesh(device, top, mesh, static_cast<unsigned>(i), RTC_BUILD_QUALITY_HIGH);
        continue;
      }
      RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
      rtcSetGeometryInstancedScene(g, proto);
      float xfm[12];  // column-major 3 x 4
      for (int col = 0; col < 4; ++col)
        for (int row = 0; row < 3; ++row) xfm[3 * col + row] = static_cast<float>(B(col, row));
      rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, xfm);
      rtcCommitGeometry(g);
      rtcAttachGeometryByID(top, g, static_cast<unsigned>(i));
      rtcReleaseGeometry(g);
      ++instances;
    }
    rtcReleaseScene(proto);
  }
  rtcCommitScene(top);
  return top;
}

struct BuiltScene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  int instances = 0;
  BuiltScene(const scenes::Scene& s, Build build) {
    device = rtcNewDevice(build == kTriangle4v ? "isa=avx2,tri_accel=bvh8.triangle4v" : "isa=avx2");
    if (build == kInstanced) {
      scene = build_instanced(device, s, instances);
      return;
    }
    const RTCBuildQuality quality = build == kMedium ? RTC_BUILD_QUALITY_MEDIUM
                                    : build == kLow  ? RTC_BUILD_QUALITY_LOW
                                                     : RTC_BUILD_QUALITY_HIGH;
    scene = rtcNewScene(device);
    rtcSetSceneFlags(scene, build == kCompact  ? RTC_SCENE_FLAG_COMPACT
                            : build == kRobust ? RTC_SCENE_FLAG_ROBUST
                                               : RTC_SCENE_FLAG_NONE);
    rtcSetSceneBuildQuality(scene, quality);
    for (size_t i = 0; i < s.objects.size(); ++i)
      if (!s.objects[i].mesh.empty()) attach_mesh(device, scene, s.objects[i].mesh, static_cast<unsigned>(i), quality);
    rtcCommitScene(scene);
  }
  ~BuiltScene() {
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
  }
};

// the scene without the objects of one surface kind (kind < 0: every object, the terrain in its own instanced BVH)
struct ClassScene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr, terrain = nullptr;
  size_t triangles = 0;  // of the kind left out
  ClassScene(const scenes::Scene& s, int kind) {
    device = rtcNewDevice("isa=avx2");
    scene = rtcNewScene(device);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    for (size_t i = 0; i < s.objects.size(); ++i) {
      const scenes::SceneObject& object = s.objects[i];
      if (object.mesh.empty()) continue;
      if (kind < 0 && object.kind == scenes::SurfaceKind::Terrain) {
        terrain = rtcNewScene(device);
        rtcSetSceneBuildQuality(terrain, RTC_BUILD_QUALITY_HIGH);
        attach_mesh(device, terrain, object.mesh, 0, RTC_BUILD_QUALITY_HIGH);
        rtcCommitScene(terrain);
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
        rtcSetGeometryInstancedScene(g, terrain);
        const float identity[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
        rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, identity);
        rtcCommitGeometry(g);
        rtcAttachGeometryByID(scene, g, static_cast<unsigned>(i));
        rtcReleaseGeometry(g);
        triangles += object.mesh.triangles.size();
        continue;
      }
      if (static_cast<int>(object.kind) == kind) {
        triangles += object.mesh.triangles.size();
        continue;
      }
      attach_mesh(device, scene, object.mesh, static_cast<unsigned>(i), RTC_BUILD_QUALITY_HIGH);
    }
    rtcCommitScene(scene);
  }
  ~ClassScene() {
    rtcReleaseScene(scene);
    if (terrain) rtcReleaseScene(terrain);
    rtcReleaseDevice(device);
  }
};

// share of the scan's rays that hit objects of one kind (in the whole scene)
double hit_share(RTCScene scene, const scenes::Scene& s, const Rays& r, int kind) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  size_t hits = 0, of_kind = 0;
  for (size_t j = 0; j < r.origin[0].size(); ++j) {
    RTCRayHit h{};
    h.ray.org_x = r.origin[0][j], h.ray.org_y = r.origin[1][j], h.ray.org_z = r.origin[2][j];
    h.ray.dir_x = r.direction[0][j], h.ray.dir_y = r.direction[1][j], h.ray.dir_z = r.direction[2][j];
    h.ray.tfar = r.t_far;
    h.ray.mask = 0xffffffffu;
    h.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &context, &h);
    if (h.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
    ++hits;
    of_kind += static_cast<int>(s.objects[h.hit.geomID].kind) == kind;
  }
  return static_cast<double>(of_kind) / static_cast<double>(std::max<size_t>(hits, 1));
}

// ---- (1) full path vs raw Embree, OS1-128 1024x20, one thread ----

void BM_FullVsRaw(benchmark::State& state) {
  const scenes::Scene& s = scene(static_cast<int>(state.range(0)));
  const RayCaster caster(s, isa_name(static_cast<int>(state.range(1))));
  LidarConfig config = config_of("os1-128", 1024, 20);
  config.noise = config.dropouts = state.range(2) == 0;
  const SensorIntrinsics in = make_intrinsics(config);
  const LidarSimulator sim(caster, in, config, 1);
  const PoseAt pose = route_pose(s);
  const Rays rays = scan_rays(s, in);
  Scan scan;
  double raw = 0, full = 0, sink = 0;
  int index = 0;
  // raw first in even iterations, the full path first in odd ones: whichever runs second finds the BVH in cache
  // where the first left it (the full path's 7 MB of output evicts much of it), so each gets both cases equally
  const auto time_raw = [&] {
    const double t0 = thread_cpu_s();
    sink += trace(caster.scene(), rays, kCols8Chunks);  // the simulator's packets, in its order
    raw += thread_cpu_s() - t0;
  };
  const auto time_full = [&] {
    const double t0 = thread_cpu_s();
    sim.simulate(index++, 0, pose, 1, scan);  // the same rays every time
    full += thread_cpu_s() - t0;
    benchmark::DoNotOptimize(scan.points.data());
  };
  for (auto _ : state) {
    if (index % 2 == 0) {
      time_raw();
      time_full();
    } else {
      time_full();
      time_raw();
    }
  }
  benchmark::DoNotOptimize(sink);
  const double n = static_cast<double>(state.iterations()), period = to_sec(in.scan_period_ns());
  state.counters["raw_ms"] = 1e3 * raw / n;
  state.counters["full_ms"] = 1e3 * full / n;
  state.counters["full_vs_raw"] = raw / full;
  state.counters["x_rt_raw"] = period * n / raw;
  state.counters["x_rt_full"] = period * n / full;
  state.SetLabel(std::string(kSceneNames[state.range(0)]) + " " + caster.device_config() +
                 (config.noise ? "" : " noise/dropouts off"));
}

// ---- (2) packet shapes, raw Embree, against one beam over 8 columns ----

void BM_PacketShape(benchmark::State& state) {
  const scenes::Scene& s = scene(static_cast<int>(state.range(0)));
  const auto shape = static_cast<Shape>(state.range(1));
  const RayCaster caster(s, isa_name(static_cast<int>(state.range(2))));
  const SensorIntrinsics in = make_intrinsics(config_of("os1-128", 1024, 20));
  const Rays rays = scan_rays(s, in);
  const Timed t = time_alternately(state, [&] { return trace(caster.scene(), rays, kCols8); },
                                   [&] { return trace(caster.scene(), rays, shape); });
  const double n = static_cast<double>(state.iterations());
  state.counters["ms"] = 1e3 * t.variant_s / n;
  state.counters["cols8_ms"] = 1e3 * t.reference_s / n;
  state.counters["speed_vs_cols8"] = t.reference_s / t.variant_s;
  state.counters["x_rt"] = to_sec(in.scan_period_ns()) * n / t.variant_s;
  state.counters["same_hits"] = std::abs(t.variant_sum - t.reference_sum) <= 1e-6 * std::abs(t.reference_sum);
  state.SetLabel(std::string(kSceneNames[state.range(0)]) + " " + kShapeNames[shape] + " " + caster.device_config());
}

// ---- (3) scene builds, raw Embree (one beam over 8 columns), against the default build ----

void BM_BuildVariant(benchmark::State& state) {
  const scenes::Scene& s = scene(static_cast<int>(state.range(0)));
  const auto build = static_cast<Build>(state.range(1));
  const BuiltScene reference(s, kDefault), variant(s, build);
  const SensorIntrinsics in = make_intrinsics(config_of("os1-128", 1024, 20));
  const Rays rays = scan_rays(s, in);
  const Timed t = time_alternately(state, [&] { return trace(reference.scene, rays, kCols8); },
                                   [&] { return trace(variant.scene, rays, kCols8); });
  const double n = static_cast<double>(state.iterations());
  state.counters["ms"] = 1e3 * t.variant_s / n;
  state.counters["default_ms"] = 1e3 * t.reference_s / n;
  state.counters["speed_vs_default"] = t.reference_s / t.variant_s;
  state.counters["x_rt"] = to_sec(in.scan_period_ns()) * n / t.variant_s;
  state.counters["hit_sum_rel_diff"] = std::abs(t.variant_sum - t.reference_sum) / std::abs(t.reference_sum);
  state.counters["instances"] = variant.instances;
  state.SetLabel(std::string(kSceneNames[state.range(0)]) + " " + kBuildNames[build]);
}

// ---- (3b) geometry classes, raw Embree (one beam over 8 columns), against the whole scene ----

void BM_GeometryClass(benchmark::State& state) {
  const scenes::Scene& s = scene(static_cast<int>(state.range(0)));
  const int kind = static_cast<int>(state.range(1));
  const BuiltScene whole(s, kDefault);
  const ClassScene variant(s, kind);
  const SensorIntrinsics in = make_intrinsics(config_of("os1-128", 1024, 20));
  const Rays rays = scan_rays(s, in);
  const Timed t = time_alternately(state, [&] { return trace(whole.scene, rays, kCols8); },
                                   [&] { return trace(variant.scene, rays, kCols8); });
  const double n = static_cast<double>(state.iterations());
  state.counters["ms"] = 1e3 * t.variant_s / n;
  state.counters["whole_ms"] = 1e3 * t.reference_s / n;
  state.counters["ms_saved"] = 1e3 * (t.reference_s - t.variant_s) / n;
  state.counters["speed_vs_whole"] = t.reference_s / t.variant_s;
  state.counters["triangles"] = static_cast<double>(variant.triangles);
  state.counters["tri_share"] = static_cast<double>(variant.triangles) / static_cast<double>(s.triangle_count());
  state.counters["hit_share"] = hit_share(whole.scene, s, rays, kind < 0 ? 0 : kind);
  state.counters["hit_sum_rel_diff"] = std::abs(t.variant_sum - t.reference_sum) / std::abs(t.reference_sum);
  state.SetLabel(std::string(kSceneNames[state.range(0)]) + " " +
                 (kind < 0 ? std::string("terrain in its own instanced BVH (all kept)")
                           : std::string("without ") + scenes::to_string(static_cast<scenes::SurfaceKind>(kind))));
}

// ---- (4) two threads against one ----

void BM_Threads(benchmark::State& state) {
  const scenes::Scene& s = scene(static_cast<int>(state.range(0)));
  const RayCaster caster(s);
  const LidarConfig config = config_of("os1-128", 1024, 20);
  const SensorIntrinsics in = make_intrinsics(config);
  const LidarSimulator sim(caster, in, config, 1);
  const PoseAt pose = route_pose(s);
  const Rays rays = scan_rays(s, in);
  Scan scan;
  double wall1 = 0, wall2 = 0, cpu1 = 0, cpu2 = 0, half[2] = {0, 0}, sink = 0;
  int index = 0;
  for (auto _ : state) {
    double c = process_cpu_s();
    double t = wall_s();
    sim.simulate(index, 0, pose, 1, scan);
    wall1 += wall_s() - t;
    cpu1 += process_cpu_s() - c;
    c = process_cpu_s();
    t = wall_s();
    sim.simulate(index++, 0, pose, 2, scan);
    wall2 += wall_s() - t;
    cpu2 += process_cpu_s() - c;
    for (int h = 0; h < 2; ++h) {
      const double t0 = thread_cpu_s();
      sink += trace(caster.scene(), rays, kCols8, h * in.columns / 2, (h + 1) * in.columns / 2);
      half[h] += thread_cpu_s() - t0;
    }
  }
  benchmark::DoNotOptimize(sink);
  state.counters["speedup"] = wall1 / wall2;
  state.counters["cores_used"] = cpu2 / wall2;
  state.counters["cores_used_1T"] = cpu1 / wall1;
  state.counters["cpu_2T_vs_1T"] = cpu2 / cpu1;
  state.counters["halves_imbalance"] = std::max(half[0], half[1]) / (0.5 * (half[0] + half[1]));
  state.SetLabel(std::string(kSceneNames[state.range(0)]) + " os1-128 1024x20");
}

// ---- (5) simulated seconds per wall second ----

void BM_RealTime(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const bool os1 = state.range(1) == 1;
  const int threads = static_cast<int>(state.range(2));
  const scenes::Scene& s = scene(which);
  const RayCaster caster(s);
  const LidarConfig config = os1 ? config_of("os1-128", 1024, 20) : config_of("os0-32", 1024, 10);
  const SensorIntrinsics in = make_intrinsics(config);
  const LidarSimulator sim(caster, in, config, 1);
  const PoseAt pose = route_pose(s);
  Scan scan;
  int index = 0;
  std::size_t valid = 0;
  for (auto _ : state) {
    sim.simulate(index, index * in.scan_period_ns(), pose, threads, scan);
    valid += scan.valid_count();
    ++index;
  }
  state.SetItemsProcessed(state.iterations() * in.rows() * in.columns);
  state.counters["x_realtime"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * to_sec(in.scan_period_ns()),
                         benchmark::Counter::kIsRate);
  state.counters["returns"] = static_cast<double>(valid) / static_cast<double>(state.iterations());
  state.SetLabel(std::string(kSceneNames[which]) + (os1 ? " os1-128 1024x20" : " os0-32 1024x10") + " " +
                 std::to_string(threads) + "T, " + std::to_string(s.triangle_count()) + " tris");
}

// ---- (6) porous crowns against solid ones, full path, one thread ----

const scenes::Scene& porous_scene(int which) {
  static std::map<int, std::unique_ptr<scenes::Scene>> cache;
  auto& slot = cache[which];
  if (!slot) {
    scenes::SceneConfig config;
    config.type = kSceneNames[which];
    config.forest.crowns = scenes::CrownConfig{};
    config.forest.crowns->model = "porous";
    config.campus.crowns = config.forest.crowns;
    slot = std::make_unique<scenes::Scene>(scenes::make_scene(config, 1));
  }
  return *slot;
}

// Two simulators of one scene and sensor timed side by side: full scans from the route's pose, the two alternating
// which goes first (the second finds the BVH's shared parts in cache); thread CPU time. Counters: NAME_ms for each,
// B_vs_A (b's time over a's) and NAME_returns (returns per scan).
void time_side_by_side(benchmark::State& state, const PoseAt& pose, const LidarSimulator& a, const char* a_name,
                       const LidarSimulator& b, const char* b_name) {
  Scan scan;
  double seconds[2] = {0, 0};
  std::size_t returns[2] = {0, 0};
  int index = 0;
  const auto run = [&](const LidarSimulator& sim, int k) {
    const double t0 = thread_cpu_s();
    sim.simulate(index, 0, pose, 1, scan);
    seconds[k] += thread_cpu_s() - t0;
    returns[k] += scan.valid_count();
  };
  for (auto _ : state) {
    if (index % 2 == 0) {
      run(a, 0);
      run(b, 1);
    } else {
      run(b, 1);
      run(a, 0);
    }
    ++index;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters[std::string(a_name) + "_ms"] = 1e3 * seconds[0] / n;
  state.counters[std::string(b_name) + "_ms"] = 1e3 * seconds[1] / n;
  state.counters[std::string(b_name) + "_vs_" + a_name] = seconds[1] / seconds[0];
  state.counters[std::string(a_name) + "_returns"] = static_cast<double>(returns[0]) / n;
  state.counters[std::string(b_name) + "_returns"] = static_cast<double>(returns[1]) / n;
}

void BM_PorousCrowns(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const scenes::Scene& solid_scene = scene(which);
  const RayCaster solid_caster(solid_scene), porous_caster(porous_scene(which));
  const LidarConfig config = config_of("os1-128", 1024, 20);
  const SensorIntrinsics in = make_intrinsics(config);
  const LidarSimulator solid(solid_caster, in, config, 1), porous(porous_caster, in, config, 1);
  time_side_by_side(state, route_pose(solid_scene), solid, "solid", porous, "porous");
  state.SetLabel(std::string(kSceneNames[which]) + ", " + std::to_string(porous_caster.porous_crown_count()) +
                 " porous crowns");
}

void BM_RangeModel(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const scenes::Scene& s = scene(which);
  const RayCaster caster(s);
  const LidarConfig simple_config = config_of("os1-128", 1024, 20);
  LidarConfig datasheet_config = simple_config;
  datasheet_config.range_model = RangeModelConfig{.model = "datasheet"};
  const LidarSimulator simple(caster, make_intrinsics(simple_config), simple_config, 1);
  const LidarSimulator datasheet(caster, make_intrinsics(datasheet_config), datasheet_config, 1);
  time_side_by_side(state, route_pose(s), simple, "simple", datasheet, "datasheet");
  state.SetLabel(kSceneNames[which]);
}

// the beam footprint (lidar.footprint: 7 or 19 sub-rays per pixel, dual returns) against one centre ray per pixel;
// its returns counter counts first returns
void BM_Footprint(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const scenes::Scene& s = scene(which);
  const RayCaster caster(s);
  const LidarConfig plain_config = config_of("os1-128", 1024, 20);
  LidarConfig footprint_config = plain_config;
  footprint_config.footprint = FootprintConfig{.sub_rays = static_cast<int>(state.range(1))};
  const LidarSimulator plain(caster, make_intrinsics(plain_config), plain_config, 1);
  const LidarSimulator footprint(caster, make_intrinsics(footprint_config), footprint_config, 1);
  time_side_by_side(state, route_pose(s), plain, "centre_ray", footprint, "footprint");
  state.SetLabel(std::string(kSceneNames[which]) + ", " + std::to_string(state.range(1)) + " sub-rays, dual returns");
}

}  // namespace

BENCHMARK(BM_FullVsRaw)
    ->ArgsProduct({{0, 1, 2}, {1}, {0}})
    ->Args({0, 1, 1})
    ->Args({1, 1, 1})
    ->Args({0, 0, 0})
    ->Args({0, 2, 0})
    ->ArgNames({"scene", "isa", "noiseless"})
    ->MinWarmUpTime(0.2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PacketShape)
    ->ArgsProduct({{0, 1, 2}, {kSingle, kBeams8, kCols16, kBeams16, kCols4, kStreamRow, kCols8Chunks}, {1}})
    ->Args({0, kCols8, 2})
    ->Args({0, kCols16, 2})
    ->ArgNames({"scene", "shape", "isa"})
    ->MinWarmUpTime(0.1)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BuildVariant)
    ->ArgsProduct({{0, 2}, {kMedium, kLow, kCompact, kRobust, kTriangle4v, kInstanced}})
    ->ArgNames({"scene", "build"})
    ->MinWarmUpTime(0.1)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_GeometryClass)
    ->ArgsProduct({{0}, {-1, 0, 1, 2, 3, 4}})   // forest: terrain, trunk, canopy, shrub, rock
    ->ArgsProduct({{2}, {-1, 0, 10, 11, 12, 13, 14, 15}})  // campus: terrain, building ... pavement
    ->ArgNames({"scene", "kind"})
    ->MinWarmUpTime(0.1)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Threads)->DenseRange(0, 2)->ArgName("scene")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RealTime)
    ->ArgsProduct({{0, 1, 2}, {1, 0}, {1, 2}})
    ->ArgNames({"scene", "os1", "threads"})
    ->MinWarmUpTime(0.2)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PorousCrowns)->Arg(0)->Arg(2)->ArgName("scene")->MinWarmUpTime(0.2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Footprint)
    ->ArgsProduct({{0, 2}, {7, 19}})
    ->ArgNames({"scene", "sub_rays"})
    ->MinWarmUpTime(0.2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RangeModel)->Arg(0)->Arg(2)->ArgName("scene")->MinWarmUpTime(0.2)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
