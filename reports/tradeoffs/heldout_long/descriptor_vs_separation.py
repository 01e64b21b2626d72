#!/usr/bin/python3
"""Descriptor distance against true separation on a kfsim run: for every 4th scan of the strategy's
descriptors.bin (default dlio) and each pair of them, the planar distance of their true positions
(RUN/groundtruth_tum.txt) and the Euclidean distance of their descriptors; per separation bin the median and the
share above alpha = 0.22 (Alg. 1's default). One markdown row per NAME=RUN argument.

    reports/tradeoffs/heldout_long/descriptor_vs_separation.py forest_os0_s8=/tmp/seeds/runs/0000/run
"""
import numpy as np, struct, sys
def load(run, strat='dlio'):
    b = open(f'{run}/{strat}/descriptors.bin','rb').read()
    n, p = struct.unpack_from('<II', b, 8); size = 16 + 4*p
    rec = np.frombuffer(b[16:16+n*size], dtype=np.uint8).reshape(n, size)
    stamps = rec[:, :8].copy().view('<i8').ravel()
    D = rec[:, 16:].copy().view('<f4').reshape(n, p)
    gt = {}
    for line in open(f'{run}/groundtruth_tum.txt'):
        if line.startswith('#') or not line.strip(): continue
        v = line.split(); gt[round(float(v[0])*1e9)] = np.array([float(x) for x in v[1:4]])
    keep = [i for i in range(n) if stamps[i] in gt]
    return D[keep], np.array([gt[stamps[i]] for i in keep])
bins = [0, 1, 2, 4, 6, 10, 20, 40]
for name, run in [(a.split('=')[0], a.split('=')[1]) for a in sys.argv[1:]]:
    D, P = load(run)
    idx = np.arange(0, len(D), 4)
    D, P = D[idx], P[idx]
    sep = np.linalg.norm(P[:, None, :2] - P[None, :, :2], axis=2)
    dd = np.linalg.norm(D[:, None, :] - D[None, :, :], axis=2)
    iu = np.triu_indices(len(D), 1)
    s, d = sep[iu], dd[iu]
    row = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        m = (s >= lo) & (s < hi)
        row.append('%.3f (%2.0f%%)' % (np.median(d[m]), 100*np.mean(d[m] > 0.22)) if m.any() else 'n/a')
    print('| %s | %s |' % (name, ' | '.join(row)))
