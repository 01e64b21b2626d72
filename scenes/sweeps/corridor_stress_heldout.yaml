# The corridor stress sweep on seeds 6-10, which no choice was made on (the remapping threshold came from
# reports/degeneracy, seed 3; max_plane_ratio 0.1 from seeds 1-5 of the bright featureless corridor): featureless
# and 0.1 features per metre, bright and dark walls, the ten strategies of corridor_base.yaml.
name: corridor_stress_heldout
base: corridor_base.yaml
seeds: {from: 6, to: 10}
axes:
  scene.hallway.feature_density: [0.0, 0.1]
  scene.hallway.wall_reflectivity: [60, 5]
reference: dlio
resources: {cpus: 1, mem_mb: 3000, time_min: 20}
