# Featureless 60 m corridor, open at both ends, whose long walls are 40 % glass: each 1.5 m cell of wall is, with
# probability 0.4, a 1.2 m pane of clear glass (floor to 2.4 m) with a 2 m room behind it. A pane returns the beam
# only within 3 degrees of normal incidence (with probability 0.9: a bright specular return); otherwise the beam
# passes through to the room behind with probability 0.8, or is lost (scene.json: each pane's glass material).
name: hallway_glass
seed: 1
duration: 25
scene:
  type: hallway
  hallway:
    length: 60
    width: 3.0
    height: 3.0
    feature_density: 0.0
    closed_end: false
    wall_reflectivity: 60
    glass:
      fraction: 0.4
      specular_angle: 3.0
      specular_return: 0.9
      transmission: 0.8
vehicle:
  speed: 2.0
  route_mode: scene
lidar:
  model: os0-32
  columns: 1024
  rate_hz: 10
imu:
  rate_hz: 200
