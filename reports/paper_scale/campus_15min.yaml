# A campus mission of 15 min with the OS0-32 1024x10: a larger campus (300 m, 18 buildings) whose 565 m path
# loop is driven 2.4 times at 1.5 m/s, so every part of it is revisited; the strategies of forest_2300m.yaml.
name: campus_15min
seed: 1
duration: 900
scene:
  type: campus
  campus: {extent: 300, buildings: 18, loop_radius: 90, trees: 120, lamp_posts: 48, benches: 30, sculpture: true}
vehicle: {speed: 1.5, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
imu: {rate_hz: 200}
# every strategy's map judged on the true scene and kept (DIR/NAME/keyframes/*.pcd, 12 B per point);
# the strategies run two at once (exact; their ms/scan then share the two cores, so time ratios come
# from runs with strategy_threads 1)
map_check: {enabled: true, voxel: 0.5, keep_clouds: true}
strategy_threads: 2
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular}}
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
  - {name: cube_map, odometry: {front_end: dlio, keyframe_policy: none, submap_policy: moving_cube}}
