# Issue 22, item 5: does the fixed 5 m keyframe rule with DLIO's submap lose track on a kilometre forest drive?
# Two laps (1009 m at 3 m/s) of a 503 m trail loop, 0.05 trees per m^2, OS0-32 1024 x 10; DLIO's adaptive rule
# beside it on the same scans (DLIO's front end for both). Report: reports/tradeoffs/fixed5_1km/README.md.
name: fixed5_forest_1km
base: fixed5_forest_1km_base.yaml
seeds: {from: 1, to: 4}
reference: dlio
resources: {cpus: 1, mem_mb: 4000, time_min: 40}
