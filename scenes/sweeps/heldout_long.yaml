# Issue 22's definition of done, judged on drives nobody tuned on: 300 s (about 600 m) of each scene type with a
# seed (7) and densities never used for a choice (forest trees 0.06 per m^2 against 0.045, a denser campus, a
# 620 m hallway with fewer features), both sensors (OS0-32 1024 x 10; OS1-128 at 20 Hz in its 512-column mode,
# half the 1024-column cost), every strategy on DLIO's front end. alg1 and alg1_alg2 take the code's defaults;
# alg1_u0.16 (unit weights, alpha 0.16, no local radius) and alg1_prev (range weights, alpha 0.14) are the two
# earlier defaults: the "before" columns. fixed5_* hold identical keyframes for the Alg. 2 comparison.
# reports/tradeoffs/heldout_long/README.md says which runs made the committed rows.
name: heldout_long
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
    - {name: hallway_os0-32, duration: 300, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os0-32, columns: 1024, rate_hz: 10},
       scene: {type: hallway, hallway: {length: 620, width: 3.0, height: 3.0, feature_density: 0.15,
               t_junction: true, closed_end: true}}}
    - {name: forest_os1-128, duration: 300, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os1-128, columns: 512, rate_hz: 20},
       scene: {type: forest, forest: {extent: 150, loop_radius: 50, trail_width: 3.0, tree_density: 0.06,
               undergrowth_density: 0.02, rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}}}
    - {name: campus_os1-128, duration: 300, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os1-128, columns: 512, rate_hz: 20},
       scene: {type: campus, campus: {extent: 170, buildings: 10, loop_radius: 50, trees: 60, lamp_posts: 24,
               benches: 16, sculpture: true}}}
    - {name: hallway_os1-128, duration: 300, imu: {rate_hz: 200}, vehicle: {speed: 2.0, route_mode: scene},
       lidar: {model: os1-128, columns: 512, rate_hz: 20},
       scene: {type: hallway, hallway: {length: 620, width: 3.0, height: 3.0, feature_density: 0.15,
               t_junction: true, closed_end: true}}}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: alg1_u0.16, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.16, local_radius: 0}, submap_policy: dlio}}
  - {name: alg1_prev, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: range}, descriptor_keyframes: {alpha: 0.14, local_radius: 0}, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular}}
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
reference: dlio
resources: {cpus: 1, mem_mb: 6000, time_min: 120}
