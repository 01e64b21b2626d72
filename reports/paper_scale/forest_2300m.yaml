# The paper's forest mission at its scale: a 2.3 km trail loop (28.5 min at Warthog speed, 1.4 m/s) that is not
# a circle (scene.forest.trail closed_curve: straights and turns of varying radius), OS1-128 1024x20. Strategies:
# the built-in comparison (all on DLIO's front end) and the keyframe-free FAST-LIO2-style map with our GICP
# (cube_map: keyframe_policy none, submap_policy moving_cube). reports/paper_scale/README.md has the commands.
name: forest_2300m
seed: 1
duration: 1710
scene:
  type: forest
  forest: {trail: closed_curve, trail_length: 2300, trail_width: 3.0, tree_density: 0.04, undergrowth_density: 0.02,
           rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}
vehicle: {speed: 1.4, route_mode: scene}
lidar: {model: os1-128, columns: 1024, rate_hz: 20}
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
