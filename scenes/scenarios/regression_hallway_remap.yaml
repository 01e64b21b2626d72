# Regression: the featureless corridor of regression_hallway_featureless.yaml with GICP's solution remapping
# (odometry.gicp.remap_threshold 7, DLIO's front end; dlio_remap_planar also leaves non-planar neighbourhoods out
# of the plane fits while remapping holds a direction, preprocess.max_plane_ratio): the estimates must not freeze; the along-axis drift
# (metrics.json corridor) is checked with the rest against reports/baselines/regression_hallway_remap.json (ctest
# label "regression").
name: regression_hallway_remap
seed: 1
duration: 15
scene:
  type: hallway
  hallway: {length: 100, width: 3.0, height: 3.0, feature_density: 0.0, t_junction: false, closed_end: false,
            wall_reflectivity: 60}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
strategies:
  - {name: dlio_remap, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio, gicp: {remap_threshold: 7}}}
  - {name: alg1_alg2_remap, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular, gicp: {remap_threshold: 7}}}
  - {name: dlio_remap_planar, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio, gicp: {remap_threshold: 7}, preprocess: {max_plane_ratio: 0.1, plane_filter_while_remapped: true}}}
