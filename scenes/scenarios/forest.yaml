# Short forest trail loop (about 160 m) on rough terrain; the default scene, generated in about 20 ms.
name: forest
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
lidar:
  model: os1-128
  columns: 1024
  rate_hz: 20
imu:
  rate_hz: 200
