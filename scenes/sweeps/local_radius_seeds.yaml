# Alg. 1 with descriptor_keyframes.local_radius (beyond the paper: a keyframe also where no keyframe within the radius
# looks alike, so that a look-alike far away does not count as covering the scan): the calibration seeds 1-3 of
# unit_weight_seeds.yaml (forest and campus loops, one lap, 150 s, OS0-32 1024 x 10, DLIO's front end and
# submap), alpha 0.16-0.22 with radii 6 and 10 m (uArR). dlio repeats unit_weight_seeds' rows bit for bit.
name: local_radius_seeds
seeds: {from: 1, to: 3}
axes:
  scenario:
    - {name: forest_os0-32, duration: 150, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os0-32, columns: 1024, rate_hz: 10},
       scene: {type: forest, forest: {extent: 150, loop_radius: 50, trail_width: 3.0, tree_density: 0.045,
               undergrowth_density: 0.02, rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}}}
    - {name: campus_os0-32, duration: 150, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os0-32, columns: 1024, rate_hz: 10},
       scene: {type: campus, campus: {extent: 160, buildings: 8, loop_radius: 45, trees: 40, lamp_posts: 20,
               benches: 12, sculpture: true}}}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: u0.16r10, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.16, local_radius: 10}, submap_policy: dlio}}
  - {name: u0.18r10, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.18, local_radius: 10}, submap_policy: dlio}}
  - {name: u0.20r10, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.20, local_radius: 10}, submap_policy: dlio}}
  - {name: u0.18r6, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.18, local_radius: 6}, submap_policy: dlio}}
  - {name: u0.20r6, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.20, local_radius: 6}, submap_policy: dlio}}
  - {name: u0.22r6, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.22, local_radius: 6}, submap_policy: dlio}}
reference: dlio
resources: {cpus: 1, mem_mb: 4000, time_min: 30}
