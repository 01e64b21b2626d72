# Does the corridor strategy's plane filter (preprocess.max_plane_ratio 0.1) or its remapping fire in forest and
# campus? Held-out seeds 41-42 of the shipped forest (60 s) and campus (90 s) scenarios, both sensors (OS0-32
# 1024 x 10, OS1-128 512 x 20), DLIO and Alg. 1 + Alg. 2 with and without the filter, and the filter with
# remapping. Report: reports/sweep_corridor/README.md, "Forest and campus".
name: corridor_planar_forest_campus
seeds: [41, 42]
axes:
  scenario: [../scenarios/forest.yaml, ../scenarios/campus.yaml]
  lidar: [{model: os0-32, columns: 1024, rate_hz: 10}, {model: os1-128, columns: 512, rate_hz: 20}]
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: dlio_planar, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio, preprocess: {max_plane_ratio: 0.1}}}
  - {name: dlio_remap_planar, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio, gicp: {remap_threshold: 7}, preprocess: {max_plane_ratio: 0.1, plane_filter_while_remapped: true}}}
  - {name: alg1_alg2, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular}}
  - {name: alg1_alg2_planar, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular, preprocess: {max_plane_ratio: 0.1}}}
reference: dlio
