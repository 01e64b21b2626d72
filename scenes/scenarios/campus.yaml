# Campus loop (about 190 m) around a plaza with a sculpture, buildings with recessed windows, trees, lamps, benches.
name: campus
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
lidar:
  model: os1-128
  columns: 1024
  rate_hz: 20
imu:
  rate_hz: 200
