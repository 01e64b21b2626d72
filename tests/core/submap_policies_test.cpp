// tests for core/src/submap_policies.cpp: the DLIO submap baseline (against a line-by-line transcription of DLIO's
// source, on generated keyframe layouts and drives), its layout-aware variant, and the Alg. 2 policy
#include "kf/core/submap_policies.hpp"

#include <gtest/gtest.h>
#include <nanoflann.hpp>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/surface/concave_hull.h>
#include <pcl/surface/convex_hull.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <numeric>
#include <queue>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace kf {
namespace {

constexpr double kPi = 3.14159265358979323846;

Iso3d make_pose(const Vec3d& t, double yaw_deg = 0.0) {
  Iso3d T = Iso3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_deg * kPi / 180.0, Vec3d::UnitZ()).toRotationMatrix();
  T.translation() = t;
  return T;
}

std::vector<KeyframeInfo> infos_at(const std::vector<Vec3d>& positions) {
  std::vector<KeyframeInfo> infos;
  for (std::size_t i = 0; i < positions.size(); ++i)
    infos.push_back(KeyframeInfo{static_cast<int>(i), 0, make_pose(positions[i]), {}});
  return infos;
}

std::vector<int> iota_ids(int first, int last) {
  std::vector<int> ids(static_cast<std::size_t>(last - first + 1));
  std::iota(ids.begin(), ids.end(), first);
  return ids;
}

DlioSubmapConfig layout_aware() {
  DlioSubmapConfig c;
  c.hull_mode = "layout_aware";
  return c;
}

// ------------------------------------------------------------------------------------------------------------
// submap policy

TEST(DlioSubmap, FewerThanFourKeyframesGivesAllWithoutHulls) {
  DlioSubmapPolicy policy;
  EXPECT_TRUE(policy.select(Iso3d::Identity(), {}).empty());
  const auto infos = infos_at({{0, 0, 0}, {5, 0, 0}, {0, 7, 0}});
  EXPECT_EQ(policy.select(make_pose(Vec3d(1, 1, 0)), infos), (std::vector<int>{0, 1, 2}));
  EXPECT_TRUE(policy.last_hulls().convex.empty());
  EXPECT_TRUE(policy.last_hulls().concave.empty());
}

TEST(DlioSubmap, LineGivesNearestTenOnlyAsDlioAndTheFarEndLayoutAware) {
  std::vector<Vec3d> positions;
  for (int i = 0; i < 30; ++i) positions.emplace_back(i, 0.0, 0.0);
  // dlio: qhull cannot build a 3-D hull of a line, so no hull keyframes
  DlioSubmapPolicy dlio;
  testing::internal::CaptureStderr();
  EXPECT_EQ(dlio.select(make_pose(Vec3d(-0.5, 0.0, 0.0)), infos_at(positions)), iota_ids(0, 9));
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(dlio.last_hulls().dimension, 3);
  EXPECT_TRUE(dlio.last_hulls().convex.empty());
  EXPECT_TRUE(dlio.last_hulls().concave.empty());
  // layout aware: the line's two ends are its convex hull
  DlioSubmapPolicy policy(layout_aware());
  testing::internal::CaptureStderr();
  const std::vector<int> ids = policy.select(make_pose(Vec3d(-0.5, 0.0, 0.0)), infos_at(positions));
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  std::vector<int> expected = iota_ids(0, 9);
  expected.push_back(29);
  EXPECT_EQ(ids, expected);
  EXPECT_EQ(policy.last_hulls().dimension, 1);
  EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 29}));
  EXPECT_TRUE(policy.last_hulls().concave.empty());
}

// 5 x 5 grid of 1 m spacing in the plane z = 0, id = 5 iy + ix
std::vector<Vec3d> grid5() {
  std::vector<Vec3d> positions;
  for (int iy = 0; iy < 5; ++iy)
    for (int ix = 0; ix < 5; ++ix) positions.emplace_back(ix, iy, 0.0);
  return positions;
}

TEST(DlioSubmap, GridNearestPlusHullMembers) {
  // query left of the grid near (0, 2): 3 nearest {10, 15, 5}; convex hull = the corners, 2 nearest {20, 0};
  // concave hull (alpha 1 m: every grid triangle has circumradius 0.71 m) = the 16 border points, 4 nearest
  // {10, 15, 5, 20} although the interior point 11 is nearer than 20
  DlioSubmapConfig config = layout_aware();
  config.knn = 3;
  config.convex_knn = 2;
  config.concave_knn = 4;
  config.concave_alpha_m = 1.0;
  DlioSubmapPolicy policy(config);
  testing::internal::CaptureStderr();
  const std::vector<int> ids = policy.select(make_pose(Vec3d(-1.0, 2.1, 0.0)), infos_at(grid5()));
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(ids, (std::vector<int>{0, 5, 10, 15, 20}));
  EXPECT_EQ(policy.last_hulls().dimension, 2);
  EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 4, 20, 24}));
  EXPECT_EQ(policy.last_hulls().concave,
            (std::vector<int>{0, 1, 2, 3, 4, 5, 9, 10, 14, 15, 19, 20, 21, 22, 23, 24}));
}

