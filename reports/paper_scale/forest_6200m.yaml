# The paper's long forest mission at its scale: a winding 3.1 km trail driven out and back (6.2 km, 43 min at
# 2.4 m/s, the paper's mean speed), OS1-128 1024x20; the strategies of forest_2300m.yaml. The Fig. 5 analog
# (identical keyframes every 5 m: fixed5_dlio against fixed5_alg2) comes from this run.
name: forest_6200m
seed: 1
duration: 2580
scene:
  type: forest
  forest: {trail: out_and_back, trail_length: 3100, trail_width: 3.0, tree_density: 0.04, undergrowth_density: 0.02,
           rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}
vehicle: {speed: 2.4, route_mode: scene}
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
