# The paper-scale mission forest_6200m.yaml as a sweep: one run per seed, locally (--local -j N) or as a
# Slurm job array (kfsim sweep without --local; reports/paper_scale/README.md). Seed 1 is the report's run.
name: paper_scale_forest_6200m
base: forest_6200m.yaml
seeds: {from: 1, to: 1}
reference: dlio
resources: {cpus: 2, mem_mb: 16000, time_min: 600}