TEST(DlioSubmap, GridTiesAreKeptAsDlioOrGoToLowerIds) {
  // at grid point 12 the four neighbours 7, 11, 13, 17 are all 1 m away
  DlioSubmapConfig config;
  config.knn = 2;
  config.convex_knn = 0;
  config.concave_knn = 0;
  EXPECT_TRUE(config.include_ties);  // DLIO's pushSubmapIndices keeps every keyframe at the k-th distance
  config.include_ties = false;
  DlioSubmapPolicy exact(config);
  EXPECT_EQ(exact.select(make_pose(Vec3d(2, 2, 0)), infos_at(grid5())), (std::vector<int>{7, 12}));
  config.include_ties = true;
  DlioSubmapPolicy ties(config);
  EXPECT_EQ(ties.select(make_pose(Vec3d(2, 2, 0)), infos_at(grid5())), (std::vector<int>{7, 11, 12, 13, 17}));
}

TEST(DlioSubmap, TiltedGridIsStillPlanar) {
  // the grid rotated out of the horizontal and shifted far from the origin: same hulls
  const Iso3d T = Eigen::Translation3d(1000.0, -2000.0, 50.0) * Eigen::AngleAxisd(0.4, Vec3d(1, 1, 0).normalized());
  std::vector<Vec3d> positions;
  for (const Vec3d& p : grid5()) positions.push_back(T * p);
  const KeyframeHulls hulls = keyframe_hulls(positions, layout_aware());
  EXPECT_EQ(hulls.dimension, 2);
  EXPECT_EQ(hulls.convex, (std::vector<int>{0, 4, 20, 24}));
  EXPECT_EQ(hulls.concave.size(), 16u);
}

TEST(DlioSubmap, LShape) {
  // leg A: ids 0..19 at (i, 0); leg B: ids 20..39 at (19, j), j = 1..20. Convex hull: the three corners. With
  // alpha 1 m only the corner triangle (18,0)-(19,0)-(19,1) (circumradius 0.71 m) is in the alpha shape; every
  // other Delaunay triangle has circumradius >= 1.58 m
  std::vector<Vec3d> positions;
  for (int i = 0; i < 20; ++i) positions.emplace_back(i, 0.0, 0.0);
  for (int j = 1; j <= 20; ++j) positions.emplace_back(19.0, j, 0.0);
  DlioSubmapConfig config = layout_aware();
  config.knn = 3;
  config.convex_knn = 2;
  config.concave_knn = 2;
  DlioSubmapPolicy policy(config);
  testing::internal::CaptureStderr();
  const std::vector<int> ids = policy.select(make_pose(Vec3d(0, 0, 0)), infos_at(positions));
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 19, 39}));
  EXPECT_EQ(policy.last_hulls().concave, (std::vector<int>{18, 19, 20}));
  // 3 nearest {0, 1, 2}; convex 2 nearest {0, 19}; concave 2 nearest {18, 19}
  EXPECT_EQ(ids, (std::vector<int>{0, 1, 2, 18, 19}));
}

TEST(DlioSubmap, RingDefaultsGiveTheTenNearest) {
  // 20 keyframes on a circle of radius 10 m: all are convex-hull vertices; alpha 1 m keeps no triangle (all
  // circumradii are 10 m), alpha 20 m keeps all, so the boundary is the whole ring
  std::vector<Vec3d> positions;
  for (int i = 0; i < 20; ++i)
    positions.emplace_back(10.0 * std::cos(i * kPi / 10.0), 10.0 * std::sin(i * kPi / 10.0), 0.0);
  DlioSubmapPolicy policy(layout_aware());
  const std::vector<int> ids = policy.select(make_pose(Vec3d(10.5, 0.2, 0.0)), infos_at(positions));
  EXPECT_EQ(ids, (std::vector<int>{0, 1, 2, 3, 4, 5, 16, 17, 18, 19}));
  EXPECT_EQ(policy.last_hulls().convex, iota_ids(0, 19));
  EXPECT_TRUE(policy.last_hulls().concave.empty());
  DlioSubmapConfig wide = layout_aware();
  wide.concave_alpha_m = 20.0;
  EXPECT_EQ(keyframe_hulls(positions, wide).concave, iota_ids(0, 19));
  // DLIO couples alpha to the keyframe threshold
  policy.set_concave_alpha(20.0);
  policy.select(make_pose(Vec3d(10.5, 0.2, 0.0)), infos_at(positions));
  EXPECT_EQ(policy.last_hulls().concave, iota_ids(0, 19));
}

