# End-to-end comparison of the two descriptors on one run: Alg. 1 (descriptor keyframes, DLIO submap) with the
# default polar_histogram descriptor and with the learned one; everything else is the same. Seed 5 (not a
# training seed of core/models/learned_descriptor.yaml). Reproduce with the commands in README.md beside this file.
name: learned_descriptor_compare
seed: 5
duration: 40
scene: {type: campus}
vehicle: {speed: 2.0}
lidar: {model: os0-32, columns: 512, rate_hz: 10}
strategies:
  - {name: alg1_polar, odometry: {keyframe_policy: descriptor, submap_policy: dlio, descriptor: {type: polar_histogram}}}
  - {name: alg1_learned, odometry: {keyframe_policy: descriptor, submap_policy: dlio, descriptor: {type: learned}}}
