#!/usr/bin/python3
"""Where a strategy's keyframes are and how its estimate drifts, on ground truth (see README.md).

usage: diagnose.py RUN_FOLDER STRATEGY[,STRATEGY...] [ALIAS_M]

Per strategy of a `kfsim run` folder:
  - relative pose error over 1, 10 and 100 scans (mean translation [mm], yaw and tilt [mdeg]), from
    STRATEGY/estimate_tum.txt against groundtruth_tum.txt;
  - the keyframes' spacing along the drive (median, max) and the true distance from every scan to its nearest
    keyframe (p95, max), from STRATEGY/scans.csv;
  - aliasing, where STRATEGY/descriptors.bin exists: the share of non-keyframe scans whose nearest keyframe in
    descriptor space (of those added before it) lies more than ALIAS_M (default 10) m away.
"""
import csv, os, sys

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'unit_weight'))
from distance import read_descriptors  # noqa: E402


def tum(path):
    d = np.loadtxt(path)
    return {round(t, 4): (p, q) for t, p, q in zip(d[:, 0], d[:, 1:4], d[:, 4:8])}


def matrix(p, q):
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(q).as_matrix()
    m[:3, 3] = p
    return m


def rpe(est, gt, lag):
    ts = sorted(t for t in est if t in gt)
    tr, yaw, tilt = [], [], []
    for a, b in zip(ts, ts[lag:]):
        e = np.linalg.inv(np.linalg.inv(matrix(*gt[a])) @ matrix(*gt[b])) @ (
            np.linalg.inv(matrix(*est[a])) @ matrix(*est[b]))
        z, y, x = Rotation.from_matrix(e[:3, :3]).as_euler('zyx', degrees=True)
        tr.append(np.linalg.norm(e[:3, 3])), yaw.append(abs(z)), tilt.append(np.hypot(y, x))
    return 1000 * np.mean(tr), 1000 * np.mean(yaw), 1000 * np.mean(tilt)


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    run, names = sys.argv[1], sys.argv[2].split(',')
    alias_m = float(sys.argv[3]) if len(sys.argv) > 3 else 10.0
    gt = tum(os.path.join(run, 'groundtruth_tum.txt'))
    for name in names:
        est = tum(os.path.join(run, name, 'estimate_tum.txt'))
        errs = ' | '.join('%d scans %.1f mm %.1f / %.1f mdeg' % ((lag,) + rpe(est, gt, lag)) for lag in (1, 10, 100))
        rows = list(csv.DictReader(open(os.path.join(run, name, 'scans.csv'))))
        t0 = int(rows[0]['stamp_ns'])
        pos = np.array([gt[round((int(r['stamp_ns']) - t0) * 1e-9, 4)][0][:2] for r in rows])
        is_kf = np.array([r['keyframe_added'] in ('1', 'true') for r in rows])
        K = pos[is_kf]
        spacing = np.linalg.norm(np.diff(K, axis=0), axis=1)
        nearest = np.array([np.min(np.linalg.norm(K - p, axis=1)) for p in pos])
        line = (f'{name}: RPE {errs}; {len(K)} keyframes, spacing median {np.median(spacing):.1f} max '
                f'{spacing.max():.1f} m; scan to nearest keyframe p95 {np.percentile(nearest, 95):.2f} max '
                f'{nearest.max():.2f} m')
        desc = os.path.join(run, name, 'descriptors.bin')
        if os.path.exists(desc):
            t, d = read_descriptors(desc)
            index = {int(round(x * 1e9)): k for k, x in enumerate(t)}
            k_of_row = [index.get(int(r['stamp_ns'])) for r in rows]
            seen, aliased, scans = [], 0, 0
            for row, k in enumerate(k_of_row):
                if k is None:
                    continue
                if is_kf[row]:
                    seen.append(row)
                    continue
                if not seen:
                    continue
                kk = [k_of_row[j] for j in seen]
                j = seen[int(np.argmin(np.linalg.norm(d[kk] - d[k], axis=1)))]
                scans += 1
                aliased += np.linalg.norm(pos[j] - pos[row]) > alias_m
            line += f'; descriptor-nearest keyframe > {alias_m:g} m away for {100 * aliased / max(scans, 1):.1f} % of the scans'
        print(line)


if __name__ == '__main__':
    main()
