#!/usr/bin/python3
"""Per drive of a sweep of held-out seeds (seeds.yaml), each strategy against its reference as ratios: 4-DoF ATE
(metrics.json) and the relative pose error over 1 and 100 scans (mean translation, diagnose.py's rpe), then per
scene their geometric mean over the seeds and the number of seeds within 1.1x. Markdown on stdout.

usage: seeds_table.py SWEEP_FOLDER [NAME/REFERENCE ...]
       (default pairs: alg1/dlio fixed5_alg2/fixed5_dlio fixed5_steady/fixed5_dlio; a pair absent from a run is
       left out)"""
import glob, json, math, os, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from diagnose import rpe, tum  # noqa: E402

PAIRS = (('alg1', 'dlio'), ('fixed5_alg2', 'fixed5_dlio'), ('fixed5_steady', 'fixed5_dlio'))


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    pairs = [tuple(p.split('/')) for p in sys.argv[2:]] or PAIRS
    ratios = {}  # (scene, strategy) -> list of (ate, rpe1, rpe100) ratios
    print('| drive | strategy | keyframes (x ref) | ATE 4-DoF [m] (x ref) | RPE 1 scan [mm] (x ref) | RPE 100 scans [mm] (x ref) |')
    print('|---|---|---|---|---|---|')
    for run in sorted(glob.glob(os.path.join(sys.argv[1], 'runs', '*', 'run'))):
        m = json.load(open(os.path.join(run, 'metrics.json')))
        scene, seed = m['scenario']['name'], m['scenario']['seed']
        by = {s['name']: s['metrics'] for s in m['strategies']}
        gt = tum(os.path.join(run, 'groundtruth_tum.txt'))
        err = {n: [rpe(tum(os.path.join(run, n, 'estimate_tum.txt')), gt, lag)[0] for lag in (1, 100)] for n in by}
        for name, ref in pairs:
            if name not in by or ref not in by:
                continue
            a, b = by[name], by[ref]
            r = (a['ate']['position_yaw_aligned']['rmse_m'] / b['ate']['position_yaw_aligned']['rmse_m'],
                 err[name][0] / err[ref][0], err[name][1] / err[ref][1])
            ratios.setdefault((scene, name), []).append(r)
            print(f"| {scene} seed {seed} | {name} / {ref} | {a['keyframes']['count']} ({a['keyframes']['count'] / b['keyframes']['count']:.2f}) "
                  f"| {a['ate']['position_yaw_aligned']['rmse_m']:.3f} ({r[0]:.2f}) | {err[name][0]:.1f} ({r[1]:.2f}) "
                  f"| {err[name][1]:.1f} ({r[2]:.2f}) |")
    print('\n| scene | strategy | seeds | ATE ratio: geometric mean (seeds within 1.1x) | RPE 1 scan | RPE 100 scans |')
    print('|---|---|---|---|---|---|')
    for (scene, name), rs in ratios.items():
        cells = []
        for i in range(3):
            g = math.exp(sum(math.log(r[i]) for r in rs) / len(rs))
            cells.append(f'{g:.2f} ({sum(r[i] <= 1.1 for r in rs)} of {len(rs)})')
        print(f'| {scene} | {name} | {len(rs)} | ' + ' | '.join(cells) + ' |')


if __name__ == '__main__':
    main()
