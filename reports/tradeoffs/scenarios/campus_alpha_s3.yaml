name: campus_alpha_s3
seed: 3
duration: 300
scene:
  type: campus
  campus: {extent: 160, buildings: 8, loop_radius: 45, trees: 40, lamp_posts: 20, benches: 12, sculpture: true}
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
