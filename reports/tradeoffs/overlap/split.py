#!/usr/bin/python3
"""Keyframes and accuracy against dlio's, calibration seeds apart from held-out ones (see README.md).

usage: split.py SOURCE[,SOURCE...] CALIBRATION_SEEDS [FIGURE]

SOURCE: a finished `kfsim sweep` folder, or a runs CSV written by this script; several (comma-separated) are
joined by (scenario, seed), so sweeps of other strategies on the same scenarios and seeds add columns. The rows
of the sweep folders are written next to FIGURE (or to ./runs.csv) as FIGURE_runs.csv, one line per (scenario,
seed, strategy). One source must hold the strategy dlio.
CALIBRATION_SEEDS: comma-separated seeds; the other seeds are the held-out ones. Prints per scene and part the
median over seeds of each strategy's keyframes, keyframe MB, 4-DoF and SE(3) ATE with the median ratio to dlio
of the same seed, and each seed's 4-DoF ratio. FIGURE: also FIGURE.png, the median ratios (gnuplot, pngcairo).
"""
import collections, csv, json, os, subprocess, sys

import numpy as np

FIELDS = ['keyframes', 'keyframe_mb', 'ate_4dof_m', 'ate_se3_m']


def from_sweep(root):
    plan = json.load(open(os.path.join(root, 'plan.json')))
    labels = plan['axes'][0]['labels']
    rows = []
    for r in plan['runs']:
        m = json.load(open(os.path.join(root, r['folder'], 'run', 'metrics.json')))
        for s in m['strategies']:
            x = s['metrics']
            rows.append({'scenario': labels[r['values'][0]], 'seed': r['seed'], 'strategy': s['name'],
                         'keyframes': x['keyframes']['count'], 'keyframe_mb': x['keyframes']['bytes'] / 1e6,
                         'ate_4dof_m': x['ate']['position_yaw_aligned']['rmse_m'],
                         'ate_se3_m': x['ate']['se3_aligned']['rmse_m']})
    return rows


def main():
    source, cal = sys.argv[1], set(int(x) for x in sys.argv[2].split(','))
    figure = sys.argv[3] if len(sys.argv) > 3 else None
    rows, swept = [], []
    for src in source.split(','):
        if os.path.isdir(src):
            swept += from_sweep(src)
        else:
            rows += list(csv.DictReader(open(src)))
    if swept:
        out = (figure + '_runs.csv') if figure else 'runs.csv'
        with open(out, 'w', newline='') as f:
            w = csv.DictWriter(f, ['scenario', 'seed', 'strategy'] + FIELDS, lineterminator='\n')
            w.writeheader()
            w.writerows(swept)
    rows += swept
    data = collections.defaultdict(dict)
    for r in rows:
        data[(r['scenario'], int(r['seed']))][r['strategy']] = [float(r[k]) for k in FIELDS]
    scenes = list(dict.fromkeys(r['scenario'] for r in rows))
    names = list(dict.fromkeys(r['strategy'] for r in rows))

    print('| scene | seeds | strategy | keyframes (x dlio) | MB (x dlio) | ATE 4-DoF m (x dlio) | 4-DoF x dlio per seed '
          '| ATE SE(3) m (x dlio) |')
    print('|---|---|---|---|---|---|---|---|')
    blocks = []
    for sc in scenes:
        for part, held in [('calibration', False), ('held out', True)]:
            seeds = sorted(s for (c, s) in data if c == sc and (s not in cal) == held)
            if not seeds:
                continue
            block = []
            for n in names:
                if any(n not in data[(sc, s)] for s in seeds):
                    continue  # not run on this scene
                v = np.array([data[(sc, s)][n] for s in seeds])
                d = np.array([data[(sc, s)]['dlio'] for s in seeds])
                med, ratio = np.median(v, axis=0), np.median(v / d, axis=0)
                per_seed = ' '.join(f'{x:.2f}' for x in v[:, 2] / d[:, 2])
                print(f"| {sc} | {part} {','.join(map(str, seeds))} | {n} | {med[0]:.0f} ({ratio[0]:.2f}) | "
                      f"{med[1]:.1f} ({ratio[1]:.2f}) | {med[2]:.3f} ({ratio[2]:.2f}) | {per_seed} | "
                      f"{med[3]:.3f} ({ratio[3]:.2f}) |")
                block.append(f'{ratio[0]:.4f} {ratio[2]:.4f} "{n}"')
            blocks.append((sc, part, block))
    if not figure:
        return

    # the figure: per scene, each strategy's median keyframe ratio against its median 4-DoF ATE ratio
    with open(figure + '.dat', 'w') as f:
        for sc, part, block in blocks:
            f.write(f'# {sc} {part}\n' + '\n'.join(block) + '\n\n\n')
    plot = [f"set terminal pngcairo size {500 * len(scenes)},450 font 'Sans,10'", f"set output '{figure}.png'",
            f"set multiplot layout 1,{len(scenes)}", "set xlabel 'keyframes / dlio (median over seeds)'",
            "set ylabel '4-DoF ATE / dlio (median over seeds)'", "set logscale x", "set grid", "set key top right",
            "set xrange [0.1:10]", "set yrange [0:2]", "set arrow 1 from graph 0, first 1.1 to graph 1, first 1.1 nohead dt 2"]
    index = 0
    for sc in scenes:
        parts = [(i, part) for i, (s, part, _) in enumerate(blocks) if s == sc]
        plot.append(f"set title '{sc}' noenhanced")
        terms = []
        for i, part in parts:
            style = 'pt 7' if part == 'calibration' else 'pt 5'
            offset = '0,1' if part == 'calibration' else '0,-1'
            terms += [f"'{figure}.dat' index {i} using 1:2 with points {style} ps 1.5 title '{part}'",
                      f"'' index {i} using 1:2:3 with labels offset {offset} notitle"]
        plot.append('plot ' + ', '.join(terms))
        index += len(parts)
    subprocess.run(['gnuplot'], input='\n'.join(plot), text=True, check=True)
    os.remove(figure + '.dat')


if __name__ == '__main__':
    main()
