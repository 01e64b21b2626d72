# seeds.yaml's drives (OS0-32 forest and campus, seeds 8-11) with Alg. 1 on the overlap novelty (beyond the
# paper, ../overlap: alpha 0.80 was the candidate with fewer keyframes than DLIO on that study's calibration
# seeds 1-3, local_radius 0 as there). Judged here on seeds it never saw; dlio again as the in-process reference.
name: heldout_seeds_overlap
seeds: {from: 8, to: 11}
axes:
  scenario:
    - {name: forest_os0-32, duration: 300, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os0-32, columns: 1024, rate_hz: 10},
       scene: {type: forest, forest: {extent: 150, loop_radius: 50, trail_width: 3.0, tree_density: 0.06,
               undergrowth_density: 0.02, rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}}}
    - {name: campus_os0-32, duration: 300, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os0-32, columns: 1024, rate_hz: 10},
       scene: {type: campus, campus: {extent: 170, buildings: 10, loop_radius: 50, trees: 60, lamp_posts: 24,
               benches: 16, sculpture: true}}}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: ov0.80, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {novelty: overlap, alpha: 0.80, local_radius: 0}, submap_policy: dlio}}
reference: dlio
resources: {cpus: 1, mem_mb: 6000, time_min: 120}
