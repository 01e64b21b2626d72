# Alg. 1's novelty test with the paper's descriptor against the geometric overlap it stands for, beside DLIO's
# keyframe rule: the tradeoffs' forest and campus loops (one lap, 150 s, 300 m), OS0-32 1024 x 10, seeds 1-6
# (1-3 calibrate alpha, 4-6 are held out), every strategy on DLIO's front end and submap.
name: overlap_seeds
seeds: {from: 1, to: 6}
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
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: range}, descriptor_keyframes: {alpha: 0.14, local_radius: 0}, submap_policy: dlio}}
  - {name: ov0.70, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {novelty: overlap, alpha: 0.70, local_radius: 0}, submap_policy: dlio}}
  - {name: ov0.75, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {novelty: overlap, alpha: 0.75, local_radius: 0}, submap_policy: dlio}}
  - {name: ov0.80, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {novelty: overlap, alpha: 0.80, local_radius: 0}, submap_policy: dlio}}
reference: dlio
resources: {cpus: 1, mem_mb: 4000, time_min: 30}
