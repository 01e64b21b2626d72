# Calibration drive of the steady variant (issue 22 item 3): sample budgets and steady ratios beside DLIO's submap
# and the paper's Alg. 2, identical keyframes every 5 m, DLIO's front end. Results: README.md in this folder.
name: steady_calibration_forest_os0_s2
seed: 2
duration: 120
scene: {type: forest}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os0-32, columns: 1024, rate_hz: 10}
strategies:
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
  - {name: b500, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {sample_budget: 500}}}
  - {name: b500_st10, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {sample_budget: 500, steady_ratio: 0.1}}}
  - {name: b1000_st10, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {sample_budget: 1000, steady_ratio: 0.1}}}
  - {name: st10, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {steady_ratio: 0.1}}}
  - {name: b1000_st20, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {sample_budget: 1000, steady_ratio: 0.2}}}
  - {name: b300_st0.1, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {sample_budget: 300, steady_ratio: 0.1}}}
  - {name: b300_st0.05, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {sample_budget: 300, steady_ratio: 0.05}}}
  - {name: b500_st0.05, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {sample_budget: 500, steady_ratio: 0.05}}}
  - {name: b200_st0.1, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {sample_budget: 200, steady_ratio: 0.1}}}
  - {name: pose_b300_st0.1, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {objective: pose, sample_budget: 300, steady_ratio: 0.1}}}
  - {name: pose_b500_st0.1, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {objective: pose, sample_budget: 500, steady_ratio: 0.1}}}
