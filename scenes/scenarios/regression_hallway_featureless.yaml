# Regression: the featureless corridor with OS0-32 (1024x10): scan alignment is unconstrained along +x, so the
# degeneracy flag must fire on most scans and Alg. 1's beta rule must add keyframes; the cross-axis (y, z) error
# must stay bounded. Checked against reports/baselines/regression_hallway_featureless.json (ctest label
# "regression").
name: regression_hallway_featureless
seed: 1
duration: 15
scene:
  type: hallway
  hallway: {length: 100, width: 3.0, height: 3.0, feature_density: 0.0, t_junction: false, closed_end: false,
            wall_reflectivity: 60}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
strategies:
  - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {keyframe_policy: descriptor, submap_policy: submodular}}
