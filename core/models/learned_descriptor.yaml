# Training config of the shipped weights core/models/learned_descriptor.pt. Reproduce them (about 21 minutes on
# two shared cores) with:
#   build/bin/kfsim train-descriptor core/models/learned_descriptor.yaml --out /tmp/learned --force
#   cp /tmp/learned/learned_descriptor.pt core/models/
# Training drives: seeds 101, 102 and 103 of every scene with both sensors; validation: seed 104; graded on seed 5
# (the seed tests/sim/descriptor_sim_test.cpp grades the default descriptor on), never trained on.
seed: 1
scenes: [forest, hallway, campus]
lidars: [os0-32, os1-128]
seeds: [101, 102, 103]
validation_seeds: [104]
test_seeds: [5]
laps: 1.5
max_duration: 40
keep_every: 3
voxel: 0.5
epochs: 24
batch: 16
rows: 32
columns: 256
trainer: {learning_rate: 0.001, margin: 1.0, min_overlap_gap: 0.05, alpha_target: 0.196, calib_low: 0.3,
          calib_high: 0.45, calib_weight: 1.0}
net: {conv1: 16, conv2: 32, conv3: 64, conv4: 64, d_model: 64, heads: 4, feedforward: 128, clusters: 16}
