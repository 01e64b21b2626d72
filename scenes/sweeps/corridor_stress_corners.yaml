# The corridor stress sweep's cornered slice: the 100 m corridor of scenes/sweeps/corridor_base.yaml as four 25 m
# legs joined by right-angle corners turning left, right, left (a staircase; the degenerate direction is each leg's
# axis, turning with the route's quarter circles at the corners), featureless and with 0.1 features per metre,
# bright walls, 5 seeds, the eight strategies. 30 s drive about 55 m: the first two corners. The pure-pursuit
# look-ahead is 1.5 m, as in scenes/scenarios/hallway_corners.yaml: the default 3 m cuts the 1.5 m turns into the walls.
name: corridor_stress_corners
base: corridor_base.yaml
seeds: {from: 1, to: 5}
axes:
  scene.hallway.feature_density: [0.0, 0.1]
  scene.hallway.corners: [3]
  scene.hallway.corner_turns: [alternate]
  vehicle.lookahead: [1.5]
reference: dlio
resources: {cpus: 1, mem_mb: 3000, time_min: 20}
