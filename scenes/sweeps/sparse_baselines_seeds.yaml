# The baselines' own sparser settings, so that Alg. 1's savings are judged against their trade-off curves and not
# against one point: DLIO's adaptive rule with its clamps doubled (1-10 m) and a fixed 10 m spacing, on the
# scenarios and seeds of unit_weight_seeds.yaml (forest and campus loops, 150 s, OS0-32 1024 x 10, seeds 1-6).
name: sparse_baselines_seeds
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
  - {name: dlio_x2, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, dlio_keyframes: {adaptive_min: 1, adaptive_max: 10}, submap_policy: dlio}}
  - {name: fixed10, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 10}, submap_policy: dlio}}
reference: dlio_x2
resources: {cpus: 1, mem_mb: 4000, time_min: 30}