TEST(DlioSubmap, ThreeDimensionalRingWithCentre) {
  // 12 keyframes on a radius-5 ring alternating between z = 0 and z = 1, and one at the centre (id 12): the
  // 3-D convex hull has the ring as vertices, not the centre
  std::vector<Vec3d> positions;
  for (int i = 0; i < 12; ++i)
    positions.emplace_back(5.0 * std::cos(i * kPi / 6.0), 5.0 * std::sin(i * kPi / 6.0), i % 2);
  positions.emplace_back(0.0, 0.0, 0.5);
  for (const std::string mode : {"dlio", "layout_aware"}) {
    DlioSubmapConfig config;
    config.hull_mode = mode;
    config.knn = 1;
    config.convex_knn = 2;
    config.concave_knn = 0;
    DlioSubmapPolicy policy(config);
    testing::internal::CaptureStderr();
    // query near the centre: nearest is the centre; the 2 nearest hull vertices are 0 and 1 (just off +x)
    const std::vector<int> ids = policy.select(make_pose(Vec3d(0.5, 0.1, 0.5)), infos_at(positions));
    EXPECT_EQ(testing::internal::GetCapturedStderr(), "") << mode;
    EXPECT_EQ(policy.last_hulls().dimension, 3) << mode;
    EXPECT_EQ(policy.last_hulls().convex, iota_ids(0, 11)) << mode;
    EXPECT_EQ(ids, (std::vector<int>{0, 1, 12})) << mode;
  }
}

TEST(DlioSubmap, DegenerateLayoutsPrintNothing) {
  // layout aware: degenerate layouts never reach qhull
  {
    DlioSubmapPolicy policy(layout_aware());
    testing::internal::CaptureStderr();
    testing::internal::CaptureStdout();
    // coincident
    const auto same = infos_at(std::vector<Vec3d>(7, Vec3d(1, 2, 3)));
    EXPECT_EQ(policy.select(Iso3d::Identity(), same), iota_ids(0, 6));
    EXPECT_EQ(policy.last_hulls().dimension, 0);
    // a line with a tiny lateral wiggle, and a grid with tiny height noise (flat by the 1e-3 ratio)
    std::vector<Vec3d> line, flat;
    for (int i = 0; i < 15; ++i) line.emplace_back(i, 1e-4 * (i % 2), 0.0);
    for (const Vec3d& p : grid5()) flat.push_back(p + Vec3d(0, 0, 1e-4 * (static_cast<int>(p.x()) % 2)));
    policy.select(Iso3d::Identity(), infos_at(line));
    EXPECT_EQ(policy.last_hulls().dimension, 1);
    policy.select(Iso3d::Identity(), infos_at(flat));
    EXPECT_EQ(policy.last_hulls().dimension, 2);
    EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 4, 20, 24}));
    // duplicated positions in a plane
    std::vector<Vec3d> doubled = grid5();
    const std::vector<Vec3d> copy = doubled;
    doubled.insert(doubled.end(), copy.begin(), copy.end());
    policy.select(Iso3d::Identity(), infos_at(doubled));
    EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 4, 20, 24}));
    EXPECT_EQ(testing::internal::GetCapturedStdout(), "");
    EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  }
  // dlio: qhull's 3-D convex hull fails on every one of these flat layouts and would print (the concave hull
  // joggles its input, qhull option QJ, and may succeed); nothing reaches the terminal, for a reused policy, a
  // fresh policy each time and the stateless keyframe_hulls
  std::vector<std::vector<Vec3d>> layouts;
  layouts.emplace_back(7, Vec3d(1, 2, 3));                                             // coincident
  layouts.emplace_back();
  for (int i = 0; i < 15; ++i) layouts.back().emplace_back(i, 0.0, 0.0);              // a line
  layouts.push_back(grid5());                                                         // a plane
  layouts.push_back(grid5());
  for (Vec3d& p : layouts.back()) p = Vec3d(1000.0 + p.x(), -2000.0 + p.y(), 50.0);   // a plane far out
  layouts.push_back(grid5());
  layouts.back().insert(layouts.back().end(), layouts[2].begin(), layouts[2].end());  // a doubled plane
  DlioSubmapPolicy reused;
  testing::internal::CaptureStderr();
  testing::internal::CaptureStdout();
  for (const std::vector<Vec3d>& positions : layouts) {
    const auto infos = infos_at(positions);
    reused.select(Iso3d::Identity(), infos);
    DlioSubmapPolicy fresh;
    fresh.select(Iso3d::Identity(), infos);
    EXPECT_TRUE(fresh.last_hulls().convex.empty());
    const KeyframeHulls h = keyframe_hulls(positions, DlioSubmapConfig{});
    EXPECT_TRUE(h.convex.empty());
  }
  EXPECT_EQ(testing::internal::GetCapturedStdout(), "");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  // the redirect is undone: stderr works again afterwards
  testing::internal::CaptureStderr();
  std::fprintf(stderr, "still here");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "still here");
}

TEST(DlioSubmap, UnknownHullModeIsAnError) {
  DlioSubmapConfig config;
  config.hull_mode = "2d";
  try {
    DlioSubmapPolicy policy(config);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("hull_mode"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'2d'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(keyframe_hulls({}, config), std::invalid_argument);
}

TEST(DlioSubmap, DeterministicAcrossCalls) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-30.0, 30.0), h(-1.0, 1.0);
  std::vector<Vec3d> positions;
  for (int i = 0; i < 200; ++i) positions.emplace_back(u(rng), u(rng), h(rng));
  for (const std::string mode : {"dlio", "layout_aware"}) {
    DlioSubmapConfig config;
    config.hull_mode = mode;
    config.concave_alpha_m = 5.0;
    const KeyframeHulls a = keyframe_hulls(positions, config);
    const KeyframeHulls b = keyframe_hulls(positions, config);
    EXPECT_EQ(a.convex, b.convex) << mode;
    EXPECT_EQ(a.concave, b.concave) << mode;
    EXPECT_FALSE(a.convex.empty()) << mode;
    EXPECT_FALSE(a.concave.empty()) << mode;
  }
}


