# Calibration drive of the steady variant (issue 22 item 3): sample budgets and steady ratios beside DLIO's submap
# and the paper's Alg. 2, identical keyframes every 5 m, DLIO's front end. Results: README.md in this folder.
name: steady_calibration_campus_os1_s1
seed: 1
duration: 60
scene: {type: campus}
vehicle: {speed: 2.0, route_mode: scene}
lidar: {model: os1-128, columns: 512, rate_hz: 20}
strategies:
  - {name: fixed5_dlio, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: dlio}}
  - {name: fixed5_alg2, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular}}
  - {name: b500_st10, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {sample_budget: 500, steady_ratio: 0.1}}}
  - {name: b300_st10, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {sample_budget: 300, steady_ratio: 0.1}}}
  - {name: pose_b300_st0.1, odometry: {front_end: dlio, keyframe_policy: fixed, fixed_keyframes: {distance: 5}, submap_policy: submodular, submodular_submap: {objective: pose, sample_budget: 300, steady_ratio: 0.1}}}
