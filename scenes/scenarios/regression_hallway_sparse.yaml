# Regression: a corridor with sparse features (doors, pillars, openings at density 0.05) with OS1-128 (512x10);
# checked against reports/baselines/regression_hallway_sparse.json (ctest label "regression").
name: regression_hallway_sparse
seed: 1
duration: 15
scene:
  type: hallway
  hallway: {length: 60, width: 3.0, height: 3.0, feature_density: 0.05, t_junction: true, closed_end: true}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os1-128, columns: 512, rate_hz: 10}
strategies:
  - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {keyframe_policy: descriptor, submap_policy: submodular}}