// ------------------------------------------------------------------------------------------------------------
// DLIO, transcribed line by line from src/dlio/odom.cc of vectr-ucla/direct_lidar_inertial_odometry at 1637f88c
// (ROS 2 branch): the hull setup of OdomNode::OdomNode, OdomNode::computeConvexHull, OdomNode::computeConcaveHull,
// OdomNode::pushSubmapIndices, OdomNode::buildSubmap up to the change check, and the alpha line of
// OdomNode::setAdaptiveParams. Left out: ROS, the keyframe mutex, building the submap cloud. DLIO's PointType
// (dlio::Point: x, y, z, intensity, t) is replaced by pcl::PointXYZ: the hulls read x, y, z only. The only
// other change: keyframes hold an int where DLIO holds the keyframe's cloud.

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wsign-compare"  // DLIO compares int with size_t

class DlioTranscription {
 public:
  using PointType = pcl::PointXYZ;
  struct State {
    Eigen::Vector3f p;
  };

  DlioTranscription(double keyframe_thresh_dist, int knn, int kcv, int kcc)
      : keyframe_thresh_dist_(keyframe_thresh_dist), submap_knn_(knn), submap_kcv_(kcv), submap_kcc_(kcc) {
    this->num_processed_keyframes = 0;
    this->submap_hasChanged = true;
    this->submap_kf_idx_prev.clear();
    this->convex_hull.setDimension(3);
    this->concave_hull.setDimension(3);
    this->concave_hull.setAlpha(this->keyframe_thresh_dist_);
    this->concave_hull.setKeepInformation(true);
  }

  // a new keyframe, processed at once (buildKeyframesAndSubmap: ++num_processed_keyframes)
  void addKeyframe(const Eigen::Vector3f& p) {
    this->keyframes.push_back(std::make_pair(std::make_pair(p, Eigen::Quaternionf::Identity()), 0));
    ++this->num_processed_keyframes;
  }
  // replaces the whole list (not something DLIO does; for the hull-state tests)
  void setKeyframes(const std::vector<Eigen::Vector3f>& ps) {
    this->keyframes.clear();
    for (const auto& p : ps) this->keyframes.push_back(std::make_pair(std::make_pair(p, Eigen::Quaternionf::Identity()), 0));
    this->num_processed_keyframes = static_cast<int>(ps.size());
  }
  // setAdaptiveParams, its last lines
  void setKeyframeThreshDist(float sp) {
    this->keyframe_thresh_dist_ = sp;
    // Concave hull alpha
    this->concave_hull.setAlpha(this->keyframe_thresh_dist_);
  }

  void computeConvexHull() {
    // at least 4 keyframes for convex hull
    if (this->num_processed_keyframes < 4) {
      return;
    }

    // create a pointcloud with points at keyframes
    pcl::PointCloud<PointType>::Ptr cloud = std::make_shared<pcl::PointCloud<PointType>>();

    for (int i = 0; i < this->num_processed_keyframes; i++) {
      PointType pt;
      pt.x = this->keyframes[i].first.first[0];
      pt.y = this->keyframes[i].first.first[1];
      pt.z = this->keyframes[i].first.first[2];
      cloud->push_back(pt);
    }

    // calculate the convex hull of the point cloud
    this->convex_hull.setInputCloud(cloud);

    // get the indices of the keyframes on the convex hull
    pcl::PointCloud<PointType>::Ptr convex_points = std::make_shared<pcl::PointCloud<PointType>>();
    this->convex_hull.reconstruct(*convex_points);

    pcl::PointIndices::Ptr convex_hull_point_idx = std::make_shared<pcl::PointIndices>();
    this->convex_hull.getHullPointIndices(*convex_hull_point_idx);

    this->keyframe_convex.clear();
    for (int i=0; i<convex_hull_point_idx->indices.size(); ++i) {
      this->keyframe_convex.push_back(convex_hull_point_idx->indices[i]);
    }
  }

  void computeConcaveHull() {
    // at least 5 keyframes for concave hull
    if (this->num_processed_keyframes < 5) {
      return;
    }

    // create a pointcloud with points at keyframes
    auto cloud = std::make_shared<pcl::PointCloud<PointType>>();

    for (int i = 0; i < this->num_processed_keyframes; i++) {
      PointType pt;
      pt.x = this->keyframes[i].first.first[0];
      pt.y = this->keyframes[i].first.first[1];
      pt.z = this->keyframes[i].first.first[2];
      cloud->push_back(pt);
    }

    // calculate the concave hull of the point cloud
    this->concave_hull.setInputCloud(cloud);

    // get the indices of the keyframes on the concave hull
    pcl::PointCloud<PointType>::Ptr concave_points = std::make_shared<pcl::PointCloud<PointType>>();
    this->concave_hull.reconstruct(*concave_points);

    pcl::PointIndices::Ptr concave_hull_point_idx = std::make_shared<pcl::PointIndices>();
    this->concave_hull.getHullPointIndices(*concave_hull_point_idx);

    this->keyframe_concave.clear();
    for (int i=0; i<concave_hull_point_idx->indices.size(); ++i) {
      this->keyframe_concave.push_back(concave_hull_point_idx->indices[i]);
    }
  }

