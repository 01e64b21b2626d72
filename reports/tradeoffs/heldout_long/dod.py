#!/usr/bin/python3
"""Issue 22's definition of done on a sweep of held-out drives (README.md here).

usage: dod.py SWEEP_FOLDER [--csv OUT.csv]

Reads every run's metrics.json under SWEEP_FOLDER/runs/*/run and prints, per drive (scenario x seed):
  1. keyframe selection: every strategy's keyframes, keyframe MB and 4-DoF ATE as ratios to dlio's, the share of
     scans flagged degenerate and the keyframes added by the degeneracy rule, and whether the estimate froze;
  2. submap generation with identical keyframes (fixed5_alg2 and the steady variant fixed5_steady against
     fixed5_dlio, and alg1_alg2 against alg1):
     keyframes per submap, 4-DoF ATE ratio, ms per scan ratio (the strategies of one run share its process and
     scans, so the ratio is side by side; the machine's load is not controlled here);
  3. the verdict per criterion, PASS or FAIL, and what failed. A drive whose run failed, whose vehicle left its
     route or whose estimate froze is a FAIL of every criterion it touches, never a number.
Exit status: 0 when every criterion holds on every drive, 1 otherwise, 2 on unreadable input.
"""
import csv, glob, json, os, sys

ATE_BOUND = 1.1          # ATE within 1.1x of the reference's
DEGENERATE_SHARE = 0.02  # the degeneracy rule fires on at most 2 % of forest and campus scans
SUBMAP_KEYFRAMES = 3.0   # Alg. 2's keyframes per submap


def load(sweep):
    runs = []
    for f in sorted(glob.glob(os.path.join(sweep, 'runs', '*', 'run', 'metrics.json'))):
        try:
            m = json.load(open(f))
        except (OSError, ValueError) as e:
            sys.exit(f'dod.py: {f}: {e}')
        runs.append(m)
    missing = [d for d in sorted(glob.glob(os.path.join(sweep, 'runs', '*')))
               if not os.path.exists(os.path.join(d, 'run', 'metrics.json'))]
    return runs, missing


def figures(s):
    x = s['metrics']
    return {'keyframes': x['keyframes']['count'], 'mb': x['keyframes']['bytes'] / 1e6,
            'ate': x['ate']['position_yaw_aligned']['rmse_m'], 'ate_se3': x['ate']['se3_aligned']['rmse_m'],
            'degenerate_share': x['degenerate']['share'],
            'kf_degeneracy': x['keyframes']['reasons'].get('degeneracy', 0),
            'reasons': x['keyframes']['reasons'], 'frozen': x['estimate_frozen'],
            'not_ok': x['scans_not_ok'], 'per_submap': x['submap_keyframes']['mean'],
            'ms': x['time_ms']['total']['mean']}


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    runs, missing = load(sys.argv[1])
    rows, fails = [], []
    for d in missing:
        fails.append(f'{d}: no metrics.json (the run failed or did not finish)')
    for m in runs:
        sc = m['scenario']
        drive = f"{sc['name']} seed {sc['seed']}"
        v = m['vehicle']
        s = {st['name']: figures(st) for st in m['strategies']}
        if not v['finished'] or v['off_route'] or v['stuck']:
            fails.append(f'{drive}: vehicle {v["message"] or "did not finish its route"}')
        if m['failures']:
            fails.append(f'{drive}: failures {m["failures"]}')
        ref = s['dlio']
        print(f'\n## {drive}: {m["path_length_m"]:.0f} m, {sc["duration"]:.0f} s\n')
        print('| strategy | keyframes (x dlio) | MB (x dlio) | ATE 4-DoF m (x dlio) | ATE SE(3) m | degenerate scans | '
              'degeneracy keyframes | keyframes/submap | ms/scan (x dlio) | frozen |')
        print('|---|---|---|---|---|---|---|---|---|---|')
        for name, f in s.items():
            print(f"| {name} | {f['keyframes']} ({f['keyframes'] / ref['keyframes']:.2f}) | {f['mb']:.1f} "
                  f"({f['mb'] / ref['mb']:.2f}) | {f['ate']:.3f} ({f['ate'] / ref['ate']:.2f}) | {f['ate_se3']:.3f} | "
                  f"{100 * f['degenerate_share']:.1f} % | {f['kf_degeneracy']} | {f['per_submap']:.2f} | "
                  f"{f['ms']:.1f} ({f['ms'] / ref['ms']:.2f}) | {'FROZEN' if f['frozen'] else 'no'} |")
            rows.append({'drive': sc['name'], 'seed': sc['seed'], 'strategy': name, 'path_m': m['path_length_m'],
                         **{k: f[k] for k in ('keyframes', 'mb', 'ate', 'ate_se3', 'degenerate_share',
                                              'kf_degeneracy', 'per_submap', 'ms', 'frozen')}})
            if f['frozen']:
                fails.append(f'{drive}: {name} estimate frozen')
        # the criteria
        a1 = s.get('alg1')
        if a1:
            ok = a1['keyframes'] <= ref['keyframes'] and a1['mb'] <= ref['mb'] and a1['ate'] <= ATE_BOUND * ref['ate']
            if not ok:
                fails.append(f"{drive}: alg1 {a1['keyframes']} keyframes / {a1['mb']:.1f} MB / ATE "
                             f"{a1['ate'] / ref['ate']:.2f}x against dlio's {ref['keyframes']} / {ref['mb']:.1f} MB")
        if 'hallway' not in sc['name']:
            for name, f in s.items():
                if f['degenerate_share'] > DEGENERATE_SHARE:
                    fails.append(f"{drive}: {name} degenerate on {100 * f['degenerate_share']:.1f} % of scans")
        for alg2, base in (('fixed5_alg2', 'fixed5_dlio'), ('fixed5_steady', 'fixed5_dlio'), ('alg1_alg2', 'alg1')):
            if alg2 in s and base in s:
                g, b = s[alg2], s[base]
                if g['per_submap'] > SUBMAP_KEYFRAMES:
                    fails.append(f"{drive}: {alg2} {g['per_submap']:.2f} keyframes per submap")
                if g['ate'] > ATE_BOUND * b['ate']:
                    fails.append(f"{drive}: {alg2} ATE {g['ate'] / b['ate']:.2f}x {base}'s")
                if g['ms'] > b['ms']:
                    fails.append(f"{drive}: {alg2} {g['ms'] / b['ms']:.2f}x {base}'s ms/scan")
    if '--csv' in sys.argv:
        with open(sys.argv[sys.argv.index('--csv') + 1], 'w', newline='') as out:
            w = csv.DictWriter(out, fieldnames=list(rows[0].keys()))
            w.writeheader()
            w.writerows(rows)
    print('\n## Verdict\n')
    print('\n'.join(f'- FAIL {f}' for f in fails) if fails else '- PASS: every criterion on every drive')
    return 1 if fails else 0


if __name__ == '__main__':
    sys.exit(main())
