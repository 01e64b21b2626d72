# The corridor stress sweep's OS1-128 slice (1024 x 20 Hz): the featureless and the sparse (0.1 per metre)
# corridor with bright walls, 3 seeds, DLIO with and without solution remapping and the paper's two algorithms with
# it, and dlio_remap_planar (the degeneracy-aware strategy of corridor_base.yaml). Its report:
# reports/sweep_corridor/os1/ (reports/sweep_corridor/README.md gives the command).
name: corridor_stress_os1
base: corridor_base.yaml
seeds: {from: 1, to: 3}
axes:
  scene.hallway.feature_density: [0.0, 0.1]
  lidar: [{model: os1-128, columns: 1024, rate_hz: 20}]
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: dlio_remap, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio, gicp: {remap_threshold: 7}}}
  - {name: alg1_remap, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio, gicp: {remap_threshold: 7}}}
  - {name: alg1_alg2_remap, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular, gicp: {remap_threshold: 7}}}
  - {name: dlio_remap_planar, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio, gicp: {remap_threshold: 7}, preprocess: {max_plane_ratio: 0.1, plane_filter_while_remapped: true}}}
reference: dlio
resources: {cpus: 1, mem_mb: 4000, time_min: 30}
