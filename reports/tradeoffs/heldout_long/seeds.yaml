# heldout_long.yaml's OS0-32 forest and campus drives with four more seeds (8-11, none used for a choice):
# whether the verdicts of seed 7 hold from seed to seed. Alg. 1 against DLIO's keyframes (dlio, alg1: the code's
# defaults), and with identical keyframes every 5 m DLIO's submap, the paper's Alg. 2 and the steady variant
# (beyond the paper); all five side by side in one process per drive, on the same simulated scans.
# Results and the command: reports/tradeoffs/heldout_long/README.md (Alg. 1) and
# reports/alg2_study/steady/README.md (Alg. 2).
name: heldout_seeds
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
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
  - {name: fixed5_steady, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular_steady}}
reference: dlio
resources: {cpus: 1, mem_mb: 6000, time_min: 120}
