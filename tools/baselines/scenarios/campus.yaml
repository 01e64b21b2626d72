# scenes/scenarios/campus.yaml (the campus loop; 90 s, 169.5 m driven after the standstill) with the default sensor, an OS0-32 at
# 1024 x 10 Hz, and a 4 s standstill for DLIO's stock 3 s IMU calibration window (README, "Replaying into a ROS
# SLAM system"). For tools/baselines/run_all.sh.
name: campus_ext
seed: 1
duration: 90
scene:
  type: campus
  campus:
    extent: 120
    buildings: 6
    loop_radius: 30
    trees: 30
    lamp_posts: 16
    benches: 10
    sculpture: true
vehicle:
  speed: 2.0
  route_mode: scene
  still_duration: 4.0
lidar:
  model: os0-32
  columns: 1024
  rate_hz: 10
imu:
  rate_hz: 200
