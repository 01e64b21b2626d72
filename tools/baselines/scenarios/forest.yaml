# scenes/scenarios/forest.yaml (the forest trail loop; 60 s, 109.5 m driven after the standstill) with the default sensor,
# an OS0-32 at 1024 x 10 Hz, and a 4 s standstill for DLIO's stock 3 s IMU calibration window (README, "Replaying
# into a ROS SLAM system"). For tools/baselines/run_all.sh.
name: forest_ext
seed: 1
duration: 60
scene:
  type: forest
  forest:
    extent: 80
    loop_radius: 25
    trail_width: 3.0
    tree_density: 0.04
    undergrowth_density: 0.02
    rock_density: 0.005
    terrain_amplitude: 1.5
    terrain_wavelength: 25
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
