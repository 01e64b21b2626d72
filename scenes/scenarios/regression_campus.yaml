# Regression: a short stretch of the campus loop with OS0-32 (512x10); checked against
# reports/baselines/regression_campus.json by the ctest label "regression".
name: regression_campus
seed: 1
duration: 15
scene:
  type: campus
  campus: {extent: 120, buildings: 6, loop_radius: 30, trees: 30, lamp_posts: 16, benches: 10, sculpture: true}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os0-32, columns: 512, rate_hz: 10}
strategies:
  - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {keyframe_policy: descriptor, submap_policy: submodular}}
