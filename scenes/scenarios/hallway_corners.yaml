# Featureless 75 m corridor of three 25 m legs joined by right-angle corners, left then right (a staircase), open at
# its start and its end: on each leg scan alignment is unconstrained along the leg's axis; near a corner the next
# leg's far wall faces the vehicle and constrains it. The route turns on quarter circles of half the width about
# the inner corners (scene.json: degenerate_corners, the centre line and the turns' radius). Pure pursuit looks
# 1.5 m ahead: its default 3 m cuts those turns until the chassis scrapes the outer walls (tests/sim/vehicle_scenes).
name: hallway_corners
seed: 1
duration: 25
scene:
  type: hallway
  hallway:
    length: 75
    width: 3.0
    height: 3.0
    feature_density: 0.0
    closed_end: false
    wall_reflectivity: 60
    corners: 2
    corner_turns: alternate
vehicle:
  speed: 2.0
  route_mode: scene
  lookahead: 1.5
lidar:
  model: os0-32
  columns: 1024
  rate_hz: 10
imu:
  rate_hz: 200
