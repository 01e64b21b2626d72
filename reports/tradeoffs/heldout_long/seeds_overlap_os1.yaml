# seeds_overlap.yaml's drives seen by the OS1-128 (512 x 20, as in heldout_long.yaml), seed 8 only: Alg. 1 on
# the overlap novelty at alpha 0.80 (beyond the paper, ../overlap: picked on that study's calibration seeds 1-3,
# local_radius 0 as there) against dlio in the same process. Results: README.md here.
name: heldout_seeds_overlap_os1
seeds: {from: 8, to: 8}
axes:
  scenario:
    - {name: forest_os1-128, duration: 300, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os1-128, columns: 512, rate_hz: 20},
       scene: {type: forest, forest: {extent: 150, loop_radius: 50, trail_width: 3.0, tree_density: 0.06,
               undergrowth_density: 0.02, rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}}}
    - {name: campus_os1-128, duration: 300, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os1-128, columns: 512, rate_hz: 20},
       scene: {type: campus, campus: {extent: 170, buildings: 10, loop_radius: 50, trees: 60, lamp_posts: 24,
               benches: 16, sculpture: true}}}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: ov0.80, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {novelty: overlap, alpha: 0.80, local_radius: 0}, submap_policy: dlio}}
reference: dlio
resources: {cpus: 1, mem_mb: 6000, time_min: 120}
