# Regression: the first 2 minutes of the paper-scale campus mission (reports/paper_scale/campus_15min.yaml), with
# its OS0-32 1024x10 and three strategies as regression_mission_forest.yaml; checked against
# reports/baselines/regression_mission_campus.json by the ctest label "regression".
name: regression_mission_campus
seed: 1
duration: 120
scene:
  type: campus
  campus: {extent: 300, buildings: 18, loop_radius: 90, trees: 120, lamp_posts: 48, benches: 30, sculpture: true}
vehicle: {speed: 1.5, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
imu: {rate_hz: 200}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular}}
  - {name: cube_map, odometry: {front_end: dlio, keyframe_policy: none, submap_policy: moving_cube}}
