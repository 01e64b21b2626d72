# The corridor of the stress sweep (scenes/sweeps/corridor_stress.yaml): a 100 m hallway open at both ends, whose
# feature density and wall reflectivity the sweep varies; OS0-32 at 1024 x 10 Hz and 30 s (2 s standing, then about
# 55 m at 2 m/s) keep one run (eight strategies) under a minute. The five strategies of the paper comparison, and
# three of them with GICP's solution remapping (gicp.remap_threshold: a translation direction whose information
# ratio reaches the degenerate flag's threshold 7 keeps the IMU prediction; README, "Corridors"), and DLIO and its
# remapped variant with non-planar neighbourhoods left out of the plane fits (preprocess.max_plane_ratio: 0.1,
# reports/sweep_corridor "Bright walls"; beyond DLIO): dlio_planar on every scan, dlio_remap_planar only after a
# scan whose alignment held a direction (plane_filter_while_remapped), so that it is DLIO where nothing is held.
name: corridor_stress
seed: 1
duration: 30
scene:
  type: hallway
  hallway: {length: 100, width: 3.0, height: 3.0, feature_density: 0.0, t_junction: false, closed_end: false,
            wall_reflectivity: 60}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular}}
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
  - {name: dlio_remap, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio, gicp: {remap_threshold: 7}}}
  - {name: alg1_remap, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio, gicp: {remap_threshold: 7}}}
  - {name: alg1_alg2_remap, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular, gicp: {remap_threshold: 7}}}
  - {name: dlio_planar, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio, preprocess: {max_plane_ratio: 0.1}}}
  - {name: dlio_remap_planar, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio, gicp: {remap_threshold: 7}, preprocess: {max_plane_ratio: 0.1, plane_filter_while_remapped: true}}}
