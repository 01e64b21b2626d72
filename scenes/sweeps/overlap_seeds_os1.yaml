# The OS1-128 (1024 x 20) slice of overlap_seeds.yaml: held-out seed 4 only, alpha 0.70 and 0.75.
name: overlap_seeds_os1
seeds: {from: 4, to: 4}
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
  - {name: ov0.70, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {novelty: overlap, alpha: 0.70, local_radius: 0}, submap_policy: dlio}}
  - {name: ov0.75, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {novelty: overlap, alpha: 0.75, local_radius: 0}, submap_policy: dlio}}
reference: dlio
resources: {cpus: 1, mem_mb: 4000, time_min: 30}
