# Regression: the first 2 minutes of the paper-scale forest mission (reports/paper_scale/forest_2300m.yaml: the
# 2.3 km closed_curve trail at 1.4 m/s), with the OS1-128 in its 512x10 mode and three strategies (DLIO's rules,
# the paper's Alg. 1 + Alg. 2, the keyframe-free cube map) to keep CI fast; checked against
# reports/baselines/regression_mission_forest.json by the ctest label "regression".
name: regression_mission_forest
seed: 1
duration: 120
scene:
  type: forest
  forest: {trail: closed_curve, trail_length: 2300, trail_width: 3.0, tree_density: 0.04, undergrowth_density: 0.02,
           rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}
vehicle: {speed: 1.4, route_mode: scene}
lidar: {model: os1-128, columns: 512, rate_hz: 10}
imu: {rate_hz: 200}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular}}
  - {name: cube_map, odometry: {front_end: dlio, keyframe_policy: none, submap_policy: moving_cube}}