  void pushSubmapIndices(std::vector<float> dists, int k, std::vector<int> frames) {

    // make sure dists is not empty
    if (!dists.size()) { return; }

    // maintain max heap of at most k elements
    std::priority_queue<float> pq;

    for (auto d : dists) {
      if (pq.size() >= k && pq.top() > d) {
        pq.push(d);
        pq.pop();
      } else if (pq.size() < k) {
        pq.push(d);
      }
    }

    // get the kth smallest element, which should be at the top of the heap
    float kth_element = pq.top();

    // get all elements smaller or equal to the kth smallest element
    for (int i = 0; i < dists.size(); ++i) {
      if (dists[i] <= kth_element)
        this->submap_kf_idx_curr.push_back(frames[i]);
    }
  }

  void buildSubmap(State vehicle_state) {

    // clear vector of keyframe indices to use for submap
    this->submap_kf_idx_curr.clear();

    // calculate distance between current pose and poses in keyframe set
    std::vector<float> ds;
    std::vector<int> keyframe_nn;
    for (int i = 0; i < this->num_processed_keyframes; i++) {
      float d = sqrt( pow(vehicle_state.p[0] - this->keyframes[i].first.first[0], 2) +
                      pow(vehicle_state.p[1] - this->keyframes[i].first.first[1], 2) +
                      pow(vehicle_state.p[2] - this->keyframes[i].first.first[2], 2) );
      ds.push_back(d);
      keyframe_nn.push_back(i);
    }

    // get indices for top K nearest neighbor keyframe poses
    this->pushSubmapIndices(ds, this->submap_knn_, keyframe_nn);

    // get convex hull indices
    this->computeConvexHull();

    // get distances for each keyframe on convex hull
    std::vector<float> convex_ds;
    for (const auto& c : this->keyframe_convex) {
      convex_ds.push_back(ds[c]);
    }

    // get indices for top kNN for convex hull
    this->pushSubmapIndices(convex_ds, this->submap_kcv_, this->keyframe_convex);

    // get concave hull indices
    this->computeConcaveHull();

    // get distances for each keyframe on concave hull
    std::vector<float> concave_ds;
    for (const auto& c : this->keyframe_concave) {
      concave_ds.push_back(ds[c]);
    }

    // get indices for top kNN for concave hull
    this->pushSubmapIndices(concave_ds, this->submap_kcc_, this->keyframe_concave);

    // sort current and previous submap kf list of indices
    std::sort(this->submap_kf_idx_curr.begin(), this->submap_kf_idx_curr.end());
    std::sort(this->submap_kf_idx_prev.begin(), this->submap_kf_idx_prev.end());

    // remove duplicate indices
    auto last = std::unique(this->submap_kf_idx_curr.begin(), this->submap_kf_idx_curr.end());
    this->submap_kf_idx_curr.erase(last, this->submap_kf_idx_curr.end());

    // check if submap has changed from previous iteration
    if (this->submap_kf_idx_curr != this->submap_kf_idx_prev){
      this->submap_hasChanged = true;
      this->submap_kf_idx_prev = this->submap_kf_idx_curr;
    } else {
      this->submap_hasChanged = false;
    }
  }

  std::vector<std::pair<std::pair<Eigen::Vector3f, Eigen::Quaternionf>, int>> keyframes;
  int num_processed_keyframes;
  double keyframe_thresh_dist_;
  int submap_knn_, submap_kcv_, submap_kcc_;
  pcl::ConvexHull<PointType> convex_hull;
  pcl::ConcaveHull<PointType> concave_hull;
  std::vector<int> keyframe_convex;
  std::vector<int> keyframe_concave;
  std::vector<int> submap_kf_idx_curr;
  std::vector<int> submap_kf_idx_prev;
  bool submap_hasChanged;
};

#pragma GCC diagnostic pop

std::vector<int> sorted_unique(std::vector<int> v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  return v;
}

// a drive: keyframe positions in order and, after each keyframe, the query positions (latest estimates) until the
// next one; alphas[i] is the keyframe threshold (concave alpha) in force for query i
struct Drive {
  std::vector<Vec3d> keyframes;
  std::vector<std::vector<Vec3d>> queries;  // queries[k]: with keyframes 0..k present
};

// what one drive gave
struct DriveComparison {
  std::size_t queries = 0;
  std::size_t mismatches = 0;
  std::size_t qhull_printed = 0;       // transcription calls where qhull / PCL wrote to stderr
  std::size_t with_hull_keyframes = 0;  // queries where the hulls added keyframes beyond the k nearest
  std::size_t with_convex = 0;          // queries with a non-empty convex hull
  std::size_t policy_output_bytes = 0;  // what the policy printed (must stay 0)
  double mean_size = 0.0;
  std::string first_mismatch;
};

