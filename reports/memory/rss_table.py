#!/usr/bin/python3
"""Resident memory against map bytes, one `kfsim run` folder per process (see README.md).

usage: rss_table.py RUN_FOLDER [RUN_FOLDER ...]

Per folder: the process's RSS after its first and last scan (memory.csv), its growth, and per strategy the map
after the last scan (scans.csv map_bytes: keyframes and merged submap) and the keyframes' exact bytes
(metrics.json); then the growth per map byte.
"""
import csv, json, os, sys


def last_map_bytes(path):
    last = None
    with open(path) as f:
        for row in csv.DictReader(f):
            if row.get('map_bytes'):
                last = int(row['map_bytes'])
    return last


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print('| process | strategies | RSS after the first scan [MB] | after the last [MB] | growth [MB] | maps after the last scan [MB] | keyframe bytes [MB] | growth / maps |')
    print('|---|---|---|---|---|---|---|---|')
    for run in sys.argv[1:]:
        with open(os.path.join(run, 'memory.csv')) as f:
            rss = [int(r['rss_bytes']) for r in csv.DictReader(f)]
        m = json.load(open(os.path.join(run, 'metrics.json')))
        names = [s['name'] for s in m['strategies']]
        maps = sum(last_map_bytes(os.path.join(run, n, 'scans.csv')) for n in names)
        kf = sum(s['metrics']['keyframes']['bytes'] for s in m['strategies'])
        growth = rss[-1] - rss[0]
        print('| %s | %s | %.0f | %.0f | %.1f | %.1f | %.1f | %.2f |' % (
            os.path.basename(os.path.normpath(run)), ', '.join(names), rss[0] / 1e6, rss[-1] / 1e6, growth / 1e6,
            maps / 1e6, kf / 1e6, growth / maps))


if __name__ == '__main__':
    main()
