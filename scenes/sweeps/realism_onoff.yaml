# Issue 23 part 4: does the simulator's realism change the paper comparisons' verdicts? The shipped paper
# comparisons (reports/paper_forest.yaml: forest, OS1-128 512 x 10, 85 s; reports/paper_campus.yaml: campus,
# OS0-32 1024 x 10, 100 s) with each realism option off and on, one at a time and all together, over two seeds.
# Beside the paper's four strategies, Alg. 1 at alpha 0.16 and 0.28 (either side of the default 0.22) gives the
# trade-off of keyframes against ATE with each option, and alg1_alg2 the built-in Alg. 1 + Alg. 2.
# Each run's descriptor_overlap_rho is Spearman's rho between the strategy's descriptor distances and the true
# voxel overlap of the scans (negative = the descriptor tells overlap). Report: reports/realism/README.md.
#   build/bin/kfsim sweep scenes/sweeps/realism_onoff.yaml --out DIR --local -j 2
name: realism_onoff
seeds: [1, 2]
axes:
  scenario: [../../reports/paper_forest.yaml, ../../reports/paper_campus.yaml]
  set:
    - {label: off}
    - label: porous
      scene.forest.crowns: {model: porous, plant_area_density: 1.0, leaf_angle: spherical}
      scene.campus.crowns: {model: porous, plant_area_density: 1.0, leaf_angle: spherical}
    - label: footprint
      lidar.footprint: {sub_rays: 7, aperture_mm: 10, dual_returns: true, min_separation_m: 1.0}
    - label: datasheet
      lidar.range_model: {model: datasheet, min_range_threshold_cm: 50, ambient_klx: 100}
    - label: all
      scene.forest.crowns: {model: porous, plant_area_density: 1.0, leaf_angle: spherical}
      scene.campus.crowns: {model: porous, plant_area_density: 1.0, leaf_angle: spherical}
      lidar.footprint: {sub_rays: 7, aperture_mm: 10, dual_returns: true, min_separation_m: 1.0}
      lidar.range_model: {model: datasheet, min_range_threshold_cm: 50, ambient_klx: 100}
strategies:
  - {name: dlio, odometry: {front_end: dlio, keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: dlio}}
  - {name: alg1_a0.16, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {alpha: 0.16}, submap_policy: dlio}}
  - {name: alg1_a0.28, odometry: {front_end: dlio, keyframe_policy: descriptor, descriptor_keyframes: {alpha: 0.28}, submap_policy: dlio}}
  - {name: alg1_alg2, odometry: {front_end: dlio, keyframe_policy: descriptor, submap_policy: submodular}}
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
reference: dlio
resources: {cpus: 1, mem_mb: 6000, time_min: 40}
