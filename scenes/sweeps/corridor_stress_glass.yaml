# The corridor stress sweep's glass slice: the 100 m corridor of scenes/sweeps/corridor_base.yaml with glass panes
# in 20 % and 50 % of its wall cells (1.2 m panes of clear glass with 2 m rooms behind; the default material: a
# specular return within 3 degrees of normal incidence with probability 0.9, else through with 0.8, else lost),
# featureless otherwise, bright walls, 5 seeds, the eight strategies. The degenerate direction stays the axis: the
# rooms seen through the panes are what may constrain it.
name: corridor_stress_glass
base: corridor_base.yaml
seeds: {from: 1, to: 5}
axes:
  scene.hallway.glass.fraction: [0.2, 0.5]
reference: dlio
resources: {cpus: 1, mem_mb: 3000, time_min: 20}
