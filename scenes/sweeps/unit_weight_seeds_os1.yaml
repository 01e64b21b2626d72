# The OS1-128 (1024 x 20) slice of unit_weight_seeds.yaml: held-out seeds 4 and 5 only (alpha is chosen on the
# OS0-32's calibration seeds; these check that the choice carries over to the other sensor).
name: unit_weight_seeds_os1
seeds: {from: 4, to: 5}
axes:
  scenario:
    - {name: forest_os1-128, duration: 150, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os1-128, columns: 1024, rate_hz: 20},
       scene: {type: forest, forest: {extent: 150, loop_radius: 50, trail_width: 3.0, tree_density: 0.045,
               undergrowth_density: 0.02, rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}}}
    - {name: campus_os1-128, duration: 150, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os1-128, columns: 1024, rate_hz: 20},
       scene: {type: campus, campus: {extent: 160, buildings: 8, loop_radius: 45, trees: 40, lamp_posts: 20,
               benches: 12, sculpture: true}}}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: range}, descriptor_keyframes: {alpha: 0.14, local_radius: 0}, submap_policy: dlio}}
  - {name: fixed10, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 10}, submap_policy: dlio}}
  - {name: u0.16, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.16, local_radius: 0}, submap_policy: dlio}}
  - {name: u0.18g10, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.18, max_gap: 10, local_radius: 0}, submap_policy: dlio}}
  - {name: u0.20g10, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.20, max_gap: 10, local_radius: 0}, submap_policy: dlio}}
reference: dlio
resources: {cpus: 1, mem_mb: 4000, time_min: 30}
