# The corridor stress sweep's tunnel slice: the featureless 100 m corridor of scenes/sweeps/corridor_base.yaml with
# rough walls (scene.hallway.wall_roughness: smooth noise whose extremes reach +-5 cm and +-20 cm), bright walls,
# 5 seeds, the ten strategies. A rough but featureless wall gives the axis a little information of its own: does
# it carry the plain strategies, and does remapping hold it needlessly?
name: corridor_stress_rough
base: corridor_base.yaml
seeds: {from: 1, to: 5}
axes:
  scene.hallway.wall_roughness: [0.05, 0.2]
reference: dlio
resources: {cpus: 1, mem_mb: 3000, time_min: 20}
