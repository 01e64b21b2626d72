# 60 m corridor with doors, pillars and side openings, a T-junction at mid-length and a closed far end.
name: hallway
seed: 1
duration: 25
scene:
  type: hallway
  hallway:
    length: 60
    width: 3.0
    height: 3.0
    feature_density: 0.2
    t_junction: true
    closed_end: true
vehicle:
  speed: 2.0
  route_mode: scene
lidar:
  model: os1-128
  columns: 1024
  rate_hz: 20
imu:
  rate_hz: 200
