#!/usr/bin/python3
"""The descriptor distance against the true displacement, from `kfsim run` outputs (see README.md).

usage: distance.py RUN_FOLDER STRATEGY [STRATEGY ...]

For each strategy, reads RUN_FOLDER/STRATEGY/descriptors.bin (every scan's descriptor, as kfsim writes it) and
RUN_FOLDER/groundtruth_tum.txt, and prints the standstill floor (the median distance between scans of the start's
standstill, within 5 mm of the first pose) and the median distance between scans of one pass (at most 20 s apart,
so no revisit) whose true horizontal positions are 0.5-1, 1-2, 2-4, 4-6, 6-10 and 10-20 m apart.
"""
import os, sys

import numpy as np

BINS = [(0.5, 1), (1, 2), (2, 4), (4, 6), (6, 10), (10, 20)]


def read_descriptors(path):
    # kfsim descriptors.bin: 8-byte magic, count and dimension (uint32), then (stamp int64, id uint64, floats)
    b = open(path, 'rb').read()
    n, dim = np.frombuffer(b[8:16], dtype='<u4')
    rec = np.dtype([('t', '<i8'), ('id', '<u8'), ('d', '<f4', (dim,))])
    r = np.frombuffer(b[16:], dtype=rec, count=n)
    return r['t'] * 1e-9, r['d'].astype(np.float64)


def main():
    run = sys.argv[1]
    gt = np.loadtxt(os.path.join(run, 'groundtruth_tum.txt'))
    print(f"{'strategy':10s} {'floor':>7s} " + ' '.join(f'{lo:g}-{hi:g} m'.rjust(8) for lo, hi in BINS))
    for name in sys.argv[2:]:
        t, d = read_descriptors(os.path.join(run, name, 'descriptors.bin'))
        p = gt[np.searchsorted(gt[:, 0], t - 1e-6).clip(0, len(gt) - 1), 1:3]
        still = np.flatnonzero(np.linalg.norm(p - p[0], axis=1) < 0.005)
        s = d[still]
        floor = np.median([np.linalg.norm(s[i] - s[j]) for i in range(len(s)) for j in range(i + 1, len(s))])
        k = np.arange(0, len(t), 2)  # every second scan keeps the pair count small
        apart = np.linalg.norm(p[k, None] - p[None, k], axis=2)
        same_pass = np.abs(t[k, None] - t[None, k]) <= 20.0
        dist = np.linalg.norm(d[k, None] - d[None, k], axis=2)
        cells = [np.median(dist[(apart >= lo) & (apart < hi) & same_pass]) for lo, hi in BINS]
        print(f'{name:10s} {floor:7.4f} ' + ' '.join(f'{c:8.3f}' for c in cells))


if __name__ == '__main__':
    main()
