# Regression: the first 2 minutes of the paper-scale out-and-back (reports/paper_scale/forest_6200m.yaml: the
# winding 3.1 km trail at 2.4 m/s), OS1-128 512x10 and three strategies as regression_mission_forest.yaml;
# checked against reports/baselines/regression_mission_out_and_back.json by the ctest label "regression".
name: regression_mission_out_and_back
seed: 1
duration: 120
scene:
  type: forest
  forest: {trail: out_and_back, trail_length: 3100, trail_width: 3.0, tree_density: 0.04, undergrowth_density: 0.02,
           rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}
vehicle: {speed: 2.4, route_mode: scene}
lidar: {model: os1-128, columns: 512, rate_hz: 10}
imu: {rate_hz: 200}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular}}
  - {name: cube_map, odometry: {front_end: dlio, keyframe_policy: none, submap_policy: moving_cube}}
