# Perfectly featureless 100 m corridor, open at both ends: scan alignment is unconstrained along +x.
name: hallway_featureless
seed: 1
duration: 45
scene:
  type: hallway
  hallway:
    length: 100
    width: 3.0
    height: 3.0
    feature_density: 0.0
    t_junction: false
    closed_end: false
    wall_reflectivity: 60
vehicle:
  speed: 2.0
  route_mode: scene
lidar:
  model: os1-128
  columns: 1024
  rate_hz: 20
imu:
  rate_hz: 200