// runs the policy and the transcription side by side over a growing keyframe list; alpha varies as DLIO's
// adaptive keyframe threshold would (seeded)
DriveComparison compare_on_drive(const Drive& drive, const DlioSubmapConfig& config, std::uint32_t seed,
                                 bool vary_alpha) {
  DriveComparison out;
  DlioTranscription dlio(config.concave_alpha_m, config.knn, config.convex_knn, config.concave_knn);
  DlioSubmapPolicy policy(config);
  DlioSubmapConfig knn_only = config;
  knn_only.convex_knn = knn_only.concave_knn = 0;
  DlioSubmapPolicy nearest(knn_only);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> sp(0.5f, 5.0f);
  std::vector<KeyframeInfo> infos;
  double size_sum = 0.0;
  for (std::size_t k = 0; k < drive.keyframes.size(); ++k) {
    dlio.addKeyframe(drive.keyframes[k].cast<float>());
    infos.push_back(KeyframeInfo{static_cast<int>(k), 0, make_pose(drive.keyframes[k]), {}});
    for (const Vec3d& q : drive.queries[k]) {
      if (vary_alpha) {
        const float a = sp(rng);
        dlio.setKeyframeThreshDist(a);
        policy.set_concave_alpha(a);
      }
      testing::internal::CaptureStderr();
      dlio.buildSubmap(DlioTranscription::State{q.cast<float>()});
      if (!testing::internal::GetCapturedStderr().empty()) ++out.qhull_printed;
      testing::internal::CaptureStderr();
      testing::internal::CaptureStdout();
      const std::vector<int> ids = policy.select(make_pose(q), infos);
      out.policy_output_bytes += testing::internal::GetCapturedStdout().size();
      out.policy_output_bytes += testing::internal::GetCapturedStderr().size();
      const bool same = ids == dlio.submap_kf_idx_curr &&
                        policy.last_hulls().convex == sorted_unique(dlio.keyframe_convex) &&
                        policy.last_hulls().concave == sorted_unique(dlio.keyframe_concave);
      if (!same && out.mismatches++ == 0)
        out.first_mismatch = "query " + std::to_string(out.queries) + " with " + std::to_string(k + 1) + " keyframes";
      if (ids != nearest.select(make_pose(q), infos)) ++out.with_hull_keyframes;
      if (!policy.last_hulls().convex.empty()) ++out.with_convex;
      size_sum += static_cast<double>(ids.size());
      ++out.queries;
    }
  }
  out.mean_size = size_sum / static_cast<double>(std::max<std::size_t>(out.queries, 1));
  return out;
}

// a drive through keyframe positions with `per_gap` queries between consecutive keyframes
Drive drive_through(const std::vector<Vec3d>& keyframes, int per_gap) {
  Drive d;
  d.keyframes = keyframes;
  for (std::size_t k = 0; k < keyframes.size(); ++k) {
    d.queries.emplace_back();
    const Vec3d next = k + 1 < keyframes.size() ? keyframes[k + 1] : keyframes[k] + Vec3d(0.5, 0.25, 0.0);
    for (int j = 0; j < per_gap; ++j)
      d.queries.back().push_back(keyframes[k] + (next - keyframes[k]) * (static_cast<double>(j) / per_gap));
  }
  return d;
}

// a street drive in the plane z = height(x, y): 2 m keyframe spacing along straight blocks of `block` m with a
// seeded left or right turn at every corner (so the route revisits streets), plus `z_noise` m of seeded noise
std::vector<Vec3d> street_drive(int keyframes, double block, double z_noise, std::uint32_t seed,
                                double slope = 0.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::bernoulli_distribution left(0.5);
  std::vector<Vec3d> out;
  Vec2d p(0.0, 0.0), dir(1.0, 0.0);
  const int per_block = static_cast<int>(block / 2.0);
  for (int i = 0; i < keyframes; ++i) {
    out.emplace_back(p.x(), p.y(), slope * p.x() + z_noise * noise(rng));
    p += 2.0 * dir;
    if ((i + 1) % per_block == 0) dir = left(rng) ? Vec2d(-dir.y(), dir.x()) : Vec2d(dir.y(), -dir.x());
  }
  return out;
}

void expect_same(const DriveComparison& c, const char* what) {
  EXPECT_EQ(c.mismatches, 0u) << what << ": first at " << c.first_mismatch;
  EXPECT_EQ(c.policy_output_bytes, 0u) << what;
  EXPECT_GT(c.queries, 0u) << what;
}

TEST(DlioTranscription, RandomThreeDimensionalLayouts) {
  // keyframes scattered in a 60 x 60 x 6 m box, growing one by one, 3 queries per keyframe, alpha varying
  for (std::uint32_t seed : {1u, 2u, 3u}) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-30.0, 30.0), h(-3.0, 3.0);
    std::vector<Vec3d> positions;
    for (int i = 0; i < 60; ++i) positions.emplace_back(u(rng), u(rng), h(rng));
    const DriveComparison c = compare_on_drive(drive_through(positions, 3), DlioSubmapConfig{}, seed, true);
    expect_same(c, "random 3-D");
    EXPECT_GT(c.with_hull_keyframes, c.queries / 2);  // the hulls matter here
  }
}

