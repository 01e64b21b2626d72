// The moving-cube map (local_map.hpp) against brute force: its voxel rule against the set each voxel's nearest
// point to the centre would give, its cube and box deletes against a transcription of FAST-LIO2's
// lasermap_fov_segment, its nearest() against a linear scan, and GICP against it for a known transform.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>
#include <vector>

#include "kf/core/gicp.hpp"
#include "kf/core/local_map.hpp"
#include "kf/core/random.hpp"
#include "synthetic_clouds.hpp"

namespace kf {
namespace {

PointCloud cloud_of(const std::vector<Vec3d>& points) {
  PointCloud c;
  c.points = points;
  c.covariances.assign(points.size(), Mat3d::Identity());
  return c;
}

std::vector<Vec3d> sorted(std::vector<Vec3d> v) {
  std::sort(v.begin(), v.end(), [](const Vec3d& a, const Vec3d& b) {
    return std::tie(a.x(), a.y(), a.z()) < std::tie(b.x(), b.y(), b.z());
  });
  return v;
}

std::vector<Vec3d> random_points(CounterRng& rng, int n, const Vec3d& centre, double half) {
  std::vector<Vec3d> out;
  for (int i = 0; i < n; ++i)
    out.push_back(centre + half * Vec3d(2 * rng.uniform() - 1, 2 * rng.uniform() - 1, 2 * rng.uniform() - 1));
  return out;
}

// ikd-tree's Add_Points with downsample (ikd_Tree.cpp l. 414-450), by brute force: per voxel the point nearest
// its centre over everything inserted, the earlier one on a tie
std::vector<Vec3d> voxel_rule(const std::vector<Vec3d>& inserted, double voxel) {
  std::map<std::tuple<int, int, int>, Vec3d> best;
  for (const Vec3d& p : inserted) {
    const Eigen::Vector3i v = (p / voxel).array().floor().cast<int>();
    const Vec3d c = (v.cast<double>().array() + 0.5) * voxel;
    const auto key = std::make_tuple(v.x(), v.y(), v.z());
    auto it = best.find(key);
    if (it == best.end() || (p - c).squaredNorm() < (it->second - c).squaredNorm()) best[key] = p;
  }
  std::vector<Vec3d> out;
  for (const auto& [key, p] : best) out.push_back(p);
  return out;
}

TEST(MovingCubeMap, KeepsPerVoxelThePointNearestItsCentre) {
  MovingCubeMapConfig config;
  config.voxel_m = 0.5;
  MovingCubeMap map(config);
  map.follow(Vec3d::Zero());
  CounterRng rng(7, stream_id("local_map_test/voxels"));
  std::vector<Vec3d> all;
  // several scans over the same 4 m box: most voxels are hit many times, within one call and across calls
  for (int scan = 0; scan < 6; ++scan) {
    const std::vector<Vec3d> batch = random_points(rng, 3000, Vec3d(0.3, -0.2, 0.1), 2.0);
    map.insert(cloud_of(batch));
    all.insert(all.end(), batch.begin(), batch.end());
    EXPECT_EQ(sorted(map.points()), sorted(voxel_rule(all, config.voxel_m))) << "after scan " << scan;
  }
  EXPECT_EQ(map.size(), voxel_rule(all, config.voxel_m).size());
  EXPECT_GT(map.bytes(), map.size() * (sizeof(Vec3d) + sizeof(Mat3d)));
}

TEST(MovingCubeMap, NearestIsTheLinearScansAnswer) {
  MovingCubeMap map;
  map.follow(Vec3d::Zero());
  CounterRng rng(3, stream_id("local_map_test/nearest"));
  for (int scan = 0; scan < 4; ++scan) map.insert(cloud_of(random_points(rng, 2000, Vec3d(scan, 0, 0), 5.0)));
  const std::vector<Vec3d> live = map.points();
  for (int q = 0; q < 500; ++q) {
    const Vec3d query =
        Vec3d(1.5, 0, 0) + 7.0 * Vec3d(2 * rng.uniform() - 1, 2 * rng.uniform() - 1, 2 * rng.uniform() - 1);
    double best = 1.0;  // radius 1 m
    for (const Vec3d& p : live) best = std::min(best, (p - query).squaredNorm());
    std::uint32_t j = 0;
    double d2 = 0.0;
    const bool found = map.nearest(query, 1.0, &j, &d2);
    ASSERT_EQ(found, best < 1.0) << q;
    if (found) {
      EXPECT_DOUBLE_EQ(d2, best);
      EXPECT_DOUBLE_EQ((map.point(j) - query).squaredNorm(), best);
    }
  }
}

// FAST-LIO2's lasermap_fov_segment (src/laserMapping.cpp l. 231-277), transcribed: the cube's corners and the
// boxes it deletes (cub_needrm)
struct FastLioCube {
  double cube_len, det_range, mov_threshold;
  Vec3d vmin = Vec3d::Zero(), vmax = Vec3d::Zero();
  bool initialized = false;
  std::vector<Eigen::AlignedBox3d> segment(const Vec3d& pos) {
    std::vector<Eigen::AlignedBox3d> needrm;
    if (!initialized) {
      vmin = pos - Vec3d::Constant(cube_len / 2.0);
      vmax = pos + Vec3d::Constant(cube_len / 2.0);
      initialized = true;
      return needrm;
    }
    double dist[3][2];
    bool need_move = false;
    for (int i = 0; i < 3; i++) {
      dist[i][0] = std::fabs(pos(i) - vmin(i));
      dist[i][1] = std::fabs(pos(i) - vmax(i));
      if (dist[i][0] <= mov_threshold * det_range || dist[i][1] <= mov_threshold * det_range) need_move = true;
    }
    if (!need_move) return needrm;
    Vec3d new_min = vmin, new_max = vmax;
    const double mov_dist =
        std::max((cube_len - 2.0 * mov_threshold * det_range) * 0.5 * 0.9, det_range * (mov_threshold - 1));
    for (int i = 0; i < 3; i++) {
      Vec3d tmin = vmin, tmax = vmax;
      if (dist[i][0] <= mov_threshold * det_range) {
        new_max(i) -= mov_dist;
        new_min(i) -= mov_dist;
        tmin(i) = vmax(i) - mov_dist;
        needrm.emplace_back(tmin, tmax);
      } else if (dist[i][1] <= mov_threshold * det_range) {
        new_max(i) += mov_dist;
        new_min(i) += mov_dist;
        tmax(i) = vmin(i) + mov_dist;
        needrm.emplace_back(tmin, tmax);
      }
    }
    vmin = new_min;
    vmax = new_max;
    return needrm;
  }
};

// a drive along a winding path: after every scan the map holds exactly what FAST-LIO2's rules leave (its box
// deletes applied to a brute-force point list, then the voxel rule over what survived and what came after)
TEST(MovingCubeMap, CubeAndBoxDeletesAreFastLio2sOverADrive) {
  MovingCubeMapConfig config;
  config.voxel_m = 1.0;
  config.cube_side_m = 60.0;
  config.detection_range_m = 10.0;
  config.move_threshold = 1.5;
  MovingCubeMap map(config);
  FastLioCube reference{config.cube_side_m, config.detection_range_m, config.move_threshold};
  CounterRng rng(11, stream_id("local_map_test/drive"));
  std::vector<Vec3d> kept;  // the brute-force map: every point inserted and not box-deleted, then voxel_rule
  int moves = 0;
  for (int k = 0; k < 120; ++k) {
    const Vec3d sensor(2.0 * k, 15.0 * std::sin(0.05 * k), 0.2 * k);
    const std::vector<Eigen::AlignedBox3d> needrm = reference.segment(sensor);
    const bool moved = map.follow(sensor);
    EXPECT_EQ(moved, !needrm.empty()) << k;
    moves += moved;
    EXPECT_TRUE(map.cube().min().isApprox(reference.vmin, 1e-12)) << k;
    EXPECT_TRUE(map.cube().max().isApprox(reference.vmax, 1e-12)) << k;
    // the reference deletes the voxels' survivors inside its boxes (the voxel rule first: a deleted point frees
    // its voxel for later ones)
    kept = voxel_rule(kept, config.voxel_m);
    std::erase_if(kept, [&](const Vec3d& p) {
      return std::any_of(needrm.begin(), needrm.end(), [&](const Eigen::AlignedBox3d& b) { return b.contains(p); });
    });
    // a scan within detection range (inside the cube, as every return of a real scan is)
    const std::vector<Vec3d> scan = random_points(rng, 400, sensor, config.detection_range_m / std::sqrt(3.0));
    map.insert(cloud_of(scan));
    kept.insert(kept.end(), scan.begin(), scan.end());
    ASSERT_EQ(sorted(map.points()), sorted(voxel_rule(kept, config.voxel_m))) << "scan " << k;
  }
  EXPECT_GE(moves, 5);
  EXPECT_EQ(map.moves(), static_cast<std::size_t>(moves));
}

TEST(MovingCubeMap, DefaultsAreFastLio2sOusterFilesAndBadValuesNameTheField) {
  const MovingCubeMapConfig c;
  EXPECT_EQ(c.voxel_m, 0.5);              // launch/mapping_ouster64.launch filter_size_map
  EXPECT_EQ(c.cube_side_m, 1000.0);       // launch/mapping_ouster64.launch cube_side_length
  EXPECT_EQ(c.detection_range_m, 150.0);  // config/ouster64.yaml mapping/det_range
  EXPECT_EQ(c.move_threshold, 1.5);       // src/laserMapping.cpp MOV_THRESHOLD
  MovingCubeMapConfig bad;
  bad.voxel_m = 0.0;
  try {
    MovingCubeMap map(bad);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("moving_cube_map.voxel"), std::string::npos) << e.what();
  }
}

// many deletes compact the buffers (index rebuilt from the live points): the answers stay those of brute force
TEST(MovingCubeMap, CompactionKeepsTheAnswers) {
  MovingCubeMapConfig config;
  config.voxel_m = 0.2;
  config.cube_side_m = 20.0;
  config.detection_range_m = 2.0;
  MovingCubeMap map(config);
  CounterRng rng(5, stream_id("local_map_test/compaction"));
  for (int k = 0; k < 60; ++k) {
    const Vec3d sensor(0.5 * k, 0, 0);
    map.follow(sensor);
    map.insert(cloud_of(random_points(rng, 3000, sensor, 1.0)));
  }
  EXPECT_GT(map.moves(), 3u);
  const std::vector<Vec3d> live = map.points();
  for (const Vec3d& p : live) EXPECT_TRUE(map.cube().contains(p));
  for (int q = 0; q < 200; ++q) {
    const Vec3d query = live[static_cast<std::size_t>(q) * live.size() / 200] + Vec3d(0.03, -0.02, 0.01);
    double best = 0.25;
    for (const Vec3d& p : live) best = std::min(best, (p - query).squaredNorm());
    std::uint32_t j = 0;
    double d2 = 0;
    ASSERT_TRUE(map.nearest(query, 0.25, &j, &d2));
    EXPECT_DOUBLE_EQ(d2, best);
  }
  // bytes follow the live map, not everything ever inserted (60 x 3000 points)
  EXPECT_LT(map.bytes(), 3 * live.size() * (sizeof(Vec3d) + sizeof(Mat3d) + 64));
}

// GICP against the map recovers a known transform, and matches GICP against the same points merged into a
// static kd-tree (same points, covariances and correspondences)
TEST(MovingCubeMap, GicpAgainstTheMapRecoversAKnownTransform) {
  PreprocessConfig prep;
  prep.voxel_size_m = 0.2;
  prep.min_range_m = 0.0;
  const PreparedCloud room = prepare_cloud(test::room_points(1, 0.15), prep);
  MovingCubeMapConfig config;
  config.voxel_m = 0.01;  // far finer than the room's own 0.2 m voxels: every point keeps its voxel
  MovingCubeMap map(config);
  map.follow(Vec3d::Zero());
  // nearly every point keeps its own voxel (a few of the room's centroids lie closer than 1 cm)
  EXPECT_GT(map.insert(room.cloud), room.cloud.size() - 10);
  const Iso3d T_world_sensor = test::make_pose(1.0, -0.5, 4.0, Vec3d(0.3, -0.2, 0.05));
  const PointCloud scan = transform_cloud(room.cloud, T_world_sensor.inverse());
  GicpConfig gicp;
  gicp.max_correspondence_distance_m = 1.0;
  const GicpResult r = align_gicp(scan, map, Iso3d::Identity(), gicp);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_LT((r.T_target_source.translation() - T_world_sensor.translation()).norm(), 1e-4);
  EXPECT_LT(Eigen::AngleAxisd(r.T_target_source.linear().transpose() * T_world_sensor.linear()).angle(), 1e-4);
  // the same points in one static kd-tree: those the map kept, with their covariances
  PointCloud kept;
  for (const Vec3d& p : map.points()) {
    const auto it = std::find(room.cloud.points.begin(), room.cloud.points.end(), p);
    ASSERT_NE(it, room.cloud.points.end());
    kept.points.push_back(p);
    kept.covariances.push_back(room.cloud.covariances[static_cast<std::size_t>(it - room.cloud.points.begin())]);
  }
  const KdTree kept_tree(kept.points);
  const GicpResult merged = align_gicp(scan, kept, kept_tree, Iso3d::Identity(), gicp);
  ASSERT_TRUE(merged.ok());
  EXPECT_EQ(r.num_correspondences, merged.num_correspondences);
  EXPECT_EQ(r.iterations, merged.iterations);
  EXPECT_TRUE(r.T_target_source.isApprox(merged.T_target_source, 1e-9));
  // an empty map is an empty target
  const MovingCubeMap empty;
  EXPECT_EQ(align_gicp(scan, empty, Iso3d::Identity(), gicp).status, RegistrationStatus::kEmptyTarget);
}

}  // namespace
}  // namespace kf
