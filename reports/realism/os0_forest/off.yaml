# reports/paper_forest.yaml's drive (seed 1) with the OS0-32 1024 x 10 instead of the OS1-128, realism setting
# 'off' (as in scenes/sweeps/realism_onoff.yaml), dlio and alg1: reports/realism/README.md, "The other sensor".
#   build/bin/kfsim run reports/realism/os0_forest/off.yaml --out /tmp/os0_forest_off
name: forest_os0_off
seed: 1
duration: 85
scene:
  type: forest
  forest: {extent: 80, loop_radius: 25, trail_width: 3.0, tree_density: 0.04, undergrowth_density: 0.02,
           rock_density: 0.005, terrain_amplitude: 1.5, terrain_wavelength: 25}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
imu: {rate_hz: 200}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio}}
