#!/usr/bin/python3
"""Descriptor distance against true separation on a kfsim run: for every 4th scan of the strategy's
descriptors.bin (dlio) and each pair of them, the planar distance of their true positions
(RUN/groundtruth_tum.txt) and the Euclidean distance of their descriptors; per separation bin the median and the
share above alpha = 0.22 (Alg. 1's default). One markdown row per NAME=RUN argument.

    reports/tradeoffs/heldout_long/descriptor_vs_separation.py forest_os0_s8=/tmp/seeds/runs/0000/run
"""
import os, sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'unit_weight'))
from distance import read_descriptors  # noqa: E402

BINS = [0, 1, 2, 4, 6, 10, 20, 40]  # [m]
ALPHA = 0.22

for name, run in (a.split('=', 1) for a in sys.argv[1:]):
    t, D = read_descriptors(os.path.join(run, 'dlio', 'descriptors.bin'))
    gt = np.loadtxt(os.path.join(run, 'groundtruth_tum.txt'))
    P = gt[np.searchsorted(gt[:, 0], t - 1e-6).clip(0, len(gt) - 1), 1:3]
    k = np.arange(0, len(t), 4)
    iu = np.triu_indices(len(k), 1)
    s = np.linalg.norm(P[k, None] - P[None, k], axis=2)[iu]
    d = np.linalg.norm(D[k, None] - D[None, k], axis=2)[iu]
    row = []
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        m = (s >= lo) & (s < hi)
        row.append('%.3f (%2.0f%%)' % (np.median(d[m]), 100 * np.mean(d[m] > ALPHA)) if m.any() else 'n/a')
    print('| %s | %s |' % (name, ' | '.join(row)))
