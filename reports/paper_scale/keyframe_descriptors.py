#!/usr/bin/python3
"""Writes the keyframes of one strategy of a kfsim run as a folder kfsim summarize reads: OUT/descriptors.bin (the
keyframes' rows of RUN/NAME/descriptors.bin, in keyframe order) and OUT/estimate_tum.txt (their estimated poses), so
Alg. 3 and greedy can be compared on a mission's keyframes (the paper: 456 -> 75 and 300).

    reports/paper_scale/keyframe_descriptors.py RUN/dlio /tmp/dlio_keyframes
    build/bin/kfsim summarize --in /tmp/dlio_keyframes --keyframes 75 --method greedy --out /tmp/sum75_greedy

The keyframes are the scans whose scans.csv row has keyframe_added 1 (keyframe_id 0, 1, ... in order); a row is
matched to its descriptor by its stamp. Exits non-zero, writing nothing, when a keyframe has no descriptor."""
import csv
import os
import struct
import sys


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    src, out = sys.argv[1], sys.argv[2]
    with open(os.path.join(src, "descriptors.bin"), "rb") as f:
        data = f.read()
    if data[:8] != b"KFDESC01":
        sys.exit(f"{src}/descriptors.bin: not a descriptors.bin file (no magic KFDESC01)")
    count, dim = struct.unpack_from("<II", data, 8)
    size = 16 + 4 * dim
    rows = {struct.unpack_from("<q", data, 16 + i * size)[0]: data[16 + i * size:16 + (i + 1) * size]
            for i in range(count)}
    poses = {}
    with open(os.path.join(src, "estimate_tum.txt")) as f:
        for line in f:
            if line.strip() and not line.startswith("#"):
                poses[round(float(line.split()[0]) * 1e9)] = line
    keyframes = []
    with open(os.path.join(src, "scans.csv")) as f:
        for r in csv.DictReader(f):
            if r["keyframe_added"] == "1":
                keyframes.append((int(r["keyframe_id"]), int(r["stamp_ns"])))
    keyframes.sort()
    if [k for k, _ in keyframes] != list(range(len(keyframes))):
        sys.exit(f"{src}/scans.csv: keyframe_id is not 0..{len(keyframes) - 1} over the rows with keyframe_added 1")
    missing = [s for _, s in keyframes if s not in rows or s not in poses]
    if missing:
        sys.exit(f"{src}: keyframe stamp {missing[0]} has no row in descriptors.bin or estimate_tum.txt")
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "descriptors.bin"), "wb") as f:
        f.write(b"KFDESC01" + struct.pack("<II", len(keyframes), dim))
        for _, s in keyframes:
            f.write(rows[s])
    with open(os.path.join(out, "estimate_tum.txt"), "w") as f:
        for _, s in keyframes:
            f.write(poses[s])
    print(f"{out}: {len(keyframes)} keyframes of {count} scans, {dim}-d descriptors")


main()
