# The paper's forest mission whole, for its maps: forest_2300m.yaml's 2.3 km closed-curve trail (28.5 min at
# 1.4 m/s), with the OS1-128 in its 512x10 mode (1024x20 takes about 4 h of CPU per strategy here) and the two
# keyframe selectors on DLIO's submap, so that the dense maps of a mission with about the paper's 456 keyframes
# and their Alg. 3 summaries of 75 and 300 keyframes are judged on the true scene and drawn.
# reports/paper_scale/README.md, "The forest mission whole", has the command and the results.
name: forest_2300m_maps
seed: 1
duration: 1710
scene:
  type: forest
  forest: {trail: closed_curve, trail_length: 2300, trail_width: 3.0, tree_density: 0.04, undergrowth_density: 0.02,
           rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}
vehicle: {speed: 1.4, route_mode: scene}
lidar: {model: os1-128, columns: 512, rate_hz: 10}
imu: {rate_hz: 200}
# both maps judged on the true scene and kept (DIR/NAME/keyframes/*.pcd, 12 B per point); the two strategies
# register each scan at once, one per core (exact)
map_check: {enabled: true, voxel: 0.5, keep_clouds: true}
strategy_threads: 2
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio}}
