# Alg. 1 with the polar histogram's unit point weights (descriptor: {weight: unit}) beside its range weights (alg1:
# the previous defaults, range weights and alpha 0.14) and DLIO's keyframe rule: the tradeoffs' forest and campus
# loops (one lap, 150 s, 300 m), OS0-32 1024 x 10, seeds 1-6 (1-3 calibrate, 4-6 are held out), every strategy on
# DLIO's front end and submap.
name: unit_weight_seeds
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
  - {name: u0.16, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.16, local_radius: 0}, submap_policy: dlio}}
  - {name: u0.18, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.18, local_radius: 0}, submap_policy: dlio}}
  - {name: u0.20, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor: {weight: unit}, descriptor_keyframes: {alpha: 0.20, local_radius: 0}, submap_policy: dlio}}
reference: dlio
resources: {cpus: 1, mem_mb: 4000, time_min: 30}
