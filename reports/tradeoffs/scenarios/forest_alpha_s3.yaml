name: forest_alpha_s3
seed: 3
duration: 300
scene:
  type: forest
  forest: {extent: 150, loop_radius: 50, trail_width: 3.0, tree_density: 0.045, undergrowth_density: 0.02, rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
imu: {rate_hz: 200}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1_a0.08, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {alpha: 0.08, local_radius: 0}, submap_policy: dlio}}
  - {name: alg1_a0.11, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {alpha: 0.11, local_radius: 0}, submap_policy: dlio}}
  - {name: alg1_a0.14, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {alpha: 0.14, local_radius: 0}, submap_policy: dlio}}
  - {name: alg1_a0.17, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {alpha: 0.17, local_radius: 0}, submap_policy: dlio}}
  - {name: alg1_a0.20, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {alpha: 0.20, local_radius: 0}, submap_policy: dlio}}