TEST(DlioTranscription, FlatPlanarDrive) {
  // exactly planar streets: qhull's 3-D convex hull fails at every query, so DLIO (and the policy) have no
  // convex-hull keyframes; the concave hull (joggled input) still returns keyframes
  const Drive d = drive_through(street_drive(80, 20.0, 0.0, 4), 2);
  const DriveComparison c = compare_on_drive(d, DlioSubmapConfig{}, 4, true);
  expect_same(c, "flat planar");
  EXPECT_EQ(c.with_convex, 0u);
  EXPECT_GT(c.with_hull_keyframes, 0u);
  EXPECT_GT(c.qhull_printed, c.queries / 2);  // the transcription's qhull calls did fail (and print)
}

TEST(DlioTranscription, NoisyAndSlopedPlanarDrives) {
  // centimetre height noise (qhull succeeds on a thin layout) and a ramp that starts flat in x only
  for (double z_noise : {0.01, 0.1}) {
    const DriveComparison c = compare_on_drive(drive_through(street_drive(80, 20.0, z_noise, 5), 2),
                                               DlioSubmapConfig{}, 5, true);
    expect_same(c, "noisy planar");
  }
  const DriveComparison ramp = compare_on_drive(drive_through(street_drive(60, 16.0, 0.0, 6, 0.05), 2),
                                                DlioSubmapConfig{}, 6, false);
  expect_same(ramp, "ramp");
}

TEST(DlioTranscription, StraightLines) {
  // collinear keyframes (qhull fails) and a line with one keyframe off it late in the drive
  std::vector<Vec3d> line;
  for (int i = 0; i < 40; ++i) line.emplace_back(1.5 * i, 0.5 * i, 0.0);
  const DriveComparison c = compare_on_drive(drive_through(line, 2), DlioSubmapConfig{}, 7, false);
  expect_same(c, "line");
  EXPECT_EQ(c.with_convex, 0u);
  EXPECT_EQ(c.with_hull_keyframes, 0u);
  line.emplace_back(10.0, 8.0, 3.0);
  for (int i = 40; i < 50; ++i) line.emplace_back(1.5 * i, 0.5 * i, 0.0);
  expect_same(compare_on_drive(drive_through(line, 2), DlioSubmapConfig{}, 7, false), "line then off");
}

TEST(DlioTranscription, GridsWithTies) {
  // a 6 x 6 planar grid and a 4 x 4 x 3 lattice with 1 m spacing, queried at lattice points and midpoints so
  // many keyframes tie at the k-th distance; small k so ties decide
  DlioSubmapConfig config;
  config.knn = 3;
  config.convex_knn = 2;
  config.concave_knn = 3;
  std::vector<Vec3d> plane, lattice;
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 6; ++x) plane.emplace_back(x, y, 0.0);
  for (int z = 0; z < 3; ++z)
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 4; ++x) lattice.emplace_back(x, y, z);
  for (const auto* layout : {&plane, &lattice}) {
    Drive d = drive_through(*layout, 2);
    // lattice points ahead of the drive as extra queries (exact ties)
    for (std::size_t k = 0; k < d.queries.size(); ++k) d.queries[k].push_back((*layout)[(k * 7) % layout->size()]);
    for (double alpha : {0.8, 1.0, 2.0}) {
      config.concave_alpha_m = alpha;
      expect_same(compare_on_drive(d, config, 8, false), layout == &plane ? "plane grid" : "lattice");
    }
  }
  // ties do add keyframes: at the centre of the lattice's middle layer 4 keyframes tie for the nearest
  DlioSubmapConfig one;
  one.knn = 1;
  one.convex_knn = one.concave_knn = 0;
  DlioSubmapPolicy policy(one);
  EXPECT_EQ(policy.select(make_pose(Vec3d(1.5, 1.5, 1.0)), infos_at(lattice)).size(), 4u);
}

TEST(DlioTranscription, FailedHullKeepsThePreviousVertices) {
  // not a DLIO drive (its list only grows), but it pins PCL's state: after a 3-D layout, a flat layout of the
  // same size makes qhull fail, and PCL's hull objects still hand out the previous vertices
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  std::vector<Vec3d> solid, flat;
  for (int i = 0; i < 20; ++i) solid.emplace_back(u(rng), u(rng), u(rng));
  for (int i = 0; i < 20; ++i) flat.emplace_back(u(rng), u(rng), 0.0);
  DlioSubmapConfig config;
  config.concave_alpha_m = 8.0;
  DlioTranscription dlio(config.concave_alpha_m, config.knn, config.convex_knn, config.concave_knn);
  DlioSubmapPolicy policy(config);
  std::vector<int> convex_before;
  for (const auto* layout : {&solid, &flat, &solid}) {
    std::vector<Eigen::Vector3f> ps;
    for (const Vec3d& p : *layout) ps.push_back(p.cast<float>());
    dlio.setKeyframes(ps);
    testing::internal::CaptureStderr();
    dlio.buildSubmap(DlioTranscription::State{Eigen::Vector3f(1, 2, 0)});
    testing::internal::GetCapturedStderr();
    testing::internal::CaptureStderr();
    EXPECT_EQ(policy.select(make_pose(Vec3d(1, 2, 0)), infos_at(*layout)), dlio.submap_kf_idx_curr);
    EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
    EXPECT_EQ(policy.last_hulls().convex, sorted_unique(dlio.keyframe_convex));
    EXPECT_EQ(policy.last_hulls().concave, sorted_unique(dlio.keyframe_concave));
    if (layout == &solid && convex_before.empty()) convex_before = policy.last_hulls().convex;
    if (layout == &flat) {
      EXPECT_EQ(policy.last_hulls().convex, convex_before);  // stale, as in DLIO
    }
  }
  EXPECT_FALSE(convex_before.empty());
}

