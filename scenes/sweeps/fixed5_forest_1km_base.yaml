# The scenario of fixed5_forest_1km.yaml (its base): seed 1 alone is one `kfsim run`.
name: fixed5_forest_1km
seed: 1
duration: 340
scene:
  type: forest
  forest: {extent: 270, loop_radius: 80, trail_width: 3.0, tree_density: 0.05}
vehicle: {speed: 3.0, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
imu: {rate_hz: 200}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
