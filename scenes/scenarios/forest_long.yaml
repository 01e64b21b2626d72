# One-kilometre forest trail loop: loop_radius = 1000 / (2 pi) m; the extent holds the loop plus the 50 m tree
# band outside it. About 10 200 objects, 1.5 M triangles, 30 MB of meshes, generated in about 0.2 s.
# OS0-32 at 10 Hz keeps the dataset near 6 GB (about 1.8 MB per scan with ground truth); `kfsim run` writes
# only trajectories and metrics.
name: forest_long
seed: 1
duration: 340
scene:
  type: forest
  forest:
    extent: 440
    loop_radius: 159.155
    trail_width: 3.0
    tree_density: 0.04
vehicle:
  speed: 3.0
  route_mode: scene
lidar:
  model: os0-32
  columns: 1024
  rate_hz: 10
imu:
  rate_hz: 200
