# Regression: a short stretch of the forest trail with OS1-128 (512x10 keeps CI fast); checked against
# reports/baselines/regression_forest.json by the ctest label "regression".
name: regression_forest
seed: 1
duration: 12
scene:
  type: forest
  forest: {extent: 80, loop_radius: 25, trail_width: 3.0, tree_density: 0.04, undergrowth_density: 0.02,
           rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os1-128, columns: 512, rate_hz: 10}
strategies:
  - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {keyframe_policy: descriptor, submap_policy: submodular}}