TEST(DlioTranscription, EarlyReturnKeepsTheHullUntilFourAndFiveKeyframes) {
  // 3 keyframes: no hulls; 4: a convex hull, no concave one yet (5 keyframes: computed; for this layout PCL's
  // 3-D alpha shape happens to be empty, in the transcription too)
  const std::vector<Vec3d> tet = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {0, 0, 4}, {1, 1, 1}};
  DlioSubmapConfig config;
  config.knn = 1;
  config.concave_alpha_m = 10.0;
  DlioSubmapPolicy policy(config);
  std::vector<KeyframeInfo> infos;
  for (int n = 1; n <= 5; ++n) {
    infos.push_back(KeyframeInfo{n - 1, 0, make_pose(tet[static_cast<std::size_t>(n - 1)]), {}});
    policy.select(make_pose(Vec3d(0.1, 0.1, 0.1)), infos);
    EXPECT_EQ(policy.last_hulls().convex.empty(), n < 4) << n;
    if (n < 5) {
      EXPECT_TRUE(policy.last_hulls().concave.empty()) << n;
    }
  }
  EXPECT_EQ(policy.last_hulls().convex, (std::vector<int>{0, 1, 2, 3}));
}

TEST(DlioSubmap, PlanarDriveSizesDlioVersusLayoutAware) {
  // mean submap size (keyframes) over a street drive, DLIO's defaults (knn = kcv = kcc = 10), alpha 1 m; the
  // printed table is the figure for the DLIO-faithfulness report
  std::printf("%-24s %8s %8s %14s %8s\n", "drive", "queries", "dlio", "layout_aware", "change");
  for (double z_noise : {0.0, 0.01, 0.1}) {
    const Drive d = drive_through(street_drive(150, 20.0, z_noise, 11), 2);
    const DriveComparison dlio = compare_on_drive(d, DlioSubmapConfig{}, 11, false);
    expect_same(dlio, "size drive");
    // layout aware on the same drive
    DlioSubmapPolicy aware(layout_aware());
    std::vector<KeyframeInfo> infos;
    double sum = 0.0;
    std::size_t n = 0;
    for (std::size_t k = 0; k < d.keyframes.size(); ++k) {
      infos.push_back(KeyframeInfo{static_cast<int>(k), 0, make_pose(d.keyframes[k]), {}});
      for (const Vec3d& q : d.queries[k]) sum += static_cast<double>(aware.select(make_pose(q), infos).size()), ++n;
    }
    const double aware_mean = sum / static_cast<double>(n);
    const std::string name = "streets z_noise " + std::to_string(z_noise).substr(0, 4) + " m";
    std::printf("%-24s %8zu %8.2f %14.2f %+7.1f%%\n", name.c_str(), n, dlio.mean_size, aware_mean,
                100.0 * (dlio.mean_size - aware_mean) / aware_mean);
    if (z_noise == 0.0) {
      EXPECT_EQ(dlio.with_convex, 0u);  // exactly flat: DLIO's convex hull fails
      EXPECT_GT(aware_mean, dlio.mean_size);
    }
  }
}

// ---------------------------------------------------------------------------------------------------------------
// the table, every entry swept

class SubmapPolicyEntry : public ::testing::TestWithParam<std::string> {};

TEST_P(SubmapPolicyEntry, BuildsItsNameDocumentsItselfAndSelectsNothingFromAnEmptyStore) {
  const SubmapPolicyRegistry::Entry& entry = submap_policies().at(GetParam());
  EXPECT_FALSE(entry.doc.empty());
  EXPECT_FALSE(entry.options.empty());
  const std::unique_ptr<SubmapPolicy> policy = make_submap_policy(GetParam(), SubmapPolicyConfigs{});
  EXPECT_EQ(policy->name(), GetParam());
  const PointCloud scan;
  const KeyframeStore store;
  EXPECT_TRUE(policy->select(SubmapQuery{scan}, store).ids.empty());
}

INSTANTIATE_TEST_SUITE_P(Table, SubmapPolicyEntry, ::testing::ValuesIn(submap_policy_names()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

TEST(SubmapPolicyTable, UnknownNamesAreErrorsNamingTheKeyAndTheNames) {
  EXPECT_THROW(make_submap_policy("nearest_three", SubmapPolicyConfigs{}), std::invalid_argument);
  std::string what;
  try {
    make_submap_policy("nearest_three", SubmapPolicyConfigs{}, "odometry.submap_policy");
  } catch (const std::invalid_argument& e) {
    what = e.what();
  }
  EXPECT_EQ(what, "odometry.submap_policy: 'nearest_three' is not one of \"dlio\", \"submodular\", \"submodular_steady\", \"moving_cube\"");
}

}  // namespace
}  // namespace kf
