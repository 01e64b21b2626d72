# Issue 22 item 3 on drives nobody tuned on: the drives of scenes/sweeps/heldout_long.yaml (seed 7, densities
# no calibration drive had, 300 s, about 600 m, two laps), forest and campus with both sensors, identical keyframes
# every 5 m: DLIO's submap, the paper's Alg. 2 and the steady variant (beyond the paper), side by side in one
# process per drive. reports/alg2_study/steady/README.md has the results and the command.
name: heldout_steady
seeds: {from: 7, to: 7}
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
    - {name: forest_os1-128, duration: 300, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os1-128, columns: 512, rate_hz: 20},
       scene: {type: forest, forest: {extent: 150, loop_radius: 50, trail_width: 3.0, tree_density: 0.06,
               undergrowth_density: 0.02, rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}}}
    - {name: campus_os1-128, duration: 300, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os1-128, columns: 512, rate_hz: 20},
       scene: {type: campus, campus: {extent: 170, buildings: 10, loop_radius: 50, trees: 60, lamp_posts: 24,
               benches: 16, sculpture: true}}}
strategies:
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
  - {name: fixed5_steady, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular_steady}}
reference: fixed5_dlio
resources: {cpus: 1, mem_mb: 6000, time_min: 120}
